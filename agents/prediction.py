"""Predict what each behaviour would teach the belief (shared by the model-based planners).

For a few *representative particles* (the most plausible one and the extremes of the credal
intervals of mass and friction inside the likelihood region, among the particles with which
the object stays at rest in its current pose: :func:`resting_mask`) and every push
behaviour, the planner simulates only the push part of the behaviour (DESIGN.md section 10):

1. the approach ray is planned from a noise-free overhead ray-cast silhouette of the current
   scene (:func:`poke_gym.sim.behaviours.plan_ray`); the first contact along it is found by
   ray casting the tip's cross-section (``mujoco.mj_ray``), and the tip is placed just before
   it, at rest;
2. the push is an open-loop command following the first part of the behaviour's push
   profile (:func:`poke_gym.sim.behaviours.push_steps`: a slide speeds up after its steady
   part; the actuators' force limit plays the role of the real behaviour's leash);
3. every (behaviour, particle) pair is rolled out in one batched ``mujoco.rollout`` call over
   per-particle models (:func:`poke_gym.sim.rollout.particle_models`);
4. at a few instants of the push the simulated states give a noise-free observation
   (window means and slopes of the velocities, the window's mean tip force and the contact
   point from ``mj_forward``, the footprint from the env's outer geometry bound, the env's
   covariances) if the motion case is one the env uses;
5. the belief after the predicted observations is the current belief re-weighted by their
   profile likelihoods, no resampling, no moves (the filter's what-if,
   ``BoundedParticleFilter.what_if``): its credal intervals come from the filter's own code
   for the env's update rule and are reported as width ratios.

:class:`PredictivePlanner` is the planners' shared base: predictions -> utilities ->
possibility expectation bounds -> the subclass's pick.

See docs/planners.md.

Probes and pushes that miss the object predict no observation (no change of the belief).

:func:`simulate_exact` runs one *whole* behaviour closed loop on a copy of the world (same
random stream), for checking the fast predictions against what the env would really see.

Nothing here changes the env: the world's model and data are only read; simulations run on
copies.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray
from scipy.stats import chi2

from agents.base import Agent
from poke_gym.belief.credal import possibility_expectation_bounds
from poke_gym.belief.observation import Observation
from poke_gym.belief.state import scored_subset
from poke_gym.envs.experiment import (
    enclosing_polygon,
    model_error_split,
    pose_error,
    result_observations,
)
from poke_gym.mechanics.wrench import validate_footprint
from poke_gym.sim.behaviours import Behaviour, plan_ray, push_steps
from poke_gym.sim.camera import DepthImage, cast, ray_directions
from poke_gym.sim.rollout import STATE_SPEC, particle_models, set_params, state_offset
from poke_gym.sim.sensors import tip_contact
from poke_gym.sim.shapes import quat_to_mat, quat_to_mats, rotate_rows

__all__ = [
    "GainTable",
    "PredictionConfig",
    "PredictivePlanner",
    "hypothetical_ratios",
    "PushPredictions",
    "plan_push",
    "predict_observations",
    "predict_ratios",
    "representatives",
    "rest_pool",
    "resting_mask",
    "scored_particles",
    "simulate_exact",
]

_MASS, _MU = 0, 4  # columns of theta (PARAMETER_NAMES order)


@dataclass(frozen=True)
class PredictionConfig:
    """Settings of the predictions.

    Attributes
    ----------
    n_representatives : particles simulated per behaviour (the most plausible first), 1..8.
    n_instants : candidate observation instants per push (evenly spread over the second half
        of the simulated push).
    max_observations : predicted observations kept per push (at most the env's
        ``max_instants``).
    push_fraction : the part of the behaviour's push profile (its timesteps) simulated, in
        (0, 1] (a shorter horizon: the observations come from the first part of the push;
        0.8 of a slide reaches 0.10 s into its acceleration).
    max_particles : belief particles scored in the hypothetical update: the likelihood
        region (with room, see :func:`scored_particles`), thinned evenly in likelihood order.
    half_window : half width of the averaging window around each instant, steps.
    behaviours : the behaviours predicted (a cheap screening), None for all; the others
        are predicted to teach nothing.
    gap : the tip starts this far before the contact along the ray, m.
    nthread : threads of the batched rollout.
    level : credibility level of the predicted intervals.
    label_band : refusal band of the noise-free motion labels: a speed or spin counts as
        zero below ``threshold / label_band`` and as non-zero above ``threshold *
        label_band`` (>= 1; 1 = no band).
    rest_check : choose the representatives among particles with which the object stays at
        rest in its current pose (:func:`resting_mask`); a particle whose centre of mass
        makes the resting object fall over contradicts what the env already shows.
    rest_steps : steps of that check (held tip, no push).
    """

    n_representatives: int = 5
    n_instants: int = 5
    max_observations: int = 2
    push_fraction: float = 0.8
    max_particles: int = 128
    half_window: int = 25
    behaviours: tuple[int, ...] | None = None
    gap: float = 0.004
    nthread: int = 2
    level: float = 0.95
    label_band: float = 1.25
    rest_check: bool = True
    rest_steps: int = 50

    def __post_init__(self) -> None:
        if not 1 <= int(self.n_representatives) <= 8:
            raise ValueError("PredictionConfig: n_representatives must be in 1..8")
        if int(self.n_instants) < 1 or int(self.max_observations) < 1:
            raise ValueError("PredictionConfig: n_instants and max_observations must be >= 1")
        if not 0.0 < float(self.push_fraction) <= 1.0:
            raise ValueError("PredictionConfig: push_fraction must be in (0, 1]")
        if int(self.half_window) < 1:
            raise ValueError("PredictionConfig: half_window must be >= 1")
        if int(self.max_particles) < 16:
            raise ValueError("PredictionConfig: max_particles must be >= 16")
        if not (np.isfinite(self.gap) and self.gap > 0):
            raise ValueError("PredictionConfig: gap must be finite and > 0")
        if int(self.nthread) < 1:
            raise ValueError("PredictionConfig: nthread must be >= 1")
        if not 0.0 < float(self.level) < 1.0:
            raise ValueError("PredictionConfig: level must be in (0, 1)")
        if not (np.isfinite(self.label_band) and self.label_band >= 1.0):
            raise ValueError("PredictionConfig: label_band must be finite and >= 1")
        if int(self.rest_steps) < 1:
            raise ValueError("PredictionConfig: rest_steps must be >= 1")


@dataclass
class GainTable:
    """Predicted belief after each behaviour, for each representative particle.

    Attributes
    ----------
    ratios : (n_behaviours, k, 11) predicted width ratios (interval width over the prior's,
        ``PARAMETER_NAMES`` order) if representative ``j`` were the truth and behaviour ``b``
        ran; the current ratios where nothing is observed.
    current : (11,) width ratios of the current belief computed the same way.
    spread : (n_behaviours, k, 11) predicted weighted standard deviations of the particles
        over the prior's width (the one-sigma cloud); ``current_spread`` (11,) now.
    n_obs : (n_behaviours, k) int, number of predicted observations.
    representatives : (k,) indices of the representative particles in the belief.
    contour : (k,) their possibility (relative likelihood) among themselves, max exactly 1.
    rollout_steps : MuJoCo steps the batched rollouts ran, the rest check's included (for
        the cost benchmark).
    rollout_seconds : wall time of the batched rollout calls alone, s.
    """

    ratios: NDArray[np.float64]
    current: NDArray[np.float64]
    spread: NDArray[np.float64]
    current_spread: NDArray[np.float64]
    n_obs: NDArray[np.int64]
    representatives: NDArray[np.intp]
    contour: NDArray[np.float64]
    rollout_steps: int = 0
    rollout_seconds: float = 0.0


# ------------------------------------------------------------------ representatives
def representatives(log_lik: NDArray[np.float64], theta: NDArray[np.float64], k: int,
                    level: float = 0.95, ll_max: float | None = None) -> NDArray[np.intp]:
    """Indices of ``k`` representative particles.

    The most plausible particle first, then the particles of the likelihood region
    (``-2 (l - l_max) <= chi2_11(level)``) with the lowest and highest mass and friction,
    then the next most plausible ones; no index twice.

    Parameters
    ----------
    log_lik : (n,) cumulative profile log-likelihoods.
    theta : (n, 11) particle parameters (kg, m, -, kg m^2).
    k : how many (>= 1).
    level : credibility level of the region.
    ll_max : the region's reference log-likelihood (default ``max(log_lik)``); pass the whole
        belief's maximum when ``log_lik`` is a subset of it, so that the extremes come from the
        belief's region (if no particle of the subset lies in it, only the plausibility order
        is used).

    Returns
    -------
    (min(k, n),) int indices.
    """
    ll = np.asarray(log_lik, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    if ll.ndim != 1 or th.shape != (ll.size, 11) or not np.all(np.isfinite(ll)):
        raise ValueError("representatives: need finite log_lik (n,) and theta (n, 11)")
    if int(k) < 1:
        raise ValueError("representatives: k must be >= 1")
    order = np.argsort(-ll, kind="stable")
    top = float(ll.max()) if ll_max is None else float(ll_max)
    region = np.flatnonzero(ll >= top - 0.5 * float(chi2.ppf(level, df=11)))
    picks = [int(order[0])]
    for col in (_MASS, _MU) if region.size else ():
        vals = th[region, col]
        picks += [int(region[np.argmin(vals)]), int(region[np.argmax(vals)])]
    picks += [int(i) for i in order]
    out: list[int] = []
    for i in picks:
        if i not in out:
            out.append(i)
        if len(out) == int(k):
            break
    return np.asarray(out, dtype=np.intp)


def rest_pool(log_lik: NDArray[np.float64], theta: NDArray[np.float64], size: int = 8,
              level: float = 0.95) -> NDArray[np.intp]:
    """Candidates for the representatives: the ``size`` most plausible particles, then the
    ``size`` lowest and highest in mass and in friction of the likelihood region; no index
    twice, in that order.

    Parameters
    ----------
    log_lik, theta, level : as in :func:`representatives`.
    size : particles per group (>= 1).

    Returns
    -------
    (m,) int indices, ``1 <= m <= 5 size``.
    """
    if int(size) < 1:
        raise ValueError(f"rest_pool: size must be >= 1, got {size}")
    ll = np.asarray(log_lik, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    order = np.argsort(-ll, kind="stable")
    region = np.flatnonzero(ll >= ll.max() - 0.5 * float(chi2.ppf(level, df=11)))
    groups = [order[:size]]
    for col in (_MASS, _MU):
        by = region[np.argsort(th[region, col], kind="stable")]
        groups += [by[:size], by[::-1][:size]]
    out: list[int] = []
    for i in np.concatenate(groups):
        if int(i) not in out:
            out.append(int(i))
    return np.asarray(out, dtype=np.intp)


def resting_mask(world: Any, thetas: NDArray[np.float64], nstep: int = 50, nthread: int = 2,
                 tol_pos: float = 1e-3, tol_rot: float = 0.02) -> NDArray[np.bool_]:
    """Which particles leave the object at rest where it now rests (tip held, no push).

    The world's current state (recentred as the next behaviour would) is rolled out
    ``nstep`` steps with each particle's parameters (one batched ``mujoco.rollout``); a
    particle passes if the object moves less than ``tol_pos`` m and turns less than
    ``tol_rot`` rad. With the world's true parameters the object stays put (the env shows
    it resting), so a particle that makes it fall over contradicts that.

    Parameters
    ----------
    world : the env's ``PokeWorld`` (read only).
    thetas : (n, 11) particle parameters.
    nstep, nthread : rollout length and threads.
    tol_pos, tol_rot : tolerances.

    Returns
    -------
    (n,) bool.
    """
    th = np.asarray(thetas, dtype=np.float64).reshape(-1, 11)
    if th.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    d = _scene_data(world)
    _recentre(world, d)
    state = np.empty(mujoco.mj_stateSize(world.model, STATE_SPEC))
    mujoco.mj_getState(world.model, d, state, STATE_SPEC)
    models = particle_models(world.model, world.index, th)
    x0 = np.repeat(state[None], len(models), axis=0)
    ctrl = np.repeat(np.repeat(d.ctrl[None, None, :], int(nstep), axis=1), len(models), axis=0)
    datas = [mujoco.MjData(world.model) for _ in range(max(int(nthread), 1))]
    warm = np.tile(world.data.qacc_warmstart, (len(models), 1))
    states, _ = rollout.rollout(models, datas, x0, ctrl, nstep=int(nstep),
                                initial_warmstart=warm)
    oq = state_offset(world.model, mujoco.mjtState.mjSTATE_QPOS) + world.index.obj_qpos
    p0, q0 = state[oq:oq + 3], state[oq + 3:oq + 7]
    end = states[:, -1]
    moved = np.linalg.norm(end[:, oq:oq + 3] - p0, axis=1)
    dot = np.clip(np.abs(end[:, oq + 3:oq + 7] @ q0)
                  / np.linalg.norm(end[:, oq + 3:oq + 7], axis=1) / np.linalg.norm(q0), 0, 1)
    turned = 2.0 * np.arccos(dot)
    ok = np.all(np.isfinite(end), axis=1)
    return ok & (moved < tol_pos) & (turned < tol_rot)


def _contour(log_lik: NDArray[np.float64]) -> NDArray[np.float64]:
    pi = np.exp(log_lik - log_lik.max())
    return pi / pi.max()


# ------------------------------------------------------------------ belief after data
def scored_particles(belief: Any, level: float, max_particles: int) -> NDArray[np.intp] | None:
    """The particles a decision's what-ifs score: those within the rule's ``scoring_room``
    of the best (particles far below it stay outside its set after more data unless the
    best ones lose a lot), thinned to ``max_particles``
    (:func:`poke_gym.belief.state.scored_subset`); None (every particle) for a rule without
    a room."""
    room = belief.rule.scoring_room(level)
    return None if room is None else scored_subset(belief.log_lik, max_particles, room)


def hypothetical_ratios(belief: Any, observations: list[Observation], level: float = 0.95,
                        scored: NDArray[np.intp] | None = None) -> NDArray[np.float64]:
    """Width ratios and spread of the belief re-weighted by extra observations (no moves).

    The filter's what-if (``BoundedParticleFilter.what_if``): the particles keep their
    places; each scored one's cumulative log-likelihood gains the profile log-likelihood of
    every new observation; the intervals come from the filter's own code
    (``BeliefState.interval_array``), with the population weighted by the gain alone
    (``placement_weights=False``: the SMC placement weights are left out; every particle not
    scored is given the smallest gain of the scored ones). With every particle scored, no
    new observation and equal SMC weights these are the filter's own ratios (tested);
    thinned to ``max_particles`` they are not (measured narrower on every parameter for two
    beliefs, com_z 0.49 against 0.63), and planners compare them across behaviours,
    ``GainTable.current`` included.

    Parameters
    ----------
    belief : the env's ``BoundedParticleFilter`` (read only).
    observations : the hypothetical observations (may be empty).
    level : credibility level.
    scored : the scored particles (:func:`scored_particles`), None for all.

    Returns
    -------
    (2, 11): the width ratios (interval width over the prior's), then the weighted standard
    deviation of every parameter over the prior's width (the one-sigma extent of the
    re-weighted cloud), ``PARAMETER_NAMES`` order.
    """
    state = belief.what_if(observations, scored=scored, placement_weights=False)
    return np.stack([state.width_ratio_array(level), state.spread_ratios()])


# ------------------------------------------------------------------ scene helpers
def _scene_data(world: Any) -> mujoco.MjData:
    """A fresh MjData holding the world's current physics state (the world is not touched)."""
    d = mujoco.MjData(world.model)
    mujoco.mj_setState(world.model, d, world.get_state(), STATE_SPEC)
    d.ctrl[:] = world.data.ctrl
    mujoco.mj_forward(world.model, d)
    return d


