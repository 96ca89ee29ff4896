"""``PokeWorld``: one unknown object on the table, the tip, the sensors and the behaviours.

Typical use (the env composes exactly this)::

    world = PokeWorld(random_object(rng), rng, noise=SensorNoise())
    world.reset(rng)
    view = world.silhouette()
    result = world.run_behaviour(3)
    truth = world.truth()
"""

from __future__ import annotations

import copy
import os
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from poke_gym.sim.behaviours import (
    DEFAULT_LIBRARY,
    Behaviour,
    Motion,
    behaviour_library,
    execute,
    plan_ray,
)
from poke_gym.sim.camera import DepthImage, cast, ray_directions
from poke_gym.sim.mjcf import object_from_mjcf
from poke_gym.sim.parts import ObjectSpec
from poke_gym.sim.recorder import Recorder
from poke_gym.sim.result import BehaviourResult
from poke_gym.sim.scene import SceneConfig, SceneIndex, build_spec, resting_pose
from poke_gym.sim.sensors import SensorNoise, add_noise, noisy_quats
from poke_gym.sim.shapes import to_marker_frame, yaw_quat
from poke_gym.sim.truth import object_truth

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
STATE_ALL = mujoco.mjtState.mjSTATE_INTEGRATION
"""Everything the integrator reads (``copy`` and pickling keep it)."""


def data_at(model: mujoco.MjModel, state: NDArray[np.float64], spec: mujoco.mjtState,
            ctrl: NDArray[np.float64] | None = None) -> mujoco.MjData:
    """A fresh ``MjData`` of ``model`` in ``state`` (a ``spec`` state vector), forwarded: the
    scene copy every simulation on the side of a world starts from.

    Parameters
    ----------
    model : the scene's model.
    state : (mj_stateSize(model, spec),) state vector (``STATE_ALL``, ``STATE_SPEC``...).
    spec : the state's components.
    ctrl : (nu,) tip command to set as well, m (``STATE_ALL`` holds it), or None.

    Returns
    -------
    mujoco.MjData
    """
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, np.asarray(state, dtype=np.float64), spec)
    if ctrl is not None:
        data.ctrl[:] = ctrl
    mujoco.mj_forward(model, data)
    return data


def recentre(model: mujoco.MjModel, data: mujoco.MjData, index: SceneIndex,
             radius: float) -> bool:
    """Move the object back over the origin if its marker is farther than ``radius`` from it.

    The world's rule at the start of every behaviour: the marker's x and y become 0 (height
    and orientation kept) and the object's velocities 0, then ``mj_forward``.

    Parameters
    ----------
    model, data : the simulation (``data`` modified).
    index : its addresses.
    radius : m.

    Returns
    -------
    bool
        Whether the object was moved.
    """
    a, b = index.obj_qpos, index.obj_dof
    if np.hypot(data.qpos[a], data.qpos[a + 1]) <= radius:
        return False
    data.qpos[a:a + 2] = 0.0
    data.qvel[b:b + 6] = 0.0
    mujoco.mj_forward(model, data)
    return True


OVERHEAD_FOV_DEG: float = 40.0
"""The overhead camera's vertical field of view, degrees, unless a call asks for another (the
env widens it when the silhouette reaches the border: ``poke_gym.envs.experiment.take_view``)."""


def overhead_view(model: mujoco.MjModel, data: mujoco.MjData, index: SceneIndex,
                  xy: NDArray[np.float64], width: int = 96, height: int = 96,
                  fov_deg: float = OVERHEAD_FOV_DEG, camera_height: float = 0.5) -> DepthImage:
    """Ray-cast depth image and silhouette from a camera looking down from above ``xy``.

    Parameters
    ----------
    model, data : the simulation (positions up to date; not modified).
    index : its addresses (the object body; the tip's body is seen through).
    xy : (2,) world point under the camera, m.
    width, height : pixels.
    fov_deg : vertical field of view, degrees.
    camera_height : camera height above the table, m.

    Returns
    -------
    DepthImage
    """
    origin = np.array([xy[0], xy[1], camera_height])
    return camera_view(model, data, index, origin, np.array([xy[0], xy[1], 0.0]),
                       np.array([0.0, 1.0, 0.0]), fov_deg, width, height)


