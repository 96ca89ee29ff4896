"""What the planners predict the env would observe: the sim's push preview of what the robot
knows, made into the env's observations, and the exact closed-loop check.

:func:`preview_start` builds the scene every fast prediction of a decision simulates
(:func:`push_preview`) from what the robot knows only: the object's shape is a hypothesis
from the env's geometry bounds (``env.geometry``, marker frame; :func:`shape_vertices`: by
default the inner hull extruded to the table, or the outer bound) as one convex mesh in a
fresh scene (:func:`poke_gym.sim.placed_scene.convex_object`, compiled by the scene builder
every world uses), at the marker pose the tracker last measured at rest
(``env.measured_pose``), resting on the table, with the tip at rest at its last measured
position (``env.measured_tip``); the particles' parameters (mass, centre of mass, inertia,
friction) are written into its copies (:func:`poke_gym.sim.rollout.set_params`). The world's
true object, model and state are not read; of the world only the robot's own settings are
(its behaviour library, motion, tip radius, recentring radius and scene settings).

For particles ``thetas`` and push behaviours, :func:`predict_observations` plans every push on
a :class:`poke_gym.sim.preview.PushPreview` (open loop, the tip ``gap`` before the contact,
the first ``push_fraction`` of the push profile), rolls every (push, particle) pair out in one
batched rollout per push length and, at ``n_instants`` steps spread over the second half of
each push, turns what the simulation shows (:class:`poke_gym.sim.preview.PreviewInstant`) into
a noise-free observation like the env's (:func:`predicted_observation`): the motion case by
the estimation's rule (:func:`poke_gym.estimation.labels.label_motion`, no covariance, the
refusal band ``label_band``), the footprint from the env's outer geometry bound (padded by
the pose error, as ``poke_gym.envs.experiment`` does), the env's covariances and its
model-error split. Instants without firm contact, or whose motion case the env does not use,
give none; probes and pushes that miss the object predict no observation.

:func:`simulate_exact` runs one *whole* behaviour closed loop on a copy of the world (a copy of
its random stream): a privileged diagnostic that reads the world's true object and state, for
checking the fast predictions against what the env would really see; no decision uses it.

Nothing here changes the env.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.observation import Observation
from poke_gym.envs.experiment import (
    enclosing_polygon,
    model_error_split,
    pose_error,
    result_observations,
)
from poke_gym.estimation.labels import label_motion
from poke_gym.mechanics.wrench import validate_footprint
from poke_gym.sim.mjcf import hull_vertices
from poke_gym.sim.placed_scene import convex_object, placed_start
from poke_gym.sim.preview import PreviewInstant, PreviewStart, PushPreview
from poke_gym.sim.rollout import set_params

if TYPE_CHECKING:
    from agents.prediction import PredictionConfig

__all__ = [
    "SHAPES",
    "ObservationContext",
    "PushPredictions",
    "observation_context",
    "predict_observations",
    "predicted_observation",
    "preview_start",
    "push_preview",
    "shape_vertices",
    "simulate_exact",
]


# ------------------------------------------------------------------ the scene simulated
SHAPES: tuple[str, ...] = ("inner_extruded", "outer")
"""The object hypotheses a preview may simulate (:func:`shape_vertices`)."""


def shape_vertices(env: Any, shape: str = "inner_extruded") -> NDArray[np.float64]:
    """(v, 3) vertices of the convex object a decision's previews simulate, marker frame, m.

    - ``"inner_extruded"``: the inner hull (the seen surface points and the contacts) together
      with its vertical shadow on the table at the measured pose (the object rests on the
      table, so it reaches down to it); the outer bound instead while that has no volume;
    - ``"outer"``: the outer bound (a sound superset: the shape the env's footprints and
      centre-of-mass prior use; from an overhead camera it is the silhouette's perspective
      cone, wider at the table than the object, docs/planners.md).

    Parameters
    ----------
    env : the unwrapped env (its ``geometry`` and ``measured_pose``; read only).
    shape : one of :data:`SHAPES`.

    Returns
    -------
    (v >= 4, 3) vertices.
    """
    if shape not in SHAPES:
        raise ValueError(f"shape_vertices: shape must be one of {SHAPES}, got {shape!r}")
    geom = env.geometry
    points = geom.inner_vertices()
    if shape == "inner_extruded" and len(points):
        rot, pos = env.measured_pose
        shadow = points @ rot.T + pos
        shadow[:, 2] = 0.0
        try:
            return hull_vertices("inner_extruded", np.vstack([points, (shadow - pos) @ rot]))
        except ValueError:  # flat or too few points: no volume yet
            pass
    return geom.outer_vertices()


def preview_start(env: Any, shape: str = "inner_extruded") -> PreviewStart:
    """The scene and start state every fast prediction of a decision simulates: the object
    hypothesis ``shape`` (:func:`shape_vertices`) at the tracker's last resting pose, the
    tip at its last measured position (module docstring).

    Parameters
    ----------
    env : the unwrapped env (read only; its ``geometry``, ``measured_pose``,
        ``measured_tip`` and the world's ``config``).
    shape : one of :data:`SHAPES`.

    Returns
    -------
    PreviewStart
    """
    obj = convex_object(shape_vertices(env, shape), name=shape)
    return placed_start(obj, env.measured_pose, env.measured_tip, env.world.config)


def push_preview(env: Any, nthread: int = 2, start: PreviewStart | None = None
                 ) -> PushPreview:
    """A :class:`PushPreview` of ``start`` (default :func:`preview_start`; a check of the
    previews may pass the world's own, ``PreviewStart.of_world``) with the world's behaviour
    settings (its motion, tip radius and recentring radius: the robot's own, not the
    object's)."""
    world = env.world
    return PushPreview(start or preview_start(env), motion=world.motion,
                       tip_radius=world.config.tip_radius,
                       recentre_radius=world.recentre_radius, nthread=nthread)


# ------------------------------------------------------------------ observations
@dataclass(frozen=True)
class ObservationContext:
    """What turns a previewed instant into an observation like the env's.

    Attributes
    ----------
    geometry : the env's ``GeometryBounds`` (its outer bound gives the footprint).
    experiment : the env's ``ExperimentConfig`` (for ``model_error_split``).
    force_cov : (3, 3) force covariance of a block-averaged sample, N^2.
    contact_cov : (3, 3) contact point covariance, m^2.
    pose_err : the pose error padding the footprint, m.
    motions : the motion cases the env uses.
    contact_force : least tip force of an observation, N.
    speed, spin : the labels' thresholds, m/s and rad/s.
    max_instants : the env's observations per experiment.
    band : the labels' refusal band (``PredictionConfig.label_band``).
    """

    geometry: Any
    experiment: Any
    force_cov: NDArray[np.float64]
    contact_cov: NDArray[np.float64]
    pose_err: float
    motions: tuple[str, ...]
    contact_force: float
    speed: float
    spin: float
    max_instants: int
    band: float


def observation_context(env: Any, tip_radius: float, band: float) -> ObservationContext:
    """The env's settings for :func:`predicted_observation` (its noise, estimation and
    experiment settings and its geometry bounds; read only)."""
    cfg, noise = env.config.experiment, env.config.noise
    block = max(int(cfg.block), 1)
    f_std = np.asarray(noise.tip_force, dtype=np.float64) / np.sqrt(block)
    p_std = np.asarray(noise.tip_pos, dtype=np.float64) / np.sqrt(block)
    s = cfg.estimation
    return ObservationContext(
        geometry=env.geometry, experiment=cfg, force_cov=np.diag(f_std ** 2),
        contact_cov=np.diag(p_std ** 2 + tip_radius ** 2 / 3.0),
        pose_err=pose_error(noise, cfg, block), motions=tuple(cfg.motions),
        contact_force=float(cfg.contact_force), speed=float(s.speed_threshold),
        spin=float(s.spin_threshold), max_instants=int(s.max_instants), band=float(band))


def predicted_observation(instant: PreviewInstant, ctx: ObservationContext
                          ) -> Observation | None:
    """The noise-free observation of a previewed instant, or None where the env would have
    none (tip force at most ``contact_force``, no motion case or one the env does not use,
    no footprint)."""
    if np.linalg.norm(instant.force) <= ctx.contact_force:
        return None
    motion = label_motion(instant.velocity[None], instant.omega[None], ctx.speed, ctx.spin,
                          band=ctx.band)[0]
    if motion is None or motion not in ctx.motions:
        return None
    rot, pos = instant.rotation, instant.position
    poly = ctx.geometry.footprint(ctx.pose_err + 1e-3, pose=(rot, pos))
    if len(poly) == 0:
        return None
    foot = validate_footprint(enclosing_polygon(poly, ctx.pose_err + 1e-6), convexify=True)
    obs = Observation(position=pos, rotation=rot, velocity=instant.velocity,
                      omega=instant.omega, acceleration=instant.acceleration,
                      alpha=instant.alpha, kinematics_cov=np.zeros((6, 6)),
                      contact_point=instant.contact_point, force=instant.force,
                      force_cov=ctx.force_cov, footprint=foot, motion=motion,
                      contact_cov=ctx.contact_cov, time=instant.time)
    return model_error_split(obs, ctx.experiment)  # the env's split (noise-free kinematics)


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
                         config: PredictionConfig, preview: PushPreview | None = None
                         ) -> PushPredictions:
    """Simulate the pushes of ``behaviours`` for particles ``thetas`` (module docstring).

    Parameters
    ----------
    env : the unwrapped env (read only).
    thetas : (k, 11) particle parameters (kg, m, -, kg m^2; marker frame).
    behaviours : behaviour indices.
    config : the prediction settings.
    preview : the decision's preview; default :func:`push_preview` of ``env``.

    Returns
    -------
    PushPredictions
    """
    world = env.world
    th = np.asarray(thetas, dtype=np.float64)
    if th.ndim != 2 or th.shape[1] != 11 or th.shape[0] < 1:
        raise ValueError(f"predict_observations: thetas must be (k, 11), got {th.shape}")
    n_b = len(world.behaviours)
    if any(not 0 <= int(i) < n_b for i in behaviours):
        raise ValueError(f"predict_observations: behaviour indices must be in 0..{n_b - 1}")
    prev = preview or push_preview(env, config.nthread, preview_start(env, config.shape))
    view = prev.view()
    pushes = [p for p in (prev.plan_push(world.behaviours[int(i)], view, config.gap,
                                         config.push_fraction) for i in behaviours)
              if p is not None]
    ctx = observation_context(env, prev.tip_radius, config.label_band)
    keep = min(ctx.max_instants, config.max_observations)
    run = prev.run(th, pushes, config.n_instants, config.half_window,
                   accept=lambda i: predicted_observation(i, ctx), keep=keep)
    return PushPredictions(dict(run.instants), run.steps, run.seconds)


# ------------------------------------------------------------------ exact check
def simulate_exact(env: Any, index: int, theta: NDArray[np.float64] | None = None
                   ) -> tuple[Any, list[Observation]]:
    """Run behaviour ``index`` closed loop on a copy of the env's world, as ``env.step`` would.

    The copy (``PokeWorld.copy``) has the world's state, random stream (a copy: the env's is
    not advanced) and, if ``theta`` is given, that particle's parameters (``set_params``);
    the streams become observations by the env's own glue (``result_observations``). A
    privileged diagnostic of the fast predictions: it runs on the true world by design (its
    true object, state and, without ``theta``, parameters); no planner decision calls it.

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
