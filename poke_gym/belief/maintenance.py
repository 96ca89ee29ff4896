"""Particle maintenance of the bounded particle filter: tempering, resampling and moves.

Resample-move SMC with likelihood tempering (:mod:`poke_gym.belief.smc`): the SMC weights only
place particles where the cumulative profile likelihood is high. Every Metropolis proposal is
scored against the whole stored history, with exact early rejection (a proposal is dropped as
soon as an upper bound of its target, ``log L_t <= -0.5 log det(2 pi S_t)`` (the noise
covariance) for the observations not yet evaluated, falls below its acceptance threshold),
the most discriminating observations first. The moves score through
:func:`~poke_gym.belief.evidence.profile_log_lik_warm` (one compiled pass per batch, no
hull-vertex arrays), each proposal's Lawson-Hanson solves warm-started from its parent's last
active sets (kept per particle and observation, carried through resampling and acceptance; a
hint only: the answers are the cold solves' to the last bit in the generic case).

The diffusion sweeps of an update that needed no resampling (``always_move``) move every
particle by default, so their cost grows with the history's length T; with a finite
``diffusion_horizon`` h and T > h each of them moves ``ceil(n h / T)`` particles drawn at
random (a Metropolis step for each, the others kept), about ``n h`` scored
particle-observation pairs whatever T.

:class:`Maintenance` holds these steps for :class:`~poke_gym.belief.filter.BoundedParticleFilter`
(which owns the state they read and replace, listed in the class docstring). A rule that keeps
per-particle evidence state (``needs_evidence``) is told of every resampling and move
(``select``, ``refresh``); a rule of the cumulative log-likelihoods needs nothing: the
maintained ``per_obs`` matrix is its state.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.evidence import Evidence, compute_evidence, profile_log_lik
from poke_gym.belief.history_score import HistoryStack, score_history
from poke_gym.belief.hull_generators import HullGenerators
from poke_gym.belief.observation import Observation
from poke_gym.belief.particles import N_PARAMS, Prior
from poke_gym.belief.rules.base import UpdateRule
from poke_gym.belief.smc import (
    RandomWalkKernel,
    effective_sample_size,
    next_increment,
    systematic_resample,
)

__all__ = ["Maintenance"]


class Maintenance:
    """The SMC steps of the filter, on the filter's own state.

    Attributes (owned by the filter)
    --------------------------------
    prior, rng, options : the prior, the generator and the maintenance options.
    _rule : the update rule.
    _n : number of particles.
    _z : (n, 11) particle coordinates.
    _logw : (n,) SMC log-weights.
    _per_obs : (n, T) profile log-likelihood of every particle and stored observation.
    _active : (n, T', 6) int16 warm-start active sets (T' <= T).
    _lp_cache : ``(z, log_prior, prior)`` for the current particles, or None.
    _history, _gens : the stored observations and their hull generators.
    _stack : the history's inputs stacked for the moves' scoring (a cache, rebuilt when the
        history is not the one it was built for; set on first use).
    _kernel : the random-walk kernel; _length : the prior's length scale (m).
    _stats : scalar diagnostics of the last update.
    """

    prior: Prior
    rng: np.random.Generator
    options: dict[str, Any]
    _rule: UpdateRule
    _n: int
    _z: NDArray[np.float64]
    _logw: NDArray[np.float64]
    _per_obs: NDArray[np.float64]
    _active: NDArray[np.int16]
    _lp_cache: tuple[NDArray[np.float64], NDArray[np.float64], Prior] | None
    _history: list[Observation]
    _gens: list[HullGenerators]
    _stack: HistoryStack
    _kernel: RandomWalkKernel
    _length: float
    _stats: dict[str, float]
    degenerate: bool

    @property
    def _loglik(self) -> NDArray[np.float64]:
        return self._per_obs.sum(axis=1)

    def _ev_args(self) -> tuple[float, float]:
        return float(self.options["jitter"]), self._length

    def _history_matrix(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k, T) profile log-likelihood of each stored observation for particles ``z``."""
        out = np.empty((z.shape[0], len(self._history)))
        for t, obs in enumerate(self._history):
            out[:, t] = profile_log_lik(obs, z, *self._ev_args(), generators=self._gens[t])[0]
        return out

    def _temper(self, w0: NDArray[np.float64], w1: NDArray[np.float64]) -> None:
        """Move the target ``per_obs @ w(beta)``, ``w = w0 + beta (w1 - w0)``, beta 0 -> 1.

        The SMC weights are assumed to target ``w0`` on entry; they target ``w1`` on return.
        """
        n = self._n
        target_ess = float(self.options["ess_threshold"]) * n
        dw = w1 - w0
        beta, stages, moves = 0.0, 0, 0
        acc: list[float] = []
        self._stats["cap_hit"] = 0.0
        while beta < 1.0:
            delta = self._per_obs @ dw
            if stages >= int(self.options["max_stages"]):
                self._stats["cap_hit"] = 1.0
                self._logw = self._logw + (1.0 - beta) * delta
                break
            step = next_increment(self._logw, delta, 1.0 - beta, target_ess)
            beta = 1.0 if step >= 1.0 - beta else beta + step
            self._logw = self._logw + step * delta
            stages += 1
            if effective_sample_size(self._logw) >= target_ess and beta >= 1.0:
                break
            idx = systematic_resample(self._logw, self.rng)
            log_prior = self._log_prior()[idx]
            self._z, self._per_obs = self._z[idx], self._per_obs[idx]
            self._lp_cache = (self._z, log_prior, self.prior)
            self._active = self._warm_sets()[idx]
            self._logw = np.zeros(n)
            if self._rule.needs_evidence:
                self._rule.select(idx)
            moves += self._moves(w0 + beta * dw, acc)
        if moves == 0 and self.options["always_move"] and int(self.options["n_moves"]) > 0:
            for _ in range(int(self.options["n_moves"])):  # diffuse: weights stayed healthy
                acc.append(self._move(w1, self._diffused()))
                moves += 1
        self._stats.update(stages=float(stages), moves=float(moves),
                           acceptance=float(np.mean(acc)) if acc else float("nan"))

    def _moves(self, w: NDArray[np.float64], acc: list[float]) -> int:
        """Metropolis sweeps at target weights ``w``; appends rates to ``acc``; returns count.

        At least ``n_moves`` sweeps, and more (up to ``max_moves``) while the particles have
        moved fewer than ``min_accepted`` times on average or the last sweep accepted more
        than half its proposals (steps too small: the adaptive scale is still growing).
        """
        moved, count = 0.0, 0
        for sweep in range(int(self.options["max_moves"])):
            enough = moved >= float(self.options["min_accepted"])
            small_steps = bool(acc) and count > 0 and acc[-1] > 0.5
            if sweep >= int(self.options["n_moves"]) and enough and not small_steps:
                break
            acc.append(self._move(w))
            moved += acc[-1]
            count += 1
        return count

    def _warm_sets(self) -> NDArray[np.int16]:
        """The warm-start sets (n, T, 6), fitted to the current history: new observations get
        empty (-1) sets. The sets are hints only (see
        ``_move``); :meth:`save` and the failure snapshot keep them, so a loaded or restored
        belief continues with the same bits. (Starting a new observation from the previous
        one's sets breaks the bit-identity with cold solves and measured no gain in
        ``bench_env_step``: 10.6x either way.)"""
        n, t = self._per_obs.shape
        act = self._active
        if act.shape[1] < t:
            act = np.concatenate([act, np.full((n, t - act.shape[1], 6), -1, np.int16)], axis=1)
        return act

    def _log_prior(self) -> NDArray[np.float64]:
        """(n,) ``prior.log_density`` of the current particles, kept with them (the cache is
        keyed by the identity of the particle array, which every change replaces, and of the
        prior)."""
        cached = self._lp_cache
        if cached is None or cached[0] is not self._z or cached[2] is not self.prior:
            cached = (self._z, self.prior.log_density(self._z), self.prior)
            self._lp_cache = cached
        return cached[1]

    def _diffused(self) -> NDArray[np.bool_] | None:
        """The particles a diffusion sweep moves: every one (None) while the history holds
        at most ``diffusion_horizon`` observations, else ``ceil(n h / T)`` of them drawn at
        random (without replacement): a sweep then scores about ``n h`` particle-observation
        pairs whatever the history's length T. Which particles move is chosen independently
        of their values, so each moved one still takes a Metropolis step that leaves the
        target invariant."""
        h, t = float(self.options["diffusion_horizon"]), len(self._history)
        if not np.isfinite(h) or t <= h:
            return None
        chosen = np.zeros(self._n, dtype=bool)
        chosen[self.rng.choice(self._n, int(np.ceil(self._n * h / t)), replace=False)] = True
        return chosen

    def _move(self, w: NDArray[np.float64], active: NDArray[np.bool_] | None = None) -> float:
        """One Metropolis sweep targeting ``prior * exp(per_obs @ w)``; returns the rate.

        Each proposal's solves start from its parent's last active sets; a particle keeps
        the sets of its accepted proposal (or of a rejected one at an observation where it
        had none). ``active`` (n,) bool: only these particles propose (None: all); the rate
        is theirs."""
        cache: dict[str, NDArray[Any]] = {}
        spread = np.std(self._per_obs, axis=0) * w
        order = np.argsort(-spread, kind="stable")  # most discriminating observations first
        warm = self._warm_sets()

        def inside(zv: NDArray[np.float64]) -> NDArray[np.bool_]:
            valid = self.prior.contains(zv)
            cache["valid"] = valid if active is None else valid & active
            return cache["valid"]

        def score(zv: NDArray[np.float64], thr: NDArray[np.float64]) -> NDArray[np.float64]:
            # the sweep scores only proposals inside the support (``inside`` said so)
            log_prior = self.prior.log_density(zv, inside=np.ones(zv.shape[0], dtype=bool))
            cache["log_prior"] = log_prior
            sets = warm[np.flatnonzero(cache["valid"])]  # the parents' (a new array)
            per, alive = self._score(zv, thr - log_prior, w, order, sets)
            cache["per"], cache["sets"] = per, sets
            return np.where(alive, per @ w + log_prior, -np.inf)

        old_prior = self._log_prior()
        current = self._per_obs @ w + old_prior
        z_new, _, accepted, valid = self._kernel.sweep(
            self._z, current, score, inside, self.rng, active=active
        )
        pos = np.cumsum(valid) - 1  # row of each valid proposal in the cache
        if np.any(valid):
            rows = np.flatnonzero(valid)
            sets = cache["sets"]
            take = accepted[rows, None] | (warm[rows, :, 0] < 0)  # (k, T)
            new_warm = warm.copy()
            new_warm[rows] = np.where(take[:, :, None], sets, warm[rows])
            warm = new_warm
        self._active = warm
        if np.any(accepted):
            per_obs = self._per_obs.copy()
            per_obs[accepted] = cache["per"][pos[accepted]]
            self._per_obs = per_obs
            log_prior = old_prior.copy()
            log_prior[accepted] = cache["log_prior"][pos[accepted]]
            self._z = z_new
            self._lp_cache = (z_new, log_prior, self.prior)
            if self._rule.needs_evidence:
                self._refresh_rule(accepted)
        return float(np.mean(accepted if active is None else accepted[active]))

    def _score(
        self, zv: NDArray[np.float64], thr: NDArray[np.float64], w: NDArray[np.float64],
        order: NDArray[np.intp], sets: NDArray[np.int16] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Per-observation log-likelihoods of proposals, with exact early rejection.

        ``log L_t <= log_norm_t`` (the squared distance is >= 0), so
        ``sum_t w_t log_norm_t - sum_{t done} w_t min(d2_t, cap_t) / 2`` (``cap_t`` the
        observation's ``d2_cap``) bounds the target from above;
        a proposal is dropped as soon as that bound falls to its threshold (it would be
        rejected anyway). Returns ``(per (k, T), alive (k,))``; rows with ``alive`` are
        complete. ``sets`` (k, T, 6), if given, holds warm-start active sets for the solves
        and receives, in place, the final sets of every solve done here (the others are left
        as they were); without it the solves start cold. One compiled call per sweep
        (:func:`~poke_gym.belief.history_score.score_history`, the history's inputs stacked
        once and kept in ``_stack``).
        """
        k, n_obs = zv.shape[0], len(self._history)
        if n_obs == 0:
            per = np.zeros((k, 0))
            return per, per @ w > thr
        if sets is None:  # cold starts (an empty set is no guess)
            sets = np.full((k, n_obs, 6), -1, dtype=np.int16)
        jitter, length = self._ev_args()
        stack = getattr(self, "_stack", None)
        stack = (HistoryStack.of(self._history, self._gens, jitter, length) if stack is None
                 else stack.updated(self._history, self._gens, jitter, length))
        self._stack = stack
        return score_history(stack, self._history, self._gens, zv, thr, w, order, sets,
                             jitter, length)

    def _refresh_rule(self, mask: NDArray[np.bool_]) -> None:
        """Rebuild the evidence rule's state of the particles in ``mask`` (moved) from the
        whole history's evidence for them (computed when the rule asks)."""
        z_moved = self._z[mask].copy()
        history, gens = list(self._history), list(self._gens)

        def fn() -> list[Evidence]:
            return [compute_evidence(o, z_moved, t, *self._ev_args(), generators=gens[t])
                    for t, o in enumerate(history)]

        self._rule.refresh(mask, fn)

    def _check_degeneracy(self) -> None:
        n_unique = np.unique(self._z, axis=0).shape[0]
        self._stats["unique"] = float(n_unique) / self._n
        least = min(2 * (N_PARAMS + 1), self._n // 2)  # enough to span the 11-D cloud
        bad = n_unique < max(least, float(self.options["min_unique"]) * self._n)
        bad |= self._stats.get("cap_hit", 0.0) > 0
        rate = self._stats.get("acceptance", float("nan"))
        bad |= bool(np.isfinite(rate) and rate < float(self.options["min_acceptance"]))
        self.degenerate = bool(bad)
