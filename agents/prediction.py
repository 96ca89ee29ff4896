"""The planners' prediction: what each behaviour would teach the belief.

For a few *representative particles* (:mod:`agents.representatives`: the most plausible one
and the extremes of the credal intervals of mass and friction inside the likelihood region,
among the particles with which the object stays at rest in its current pose) and every push
behaviour, :func:`predict_ratios` predicts the observations of the push part of the behaviour
(:func:`agents.preview.predict_observations`: an open-loop push previewed by
:mod:`poke_gym.sim.preview`, every (behaviour, particle) pair in one batched rollout per push
length, noise-free observations at a few instants of the push) and the belief after them: the
current belief re-weighted by their profile likelihoods, no resampling, no moves (the filter's
what-if, ``BoundedParticleFilter.what_if``, :func:`hypothetical_ratios`), whose credal
intervals come from the filter's own code for the env's update rule and are reported as width
ratios (:class:`GainTable`). Probes and pushes that miss the object predict no observation
(no change of the belief).

:class:`agents.planner.PredictivePlanner` turns a :class:`GainTable` into a decision. See
docs/planners.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.preview import SHAPES, predict_observations, preview_start, push_preview
from agents.representatives import choose_representatives, contour
from poke_gym.belief.observation import Observation
from poke_gym.belief.state import scored_subset

__all__ = [
    "GainTable",
    "PredictionConfig",
    "hypothetical_ratios",
    "predict_ratios",
    "scored_particles",
]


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
        rest in its current pose (:meth:`poke_gym.sim.preview.PushPreview.resting`); a
        particle whose centre of mass makes the resting object fall over contradicts what the
        env already shows.
    rest_steps : steps of that check (held tip, no push).
    shape : the object hypothesis simulated (``agents.preview.SHAPES``): ``"inner_extruded"``
        (the inner hull and its shadow on the table) or ``"outer"`` (the outer bound); see
        :func:`agents.preview.shape_vertices`.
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
    shape: str = "inner_extruded"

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
        if self.shape not in SHAPES:
            raise ValueError(f"PredictionConfig: shape must be one of {SHAPES}, got "
                             f"{self.shape!r}")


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
    rollout_seconds : wall time of the batched rollout calls and of the rest check, s.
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
    new observation and equal SMC weights these are the ratios of the filter's own belief
    without its searched edge points (a what-if's likelihood is not searched), the filter's
    own at the prior (tested); after data, and thinned to ``max_particles``, they are not
    (docs/planners.md, measured), and planners compare them across behaviours,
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


# ------------------------------------------------------------------ the table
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
    preview = push_preview(env, cfg.nthread, preview_start(env, cfg.shape))
    reps, rest_steps, rest_seconds = choose_representatives(
        ll, theta, cfg.n_representatives, cfg.level, preview if cfg.rest_check else None,
        cfg.rest_steps)
    scored = scored_particles(belief, cfg.level, cfg.max_particles)
    current, cur_spread = hypothetical_ratios(belief, [], cfg.level, scored)
    n_b = len(world.behaviours)
    if behaviours is None:
        behaviours = list(range(n_b)) if cfg.behaviours is None else list(cfg.behaviours)
    ratios = np.tile(current, (n_b, len(reps), 1))
    spread = np.tile(cur_spread, (n_b, len(reps), 1))
    n_obs = np.zeros((n_b, len(reps)), dtype=np.int64)
    pred = predict_observations(env, theta[reps], behaviours, cfg, preview)
    for (b, j), obs in pred.observations.items():
        n_obs[b, j] = len(obs)
        if obs:
            ratios[b, j], spread[b, j] = hypothetical_ratios(belief, obs, cfg.level, scored)
    return GainTable(ratios=ratios, current=current, spread=spread, current_spread=cur_spread,
                     n_obs=n_obs, representatives=reps,
                     contour=contour(ll[reps]), rollout_steps=pred.rollout_steps + rest_steps,
                     rollout_seconds=pred.rollout_seconds + rest_seconds)
