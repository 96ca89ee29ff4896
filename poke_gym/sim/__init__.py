"""The MuJoCo world: scene (MjSpec), unknown objects, ground truth, sensors, ray camera,
behaviours and batched particle prediction. See docs/sim.md.

Only this package (and the env above it) imports mujoco.
"""

from poke_gym.sim.behaviours import Behaviour, Motion, behaviour_library
from poke_gym.sim.camera import DepthImage
from poke_gym.sim.errors import SimulationUnstable
from poke_gym.sim.mjcf import EXAMPLE_MESH_OBJECT, EXAMPLE_OBJECTS, object_from_mjcf
from poke_gym.sim.objects import FAMILIES, random_object
from poke_gym.sim.parts import Inertial, ObjectSpec, Part
from poke_gym.sim.result import BehaviourResult
from poke_gym.sim.rollout import BatchPredictor
from poke_gym.sim.scene import SceneConfig
from poke_gym.sim.sensors import SensorNoise
from poke_gym.sim.truth import TRUTH_KEYS, object_truth
from poke_gym.sim.world import PokeWorld

__all__ = [
    "EXAMPLE_MESH_OBJECT",
    "EXAMPLE_OBJECTS",
    "FAMILIES",
    "TRUTH_KEYS",
    "BatchPredictor",
    "Behaviour",
    "BehaviourResult",
    "DepthImage",
    "Inertial",
    "Motion",
    "ObjectSpec",
    "Part",
    "PokeWorld",
    "SceneConfig",
    "SensorNoise",
    "SimulationUnstable",
    "behaviour_library",
    "object_from_mjcf",
    "object_truth",
    "random_object",
]
