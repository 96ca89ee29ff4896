"""``UnknownObjectPoke-v0``: choose experiments that identify an unknown object."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES
from poke_gym.belief.filter import BoundedParticleFilter
from poke_gym.envs.config import PROFILE_ITERATIONS_PER_STEP, RENDER_MODES, EnvConfig
from poke_gym.envs.experiment import (
    add_view,
    make_prior,
    pose_error,
    resting_pose,
    result_observations,
    take_view,
    update_geometry,
)
from poke_gym.envs.reward import belief_score
from poke_gym.envs.summary import OBS_BOUND, OBS_SIZE, Outcome, belief_vector
from poke_gym.geometry import GeometryBounds
from poke_gym.sim import PokeWorld, SimulationUnstable, object_from_mjcf
from poke_gym.sim.sensors import add_noise, noisy_quats
from poke_gym.sim.shapes import quat_to_mat

_REST = 50  # tracker samples averaged for the pose at reset
_VIEW_ANGLE = 0.2  # rad: a new overhead view is used when the object has tilted this much


def _mean_pose(world: PokeWorld, rng: np.random.Generator, k: int) -> tuple:
    """Measured resting pose: the mean of ``k`` noisy tracker readings (R (3, 3), p (3,))."""
    p, q = world.marker_pose()
    pos = add_noise(np.tile(p, (k, 1)), world.noise.marker_pos, rng).mean(axis=0)
    quats = noisy_quats(np.tile(q, (k, 1)), world.noise.marker_rot, rng)
    quats = quats * np.where(quats @ quats[0] < 0, -1.0, 1.0)[:, None]
    qm = quats.mean(axis=0)
    return quat_to_mat(qm / np.linalg.norm(qm)), pos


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

    ``Box(-10, 10, (60,), float32)``, a summary of the belief (blocks of
    :data:`poke_gym.envs.summary.LAYOUT`; ``OBS_SLICES[name]`` indexes one). Parameters are
    in ``PARAMETER_NAMES`` order (mass, com_x, com_y, com_z, mu, ixx, iyy, izz, ixy, ixz,
    iyz); the geometry is in the marker frame.

    | index | meaning | units |
    |---|---|---|
    | 0:11 | interval width over the prior's, per parameter (1: nothing learned) | - |
    | 11:22 | interval lower ends, normalised: (lo - prior lo) / prior width | - |
    | 22:33 | interval upper ends, normalised the same way | - |
    | 33:39 | outer bound's support along +x, -x, +y, -y, +z, -z (marker frame) | dm |
    | 39:45 | inner hull's support along the same axes (0 while unknown) | dm |
    | 45 | inner volume over outer volume | - |
    | 46 | outer volume over the outer volume at reset | - |
    | 47 | observations of the last experiment over the per-experiment maximum | - |
    | 48:51 | fractions of those that were stationary, translating, rotating | - |
    | 51 | the last experiment detected contact | 0 / 1 |
    | 52 | marker displacement during the last experiment | dm |
    | 53 | marker rotation during the last experiment | rad |
    | 54 | (last action + 1) over the number of actions (0 before the first) | - |
    | 55 | experiments done over the budget | - |
    | 56 | effective sample size over the particle count | - |
    | 57 | the filter's degeneracy flag | 0 / 1 |
    | 58 | the last experiment was recentred first | 0 / 1 |
    | 59 | log10 of the particle count over 4 | - |

    ## Rewards

    ``reward = info["reward_terms"]["width"] + info["reward_terms"]["geometry"]`` with
    ``width`` the decrease of the belief's score and ``geometry`` = ``geometry_weight`` times
    the decrease of (outer - inner volume) over the outer volume at reset. The score is set by
    ``reward``: ``"width"`` (default) the sum of the width ratios (marginal interval width at
    ``credal_level`` over the prior's width), ``"log_volume"`` the sum of their logarithms;
    ``reward_parameters`` restricts or weights the parameters (default: all 11, weight 1;
    :mod:`poke_gym.envs.reward`).

    ## Starting State

    A new random object (``object_family``) or the user's (``object_mjcf``) at rest near the
    origin with a random yaw; the geometry bounds from one overhead ray-cast view; the filter's
    particles drawn from the prior (COM inside the outer bound, ``mass_range``, ``mu_range``).

    ## Episode End

    Terminated when every width ratio is below ``width_tolerance``. Truncated after
    ``budget`` experiments (the env's own count: the registration sets no
    ``max_episode_steps``, and a ``max_episode_steps`` other than ``budget`` given to
    ``gymnasium.make`` is refused), or when the simulation becomes unstable or cannot run
    the experiment (``info["simulation_unstable"]``, ``info["simulation_warning"]``; the
    belief is left untouched).

    ## Arguments

    Keyword arguments, validated by :class:`poke_gym.envs.config.EnvConfig` (a bad value is
    a ``ValueError`` naming it, an unknown keyword a ``TypeError``):

    | argument | default | meaning |
    |---|---|---|
    | `object_mjcf` | `None` | the user's object: MJCF text (`<body>`, `<mujoco>`) or a file path |
    | `object_family` | `None` | `box`, `cylinder`, `prism`, `composite`, None draws one |
    | `n_particles` | `256` | particles of the filter |
    | `budget` | `20` | experiments per episode (then truncated) |
    | `noise` | `SensorNoise()` | tracker and tip noise (`SensorNoise` or a dict of it) |
    | `mass_range` | `(0.05, 5.0)` | the prior's mass range (lo, hi), kg |
    | `mu_range` | `(0.05, 1.2)` | the prior's table friction range (lo, hi) |
    | `width_tolerance` | `0.05` | terminated when every width ratio is below |
    | `geometry_weight` | `1.0` | weight of the geometry reward term |
    | `credal_level` | `0.95` | level of the reported intervals (marginal; the reward's too) |
    | `reward` | `'width'` | `"width"` (summed ratios) or `"log_volume"` (summed logs) |
    | `reward_parameters` | `None` | parameters scored: None (all), names or {name: weight} |
    | `filter_options` | `{'hull_resolution': 12, 'profile_iterations': 0}` | the filter's options |
    | `experiment` | `ExperimentConfig()` | settings of the sensor-to-belief glue |
    | `render_mode` | `None` | `"rgb_array"` or None |

    ## Version History

    - v0 (unreleased; improved in place):

      - ``measured_pose`` and ``measured_tip``: the tracker's last resting pose of the marker
        and the tip's last measured position (what the planners' predictions start from);
      - an episode lasts ``budget`` experiments whatever ``max_episode_steps`` says (the
        registration's ``TimeLimit`` of 20 is gone; a ``max_episode_steps`` other than
        ``budget`` is an error);
      - ``object_mjcf`` also takes a ``<mujoco>`` document (mesh assets, inline or OBJ/STL
        files) or a path to an MJCF file;
      - the settings are ``env.config`` (an ``EnvConfig``), not one attribute each;
      - ``info["intervals"]``, the reward and the observation use marginal
        (profile-likelihood) intervals at ``credal_level`` (new, default 0.95), with searched
        edges; the joint credal set's projections are ``info["joint_intervals"]``; the
        inertia terms' marginal intervals are their joint ones (their edges are not searched);
        ``info["observations"]`` holds the last experiment's observations; an experiment in
        which the object tumbles too fast for the fit window gives no observation (it raised);
      - ``info["support"]``: the prior's support of each parameter, the denominators of
        ``info["width_ratios"]``;
      - the overhead views widen their field of view (40, 60, 80 degrees) until the
        silhouette is clear of the image's border, and a silhouette that touches it bounds
        nothing but the table (its cone can cut a large object; episodes of objects whose
        40-degree view is truncated differ);
      - ``reward`` (``"width"``, the default, or ``"log_volume"``) and ``reward_parameters``
        (a subset of the parameters, or weights) choose the width term's score;
      - ``ExperimentConfig.d2_cap`` caps the squared distance each instant counts in the
        likelihood (an outlier model; off by default);
      - initial version.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 4}

    def __init__(self, **settings: Any) -> None:
        self.config = cfg = EnvConfig(**settings)
        self.render_mode = cfg.render_mode
        self.object_spec = None if cfg.object_mjcf is None else object_from_mjcf(cfg.object_mjcf)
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

        cfg = self.config
        obj = self.object_spec or random_object(obj_rng, cfg.object_family)
        self.world = PokeWorld(obj, self._world_rng, noise=cfg.noise)
        if len(self.world.behaviours) != self.n_actions:
            raise ValueError("UnknownObjectPoke: the behaviour library changed size")
        glue = cfg.experiment
        self.geometry = GeometryBounds(workspace=glue.workspace)
        self._pose = _mean_pose(self.world, self._world_rng, _REST)
        self._tip = self.world.home  # parked there by the world's reset
        self._views = [self._pose[0].T @ np.array([0.0, 0.0, 1.0])]
        add_view(self.geometry, take_view(self.world), self._pose,
                 pose_error(cfg.noise, glue, _REST), glue)
        self.prior = make_prior(self.geometry, cfg.mass_range, cfg.mu_range)
        options = {"profile_levels": (cfg.credal_level,), **cfg.filter_options}
        self.filter = BoundedParticleFilter(self.prior, cfg.n_particles, rng=self._filter_rng,
                                            **options)
        self._support = self.prior.support()
        self._outer0 = self.geometry.outer_volume()
        self._steps = 0
        self._view_conflicts = 0
        self._outcome = Outcome(max_observations=glue.estimation.max_instants)
        self._width = self._belief_score()
        self._gap = self._geometry_gap()
        self._last_obs: tuple = ()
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
            self._last_obs = ()
            info = self._info({"width": 0.0, "geometry": 0.0}, unstable=True)
            info["simulation_warning"] = f"{type(exc).__name__}: {exc}"
            return self._obs(), 0.0, False, True, info
        cfg, glue = self.config, self.config.experiment
        est = result_observations(result, self.geometry, cfg.noise, glue)
        obs_list = [] if est is None else est.observations
        for o in obs_list:
            self.filter.update(o)
        if obs_list:
            self.filter.search_profile(PROFILE_ITERATIONS_PER_STEP)
        update_geometry(self.geometry, result, cfg.noise, glue)
        rest = resting_pose(result, glue.rest_samples)
        if rest is not None:
            self._pose = rest
        self._tip = result.tip_pos[-glue.rest_samples:].mean(axis=0)
        if rest is not None and self._new_viewpoint(rest[0]):
            try:
                add_view(self.geometry, take_view(self.world), rest,
                         pose_error(cfg.noise, glue, glue.rest_samples), glue)
            except ValueError:  # the view contradicts the bounds (kept as they were)
                self._view_conflicts += 1
        self._outcome = self._outcome_of(result, obs_list, a)
        self._last_obs = tuple(obs_list)
        width, gap = self._belief_score(), self._geometry_gap()
        terms = {"width": float(self._width - width),
                 "geometry": float(cfg.geometry_weight * (self._gap - gap))}
        self._width, self._gap = width, gap
        reward = float(sum(terms.values()))
        ratios = self.filter.width_ratios(cfg.credal_level)
        terminated = bool(max(ratios.values()) < cfg.width_tolerance)
        truncated = bool(self._steps >= cfg.budget and not terminated)
        return self._obs(), reward, terminated, truncated, self._info(terms, unstable=False)

    # ------------------------------------------------------------------ what is measured
    @property
    def measured_pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The marker pose the tracker last measured at rest (a copy).

        ``(R (3, 3) world-from-marker, p (3,) world, m)``: the mean of the reset's tracker
        readings, then of the last ``rest_samples`` readings of every experiment that ended
        with the object at rest (``poke_gym.envs.experiment.resting_pose``); after one that
        ended with it still moving, the pose before. The pose the env's own geometry views
        use; the simulator's true pose is never returned.
        """
        if self.world is None:
            raise RuntimeError("UnknownObjectPoke: call reset() before measured_pose")
        return self._pose[0].copy(), self._pose[1].copy()

    @property
    def measured_tip(self) -> NDArray[np.float64]:
        """(3,) tip position at the end of the last experiment, world, m (a copy): the mean of
        its last ``rest_samples`` noisy tip readings; at reset the park position the world's
        reset commands (``PokeWorld.home``)."""
        if self.world is None:
            raise RuntimeError("UnknownObjectPoke: call reset() before measured_tip")
        return np.array(self._tip, dtype=np.float64)

    # ------------------------------------------------------------------ pieces
    def _belief_score(self) -> float:
        """The score whose decrease is the ``width`` reward term (``reward``,
        ``reward_parameters``; :func:`poke_gym.envs.reward.belief_score`)."""
        cfg = self.config
        return belief_score(self.filter.width_ratios(cfg.credal_level), cfg.reward,
                            cfg.reward_parameters)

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
                       max_observations=self.config.experiment.estimation.max_instants,
                       motions=tuple(o.motion for o in obs_list),
                       contact=bool(result.contact_detected),
                       displacement=float(np.linalg.norm(p1 - p0)), rotation=float(angle),
                       action=action, recentred=bool(result.recentred))

    def _obs(self) -> NDArray[np.float32]:
        cfg = self.config
        return belief_vector(self.filter.interval_array(cfg.credal_level), self._support,
                             self.geometry.summary(), self.geometry.directions, self._outer0,
                             self._outcome, self.n_actions, self._steps / cfg.budget,
                             self.filter.ess / cfg.n_particles, self.filter.degenerate,
                             cfg.n_particles)

    def _info(self, terms: dict[str, float], unstable: bool) -> dict[str, Any]:
        assert self.world is not None
        g = self.geometry.summary()
        lo, hi = g.com_box
        diag = self.filter.diagnostics()
        level = self.config.credal_level
        return {
            "truth": self.world.truth(),
            "intervals": self.filter.intervals(level),
            "joint_intervals": self.filter.intervals(level, joint=True),
            "width_ratios": self.filter.width_ratios(level),
            "support": {p: (float(lo), float(hi))
                        for p, (lo, hi) in zip(PARAMETER_NAMES, self._support, strict=True)},
            "geometry": {"inner_volume": float(g.inner_volume),
                         "outer_volume": float(g.outer_volume),
                         "com_box": (lo.copy(), hi.copy()),
                         "inconsistencies": g.inconsistencies,
                         "view_conflicts": self._view_conflicts},
            "reward_terms": dict(terms),
            "ess": float(self.filter.ess),
            "degenerate": bool(self.filter.degenerate),
            "diagnostics": diag,
            "simulation_unstable": bool(unstable),
            "n_observations": int(diag["n_observations"]),
            "observations": self._last_obs,
            "experiments": self._steps,
        }

    # ------------------------------------------------------------------ render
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
                                     self.filter.interval_array(self.config.credal_level),
                                     self._support,
                                     np.array([truth[n] for n in PARAMETER_NAMES]))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.world is not None:
            self.world.close()
