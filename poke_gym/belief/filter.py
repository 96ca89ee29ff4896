"""The bounded particle filter.

Particles are hypotheses of the 11 physical parameters (:mod:`poke_gym.belief.particles`);
each observation yields per-particle evidence (:mod:`poke_gym.belief.evidence`), of which the
filter keeps every particle's profile log-likelihood per stored observation. An update rule
(:mod:`poke_gym.belief.rules`; default: the likelihood-based belief function,
:mod:`poke_gym.belief.rules.likelihood`) turns that into lower and upper probabilities and
credal intervals; a rule that needs more than the log-likelihoods (per-observation evidence)
says so (``needs_evidence``) and is handed every observation's evidence record.

Maintenance (for rules that allow it) is resample-move SMC with likelihood tempering
(:mod:`poke_gym.belief.maintenance`): the SMC weights only place particles where the
cumulative profile likelihood is high; the bounds come from each particle's own cumulative
log-likelihood ``l_k`` over the whole stored history, which does not depend on how the
particle got there, so they stay meaningful after resampling.

Intervals: :meth:`BoundedParticleFilter.belief` is the current belief as a
:class:`~poke_gym.belief.state.BeliefState`, whose ``interval_array`` is the one place
intervals are computed (the rule's extent of its credal set, padded outward by ``pad_factor``
times the rule's margin and clipped to the prior's support). The default rule's intervals are
marginal (profile-likelihood) intervals: the projection of the region
``2 (l* - l) <= chi2_1(level)`` onto each parameter, from the particles inside it and the edge
points :class:`~poke_gym.belief.profile.ProfileSearch` finds in it (searched after each
update at the ``profile_levels``, for the ``profile_parameters``), padded by the search's
resolution; ``joint=True`` gives the projections of the joint credal set instead.
:meth:`BoundedParticleFilter.what_if` is the belief re-weighted by hypothetical observations,
with intervals from the same code (what the planners predict with; not searched).

Degeneracy and recovery: after each update the filter is flagged ``degenerate`` if fewer than
``2 (11 + 1) = 24`` particles (half of them, for fewer than 48) are distinct, too few to span
the 11-D cloud the moves and the edge search take their metric from (or fewer than the
``min_unique`` fraction), the tempering hit ``max_stages``, or the moves accepted (almost)
nothing. :meth:`BoundedParticleFilter.rejuvenate` then redraws
every particle from the prior and tempers from the prior to the full posterior over the
stored history (with moves scoring the whole history); with ``auto_recover=True`` (default)
this happens automatically, at most once per update.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import replace
from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES
from poke_gym.belief import persistence
from poke_gym.belief.evidence import Evidence, compute_evidence, profile_log_lik
from poke_gym.belief.filter_options import DEFAULT_OPTIONS, check_options
from poke_gym.belief.hull_generators import HullGenerators, hull_generators
from poke_gym.belief.maintenance import Maintenance
from poke_gym.belief.observation import Observation, check_observation
from poke_gym.belief.particles import N_PARAMS, Prior, from_physical, to_physical
from poke_gym.belief.profile import ProfileSearch
from poke_gym.belief.rules import UpdateRule, make_rule
from poke_gym.belief.smc import RandomWalkKernel, effective_sample_size
from poke_gym.belief.state import BeliefState

__all__ = ["DEFAULT_OPTIONS", "WEAK_PARAMETERS", "BoundedParticleFilter"]

WEAK_PARAMETERS: NDArray[np.bool_] = np.array([name[0] == "i" for name in PARAMETER_NAMES])
"""(11,) the parameters pushes identify weakly (the inertia terms): the likelihood rule pads
their intervals more (``LikelihoodRule.weak_sd_floor``)."""


class BoundedParticleFilter(Maintenance):
    """Particles over the 11 physical parameters with lower/upper probabilities.

    Parameters
    ----------
    prior : the :class:`~poke_gym.belief.particles.Prior` (support and sampling).
    n_particles : number of particles (>= 16).
    rule : registered update rule name (``"likelihood"`` default, ``"interval"``, ...), see
        :func:`poke_gym.belief.rules.register_rule`.
    rng : the generator every random draw of the filter uses (its state is saved).
    rule_options : keyword options for the rule factory (JSON-serialisable, to be saved).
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
        self._lp_cache = None
        self._history: list[Observation] = []
        self._gens: list[HullGenerators] = []
        if self._rule.needs_evidence:
            self._rule.reset(n)
        self._stats: dict[str, float] = {"stages": 0.0, "moves": 0.0, "acceptance": float("nan"),
                                         "recoveries": 0.0, "cap_hit": 0.0}
        self.degenerate = False
        self._belief: BeliefState | None = None
        self._profile = self._new_profile(int(rng.integers(2**63 - 1)))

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
        return self.belief().bounds()[0]

    @property
    def upper(self) -> NDArray[np.float64]:
        """(n,) upper probabilities."""
        return self.belief().bounds()[1]

    @property
    def ess(self) -> float:
        """Effective sample size of the SMC weights."""
        return effective_sample_size(self._logw)

    @property
    def history(self) -> tuple[Observation, ...]:
        """The observations folded in so far, oldest first."""
        return tuple(self._history)

    @property
    def rule(self) -> UpdateRule:
        """The update rule object (read its state, do not modify it)."""
        return self._rule

    def _generators(self, obs: Observation) -> HullGenerators:
        return hull_generators(obs, resolution=int(self.options["hull_resolution"]))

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
            gen = self._generators(obs)
            ev = compute_evidence(obs, self._z, len(self._history), *self._ev_args(),
                                  generators=gen)
            self._history.append(obs)
            self._gens.append(gen)
            self._per_obs = np.column_stack([self._per_obs, ev.log_lik_max])
            if self._rule.needs_evidence:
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
            self._advance_profile()
        except BaseException:
            self._restore(snapshot)
            raise
        self._belief = None  # the belief changed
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
            self._advance_profile()
        except BaseException:
            self._restore(snapshot)
            raise
        self._belief = None  # the belief changed

    def _rejuvenate(self) -> None:
        """The body of :meth:`rejuvenate` (not transactional on its own)."""
        self._stats["recoveries"] += 1
        self._profile.reset()
        self._z = self.prior.sample(self._n, self.rng)
        self._logw = np.zeros(self._n)
        self._per_obs = self._history_matrix(self._z)
        self._active = np.full((self._n, 0, 6), -1, dtype=np.int16)  # fresh particles
        if self._rule.needs_evidence:
            self._rule.reset(self._n)
            self._refresh_rule(np.ones(self._n, dtype=bool))
        t = len(self._history)
        if t:
            self._temper(np.zeros(t), np.full(t, 1.0 / float(self.options["temperature"])))
        self._check_degeneracy()

    # ------------------------------------------------------------------ summaries
    def belief(self) -> BeliefState:
        """The current belief as a :class:`~poke_gym.belief.state.BeliefState` (built once per
        belief state; its intervals are computed once per level)."""
        pad = float(self.options["pad_factor"])
        if self._belief is None or self._belief.pad_factor != pad:
            rule = copy.deepcopy(self._rule) if self._rule.needs_evidence else self._rule
            self._belief = BeliefState(rule=rule, particles=to_physical(self._z),
                                       log_lik=self._loglik, log_weights=self._logw,
                                       support=self._support, weak=WEAK_PARAMETERS,
                                       pad_factor=pad, edges=self._profile_edges())
        return self._belief

    # ------------------------------------------------------------ marginal intervals
    def _new_profile(self, seed: int) -> ProfileSearch:
        names = set(self.options["profile_parameters"])
        return ProfileSearch(tuple(self.options["profile_levels"]),
                             int(self.options["profile_iterations"]),
                             int(self.options["profile_batch"]),
                             np.array([n in names for n in PARAMETER_NAMES]), seed)

    def _advance_profile(self, iterations: int | None = None) -> None:
        """Move the marginal intervals' edge points on (:class:`ProfileSearch`; its own
        generators, seeded from the filter's at construction)."""
        its = self._profile.iterations if iterations is None else int(iterations)
        if not self._history or its <= 0 or not self._rule.maintain:
            return
        box = self.prior.coordinate_box()
        self._profile.advance(self._profile_score, self._z, self._loglik,
                              1e-3 * (box[:, 1] - box[:, 0]), its)

    def _profile_score(self, zv: NDArray[np.float64], thr: NDArray[np.float64]
                       ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Cumulative log-likelihood of points ``zv`` (k, 11) over the history, with exact
        early rejection below ``thr`` (k,) (:data:`poke_gym.belief.profile.ScoreFn`); points
        outside the prior's support are dropped."""
        k = zv.shape[0]
        out, alive = np.full(k, -np.inf), np.zeros(k, dtype=bool)
        inside = self.prior.contains(zv)
        if np.any(inside):
            t = len(self._history)
            order = np.argsort(-np.std(self._per_obs, axis=0), kind="stable")
            per, ok = self._score(zv[inside], thr[inside], np.ones(t), order)
            rows = np.flatnonzero(inside)
            out[rows] = np.where(ok, per.sum(axis=1), -np.inf)
            alive[rows] = ok
        return out, alive

    def log_lik_at(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k,) cumulative profile log-likelihood over the stored history of parameter points
        ``theta`` (k, 11) (physical, ``PARAMETER_NAMES`` order); -inf outside the prior's
        support. With :attr:`max_log_lik`, ``2 (max_log_lik - log_lik_at(theta))`` is the
        likelihood-ratio statistic of ``theta`` (e.g. at the truth, in studies). ValueError
        for a bad shape or a physically inconsistent point (``from_physical``'s message)."""
        th = np.atleast_2d(np.asarray(theta, dtype=np.float64))
        if th.ndim != 2 or th.shape[1] != N_PARAMS or not np.all(np.isfinite(th)):
            raise ValueError(f"log_lik_at: theta must be finite with shape (k, {N_PARAMS}), "
                             f"got {np.shape(theta)}")
        return self._profile_score(from_physical(th), np.full(th.shape[0], -np.inf))[0]

    @property
    def max_log_lik(self) -> float:
        """The largest cumulative log-likelihood found: the particles' and the edge search's
        climb (the threshold the marginal intervals are cut from)."""
        best = float(np.max(self._loglik)) if self._loglik.size else 0.0
        return max(best, self._profile.best_log_lik)

    def search_profile(self, iterations: int) -> None:
        """Run ``iterations`` more edge-search iterations now (for studies that want the
        marginal intervals' edges found more thoroughly than the per-update budget does).

        Raises
        ------
        ValueError
            If a likelihood is not finite; the belief is then left exactly as it was.
        """
        snapshot = self._snapshot()
        try:
            self._advance_profile(iterations)
        except BaseException:
            self._restore(snapshot)
            raise
        self._belief = None

    def _profile_edges(self) -> dict[float, tuple[NDArray[np.float64], NDArray[np.float64]]]:
        out = {}
        for lv in self._profile.levels:
            edges, res = self._profile.edges(lv), self._profile.resolution(lv)
            if edges is not None and res is not None:
                out[lv] = (edges, res)
        return out

    def what_if(self, observations: Sequence[Observation] = (), *,
                scored: NDArray[np.intp] | None = None,
                placement_weights: bool = True) -> BeliefState:
        """The belief after hypothetical observations, without resampling or moves.

        Each particle's cumulative log-likelihood gains its profile log-likelihood of every
        observation (the evidence :meth:`update` would compute); its intervals come from the
        same code as the filter's own (:meth:`BeliefState.interval_array`). With no
        observation and every particle scored it is the current belief (up to
        ``placement_weights``).

        Parameters
        ----------
        observations : the hypothetical observations, in order.
        scored : (k,) sorted particle indices: only these are scored and the rule's set is
            taken from them (e.g. :func:`~poke_gym.belief.state.scored_subset` with the rule's
            ``scoring_room``); None for every particle (required for a rule that keeps
            per-particle evidence state: it folds the observations into a copy of itself).
        placement_weights : see :meth:`BeliefState.reweighted`.

        Raises
        ------
        ValueError
            For a malformed observation, bad ``scored`` indices, or ``scored`` with a rule
            that needs every particle's evidence.
        """
        obs = [check_observation(o) for o in observations]
        base = self.belief() if scored is None else replace(self.belief(), scored=scored)
        if self._rule.needs_evidence:
            if scored is not None:
                raise ValueError(f"what_if: rule {self.rule_name!r} keeps per-particle evidence "
                                 "state; score every particle (scored=None)")
            rule = copy.deepcopy(self._rule)
            gain = np.zeros(self._n)
            for t, o in enumerate(obs):
                ev = compute_evidence(o, self._z, len(self._history) + t, *self._ev_args(),
                                      generators=self._generators(o))
                rule.observe(ev)
                gain = gain + ev.log_lik_max
            base = replace(base, rule=rule)
        else:
            z = self._z if base.scored is None else self._z[base.scored]
            gain = np.zeros(z.shape[0])
            for o in obs:
                gain = gain + profile_log_lik(o, z, *self._ev_args(),
                                              generators=self._generators(o))[0]
        return base.reweighted(gain, placement_weights=placement_weights)

    def interval_array(self, level: float = 0.95, joint: bool = False) -> NDArray[np.float64]:
        """(11, 2) credal intervals in ``PARAMETER_NAMES`` order (physical units).

        ``joint`` False (default): each parameter's marginal (profile-likelihood) interval at
        ``level``; True: the projection of the joint credal set at ``level``. Computed once
        per belief state, level and kind (the env reads them several times a step); every
        call returns a new array.
        """
        return self.belief().interval_array(level, joint)

    def intervals(self, level: float = 0.95, joint: bool = False
                  ) -> dict[str, tuple[float, float]]:
        """Per-parameter credal intervals ``{name: (lo, hi)}`` in ``PARAMETER_NAMES`` order
        (``joint`` as in :meth:`interval_array`)."""
        return self.belief().intervals(level, joint)

    def width_ratios(self, level: float = 0.95, joint: bool = False) -> dict[str, float]:
        """Interval width over the prior's width, per parameter (1 = nothing learned)."""
        return self.belief().width_ratios(level, joint)

    def total_width(self, level: float = 0.95, joint: bool = False) -> float:
        """Sum of :meth:`width_ratios` over the 11 parameters."""
        return float(sum(self.width_ratios(level, joint).values()))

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
        out.update({f"rule_{k}": v for k, v in self._rule.diagnostics(self.belief()).items()})
        return out

    # --------------------------------------------------------------- persistence
    def _snapshot(self) -> dict[str, Any]:
        return {
            "z": self._z, "logw": self._logw, "per_obs": self._per_obs,
            "active": self._warm_sets(),
            "history": list(self._history), "gens": list(self._gens),
            "rule": {k: np.array(v, copy=True) for k, v in self._rule.state_dict().items()},
            "rng": self.rng.bit_generator.state, "kernel": (self._kernel.scale,
                                                            self._kernel.last_acceptance),
            "stats": dict(self._stats), "degenerate": self.degenerate,
            "profile": self._profile.state_dict(),
        }

    def _restore(self, s: dict[str, Any]) -> None:
        self._belief = None
        self._z, self._logw, self._per_obs = s["z"], s["logw"], s["per_obs"]
        self._active = s["active"]
        self._history, self._gens = s["history"], s["gens"]
        if self._rule.needs_evidence:
            self._rule.reset(self._n)
        self._rule.load_state_dict(s["rule"])
        self.rng.bit_generator.state = s["rng"]
        self._kernel.scale, self._kernel.last_acceptance = s["kernel"]
        self._stats, self.degenerate = s["stats"], s["degenerate"]
        self._profile.load_state_dict(s["profile"])

    def save(self, path: str | PathLike[str]) -> None:
        """Write the whole belief (particles, rule state, history, RNG state) atomically.

        The file is an ``.npz`` written to a temporary file in the same directory and moved
        into place with ``os.replace`` (:func:`poke_gym.belief.persistence.save_filter`). A
        prior with a ``com_inside`` callable cannot be stored; :meth:`load` then needs it
        passed back.
        """
        persistence.save_filter(self, path)

    @classmethod
    def load(cls, path: str | PathLike[str], prior: Prior | None = None) -> BoundedParticleFilter:
        """Read what :meth:`save` wrote; the result continues bit-identically.

        Parameters
        ----------
        path : the file.
        prior : required if the saved prior had a ``com_inside`` callable (it is used instead
            of the stored box prior), otherwise optional and ignored.
        """
        return persistence.load_filter(cls, path, prior)
