"""``UnknownObjectPoke-v0``: choose experiments that identify an unknown object."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES
from poke_gym.belief.filter import BoundedParticleFilter
from poke_gym.belief.filter_options import check_filter_options
from poke_gym.envs.experiment import (
    ExperimentConfig,
    add_view,
    make_prior,
    pose_error,
    resting_pose,
    result_observations,
    update_geometry,
)
from poke_gym.envs.summary import OBS_BOUND, OBS_SIZE, Outcome, belief_vector
from poke_gym.geometry import GeometryBounds
from poke_gym.sim import FAMILIES, PokeWorld, SensorNoise, SimulationUnstable, object_from_mjcf
from poke_gym.sim.sensors import add_noise, noisy_quats
from poke_gym.sim.shapes import quat_to_mat

STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_REST = 50  # tracker samples averaged for the pose at reset
_VIEW_ANGLE = 0.2  # rad: a new overhead view is used when the object has tilted this much
ENV_FILTER_OPTIONS: dict[str, Any] = {"hull_resolution": 12}
"""The env's defaults over the filter's: 12-sided friction polygons (excess factor 3.5%
instead of 16's 2.0%, both supersets of the exact hull). Measured on 60 episodes: the same
coverage and no measurable width cost; a step at 1024 particles ~5% cheaper (the cone
kernel ~12%); docs/env.md, "Coverage, current")."""


def _mean_pose(world: PokeWorld, rng: np.random.Generator, k: int) -> tuple:
    """Measured resting pose: the mean of ``k`` noisy tracker readings (R (3, 3), p (3,))."""
    p, q = world.marker_pose()
    pos = add_noise(np.tile(p, (k, 1)), world.noise.marker_pos, rng).mean(axis=0)
    quats = noisy_quats(np.tile(q, (k, 1)), world.noise.marker_rot, rng)
    quats = quats * np.where(quats @ quats[0] < 0, -1.0, 1.0)[:, None]
    qm = quats.mean(axis=0)
    return quat_to_mat(qm / np.linalg.norm(qm)), pos


def _check_range(name: str, v: object, positive: bool = True) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in v)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError(f"UnknownObjectPoke: {name} must be a (lo, hi) pair, got {v!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi and (lo > 0 or not positive)):
        raise ValueError(f"UnknownObjectPoke: {name} needs finite 0 < lo < hi, got {v!r}")
    return lo, hi


class UnknownObjectPokeEnv(gym.Env[NDArray[np.float32], np.int64]):
    """## Description

    An unknown rigid object rests on a table. A robot with a single point tip (force
    sensor) and a tracker on one point of the object (the marker frame) runs experiments:
    pushes, topples and probes. The agent chooses which experiment to run next so that a
    *bounded particle filter* learns the object's mass, centre of mass, inertia and table
    friction (11 parameters, marker frame) and its convex geometry as fast as possible. The
    table's pressure distribution is indeterminate, so each observation constrains the
    parameters only through a convex set of possible table wrenches; the belief reports 95%
    credal intervals. See docs/env.md.

    ## Action Space

    ``Discrete(47)``: the behaviour to run (``poke_gym.sim.behaviour_library``: 18 slides,
    18 topples, 6 side probes, 5 top probes, planned from the overhead silhouette).

    ## Observation Space

    ``Box(-10, 10, (60,), float32)``: a summary of the belief, laid out in
    :mod:`poke_gym.envs.summary`: width ratios of the 11 intervals, the intervals normalised by
    the prior's range, the outer/inner geometry offsets along the marker axes, volume ratios,
    the last experiment's outcome, progress and filter health.

    ## Rewards

    ``reward = info["reward_terms"]["width"] + info["reward_terms"]["geometry"]`` with
    ``width`` the decrease of the summed width ratios (interval width over the prior's, 11
    parameters) and ``geometry`` = ``geometry_weight`` times the decrease of
    (outer - inner volume) over the outer volume at reset.

    ## Starting State

    A new random object (``object_family``) or the user's (``object_mjcf``) at rest near the
    origin with a random yaw; the geometry bounds from one overhead ray-cast view; the filter's
    particles drawn from the prior (COM inside the outer bound, ``mass_range``, ``mu_range``).

    ## Episode End

    Terminated when every width ratio is below ``width_tolerance``; truncated after
    ``budget`` experiments, or when the simulation becomes unstable or cannot run the
    experiment (``info["simulation_unstable"]``, ``info["simulation_warning"]``; the belief is
    left untouched).

    ## Arguments

    - ``object_mjcf`` (str | None): an MJCF ``<body>`` fragment (optional site ``marker``).
    - ``object_family`` (str | None): one of ``box, cylinder, prism, composite``; None draws one.
    - ``n_particles`` (int, 256), ``budget`` (int, 20), ``width_tolerance`` (float, 0.05).
    - ``noise`` (SensorNoise | dict | None): tracker/tip noise (``SensorNoise`` fields).
    - ``mass_range`` ((lo, hi) kg), ``mu_range`` ((lo, hi)): the prior's ranges.
    - ``geometry_weight`` (float, 1.0), ``filter_options`` (dict, over
      :data:`ENV_FILTER_OPTIONS`: ``hull_resolution`` 12; ``rule`` and ``rule_options`` choose
      a registered update rule, :func:`poke_gym.belief.rules.register_rule`), ``experiment``
      (ExperimentConfig), ``render_mode`` (``"rgb_array"`` or None).

    ## Version History

    - v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        object_mjcf: str | None = None,
        object_family: str | None = None,
        n_particles: int = 256,
        budget: int = 20,
        noise: SensorNoise | dict[str, Any] | None = None,
        mass_range: tuple[float, float] = (0.05, 5.0),
        mu_range: tuple[float, float] = (0.05, 1.2),
        width_tolerance: float = 0.05,
        geometry_weight: float = 1.0,
        filter_options: dict[str, Any] | None = None,
        experiment: ExperimentConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        if object_mjcf is not None and not isinstance(object_mjcf, str):
            raise ValueError("UnknownObjectPoke: object_mjcf must be an MJCF <body> string")
        if object_family is not None and object_family not in FAMILIES:
            raise ValueError(f"UnknownObjectPoke: object_family {object_family!r} not in "
                             f"{FAMILIES}")
        if not isinstance(n_particles, int | np.integer) or isinstance(n_particles, bool) \
                or n_particles < 16:
            raise ValueError(f"UnknownObjectPoke: n_particles must be an integer >= 16, "
                             f"got {n_particles!r}")
        if not isinstance(budget, int | np.integer) or isinstance(budget, bool) or budget < 1:
            raise ValueError(f"UnknownObjectPoke: budget must be an integer >= 1, got {budget!r}")
        if not (np.isfinite(width_tolerance) and width_tolerance > 0):
            raise ValueError("UnknownObjectPoke: width_tolerance must be finite and > 0")
        if not (np.isfinite(geometry_weight) and geometry_weight >= 0):
            raise ValueError("UnknownObjectPoke: geometry_weight must be finite and >= 0")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"UnknownObjectPoke: render_mode {render_mode!r} not in "
                             f"{self.metadata['render_modes']}")
        if isinstance(noise, dict):
            try:
                noise = SensorNoise(**noise)
            except TypeError as exc:
                raise ValueError(f"UnknownObjectPoke: bad noise settings ({exc})") from None
        if noise is not None and not isinstance(noise, SensorNoise):
            raise ValueError("UnknownObjectPoke: noise must be a SensorNoise, a dict or None")
        if experiment is not None and not isinstance(experiment, ExperimentConfig):
            raise ValueError("UnknownObjectPoke: experiment must be an ExperimentConfig")
        self.object_spec = object_from_mjcf(object_mjcf) if object_mjcf is not None else None
        self.object_family = object_family
        self.n_particles = int(n_particles)
        self.budget = int(budget)
        self.noise = noise or SensorNoise()
        self.mass_range = _check_range("mass_range", mass_range)
        self.mu_range = _check_range("mu_range", mu_range)
        self.width_tolerance = float(width_tolerance)
        self.geometry_weight = float(geometry_weight)
        self.filter_options = {**ENV_FILTER_OPTIONS, **(filter_options or {})}
        check_filter_options(self.filter_options)  # a malformed option fails here, by name
        self.experiment = experiment or ExperimentConfig()
        self.render_mode = render_mode
        self.n_actions = 47
        self.action_space = spaces.Discrete(self.n_actions)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (OBS_SIZE,), np.float32)
        self.world: PokeWorld | None = None
        self._renderer = None

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        seeds = rng.integers(0, 2**63 - 1, size=3)
        self._world_rng = np.random.default_rng(int(seeds[0]))
        self._filter_rng = np.random.default_rng(int(seeds[1]))
        obj_rng = np.random.default_rng(int(seeds[2]))
        from poke_gym.sim import random_object  # local: only needed for random objects

        obj = self.object_spec or random_object(obj_rng, self.object_family)
        self.world = PokeWorld(obj, self._world_rng, noise=self.noise)
        if len(self.world.behaviours) != self.n_actions:
            raise ValueError("UnknownObjectPoke: the behaviour library changed size")
        cfg = self.experiment
        self.geometry = GeometryBounds(workspace=cfg.workspace)
        self._pose = _mean_pose(self.world, self._world_rng, _REST)
        self._views = [self._pose[0].T @ np.array([0.0, 0.0, 1.0])]
        add_view(self.geometry, self.world.silhouette(), self._pose,
                 pose_error(self.noise, cfg, _REST), cfg)
        self.prior = make_prior(self.geometry, self.mass_range, self.mu_range)
        self.filter = BoundedParticleFilter(self.prior, self.n_particles, rng=self._filter_rng,
                                            **self.filter_options)
        self._support = self.prior.support()
        self._outer0 = self.geometry.outer_volume()
        self._steps = 0
        self._view_conflicts = 0
        self._outcome = Outcome(max_observations=cfg.estimation.max_instants)
        self._width = self.filter.total_width()
        self._gap = self._geometry_gap()
        info = self._info({"width": 0.0, "geometry": 0.0}, unstable=False)
        return self._obs(), info

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict]:
        if self.world is None:
            raise RuntimeError("UnknownObjectPoke: call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"UnknownObjectPoke: action {action!r} is not in {self.action_space}")
        a = int(action)
        self._steps += 1
        try:
            result = self.world.run_behaviour(a)
        except (SimulationUnstable, ValueError) as exc:
            # MuJoCo warned / went non-finite, or the world could not run the experiment
            # (e.g. the object left the camera's view): end the episode, keep the belief.
            info = self._info({"width": 0.0, "geometry": 0.0}, unstable=True)
            info["simulation_warning"] = f"{type(exc).__name__}: {exc}"
            return self._obs(), 0.0, False, True, info
        cfg = self.experiment
        est = result_observations(result, self.geometry, self.noise, cfg)
        obs_list = [] if est is None else est.observations
        for o in obs_list:
            self.filter.update(o)
        update_geometry(self.geometry, result, self.noise, cfg)
        rest = resting_pose(result, cfg.rest_samples)
        if rest is not None:
            self._pose = rest
        if rest is not None and self._new_viewpoint(rest[0]):
            try:
                add_view(self.geometry, self.world.silhouette(), rest,
                         pose_error(self.noise, cfg, cfg.rest_samples), cfg)
            except ValueError:  # the view contradicts the bounds (kept as they were)
                self._view_conflicts += 1
        self._outcome = self._outcome_of(result, obs_list, a)
        width, gap = self.filter.total_width(), self._geometry_gap()
        terms = {"width": float(self._width - width),
                 "geometry": float(self.geometry_weight * (self._gap - gap))}
        self._width, self._gap = width, gap
        reward = float(sum(terms.values()))
        ratios = self.filter.width_ratios()
        terminated = bool(max(ratios.values()) < self.width_tolerance)
        truncated = bool(self._steps >= self.budget and not terminated)
        return self._obs(), reward, terminated, truncated, self._info(terms, unstable=False)

    # ------------------------------------------------------------------ pieces
    def _new_viewpoint(self, rot: NDArray[np.float64]) -> bool:
        """Whether the camera's direction in the marker frame is new (> ``_VIEW_ANGLE``).

        An overhead view from a direction already used adds facets but little volume.
        """
        up = rot.T @ np.array([0.0, 0.0, 1.0])
        if any(float(up @ u) > np.cos(_VIEW_ANGLE) for u in self._views):
            return False
        self._views.append(up)
        return True

    def _geometry_gap(self) -> float:
        g = self.geometry
        return float((g.outer_volume() - g.inner_volume()) / self._outer0)

    def _outcome_of(self, result: Any, obs_list: list, action: int) -> Outcome:
        p0, p1 = result.marker_pos[:10].mean(axis=0), result.marker_pos[-10:].mean(axis=0)
        q0, q1 = result.marker_quat[0], result.marker_quat[-1]
        angle = 2.0 * np.arccos(np.clip(abs(float(q0 @ q1)), 0.0, 1.0))
        return Outcome(n_observations=len(obs_list),
                       max_observations=self.experiment.estimation.max_instants,
                       motions=tuple(o.motion for o in obs_list),
                       contact=bool(result.contact_detected),
                       displacement=float(np.linalg.norm(p1 - p0)), rotation=float(angle),
                       action=action, recentred=bool(result.recentred))

    def _obs(self) -> NDArray[np.float32]:
        return belief_vector(self.filter.interval_array(), self._support,
                             self.geometry.summary(), self.geometry.directions, self._outer0,
                             self._outcome, self.n_actions, self._steps / self.budget,
                             self.filter.ess / self.n_particles, self.filter.degenerate,
                             self.n_particles)

    def _info(self, terms: dict[str, float], unstable: bool) -> dict[str, Any]:
        g = self.geometry.summary()
        lo, hi = g["com_box"]  # type: ignore[misc]
        diag = self.filter.diagnostics()
        return {
            "truth": self.world.truth(),  # type: ignore[union-attr]
            "intervals": self.filter.intervals(),
            "width_ratios": self.filter.width_ratios(),
            "geometry": {"inner_volume": float(g["inner_volume"]),  # type: ignore[arg-type]
                         "outer_volume": float(g["outer_volume"]),  # type: ignore[arg-type]
                         "com_box": (np.asarray(lo).copy(), np.asarray(hi).copy()),
                         "inconsistencies": int(g["inconsistencies"]),  # type: ignore
                         "view_conflicts": self._view_conflicts},
            "reward_terms": dict(terms),
            "ess": float(self.filter.ess),
            "degenerate": bool(self.filter.degenerate),
            "diagnostics": diag,
            "simulation_unstable": bool(unstable),
            "n_observations": int(diag["n_observations"]),
            "experiments": self._steps,
        }

    # ------------------------------------------------------------------ render, pickle
    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None or self.world is None:
            return None
        from poke_gym.envs.render import SceneRenderer

        if self._renderer is None:
            self._renderer = SceneRenderer()
        truth = self.world.truth()
        pos, quat = self.world.marker_pose()
        return self._renderer.render(self.world.model, self.world.data,
                                     (quat_to_mat(quat), pos), self.geometry,
                                     self.filter.interval_array(), self._support,
                                     np.array([truth[n] for n in PARAMETER_NAMES]))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.world is not None:
            self.world.close()

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_renderer"] = None
        world = state.pop("world")
        if world is not None:
            n = mujoco.mj_stateSize(world.model, STATE)
            phys = np.empty(n)
            mujoco.mj_getState(world.model, world.data, phys, STATE)
            state["_world_recipe"] = (world.obj, phys, world.rng.bit_generator.state)
        else:
            state["_world_recipe"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        recipe = state.pop("_world_recipe")
        self.__dict__.update(state)
        self.world = None
        if recipe is not None:
            obj, phys, rng_state = recipe
            self.world = PokeWorld(obj, self._world_rng, noise=self.noise)
            mujoco.mj_setState(self.world.model, self.world.data, phys, STATE)
            mujoco.mj_forward(self.world.model, self.world.data)
            self._world_rng.bit_generator.state = rng_state
            self.world.rng = self._world_rng
