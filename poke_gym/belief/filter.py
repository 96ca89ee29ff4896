"""The bounded particle filter (DESIGN section 5).

Particles are hypotheses of the 11 physical parameters (:mod:`poke_gym.belief.particles`);
each observation yields per-particle :class:`~poke_gym.belief.rules_base.Evidence`
(:mod:`poke_gym.belief.evidence`), which an update rule turns into lower and upper
probabilities and credal intervals (default: the likelihood-based belief function,
:mod:`poke_gym.belief.likelihood_rule`).

Maintenance (for rules that allow it) is resample-move SMC with likelihood tempering
(:mod:`poke_gym.belief.smc`): the SMC weights only place particles where the cumulative
profile likelihood is high; the bounds come from each particle's own cumulative
log-likelihood ``l_k`` over the whole stored history, which does not depend on how the
particle got there, so they stay meaningful after resampling.

Intervals: the rule's interval per parameter (default: the range over the particles of a
likelihood region containing the Wilks region), padded outward by ``pad_factor`` times the
rule's margin (:meth:`~poke_gym.belief.rules_base.UpdateRule.margin`; default rule: the larger
of twice the local particle spacing at the region's edges, ``likelihood_rule.edge_spacing``,
and 0.5 population sd, 3 sd for the weakly identified inertia terms) and clipped to the
prior's support. The padding errs toward the larger set: the particles inside a region
rarely reach its boundary.

Cost: the observation history is kept (it is small) and every Metropolis proposal is scored
against all of it, with exact early rejection (a proposal is dropped as soon as an upper bound
of its target, ``log L_t <= -0.5 log det(2 pi S_t)`` (the noise covariance) for the
observations not yet evaluated, falls below its acceptance threshold), the most discriminating
observations first.
Each observation's hull generators are built once and shared by all particles; the moves
score through :func:`~poke_gym.belief.evidence.profile_log_lik_warm` (one compiled pass per
batch, no hull-vertex arrays), each proposal's Lawson-Hanson solves warm-started from its
parent's last active sets (kept per particle and observation, carried through resampling and
acceptance; a hint only: the answers are the cold solves' to the last bit in the generic case,
see ``profile_log_lik_warm``). The intervals are computed once per belief state.

Degeneracy and recovery: after each update the filter is flagged ``degenerate`` if fewer than
``min_unique`` (fraction) of the particles are distinct, the tempering hit ``max_stages``, or
the moves accepted (almost) nothing. :meth:`BoundedParticleFilter.rejuvenate` then redraws
every particle from the prior and tempers from the prior to the full posterior over the
stored history (with moves scoring the whole history); with ``auto_recover=True`` (default)
this happens automatically, at most once per update.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES
from poke_gym.belief.evidence import (
    Gaussian,
    HullGenerators,
    check_observation,
    compute_evidence,
    gaussian_parts,
    hull_generators,
    profile_log_lik,
    profile_log_lik_warm,
)
from poke_gym.belief.filter_options import DEFAULT_OPTIONS, check_options
from poke_gym.belief.likelihood_rule import LikelihoodRule
from poke_gym.belief.observation import Observation
from poke_gym.belief.particles import N_PARAMS, Prior, inertia_matrix, to_physical
from poke_gym.belief.rules_base import Evidence, make_rule
from poke_gym.belief.smc import (
    RandomWalkKernel,
    effective_sample_size,
    next_increment,
    normalised_weights,
    systematic_resample,
)

__all__ = ["DEFAULT_OPTIONS", "WEAK_PARAMETERS", "BoundedParticleFilter"]

WEAK_PARAMETERS: NDArray[np.bool_] = np.array([name[0] == "i" for name in PARAMETER_NAMES])
"""(11,) the parameters pushes identify weakly (the inertia terms): the likelihood rule pads
their intervals more (``LikelihoodRule.weak_sd_floor``)."""

_OBS_ARRAYS = ("position", "rotation", "velocity", "omega", "acceleration", "alpha",
               "kinematics_cov", "contact_point", "force", "force_cov", "footprint",
               "contact_cov", "twist_cov", "force_model_cov", "kinematics_model_cov")


class BoundedParticleFilter:
    """Particles over the 11 physical parameters with lower/upper probabilities.

    Parameters
    ----------
    prior : the :class:`~poke_gym.belief.particles.Prior` (support and sampling).
    n_particles : number of particles (>= 16).
    rule : registered update rule name (``"likelihood"`` default, ``"interval"``), see
        :func:`poke_gym.belief.rules_base.register_rule`.
    rng : the generator every random draw of the filter uses (its state is saved).
    rule_options : keyword options for the rule factory.
    **options : maintenance options, see ``DEFAULT_OPTIONS``; an unknown one is a ValueError.

    Attributes
    ----------
    particles : (n, 11) physical parameters in ``PARAMETER_NAMES`` order (kg, m, -, kg m^2).
    coordinates : (n, 11) the particles' coordinates (:mod:`poke_gym.belief.particles`).
    lower, upper : (n,) probability bounds from the rule.
    log_lik : (n,) cumulative profile log-likelihood of each particle over the history.
    ess : effective sample size of the SMC weights (placement only).
    degenerate : True when maintenance failed (see :meth:`rejuvenate`).
    history : tuple of the observations folded in so far.
    """

    def __init__(
        self,
        prior: Prior,
        n_particles: int = 1024,
        rule: str = "likelihood",
        *,
        rng: np.random.Generator,
        rule_options: dict[str, Any] | None = None,
        **options: Any,
    ) -> None:
        if not isinstance(prior, Prior):
            raise ValueError("BoundedParticleFilter: prior must be a Prior")
        if not isinstance(rng, np.random.Generator):
            raise ValueError("BoundedParticleFilter: rng must be a numpy Generator")
        if int(n_particles) < 16:
            raise ValueError(f"BoundedParticleFilter: n_particles must be >= 16, got {n_particles}")
        self.prior = prior
        self.rng = rng
        self.rule_name = str(rule)
        self.rule_options = dict(rule_options or {})
        self.options = check_options(options)
        self._rule = make_rule(self.rule_name, **self.rule_options)
        n = int(n_particles)
        self._n = n
        self._support = prior.support()
        box = prior.coordinate_box()
        self._length = float(np.linalg.norm(prior.half_width))
        self._kernel = RandomWalkKernel(
            scale=2.38 / np.sqrt(N_PARAMS), floor=1e-4 * (box[:, 1] - box[:, 0])
        )
        self._z = prior.sample(n, rng)
        self._logw = np.zeros(n)
        self._per_obs = np.zeros((n, 0))  # (n, T) log-likelihood of each observation
        # (n, T, 6) the last Lawson-Hanson active set of each particle and observation (-1
        # padded), warm starts for its Metropolis proposals' solves; a hint only (the answers
        # do not depend on it, see profile_log_lik_warm), carried along like _per_obs
        self._active = np.full((n, 0, 6), -1, dtype=np.int16)
        self._history: list[Observation] = []
        self._gens: list[HullGenerators] = []
        self._rule.reset(n)
        self._stats: dict[str, float] = {"stages": 0.0, "moves": 0.0, "acceptance": float("nan"),
                                         "recoveries": 0.0, "cap_hit": 0.0}
        self.degenerate = False
        self._interval_cache: dict[float, NDArray[np.float64]] = {}

    # ------------------------------------------------------------------ properties
    @property
    def n_particles(self) -> int:
        """Number of particles."""
        return self._n

    @property
    def particles(self) -> NDArray[np.float64]:
        """(n, 11) physical parameters (a new array)."""
        return to_physical(self._z)

    @property
    def coordinates(self) -> NDArray[np.float64]:
        """(n, 11) particle coordinates (a copy)."""
        return self._z.copy()

    @property
    def log_lik(self) -> NDArray[np.float64]:
        """(n,) cumulative profile log-likelihood (a copy)."""
        return self._loglik.copy()

    @property
    def lower(self) -> NDArray[np.float64]:
        """(n,) lower probabilities."""
        return self._rule.bounds()[0]

    @property
    def upper(self) -> NDArray[np.float64]:
        """(n,) upper probabilities."""
        return self._rule.bounds()[1]

    @property
    def ess(self) -> float:
        """Effective sample size of the SMC weights."""
        return effective_sample_size(self._logw)

    @property
    def history(self) -> tuple[Observation, ...]:
        """The observations folded in so far, oldest first."""
        return tuple(self._history)

    @property
    def rule(self) -> Any:
        """The update rule object (read its state, do not modify it)."""
        return self._rule

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickle; options added since the pickle was written take their defaults."""
        state["options"] = {**DEFAULT_OPTIONS, **state.get("options", {})}
        self.__dict__.update(state)

    # ---------------------------------------------------------------------- update
    def update(self, obs: Observation) -> Evidence:
        """Fold one observation in.

        Parameters
        ----------
        obs : the observation.

        Returns
        -------
        Its evidence for the particles as they were before maintenance.

        Raises
        ------
        ValueError
            On a malformed or non-finite observation, or a non-finite likelihood; the belief
            is then left exactly as it was (RNG state included).
        """
        obs = check_observation(obs)
        snapshot = self._snapshot()
        try:
            gen = hull_generators(obs, resolution=int(self.options["hull_resolution"]))
            ev = compute_evidence(obs, self._z, len(self._history), *self._ev_args(),
                                  generators=gen)
            self._history.append(obs)
            self._gens.append(gen)
            self._per_obs = np.column_stack([self._per_obs, ev.log_lik_max])
            self._rule.observe(ev)
            if self._rule.maintain:
                t = len(self._history)
                w1 = np.full(t, 1.0 / float(self.options["temperature"]))
                w0 = w1.copy()
                w0[-1] = 0.0
                self._temper(w0, w1)
            self._check_degeneracy()
            if self.degenerate and self.options["auto_recover"] and self._rule.maintain:
                self._rejuvenate()
        except BaseException:
            self._restore(snapshot)
            raise
        self._interval_cache = {}  # the belief changed
        return ev

    def rejuvenate(self) -> None:
        """Recovery: redraw from the prior and temper over the whole stored history.

        The tempering goes from the prior (beta = 0) to the full cumulative likelihood of the
        history (beta = 1) in ESS-controlled stages, each followed by Metropolis moves scored
        against the whole history. Sets ``degenerate`` afresh.

        Raises
        ------
        ValueError
            If the rule does not allow maintenance, or a likelihood is not finite; the belief
            is then left exactly as it was (RNG state included).
        """
        if not self._rule.maintain:
            raise ValueError(f"rule {self.rule_name!r} does not allow particle maintenance")
        snapshot = self._snapshot()
        try:
            self._rejuvenate()
        except BaseException:
            self._restore(snapshot)
            raise
        self._interval_cache = {}  # the belief changed

    def _rejuvenate(self) -> None:
        """The body of :meth:`rejuvenate` (not transactional on its own)."""
        self._stats["recoveries"] += 1
        self._z = self.prior.sample(self._n, self.rng)
        self._logw = np.zeros(self._n)
        self._per_obs = self._history_matrix(self._z)
        self._active = np.full((self._n, 0, 6), -1, dtype=np.int16)  # fresh particles
        self._rule.reset(self._n)
        self._rule_refresh(np.ones(self._n, dtype=bool))
        t = len(self._history)
        if t:
            self._temper(np.zeros(t), np.full(t, 1.0 / float(self.options["temperature"])))
        self._check_degeneracy()

    @property
    def _loglik(self) -> NDArray[np.float64]:
        return self._per_obs.sum(axis=1)

    # ------------------------------------------------------------------ tempering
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
            self._rule_select(idx)
            moves += self._moves(w0 + beta * dw, acc)
        if moves == 0 and self.options["always_move"] and int(self.options["n_moves"]) > 0:
            for _ in range(int(self.options["n_moves"])):  # diffuse: weights stayed healthy
                acc.append(self._move(w1))
                moves += 1
        self._sync_rule()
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
        """The warm-start sets (n, T, 6), fitted to the current particles and history: new
        observations get empty (-1) sets, a mismatched array (a belief from a file or a
        pickle without them) is replaced by empty ones. The sets are hints only (see
        ``_move``); :meth:`save` and the failure snapshot keep them, so a loaded or restored
        belief continues with the same bits. (Starting a new observation from the previous
        one's sets breaks the bit-identity with cold solves and measured no gain in
        ``bench_env_step``: 10.6x either way.)"""
        n, t = self._per_obs.shape
        act = getattr(self, "_active", None)
        if act is None or act.ndim != 3 or act.shape[0] != n or act.shape[1] > t \
                or act.shape[2] != 6:
            act = np.full((n, 0, 6), -1, dtype=np.int16)
        if act.shape[1] < t:
            act = np.concatenate([act, np.full((n, t - act.shape[1], 6), -1, np.int16)], axis=1)
        return act

    def _log_prior(self) -> NDArray[np.float64]:
        """(n,) ``prior.log_density`` of the current particles, kept with them (the cache is
        keyed by the identity of the particle array, which every change replaces, and of the
        prior)."""
        cached = getattr(self, "_lp_cache", None)
        if cached is None or cached[0] is not self._z or cached[2] is not self.prior:
            cached = (self._z, self.prior.log_density(self._z), self.prior)
            self._lp_cache = cached
        return cached[1]

    def _move(self, w: NDArray[np.float64]) -> float:
        """One Metropolis sweep targeting ``prior * exp(per_obs @ w)``; returns the rate.

        Each proposal's solves start from its parent's last active sets; a particle keeps
        the sets of its accepted proposal (or of a rejected one at an observation where it
        had none)."""
        cache: dict[str, NDArray[Any]] = {}
        spread = np.std(self._per_obs, axis=0) * w
        order = np.argsort(-spread, kind="stable")  # most discriminating observations first
        warm = self._warm_sets()

        def inside(zv: NDArray[np.float64]) -> NDArray[np.bool_]:
            cache["valid"] = self.prior.contains(zv)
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
            self._z, current, score, inside, self.rng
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
            self._rule_refresh(accepted)
        return float(np.mean(accepted))

    def _score(
        self, zv: NDArray[np.float64], thr: NDArray[np.float64], w: NDArray[np.float64],
        order: NDArray[np.intp], sets: NDArray[np.int16] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Per-observation log-likelihoods of proposals, with exact early rejection.

        ``log L_t <= log_norm_t`` (the squared distance is >= 0), so
        ``sum_t w_t log_norm_t - sum_{t done} w_t d2_t / 2`` bounds the target from above;
        a proposal is dropped as soon as that bound falls to its threshold (it would be
        rejected anyway). Returns ``(per (k, T), alive (k,))``; rows with ``alive`` are
        complete. ``sets`` (k, T, 6), if given, holds warm-start active sets for the solves
        (:func:`~poke_gym.belief.evidence.profile_log_lik_warm`) and receives, in place, the
        final sets of every solve done here (the others are left as they were).
        """
        k, n_obs = zv.shape[0], len(self._history)
        inertia = inertia_matrix(zv)
        gauss = gaussian_parts(self._history, zv, *self._ev_args(), inertia=inertia)
        per = np.column_stack([g.log_norm for g in gauss]) if n_obs else np.zeros((k, 0))
        bound = per @ w
        alive = bound > thr
        for t in order:
            rows = np.flatnonzero(alive)
            if rows.size == 0:
                break
            g = gauss[t]
            sub = g if rows.size == k else Gaussian(  # (all alive: no copies)
                wrench=g.wrench[rows], cov=g.cov[rows], com=g.com[rows],
                log_norm=g.log_norm[rows])
            start = None if sets is None else sets[rows, t]
            loglik, d2, act = profile_log_lik_warm(self._history[t], zv[rows], *self._ev_args(),
                                                   generators=self._gens[t], gaussian=sub,
                                                   start=start)
            if sets is not None:
                sets[rows, t] = act
            per[rows, t] = loglik
            bound[rows] -= 0.5 * w[t] * d2
            alive[rows] = bound[rows] > thr[rows]
        return per, alive

    # ------------------------------------------------------------------- rule sync
    def _sync_rule(self) -> None:
        if isinstance(self._rule, LikelihoodRule):
            self._rule.set_log_lik(self._loglik)

    def _rule_select(self, idx: NDArray[np.intp]) -> None:
        if not isinstance(self._rule, LikelihoodRule):
            self._rule.select(idx)

    def _rule_refresh(self, mask: NDArray[np.bool_]) -> None:
        if isinstance(self._rule, LikelihoodRule):
            self._rule.set_log_lik(self._loglik)
            return
        z_moved = self._z[mask].copy()
        history, gens = list(self._history), list(self._gens)

        def fn() -> list[Evidence]:
            return [compute_evidence(o, z_moved, t, *self._ev_args(), generators=gens[t])
                    for t, o in enumerate(history)]

        self._rule.refresh(mask, fn)

    # --------------------------------------------------------------- degeneracy
    def _check_degeneracy(self) -> None:
        n_unique = np.unique(self._z, axis=0).shape[0]
        self._stats["unique"] = float(n_unique) / self._n
        bad = n_unique < max(2.0, float(self.options["min_unique"]) * self._n)
        bad |= self._stats.get("cap_hit", 0.0) > 0
        rate = self._stats.get("acceptance", float("nan"))
        bad |= bool(np.isfinite(rate) and rate < float(self.options["min_acceptance"]))
        self.degenerate = bool(bad)

    # ------------------------------------------------------------------ summaries
    def margin(self, values: NDArray[np.float64], level: float = 0.95,
               weak: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
        """(p, 2) outward interval margins (below, above) for per-particle ``values`` (n, p):
        ``pad_factor`` times the rule's :meth:`~poke_gym.belief.rules_base.UpdateRule.margin`
        (``weak``: (p,) the weakly identified columns). Any function of the particles can be
        padded like the parameters (fit_log pads mu m)."""
        vals = np.asarray(values, dtype=np.float64)
        if vals.ndim != 2 or vals.shape[0] != self._n:
            raise ValueError(f"margin: expected ({self._n}, p) values, got {vals.shape}")
        w = normalised_weights(self._logw)
        return float(self.options["pad_factor"]) * self._rule.margin(vals, float(level), w, weak)

    def _pad(self, level: float = 0.95) -> NDArray[np.float64]:
        """(11, 2) outward interval margins of the parameters (:meth:`margin`; the inertia
        terms are the weakly identified ones)."""
        return self.margin(self.particles, level, WEAK_PARAMETERS)

    def interval_array(self, level: float = 0.95) -> NDArray[np.float64]:
        """(11, 2) credal intervals in ``PARAMETER_NAMES`` order (physical units).

        Computed once per belief state and level (the env reads them several times a step);
        every call returns a new array.
        """
        if not 0.0 < float(level) < 1.0:
            raise ValueError(f"level must be in (0, 1), got {level}")
        key = (float(level), float(self.options["pad_factor"]))
        cache = self.__dict__.setdefault("_interval_cache", {})  # (pickles made before it)
        if key not in cache:
            cache[key] = self._rule.intervals(self.particles, key[0], self._support,
                                              self._pad(key[0]))
        return cache[key].copy()

    def intervals(self, level: float = 0.95) -> dict[str, tuple[float, float]]:
        """Per-parameter credal intervals ``{name: (lo, hi)}`` in ``PARAMETER_NAMES`` order."""
        arr = self.interval_array(level)
        return {name: (float(arr[i, 0]), float(arr[i, 1])) for i, name in
                enumerate(PARAMETER_NAMES)}

    def width_ratios(self, level: float = 0.95) -> dict[str, float]:
        """Interval width over the prior's width, per parameter (1 = nothing learned)."""
        arr = self.interval_array(level)
        prior_w = self._support[:, 1] - self._support[:, 0]
        ratio = (arr[:, 1] - arr[:, 0]) / prior_w
        return {name: float(ratio[i]) for i, name in enumerate(PARAMETER_NAMES)}

    def total_width(self, level: float = 0.95) -> float:
        """Sum of :meth:`width_ratios` over the 11 parameters."""
        return float(sum(self.width_ratios(level).values()))

    def diagnostics(self) -> dict[str, float]:
        """Scalars: ess, stages, moves, acceptance, unique fraction, degenerate, ..."""
        out = {
            "ess": self.ess,
            "n_observations": float(len(self._history)),
            "degenerate": float(self.degenerate),
            "kernel_scale": float(self._kernel.scale),
            "max_log_lik": float(self._loglik.max()),
        }
        out.update(self._stats)
        out.update({f"rule_{k}": v for k, v in self._rule.diagnostics().items()})
        return out

    # --------------------------------------------------------------- persistence
    def _snapshot(self) -> dict[str, Any]:
        return {
            "z": self._z, "logw": self._logw, "per_obs": self._per_obs,
            "active": self._warm_sets(),
            "history": list(self._history), "gens": list(self._gens),
            "rule": _copy_state(self._rule.state_dict()),
            "rng": self.rng.bit_generator.state, "kernel": (self._kernel.scale,
                                                            self._kernel.last_acceptance),
            "stats": dict(self._stats), "degenerate": self.degenerate,
        }

    def _restore(self, s: dict[str, Any]) -> None:
        self._interval_cache = {}
        self._z, self._logw, self._per_obs = s["z"], s["logw"], s["per_obs"]
        self._active = s["active"]
        self._history, self._gens = s["history"], s["gens"]
        self._rule.reset(self._n)
        self._rule.load_state_dict(s["rule"])
        self.rng.bit_generator.state = s["rng"]
        self._kernel.scale, self._kernel.last_acceptance = s["kernel"]
        self._stats, self.degenerate = s["stats"], s["degenerate"]

    def save(self, path: str | PathLike[str]) -> None:
        """Write the whole belief (particles, rule state, history, RNG state) atomically.

        The file is an ``.npz`` written to a temporary file in the same directory and moved
        into place with ``os.replace``. A prior with a ``com_inside`` callable cannot be
        stored; :meth:`load` then needs it passed back.
        """
        arrays: dict[str, NDArray[Any]] = {
            "z": self._z, "logw": self._logw, "per_obs": self._per_obs,
            "active": self._warm_sets(),
            "com_lo": self.prior.com_box[0], "com_hi": self.prior.com_box[1],
            "mass": np.array(self.prior.mass), "mu": np.array(self.prior.mu),
            "min_extent": np.array(self.prior.min_extent),
            "kernel": np.array([self._kernel.scale, self._kernel.last_acceptance]),
            "kernel_floor": self._kernel.floor,
        }
        meta = {
            "rule": self.rule_name, "rule_options": self.rule_options, "options": self.options,
            "rng": self.rng.bit_generator.state, "stats": self._stats,
            "degenerate": self.degenerate, "has_com_inside": self.prior.com_inside is not None,
            "n_history": len(self._history),
            "margin_version": 2,  # pad_factor multiplies UpdateRule.margin (was: in sd)
            "motions": [o.motion for o in self._history],
            "times": [float(o.time).hex() for o in self._history],
        }
        arrays["meta"] = np.array(json.dumps(meta))
        for key, val in self._rule.state_dict().items():
            arrays[f"rule__{key}"] = np.asarray(val)
        for t, obs in enumerate(self._history):
            for name in _OBS_ARRAYS:
                arrays[f"obs{t}__{name}"] = getattr(obs, name)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        target = os.fspath(path)
        folder = os.path.dirname(os.path.abspath(target))
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".belief-", suffix=".npz.tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(buf.getvalue())
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, target)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    @classmethod
    def load(cls, path: str | PathLike[str], prior: Prior | None = None) -> BoundedParticleFilter:
        """Read what :meth:`save` wrote; the result continues bit-identically.

        Parameters
        ----------
        path : the file.
        prior : required if the saved prior had a ``com_inside`` callable (it is used instead
            of the stored box prior), otherwise optional and ignored.
        """
        with np.load(os.fspath(path), allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(str(arrays["meta"]))
        if meta["has_com_inside"]:
            if prior is None:
                raise ValueError("load: the saved prior had com_inside; pass prior=")
        else:
            prior = Prior(com_box=(arrays["com_lo"], arrays["com_hi"]),
                          mass=tuple(arrays["mass"]), mu=tuple(arrays["mu"]),
                          min_extent=float(arrays["min_extent"]))
        state = meta["rng"]
        rng = np.random.Generator(getattr(np.random, state["bit_generator"])())
        rng.bit_generator.state = state
        z = arrays["z"]
        self = cls.__new__(cls)
        self.__init_from(prior, z, rng, meta, arrays)
        return self

    def __init_from(self, prior: Prior, z: NDArray[np.float64], rng: np.random.Generator,
                    meta: dict[str, Any], arrays: dict[str, NDArray[Any]]) -> None:
        _check_loaded(z, arrays["logw"], arrays["per_obs"], int(meta["n_history"]))
        self.prior, self.rng = prior, rng
        self.rule_name, self.rule_options = meta["rule"], meta["rule_options"]
        options = dict(meta["options"])
        if "margin_version" not in meta and "pad_factor" in options:  # an older file: its
            options["pad_factor"] = float(options["pad_factor"]) / 3.0  # factor was in sd
        self.options = check_options(options)
        self._rule = make_rule(self.rule_name, **self.rule_options)
        self._n = z.shape[0]
        self._support = prior.support()
        self._length = float(np.linalg.norm(prior.half_width))
        k = arrays["kernel"]
        self._kernel = RandomWalkKernel(scale=float(k[0]), floor=arrays["kernel_floor"])
        self._kernel.last_acceptance = float(k[1])
        self._z, self._logw, self._per_obs = z, arrays["logw"], arrays["per_obs"]
        self._active = np.asarray(arrays.get("active", np.full((self._n, 0, 6), -1)),
                                  dtype=np.int16)  # (files without it start cold)
        self._history = []
        for t in range(int(meta["n_history"])):
            kw = {name: arrays[f"obs{t}__{name}"] for name in _OBS_ARRAYS
                  if f"obs{t}__{name}" in arrays}  # files without twist_cov: exact twist
            self._history.append(Observation(**kw, motion=meta["motions"][t],
                                             time=float.fromhex(meta["times"][t])))
        res = int(self.options["hull_resolution"])
        self._gens = [hull_generators(o, resolution=res) for o in self._history]
        self._rule.reset(self._n)
        self._rule.load_state_dict({key[6:]: v for key, v in arrays.items()
                                    if key.startswith("rule__")})
        self._stats = {k2: float(v) for k2, v in meta["stats"].items()}
        self.degenerate = bool(meta["degenerate"])
        self._interval_cache = {}


def _check_loaded(z: NDArray[Any], logw: NDArray[Any], per_obs: NDArray[Any], t: int) -> None:
    """Reject a saved belief whose arrays are inconsistent or not finite (no NaN enters)."""
    n = z.shape[0] if z.ndim == 2 else -1
    if z.ndim != 2 or z.shape[1] != N_PARAMS or logw.shape != (n,) or per_obs.shape != (n, t):
        raise ValueError(f"load: inconsistent belief arrays (z {z.shape}, logw {logw.shape}, "
                         f"per_obs {per_obs.shape}, {t} observations)")
    for name, a in (("z", z), ("logw", logw), ("per_obs", per_obs)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"load: {name} contains NaN or inf")


def _copy_state(state: dict[str, NDArray[Any]]) -> dict[str, NDArray[Any]]:
    return {k: np.array(v, copy=True) for k, v in state.items()}