def _recentre(world: Any, d: mujoco.MjData) -> None:
    """Mirror ``PokeWorld._maybe_recentre`` on the copy ``d``."""
    a, b = world.index.obj_qpos, world.index.obj_dof
    if np.hypot(d.qpos[a], d.qpos[a + 1]) > world.recentre_radius:
        d.qpos[a:a + 2] = 0.0
        d.qvel[b:b + 6] = 0.0
        mujoco.mj_forward(world.model, d)


def _silhouette(world: Any, d: mujoco.MjData) -> DepthImage:
    """Noise-free overhead view of the copy ``d`` (as ``PokeWorld.silhouette``)."""
    a = world.index.obj_qpos
    xy = d.qpos[a:a + 2]
    origin = np.array([xy[0], xy[1], 0.5])
    dirs = ray_directions(origin, np.array([xy[0], xy[1], 0.0]), np.array([0.0, 1.0, 0.0]),
                          40.0, 96, 96)
    tip_body = int(world.model.geom_bodyid[world.index.tip_geom])
    return cast(world.model, d, origin, dirs, world.index.body, tip_body)


def _first_contact(world: Any, d: mujoco.MjData, start: NDArray[np.float64],
                   direction: NDArray[np.float64], reach: float) -> float | None:
    """Distance along the ray at which the tip sphere first meets the object, or None.

    Rays from the centre and 8 rim points of the tip's cross-section; the nearest object hit.
    """
    m, r = world.model, world.config.tip_radius
    u = direction / np.linalg.norm(direction)
    e1 = np.cross(u, [0.0, 0.0, 1.0])
    e1 = e1 / np.linalg.norm(e1) if np.linalg.norm(e1) > 1e-9 else np.array([1.0, 0.0, 0.0])
    e2 = np.cross(u, e1)
    obj = world.index.body
    tip_body = int(m.geom_bodyid[world.index.tip_geom])
    geomid = np.zeros(1, dtype=np.int32)
    best = np.inf
    offsets = [np.zeros(3)] + [r * (np.cos(a) * e1 + np.sin(a) * e2)
                               for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
    for off in offsets:
        dist = mujoco.mj_ray(m, d, start + off, u, None, 1, tip_body, geomid)
        if dist >= 0 and int(m.geom_bodyid[geomid[0]]) == obj:
            best = min(best, float(dist) - (r if not off.any() else 0.0))
    if not np.isfinite(best) or best > reach:
        return None
    return max(best, 0.0)


@dataclass(frozen=True)
class _Push:
    """The open-loop push of one behaviour: start state and commands."""

    behaviour: int
    state: NDArray[np.float64]
    controls: NDArray[np.float64]
    push_start: int


def plan_push(world: Any, b: Behaviour, d: mujoco.MjData, view: DepthImage,
              gap: float, fraction: float = 1.0) -> _Push | None:
    """The start state and (T, 3) open-loop tip commands of behaviour ``b``'s push, or None.

    The tip starts ``gap`` m before the contact, at rest, and is commanded along the ray at
    the push speed over ``gap``, then by the first ``fraction`` of the behaviour's push
    profile (:func:`poke_gym.sim.behaviours.push_steps`; open loop, no leash). None for
    probes and for rays that miss the object.
    """
    if b.kind not in ("slide", "topple"):
        return None
    motion = world.motion
    ray = plan_ray(b, view, world.config.tip_radius, motion)
    s = _first_contact(world, d, ray.start, ray.direction, ray.reach)
    if s is None:
        return None
    dt = world.model.opt.timestep
    tip0 = ray.start + ray.direction * max(s - gap, 0.0)
    n_gap = int(np.ceil(gap / (motion.push_speed * dt)))
    push = push_steps(b.kind, motion, dt)
    steps = np.concatenate([np.full(n_gap, motion.push_speed * dt),
                            push[:int(np.ceil(fraction * len(push)))]])
    controls = tip0 + ray.direction * np.cumsum(steps)[:, None]
    qpos = d.qpos.copy()
    qvel = d.qvel.copy()
    qpos[world.index.tip_qpos] = tip0
    qvel[world.index.tip_dof] = 0.0
    state = np.empty(mujoco.mj_stateSize(world.model, STATE_SPEC))
    mujoco.mj_getState(world.model, d, state, STATE_SPEC)
    oq = state_offset(world.model, mujoco.mjtState.mjSTATE_QPOS)
    ov = state_offset(world.model, mujoco.mjtState.mjSTATE_QVEL)
    state[oq:oq + world.model.nq] = qpos
    state[ov:ov + world.model.nv] = qvel
    return _Push(b.index, state, controls, n_gap)


# ------------------------------------------------------------------ observations
@dataclass(frozen=True)
class _ObsContext:
    """What turns a simulated state into an observation like the env's."""

    geometry: Any
    experiment: Any  # the env's ExperimentConfig (for model_error_split)
    force_cov: NDArray[np.float64]
    contact_cov: NDArray[np.float64]
    pose_err: float
    motions: tuple[str, ...]
    contact_force: float
    speed: float
    spin: float
    max_instants: int
    band: float = 1.25


def _obs_context(env: Any, tip_radius: float, band: float = 1.25) -> _ObsContext:
    cfg, noise = env.config.experiment, env.config.noise
    block = max(int(cfg.block), 1)
    f_std = np.asarray(noise.tip_force, dtype=np.float64) / np.sqrt(block)
    p_std = np.asarray(noise.tip_pos, dtype=np.float64) / np.sqrt(block)
    s = cfg.estimation
    return _ObsContext(
        geometry=env.geometry, experiment=cfg, force_cov=np.diag(f_std ** 2),
        contact_cov=np.diag(p_std ** 2 + tip_radius ** 2 / 3.0),
        pose_err=pose_error(noise, cfg, block), motions=tuple(cfg.motions),
        contact_force=float(cfg.contact_force), speed=float(s.speed_threshold),
        spin=float(s.spin_threshold), max_instants=int(s.max_instants), band=float(band))


def _label(v: NDArray[np.float64], w: NDArray[np.float64], ctx: _ObsContext,
           band: float | None = None) -> str | None:
    """Motion case of a noise-free instant, with a refusal band around the thresholds.

    The env's decision table (``poke_gym.estimation.labels``): a quantity is zero below
    ``threshold / band`` and non-zero above ``threshold * band``; undecided instants (and a
    vertical velocity with no tilt) give None. ``band`` defaults to ``ctx.band``
    (``PredictionConfig.label_band``).
    """
    band = ctx.band if band is None else float(band)
    lo_w, hi_w = ctx.spin / band, ctx.spin * band
    lo_v, hi_v = ctx.speed / band, ctx.speed * band
    if np.linalg.norm(w[:2]) > hi_w:
        return "pivoting"
    if np.linalg.norm(w[:2]) >= lo_w or abs(v[2]) >= lo_v:
        return None
    if abs(w[2]) > hi_w:
        return "rotating"
    if abs(w[2]) < lo_w and np.linalg.norm(v) > hi_v:
        return "translating"
    if abs(w[2]) < lo_w and np.linalg.norm(v) < lo_v:
        return "stationary"
    return None


def _window_kinematics(world: Any, states: NDArray[np.float64], rows: NDArray[np.intp],
                       dt: float) -> tuple[NDArray[np.float64], ...]:
    """Mean velocity and angular velocity over ``rows`` and their least-squares slopes.

    The estimation chain of the env fits a window of samples, so the simulated contact
    vibrations average out there; the prediction does the same.

    Returns
    -------
    v (3,) m/s, w (3,) rad/s (world), acceleration (3,) m/s^2, alpha (3,) rad/s^2.
    """
    oq = state_offset(world.model, mujoco.mjtState.mjSTATE_QPOS) + world.index.obj_qpos
    ov = state_offset(world.model, mujoco.mjtState.mjSTATE_QVEL) + world.index.obj_dof
    win = states[rows]
    lin = win[:, ov:ov + 3]
    ang = rotate_rows(quat_to_mats(win[:, oq + 3:oq + 7]), win[:, ov + 3:ov + 6])
    t = (rows - rows.mean()) * dt
    den = float(t @ t) or 1.0
    return lin.mean(axis=0), ang.mean(axis=0), t @ lin / den, t @ ang / den


def _slope_weights(rows: NDArray[np.intp], sampled: NDArray[np.intp]) -> NDArray[np.float64]:
    """Weights (sum 1, >= 0) at ``sampled`` rows of the least-squares velocity slope's kernel.

    The slope ``sum_i t_i v_i / sum_i t_i^2`` over ``rows`` (centred times ``t_i``, ``v`` the
    running sum of the per-step accelerations ``a_j``) equals ``sum_j K_j a_j`` with
    ``K_j = sum_{i >= j} t_i / sum_i t_i^2``: a non-negative bell. Each sampled row gets the
    kernel's mass of the rows nearest to it (the force is only sampled every few steps).
    """
    t = (rows - rows.mean()).astype(np.float64)
    k = np.clip(np.cumsum(t[::-1])[::-1], 0.0, None)  # K_j up to the common factor
    nearest = np.abs(rows[:, None] - np.asarray(sampled)[None, :]).argmin(axis=1)
    w = np.bincount(nearest, weights=k, minlength=len(sampled))
    total = w.sum()
    return w / total if total > 0 else np.full(len(sampled), 1.0 / len(sampled))


def _instant_obs(world: Any, model: mujoco.MjModel, d: mujoco.MjData,
                 states: NDArray[np.float64], controls: NDArray[np.float64], row: int,
                 half: int, ctx: _ObsContext) -> Observation | None:
    """The noise-free observation around one simulated instant, or None if the env would
    skip it (no firm contact, or a motion case it does not use).

    Kinematics are window means and slopes (:func:`_window_kinematics`, ``+-half`` steps);
    the tip force is averaged over every 5th step of the window with the slope's own kernel
    (:func:`_slope_weights`), as the env's matched force is with its fit's.
    """
    rows = np.arange(max(row - half, 0), min(row + half, len(states) - 1) + 1)
    forces = []
    for r in rows[::5]:
        mujoco.mj_setState(model, d, states[r], STATE_SPEC)
        d.ctrl[:] = controls[r]
        mujoco.mj_forward(model, d)
        f, pt = tip_contact(model, d, world.index.tip_geom, world.index.geoms)
        if pt is None:
            return None
        forces.append(f)
    force = _slope_weights(rows, rows[::5]) @ np.asarray(forces)
    mujoco.mj_setState(model, d, states[row], STATE_SPEC)
    d.ctrl[:] = controls[row]
    mujoco.mj_forward(model, d)
    _, point = tip_contact(model, d, world.index.tip_geom, world.index.geoms)
    if point is None or np.linalg.norm(force) <= ctx.contact_force:
        return None
    v, w, acc, alpha = _window_kinematics(world, states, rows, float(model.opt.timestep))
    motion = _label(v, w, ctx)
    if motion is None or motion not in ctx.motions:
        return None
    a = world.index.obj_qpos
    rot = quat_to_mat(d.qpos[a + 3:a + 7])
    pos = d.qpos[a:a + 3].copy()
    poly = ctx.geometry.footprint(ctx.pose_err + 1e-3, pose=(rot, pos))
    if len(poly) == 0:
        return None
    foot = validate_footprint(enclosing_polygon(poly, ctx.pose_err + 1e-6), convexify=True)
    obs = Observation(position=pos, rotation=rot, velocity=v, omega=w, acceleration=acc,
                      alpha=alpha, kinematics_cov=np.zeros((6, 6)), contact_point=point,
                      force=force, force_cov=ctx.force_cov, footprint=foot, motion=motion,
                      contact_cov=ctx.contact_cov, time=float(d.time))
    return model_error_split(obs, ctx.experiment)  # the env's split (noise-free kinematics)


# ------------------------------------------------------------------ the batch
def _rollout_group(world: Any, models: list[mujoco.MjModel], pushes: list[_Push],
                   nthread: int) -> tuple[NDArray[np.float64], int, float]:
    """Roll every (push, particle) pair of equal-length pushes in one call.

    Returns (len(pushes) * k, T, nstate) states (push-major), steps run and wall time.
    """
    k = len(models)
    x0 = np.repeat(np.stack([p.state for p in pushes]), k, axis=0)
    ctrl = np.repeat(np.stack([p.controls for p in pushes]), k, axis=0)
    datas = [mujoco.MjData(world.model) for _ in range(nthread)]
    warm = np.tile(world.data.qacc_warmstart, (x0.shape[0], 1))  # same start for every roll
    t0 = time.perf_counter()
    state, _ = rollout.rollout(models * len(pushes), datas, x0, ctrl, nstep=ctrl.shape[1],
                               initial_warmstart=warm)
    return state, int(ctrl.shape[0] * ctrl.shape[1]), time.perf_counter() - t0


@dataclass
class PushPredictions:
    """Predicted observations of pushes for given particles.

    Attributes
    ----------
    observations : ``{(behaviour, j): [Observation, ...]}`` for every planned push and
        particle ``j`` (possibly empty lists); probes and missed rays are absent.
    rollout_steps : MuJoCo steps the batched rollouts ran.
    rollout_seconds : wall time of the batched rollout calls alone, s.
    """

    observations: dict[tuple[int, int], list[Observation]]
    rollout_steps: int
    rollout_seconds: float


def predict_observations(env: Any, thetas: NDArray[np.float64], behaviours: list[int],
                         config: PredictionConfig | None = None) -> PushPredictions:
    """Simulate the pushes of ``behaviours`` for particles ``thetas`` (module docstring).

    Parameters
    ----------
    env : the unwrapped env (read only).
    thetas : (k, 11) particle parameters (kg, m, -, kg m^2; marker frame).
    behaviours : behaviour indices.
    config : settings; default ``PredictionConfig()``.

    Returns
    -------
    PushPredictions
    """
    cfg = config or PredictionConfig()
    world = env.world
    th = np.asarray(thetas, dtype=np.float64)
    if th.ndim != 2 or th.shape[1] != 11 or th.shape[0] < 1:
        raise ValueError(f"predict_observations: thetas must be (k, 11), got {th.shape}")
    n_b = len(world.behaviours)
    if any(not 0 <= int(i) < n_b for i in behaviours):
        raise ValueError(f"predict_observations: behaviour indices must be in 0..{n_b - 1}")
    d = _scene_data(world)
    _recentre(world, d)
    view = _silhouette(world, d)
    pushes = [p for p in (plan_push(world, world.behaviours[int(i)], d, view, cfg.gap,
                                    cfg.push_fraction) for i in behaviours) if p is not None]
    models = particle_models(world.model, world.index, th)
    ctx = _obs_context(env, world.config.tip_radius, cfg.label_band)
    keep = min(ctx.max_instants, cfg.max_observations)
    sdatas = [mujoco.MjData(model) for model in models]
    out: dict[tuple[int, int], list[Observation]] = {}
    steps, seconds = 0, 0.0
    for length in sorted({len(p.controls) for p in pushes}):
        group = [p for p in pushes if len(p.controls) == length]
        states, st, sec = _rollout_group(world, models, group, cfg.nthread)
        steps, seconds = steps + st, seconds + sec
        for g, push in enumerate(group):
            rows = np.linspace(push.push_start + 0.5 * (length - push.push_start), length - 1,
                               cfg.n_instants).astype(int)
            for j, (model, sdat) in enumerate(zip(models, sdatas, strict=True)):
                found = (_instant_obs(world, model, sdat, states[g * len(models) + j],
                                      push.controls, int(r), cfg.half_window, ctx)
                         for r in rows)
                out[(push.behaviour, j)] = [o for o in found if o is not None][:keep]
    return PushPredictions(out, steps, seconds)


def _choose_representatives(world: Any, ll: NDArray[np.float64], theta: NDArray[np.float64],
                            cfg: PredictionConfig) -> tuple[NDArray[np.intp], int, float]:
    """:func:`representatives`, among the resting particles of :func:`rest_pool` if
    ``cfg.rest_check`` (all particles if none of the pool rests); also the rest check's
    MuJoCo steps and wall time."""
    if not cfg.rest_check:
        return representatives(ll, theta, cfg.n_representatives, cfg.level), 0, 0.0
    pool = rest_pool(ll, theta, 8, cfg.level)
    t0 = time.perf_counter()
    calm = pool[resting_mask(world, theta[pool], cfg.rest_steps, cfg.nthread)]
    cost = (int(pool.size * cfg.rest_steps), time.perf_counter() - t0)
    if calm.size == 0:
        return representatives(ll, theta, cfg.n_representatives, cfg.level), *cost
    picked = representatives(ll[calm], theta[calm], cfg.n_representatives, cfg.level,
                             ll_max=float(ll.max()))
    return calm[picked], *cost


def predict_ratios(env: Any, config: PredictionConfig | None = None,
                   behaviours: list[int] | None = None) -> GainTable:
    """Predicted width ratios after each behaviour for representative particles.

    Parameters
    ----------
    env : the unwrapped ``UnknownObjectPoke-v0`` (its ``world``, ``filter``, ``geometry``,
        ``noise`` and ``experiment`` are read, never changed).
    config : settings; default ``PredictionConfig()``.
    behaviours : indices to predict (default ``config.behaviours``, else all); the others
        get the current ratios (nothing predicted).

    Returns
    -------
    GainTable
    """
    cfg = config or PredictionConfig()
    world, belief = getattr(env, "world", None), getattr(env, "filter", None)
    if world is None or belief is None:
        raise ValueError("predict_ratios: the env has not been reset (no world or filter)")
    ll, theta = belief.log_lik, belief.particles
    reps, rest_steps, rest_seconds = _choose_representatives(world, ll, theta, cfg)
    scored = scored_particles(belief, cfg.level, cfg.max_particles)
    current, cur_spread = hypothetical_ratios(belief, [], cfg.level, scored)
    n_b = len(world.behaviours)
    if behaviours is None:
        behaviours = list(range(n_b)) if cfg.behaviours is None else list(cfg.behaviours)
    ratios = np.tile(current, (n_b, len(reps), 1))
    spread = np.tile(cur_spread, (n_b, len(reps), 1))
    n_obs = np.zeros((n_b, len(reps)), dtype=np.int64)
    pred = predict_observations(env, theta[reps], behaviours, cfg)
    for (b, j), obs in pred.observations.items():
        n_obs[b, j] = len(obs)
        if obs:
            ratios[b, j], spread[b, j] = hypothetical_ratios(belief, obs, cfg.level, scored)
    return GainTable(ratios=ratios, current=current, spread=spread, current_spread=cur_spread,
                     n_obs=n_obs, representatives=reps,
                     contour=_contour(ll[reps]), rollout_steps=pred.rollout_steps + rest_steps,
                     rollout_seconds=pred.rollout_seconds + rest_seconds)


# ------------------------------------------------------------------ exact check
def simulate_exact(env: Any, index: int, theta: NDArray[np.float64] | None = None
                   ) -> tuple[Any, list[Observation]]:
    """Run behaviour ``index`` closed loop on a copy of the env's world, as ``env.step`` would.

    The copy has the world's state, random stream (a copy: the env's is not advanced) and,
    if ``theta`` is given, that particle's parameters (``set_params``); the streams become
    observations by the env's own glue (``result_observations``).

    Parameters
    ----------
    env : the unwrapped env (read only).
    index : behaviour index.
    theta : (11,) parameters, or None for the world's own (true) model.

    Returns
    -------
    (BehaviourResult, list of Observation)
    """
    world = env.world
    model = None
    if theta is not None:
        model = copy.copy(world.model)
        set_params(model, world.index, np.asarray(theta, dtype=np.float64))
    result = world.copy(model).run_behaviour(int(index))
    cfg = env.config
    est = result_observations(result, copy.deepcopy(env.geometry), cfg.noise, cfg.experiment)
    return result, [] if est is None else list(est.observations)


# ------------------------------------------------------------------ the planners' base
_FLAT = 1e-9  # gains below this (in summed width ratio) count as "nothing to learn"


class PredictivePlanner(Agent):
    """Shared machinery of the model-based planners (heuristic, dominance, info_gain).

    Each decision predicts the belief after every behaviour for representative particles
    (:func:`predict_ratios`), turns the predictions into utilities (:meth:`utilities`: one
    per behaviour and representative), bounds their expectation over the representatives'
    possibility distribution (Choquet integrals,
    :func:`poke_gym.belief.credal.possibility_expectation_bounds`) and lets the subclass pick
    (:meth:`pick`). Behaviours that ran and taught nothing (no width decrease) are remembered
    per episode. When no behaviour is predicted to teach anything, the planner falls back to
    a push drawn from its own seeded generator among those not yet found uninformative.

    Parameters
    ----------
    config : prediction settings (default ``PredictionConfig()``).

    Attributes
    ----------
    last_table : the :class:`GainTable` of the last decision (None before the first).
    last_utilities : (n_behaviours, k) utilities of the last decision.
    last_bounds : (lower (n_behaviours,), upper (n_behaviours,)) expected-utility bounds.
    """

    model_based = True

    def __init__(self, *, config: PredictionConfig | None = None) -> None:
        super().__init__()
        if config is not None and not isinstance(config, PredictionConfig):
            raise ValueError(f"{type(self).__name__}: config must be a PredictionConfig")
        self.config = config or PredictionConfig()
        self.rng: np.random.Generator | None = None
        self._reset_episode()

    def _reset_episode(self) -> None:
        self.last_table: GainTable | None = None
        self.last_utilities: NDArray[np.float64] | None = None
        self.last_bounds: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self.last_action: int | None = None
        self.uninformative: dict[int, int] = {}

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        """New episode; (re)seed the fallback generator. See :meth:`Agent.reset`."""
        super().reset(env, seed)
        self.rng = np.random.default_rng(seed)
        self._reset_episode()

    # --- to override -------------------------------------------------------------------
    def utilities(self, table: GainTable) -> NDArray[np.float64]:
        """(n_behaviours, k) utility of each behaviour if representative j were the truth.

        Default: the predicted decrease of the summed width ratios (the env's width reward).
        """
        return table.current.sum() - table.ratios.sum(axis=2)

    def pick(self, utilities: NDArray[np.float64], lower: NDArray[np.float64],
             upper: NDArray[np.float64], table: GainTable) -> int:
        """The behaviour to run, from the utilities and their expectation bounds."""
        raise NotImplementedError

    # --- the decision ------------------------------------------------------------------
    def _learn_from(self, info: Mapping[str, Any]) -> None:
        if self.last_action is None:
            return
        terms = info.get("reward_terms", {}) if isinstance(info, Mapping) else {}
        gain = float(terms.get("width", 0.0))
        if not gain > _FLAT:
            self.uninformative[self.last_action] = self.uninformative.get(self.last_action,
                                                                          0) + 1

    def _fallback(self) -> int:
        assert self.rng is not None
        world = self.world
        pushes = [b.index for b in world.behaviours if b.kind in ("slide", "topple")]
        fresh = [i for i in pushes if i not in self.uninformative] or pushes
        return int(fresh[int(self.rng.integers(len(fresh)))])

    def act(self, obs: NDArray[np.float32], info: Mapping[str, Any]) -> int:
        """Choose the next behaviour (see the class docstring).

        Raises
        ------
        ValueError
            Before :meth:`reset`, or if the env is not ``UnknownObjectPoke-v0``.
        """
        if self.rng is None or self.env is None:
            raise ValueError(f"{type(self).__name__}.act: call reset(env, seed) first")
        self._learn_from(info)
        self.world  # noqa: B018  (raises a clear ValueError for an env without a world)
        table = predict_ratios(self.env, self.config)
        u = self.utilities(table)
        if not np.all(np.isfinite(u)):
            raise ValueError(f"{type(self).__name__}.act: non-finite predicted utilities")
        lo, hi = possibility_expectation_bounds(u.T, table.contour)
        lo, hi = np.atleast_1d(np.asarray(lo, float)), np.atleast_1d(np.asarray(hi, float))
        self.last_table, self.last_utilities, self.last_bounds = table, u, (lo, hi)
        if float(np.max(hi)) <= _FLAT:
            action = self._fallback()
        else:
            action = int(self.pick(u, lo, hi, table))
        if not 0 <= action < self.n_actions:
            raise ValueError(f"{type(self).__name__}.act: chose {action} outside the actions")
        self.last_action = action
        return action