def camera_view(model: mujoco.MjModel, data: mujoco.MjData, index: SceneIndex,
                origin: NDArray[np.float64], target: NDArray[np.float64],
                up: NDArray[np.float64], fov_deg: float, width: int, height: int) -> DepthImage:
    """Ray-cast depth image of the scene from ``origin`` looking at ``target`` (world, m;
    ``up`` the image's approximate up); the object's hits form the silhouette and the tip's
    geoms are seen through (the camera rides on it or above it)."""
    dirs = ray_directions(origin, target, up, fov_deg, width, height)
    tip_body = int(model.geom_bodyid[index.tip_geom])
    return cast(model, data, origin, dirs, index.body, tip_body)


class PokeWorld:
    """The simulated world of one object.

    Parameters
    ----------
    obj : the object, or MJCF text or a path to an MJCF file (loaded and validated by
        :func:`poke_gym.sim.mjcf.object_from_mjcf`).
    rng : random generator for the first reset and the sensor noise.
    noise : sensor noise; default ``SensorNoise()``.
    config : scene settings; default ``SceneConfig()``.
    motion : behaviour speeds and distances; default ``Motion()``.
    recentre_radius : if the object's marker is farther than this from the origin at the
        start of a behaviour, it is moved back (yaw kept), m.
    library : the behaviour library's name (``poke_gym.sim.behaviours.LIBRARIES``).

    Attributes
    ----------
    model, data : the MuJoCo model and data.
    index : name lookups (:class:`poke_gym.sim.scene.SceneIndex`).
    behaviours : the behaviour library (list of :class:`Behaviour`).
    """

    def __init__(self, obj: ObjectSpec | str | os.PathLike[str], rng: np.random.Generator,
                 noise: SensorNoise | None = None, config: SceneConfig | None = None,
                 motion: Motion | None = None, recentre_radius: float = 0.1,
                 library: str = DEFAULT_LIBRARY) -> None:
        if not isinstance(rng, np.random.Generator):
            raise ValueError("PokeWorld: rng must be a numpy.random.Generator")
        config = config or SceneConfig()
        if not isinstance(obj, ObjectSpec):
            obj = object_from_mjcf(obj, config)
        self._build(obj, noise or SensorNoise(), config, motion or Motion(), recentre_radius,
                    library)
        self.reset(rng)

    def _build(self, obj: ObjectSpec, noise: SensorNoise, config: SceneConfig, motion: Motion,
               recentre_radius: float, library: str = DEFAULT_LIBRARY) -> None:
        """Set the settings and compile the scene (no state: ``reset`` or ``mj_setState``)."""
        self.behaviours: list[Behaviour] = behaviour_library(library=library)
        self.library = library
        self.obj, self.noise, self.config, self.motion = obj, noise, config, motion
        self.recentre_radius = recentre_radius
        self.spec = build_spec(self.obj, self.config)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.index = SceneIndex.of(self.model)
        self._renderer: mujoco.Renderer | None = None

    # --- copies and pickles ----------------------------------------------------------------
    def copy(self, model: mujoco.MjModel | None = None) -> PokeWorld:
        """An independent world in this one's state.

        The copy has its own model (a copy of this one's, or ``model``), its own data in this
        world's integration state (``mjSTATE_INTEGRATION``: time, positions, velocities,
        controls, warm start...) and a copy of the random generator (running the copy does
        not advance this world's stream); the object, settings, scene index and behaviour
        library are shared (never modified).

        Parameters
        ----------
        model : a model of the same scene to use instead of a copy of this one's (e.g. with a
            particle's parameters set); taken as it is, not copied.

        Returns
        -------
        PokeWorld
        """
        clone = object.__new__(PokeWorld)
        clone.obj, clone.noise, clone.config = self.obj, self.noise, self.config
        clone.motion, clone.recentre_radius = self.motion, self.recentre_radius
        clone.spec, clone.index, clone.behaviours = self.spec, self.index, self.behaviours
        clone.library = self.library
        clone._renderer = None
        clone.model = copy.copy(self.model) if model is None else model
        clone.data = data_at(clone.model, self._integration_state(), STATE_ALL)
        clone.rng = copy.deepcopy(self.rng)
        return clone

    def _integration_state(self) -> NDArray[np.float64]:
        out = np.empty(mujoco.mj_stateSize(self.model, STATE_ALL))
        mujoco.mj_getState(self.model, self.data, out, STATE_ALL)
        return out

    def __getstate__(self) -> dict[str, Any]:
        """The object, settings, generator and integration state (the scene is recompiled)."""
        return {"obj": self.obj, "noise": self.noise, "config": self.config,
                "motion": self.motion, "recentre_radius": self.recentre_radius,
                "library": self.library, "rng": self.rng, "state": self._integration_state()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._build(state["obj"], state["noise"], state["config"], state["motion"],
                    state["recentre_radius"], state.get("library", DEFAULT_LIBRARY))
        self.rng = state["rng"]
        self.data = data_at(self.model, state["state"], STATE_ALL)

    # --- state ---------------------------------------------------------------------------
    @property
    def home(self) -> NDArray[np.float64]:
        """(3,) tip park position above the workspace centre, m."""
        return np.array([0.0, 0.0, self.config.z_max - 0.05])

    def reset(self, rng: np.random.Generator) -> None:
        """Put the object at rest near the origin with a random yaw; park the tip.

        Parameters
        ----------
        rng : random generator; it is also kept for the sensor noise that follows.
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError("PokeWorld.reset: rng must be a numpy.random.Generator")
        self.rng = rng
        m, d, ix = self.model, self.data, self.index
        mujoco.mj_resetData(m, d)
        xy = rng.uniform(-0.02, 0.02, size=2)
        pos, quat = resting_pose(self.obj, xy, yaw_quat(float(rng.uniform(-np.pi, np.pi))))
        d.qpos[ix.obj_qpos:ix.obj_qpos + 3] = pos
        d.qpos[ix.obj_qpos + 3:ix.obj_qpos + 7] = quat
        d.qpos[ix.tip_qpos] = self.home
        d.ctrl[:] = self.home
        mujoco.mj_forward(m, d)

    def marker_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """True marker position (3,) m and orientation (4,) (w, x, y, z), world."""
        a = self.index.obj_qpos
        return self.data.qpos[a:a + 3].copy(), self.data.qpos[a + 3:a + 7].copy()

    def get_state(self) -> NDArray[np.float64]:
        """Full physics state (``mjSTATE_FULLPHYSICS``), shape (n,)."""
        n = mujoco.mj_stateSize(self.model, STATE_SPEC)
        out = np.empty(n)
        mujoco.mj_getState(self.model, self.data, out, STATE_SPEC)
        return out

    def truth(self) -> dict[str, float]:
        """Ground truth from the compiled model (see :func:`poke_gym.sim.truth.object_truth`)."""
        return object_truth(self.model, self.index.body)

    # --- sensing -------------------------------------------------------------------------
    def silhouette(self, width: int = 96, height: int = 96, fov_deg: float = OVERHEAD_FOV_DEG,
                   camera_height: float = 0.5) -> DepthImage:
        """Overhead ray-cast depth image and silhouette, camera above the (noisy) marker.

        Parameters
        ----------
        width, height, fov_deg, camera_height : as :func:`overhead_view` (pixels, degrees,
            m above the table).

        Returns
        -------
        DepthImage
        """
        mujoco.mj_forward(self.model, self.data)
        pos, _ = self.marker_pose()
        xy = pos[:2] + self.rng.standard_normal(2) * self.noise.marker_pos[:2]
        return overhead_view(self.model, self.data, self.index, xy, width, height, fov_deg,
                             camera_height)

    def tip_view(self, target: NDArray[np.float64] | None = None, width: int = 64,
                 height: int = 48, fov_deg: float = 60.0) -> DepthImage:
        """Ray-cast depth image from the tip (the camera rides on the manipulator).

        Parameters
        ----------
        target : (3,) world point to look at, m; default the noisy marker position.
        width, height : pixels.
        fov_deg : vertical field of view, degrees.

        Returns
        -------
        DepthImage
        """
        mujoco.mj_forward(self.model, self.data)
        origin = self.data.qpos[self.index.tip_qpos].copy()
        if target is None:
            pos, _ = self.marker_pose()
            target = pos + self.rng.standard_normal(3) * self.noise.marker_pos
        fwd = np.asarray(target, float) - origin
        up = np.array([0.0, 0.0, 1.0]) if abs(fwd[2]) < 0.9 * np.linalg.norm(fwd) else \
            np.array([0.0, 1.0, 0.0])
        return camera_view(self.model, self.data, self.index, origin, np.asarray(target, float),
                           up, fov_deg, width, height)

    # --- behaviours ----------------------------------------------------------------------
    def run_behaviour(self, index: int, target: NDArray[np.float64] | None = None
                      ) -> BehaviourResult:
        """Run behaviour ``index`` of :attr:`behaviours` and return its streams.

        Parameters
        ----------
        index : behaviour index, 0 <= index < len(behaviours).
        target : (2,) or (3,) world point the ray of a ``slide_aimed`` behaviour passes
            through, m (e.g. the belief's COM estimate placed with the current pose); None
            aims at the silhouette centroid. Only ``slide_aimed`` takes one.

        Returns
        -------
        BehaviourResult

        Raises
        ------
        ValueError
            For an index out of range, a target for another kind than ``slide_aimed``, or if
            the object is out of the camera's view.
        SimulationUnstable
            If MuJoCo warns or the state becomes non-finite.
        """
        if not 0 <= int(index) < len(self.behaviours):
            raise ValueError(f"run_behaviour: index {index} outside 0..{len(self.behaviours) - 1}")
        b = self.behaviours[int(index)]
        if target is not None and b.kind != "slide_aimed":
            raise ValueError(f"run_behaviour: a target is for slide_aimed behaviours, not "
                             f"{b.name}")
        recentred = recentre(self.model, self.data, self.index, self.recentre_radius)
        ray = plan_ray(b, self.silhouette(), self.config.tip_radius, self.motion, target)
        initial = self.get_state()
        warm = self.data.qacc_warmstart.copy()
        rec = Recorder(self.model, self.data, self.index, where=b.name)
        lead = 1.05 * self.config.f_max / self.config.kp
        hit = execute(rec, b, ray, self.motion, self.model.opt.timestep, lead)
        return self._result(b, rec.arrays(), (initial, warm), hit, recentred)

    def _result(self, b: Behaviour, r: dict,
                initial: tuple[NDArray[np.float64], NDArray[np.float64]], hit: bool,
                recentred: bool) -> BehaviourResult:
        n, rng = self.noise, self.rng
        c = r["contact"]
        pts = r["point"][c]
        free = r["tip"][~c]
        return BehaviourResult(
            behaviour=b, times=r["time"],
            marker_pos=add_noise(r["pos"], n.marker_pos, rng),
            marker_quat=noisy_quats(r["quat"], n.marker_rot, rng),
            tip_pos=add_noise(r["tip"], n.tip_pos, rng),
            tip_force=add_noise(r["force"], n.tip_force, rng),
            true_marker_pos=r["pos"], true_marker_quat=r["quat"], true_velocity=r["vel"],
            true_omega=r["omega"], true_acceleration=r["acc"], true_alpha=r["alpha"],
            true_tip_pos=r["tip"], true_tip_force=r["force"], contact=c,
            true_contact_point=np.where(c[:, None], r["point"], r["tip"]),
            contact_points=pts,
            contact_points_marker=to_marker_frame(pts, r["pos"][c], r["quat"][c]),
            free_space=free, free_space_marker=to_marker_frame(free, r["pos"][~c], r["quat"][~c]),
            controls=r["ctrl"], initial_state=initial[0], initial_warmstart=initial[1],
            contact_detected=hit,
            recentred=recentred, tip_radius=self.config.tip_radius,
        )

    # --- human view ----------------------------------------------------------------------
    def render(self, width: int = 640, height: int = 480, camera: str = "overview"
               ) -> NDArray[np.uint8]:
        """RGB image for humans (``mujoco.Renderer``, created on first use; MUJOCO_GL=egl).

        Returns
        -------
        (height, width, 3) uint8 image.
        """
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height, width)
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    def close(self) -> None:
        """Release the renderer if one was created."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
