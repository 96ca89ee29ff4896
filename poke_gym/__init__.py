"""poke-gym: learn what an unknown rigid object is by touching it.

The mathematics (``poke_gym.mechanics``, ``poke_gym.geometry``, ``poke_gym.belief``,
``poke_gym.estimation``) is pure numpy/scipy/piqp; the simulator (``poke_gym.sim``) and the
Gymnasium environment (``poke_gym.envs``) build on it.
"""

__version__ = "0.1.0"

PARAMETER_NAMES: tuple[str, ...] = (
    "mass",
    "com_x",
    "com_y",
    "com_z",
    "mu",
    "ixx",
    "iyy",
    "izz",
    "ixy",
    "ixz",
    "iyz",
)
"""The 11 physical unknowns, in the order used everywhere (docs/architecture.md).

COM and inertia (about the COM) are expressed in the marker (body) frame; SI units.
"""

LEARNED_PARAMETERS: tuple[str, ...] = ("mass", "mu", "com_x", "com_y")
"""The parameters the env's observations narrow well below their prior: the set that width
targets, width reports and the planner comparison's score are stated on (docs/identifiability.md:
com_z and the inertia terms stay near their prior or their mass-only reference)."""


def parameter_set(text: str) -> tuple[str, ...]:
    """A command line's set of parameters: ``"learned"`` (:data:`LEARNED_PARAMETERS`),
    ``"all"`` (:data:`PARAMETER_NAMES`) or comma-separated names, in their order. The names
    are not checked here: the setting they go to checks them (and names itself in the
    error)."""
    named = {"learned": LEARNED_PARAMETERS, "all": PARAMETER_NAMES}.get(text.strip())
    return named if named is not None else tuple(s.strip() for s in text.split(",") if s.strip())

# Importing poke_gym registers the env with gymnasium by one plain call. This loads gymnasium
# (~3% of the maths' import time, never mujoco or torch: python -m benchmarks.bench_import,
# tests/test_boundaries.py); mujoco and the env module are imported by ``gymnasium.make``.
# No ``max_episode_steps``: the env ends each episode after its ``budget`` experiments, and
# ``BudgetCheck`` (the outermost wrapper) refuses a caller's TimeLimit that disagrees.
from gymnasium.envs.registration import WrapperSpec, register  # noqa: E402

register(
    id="UnknownObjectPoke-v0",
    entry_point="poke_gym.envs.poke_v0:UnknownObjectPokeEnv",
    additional_wrappers=(WrapperSpec("BudgetCheck", "poke_gym.envs.budget:BudgetCheck", {}),),
)
