"""The source work's update rules: probability intervals and the generalised Bayes rule.

Registered rule names (see :mod:`poke_gym.belief.rules`):

``"interval"``
    Probability intervals ``[l_k, u_k]`` over a fixed particle set drawn from the prior. Per
    observation, particle k's likelihood is known only within ``[L_min, L_max]``: ``L_max``
    from the *nearest* point of its support wrench hull, ``L_min`` from the *farthest* vertex
    (Gaussian densities of the squared Mahalanobis distances), combined by the generalised
    Bayes rule (:func:`poke_gym.belief.credal.posterior_bounds_log`) with the source's
    normal-force coupling: one normal force ``N`` shared by all particles in a bound
    computation, each particle's bound the extreme over ``N``.
``"interval_decoupled"``
    The same, with each particle's ``L_min`` and ``L_max`` extremised over ``N`` on its own.
``"interval_kappa"``
    A bounded likelihood ratio: ``L_max`` the profile likelihood of the filter's evidence and
    ``L_min = kappa * L_max``.

Definition of the normal-force coupling (also in ``docs/filter_rules.md``). Every vertex of
the unit-normal hull ``H_k`` has a unit normal (z) force, so the hull for normal force ``N`` is
``N * H_k``. The normal force is one physical quantity, the same whatever particle is true,
with its own density ``p(N) = Normal(N_hat, s_N^2)``, where ``N_hat`` is the mean of the
particles' implied normal forces (the z force of the implied table wrench) and ``s_N^2`` the
mean of their variances plus the variance of the means across particles (the moment-matched
predictive density of the normal force under the particle set). ``N`` ranges over
``[max(0, N_hat - z_N s_N), N_hat + z_N s_N]`` (``z_N = 4`` by default). At a given ``N``

    L_max,k(N) = phi(o_k; nearest point of N H_k, Sigma_k) p(N)
    L_min,k(N) = phi(o_k; farthest vertex of N H_k, Sigma_k) p(N)

(each density's squared distance counted at most the observation's ``d2_cap``, as in the
likelihood rule: ``min`` is monotone, so the bounds stay bounds)

and the coupled bounds are ``u_b = sup_N GBR_upper_b(N)`` and ``l_b = inf_N GBR_lower_b(N)``.

Computation, sound by construction (it errs toward wider intervals). The N range is split into
``n_cells`` equal cells. Over a cell ``[a, b]`` the set ``{N h : N in [a, b], h in H_k}`` is the
convex hull of ``a V_k`` and ``b V_k`` (``V_k`` the vertices), so one nearest / farthest
computation on those ``2 m`` points gives the smallest nearest-point distance and the largest
farthest-vertex distance over the whole cell (``hull_mahalanobis``). The generalised Bayes
upper bound of b increases with ``L_b`` and decreases with every other ``L_k``, so taking the
cell's largest ``L_max,b`` and smallest ``L_min,k`` bounds it over the whole cell from above
(the lower bound is the mirror image); the rule keeps the extreme over cells, after a few
rounds of branch and bound (:func:`refine_cells`). At a fixed shared ``N`` the factor ``p(N)``
is common to all particles and cancels, so the coupled rule omits it exactly. The result is
never tighter than the exact coupled bound and converges to it as the cells shrink (the source
reduces the same 1-D problem to root finding between adjacent means; the cells replace that by
an outer bound). The decoupled rule bounds each particle's likelihoods (with ``p(N)``, bounded
by its extremes on each cell) over all cells first, hence is never tighter than the coupled
one. Once every lower bound is 0 and every upper bound 1 the state is absorbing and an update
leaves it unchanged (exactly).

These rules never resample or move particles (``maintain = False``): the source's fixed set.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.credal import credal_interval, posterior_bounds_log
from poke_gym.belief.evidence import Evidence
from poke_gym.belief.nearest import hull_mahalanobis
from poke_gym.belief.rules.base import EvidenceRule

if TYPE_CHECKING:
    from poke_gym.belief.state import BeliefState

__all__ = [
    "CoupledIntervalRule",
    "DecoupledIntervalRule",
    "KappaIntervalRule",
    "normal_force_density",
    "refine_cells",
]

Array = NDArray[np.float64]


def normal_force_density(
    wrench: Array, cov: Array, n_sigma: float = 4.0
) -> tuple[float, float, float, float]:
    """The shared normal force's density and range for one observation.

    Parameters
    ----------
    wrench : (n, 6) implied table wrenches (force N, torque N m about each particle's COM,
        world frame); the normal force is component 2.
    cov : (n, 6, 6) their covariances.
    n_sigma : half-width of the N range in standard deviations (> 0).

    Returns
    -------
    n_hat, s_n, n_lo, n_hi : mean (N), standard deviation (N) and range ``[n_lo, n_hi]`` (N)
        of the normal force, ``0 <= n_lo < n_hi``.
    """
    if not (np.isfinite(n_sigma) and n_sigma > 0):
        raise ValueError(f"n_sigma: must be finite and > 0, got {n_sigma}")
    nz = np.asarray(wrench, dtype=np.float64)[:, 2]
    var = np.asarray(cov, dtype=np.float64)[:, 2, 2]
    n_hat = float(nz.mean())
    s_n = float(np.sqrt(max(float(var.mean() + nz.var()), 1e-24)))
    n_lo = max(0.0, n_hat - n_sigma * s_n)
    n_hi = max(n_hat + n_sigma * s_n, n_lo + s_n)
    return n_hat, s_n, n_lo, n_hi


def _log_density_range(a: float, b: float, n_hat: float, s_n: float) -> tuple[float, float]:
    """Largest and smallest log of the normal density N(n_hat, s_n^2) over [a, b]."""
    def logp(x: float) -> float:
        return -0.5 * ((x - n_hat) / s_n) ** 2 - np.log(s_n * np.sqrt(2.0 * np.pi))
    peak = logp(min(max(n_hat, a), b))
    return peak, min(logp(a), logp(b))


def _cell_log_likelihoods(evidence: Evidence, a: float, b: float, n_hat: float, s_n: float,
                          density: bool) -> tuple[Array, Array]:
    """Bounds of log L_min and log L_max of every particle over the cell N in [a, b]."""
    v = evidence.vertices
    pts = np.concatenate([a * v, b * v], axis=1)          # (n, 2m, 6): conv = the cell's set
    try:
        d2_near, d2_far = hull_mahalanobis(pts, evidence.wrench, evidence.cov)
    except RuntimeError:
        # the nearest-point solver gave up on some case: take the nearest distance as 0 (the
        # largest possible L_max, i.e. a wider bound) and the farthest by vertex enumeration
        diff = pts - evidence.wrench[:, None, :]
        sol = np.linalg.solve(evidence.cov, np.swapaxes(diff, 1, 2))    # (n, 6, 2m)
        d2_far = np.einsum("nmi,nim->nm", diff, sol).max(axis=1)
        d2_near = np.zeros_like(d2_far)
    hi_p, lo_p = _log_density_range(a, b, n_hat, s_n) if density else (0.0, 0.0)
    cap = evidence.d2_cap  # (Observation.d2_cap: min is monotone, so the bounds stay bounds)
    lmax = evidence.log_norm - 0.5 * np.minimum(np.asarray(d2_near, dtype=np.float64), cap) + hi_p
    lmin = evidence.log_norm - 0.5 * np.minimum(np.asarray(d2_far, dtype=np.float64), cap) + lo_p
    if not (np.all(np.isfinite(lmax)) and np.all(np.isfinite(lmin))):
        raise ValueError("interval rule: non-finite likelihood bound (check the evidence)")
    return np.minimum(lmin, lmax), lmax


def _check_vertices(evidence: Evidence) -> None:
    v = np.asarray(evidence.vertices)
    if v.ndim != 3 or v.shape[2] != 6 or v.shape[0] != evidence.n:
        raise ValueError(f"evidence.vertices: expected shape (n, m, 6), got {v.shape}")


CellFn = Callable[[float, float], tuple[Array, Array]]


def refine_cells(cell_fn: CellFn, n_lo: float, n_hi: float, n_cells: int, rounds: int,
                 max_split: int) -> tuple[Array, Array, Array]:
    """Branch and bound over the normal force: bisect the cells with the largest slack.

    ``cell_fn(a, b)`` returns ``(low, high)``, each (n,): a lower bound of a per-particle
    quantity to minimise and an upper bound of one to maximise, over ``N in [a, b]``;
    ``cell_fn(x, x)`` is then the exact value at ``N = x``. The cells always partition
    ``[n_lo, n_hi]``, so the extremes over cells stay sound after any split. The value at every
    cell edge is also computed (an inner estimate of each extreme); each round bisects the (at
    most ``max_split``) cells whose bound exceeds the best inner estimate by the most, for any
    particle, and stops early when no cell has slack.

    Returns
    -------
    edges : (c + 1,) final cell edges, N.
    low, high : (c, n) per-cell values.
    """
    edges = [float(e) for e in np.linspace(n_lo, n_hi, int(n_cells) + 1)]
    cells = [cell_fn(edges[c], edges[c + 1]) for c in range(int(n_cells))]
    points = [cell_fn(e, e) for e in edges] if int(rounds) > 0 else []
    for _ in range(int(rounds)):
        low = np.stack([v[0] for v in cells])
        high = np.stack([v[1] for v in cells])
        best_low = np.stack([v[0] for v in points]).min(axis=0)
        best_high = np.stack([v[1] for v in points]).max(axis=0)
        slack = np.maximum((high - best_high).max(axis=1), (best_low - low).max(axis=1))
        order = np.argsort(-slack, kind="stable")[: int(max_split)]
        chosen = sorted((int(c) for c in order if slack[c] > 1e-12), reverse=True)
        if not chosen:
            break
        for c in chosen:  # from the right, so the indices to the left stay valid
            a, b = edges[c], edges[c + 1]
            mid = 0.5 * (a + b)
            edges.insert(c + 1, mid)
            points.insert(c + 1, cell_fn(mid, mid))
            cells[c:c + 1] = [cell_fn(a, mid), cell_fn(mid, b)]
    return (np.array(edges), np.stack([v[0] for v in cells]), np.stack([v[1] for v in cells]))


class _IntervalBase(EvidenceRule):
    """Shared state and intervals of the probability-interval rules."""

    maintain = False

    def __init__(self) -> None:
        self._lower = np.zeros(0)
        self._upper = np.zeros(0)
        self._count = 0

    def reset(self, n: int) -> None:
        if int(n) < 1:
            raise ValueError(f"reset: n must be >= 1, got {n}")
        self._lower = np.full(int(n), 1.0 / int(n))
        self._upper = self._lower.copy()
        self._count = 0

    def _check(self, evidence: Evidence) -> None:
        if evidence.n != self._lower.size:
            raise ValueError(f"{self.name}: evidence for {evidence.n} particles, "
                             f"rule holds {self._lower.size} (call reset first)")

    def _vacuous(self) -> bool:
        """All lower bounds 0 and all upper bounds 1 (n >= 2): absorbing for these rules.

        With ``l = 0, u = 1`` the generalised Bayes rule may put all mass on any particle with
        a positive likelihood (upper 1) or none on it (lower 0), whatever the likelihoods.
        """
        return (self._lower.size >= 2 and bool(np.all(self._lower == 0.0))
                and bool(np.all(self._upper == 1.0)))

    def _set(self, lower: Array, upper: Array) -> None:
        self._lower = np.clip(np.minimum(lower, upper), 0.0, 1.0)
        self._upper = np.clip(upper, 0.0, 1.0)
        self._count += 1

    def bounds(self, belief: BeliefState) -> tuple[Array, Array]:
        return self._lower.copy(), self._upper.copy()

    def extent(self, belief: BeliefState, level: float, joint: bool = False) -> Array:
        """(p, 2) per column the shortest interval of lower probability >= ``level``
        (:func:`~poke_gym.belief.credal.credal_interval`; defined per column, so ``joint``
        changes nothing)."""
        vals = belief.candidates
        if vals.shape[0] != self._lower.size:
            raise ValueError(f"values: expected ({self._lower.size}, p), got {vals.shape}")
        return np.array([credal_interval(vals[:, j], self._lower, self._upper, level)
                         for j in range(vals.shape[1])], dtype=np.float64).reshape(-1, 2)

    def state_dict(self) -> dict[str, NDArray[Any]]:
        return {"lower": self._lower.copy(), "upper": self._upper.copy(),
                "count": np.array(self._count)}

    def load_state_dict(self, state: dict[str, NDArray[Any]]) -> None:
        missing = {"lower", "upper", "count"} - set(state)
        if missing:
            raise ValueError(f"{self.name}: state lacks {sorted(missing)}")
        lo = np.array(state["lower"], dtype=np.float64)
        up = np.array(state["upper"], dtype=np.float64)
        if lo.shape != up.shape or lo.ndim != 1:
            raise ValueError(f"{self.name}: lower/upper shapes {lo.shape}, {up.shape}")
        self._lower, self._upper, self._count = lo, up, int(state["count"])

    def diagnostics(self, belief: BeliefState) -> dict[str, float]:
        if self._lower.size == 0:
            return {}
        return {"sum_lower": float(self._lower.sum()), "sum_upper": float(self._upper.sum()),
                "max_upper": float(self._upper.max()),
                "vacuous_fraction": float(np.mean(self._upper >= 1.0 - 1e-12)),
                "observations": float(self._count)}


class CoupledIntervalRule(_IntervalBase):
    """Rule ``"interval"``: probability intervals with the shared normal force.

    Parameters
    ----------
    n_cells : initial cells of the normal-force range.
    refine : bisection rounds of :func:`refine_cells` (more = tighter, never less sound).
    max_split : cells bisected per round.
    n_sigma : half-width of the normal-force range in standard deviations of ``p(N)``.
    """

    name = "interval"

    def __init__(self, n_cells: int = 8, refine: int = 4, max_split: int = 4,
                 n_sigma: float = 4.0) -> None:
        super().__init__()
        for label, val in (("n_cells", n_cells), ("max_split", max_split)):
            if int(val) < 1:
                raise ValueError(f"{label}: must be >= 1, got {val}")
        if int(refine) < 0:
            raise ValueError(f"refine: must be >= 0, got {refine}")
        if not (np.isfinite(n_sigma) and n_sigma > 0):
            raise ValueError(f"n_sigma: must be finite and > 0, got {n_sigma}")
        self.n_cells, self.refine, self.max_split = int(n_cells), int(refine), int(max_split)
        self.n_sigma = float(n_sigma)

    def _density(self, evidence: Evidence) -> tuple[float, float, float, float] | None:
        """Check the evidence; None (state kept) when vacuous, else the normal-force density."""
        self._check(evidence)
        _check_vertices(evidence)
        if self._vacuous():
            self._set(self._lower, self._upper)
            return None
        return normal_force_density(evidence.wrench, evidence.cov, self.n_sigma)

    def _cells(self, cell_fn: CellFn, n_lo: float, n_hi: float) -> tuple[Array, Array]:
        _, low, high = refine_cells(cell_fn, n_lo, n_hi, self.n_cells, self.refine,
                                    self.max_split)
        return low, high

    def observe(self, evidence: Evidence) -> None:
        density = self._density(evidence)
        if density is None:
            return
        n_hat, s_n, n_lo, n_hi = density

        def posterior(a: float, b: float) -> tuple[Array, Array]:
            lmin, lmax = _cell_log_likelihoods(evidence, a, b, n_hat, s_n, density=False)
            return posterior_bounds_log(self._lower, self._upper, lmin, lmax)

        low, high = self._cells(posterior, n_lo, n_hi)
        self._set(low.min(axis=0), high.max(axis=0))


class DecoupledIntervalRule(CoupledIntervalRule):
    """Rule ``"interval_decoupled"``: each particle's likelihood bounds extremised over N alone.

    ``L_max,k = sup_N L_max,k(N)`` and ``L_min,k = inf_N L_min,k(N)`` (with the density
    ``p(N)``), then one generalised Bayes step. Parameters are those of
    :class:`CoupledIntervalRule`.
    """

    name = "interval_decoupled"

    def observe(self, evidence: Evidence) -> None:
        density = self._density(evidence)
        if density is None:
            return
        n_hat, s_n, n_lo, n_hi = density

        def loglik(a: float, b: float) -> tuple[Array, Array]:
            return _cell_log_likelihoods(evidence, a, b, n_hat, s_n, density=True)

        low, high = self._cells(loglik, n_lo, n_hi)
        self._set(*posterior_bounds_log(self._lower, self._upper, low.min(axis=0),
                                        high.max(axis=0)))


class KappaIntervalRule(_IntervalBase):
    """Rule ``"interval_kappa"``: ``L_max`` the profile likelihood, ``L_min = kappa L_max``.

    Parameters
    ----------
    kappa : likelihood ratio bound in (0, 1].
    """

    name = "interval_kappa"

    def __init__(self, kappa: float = 0.1) -> None:
        super().__init__()
        if not (np.isfinite(kappa) and 0.0 < kappa <= 1.0):
            raise ValueError(f"kappa: must be in (0, 1], got {kappa}")
        self.kappa = float(kappa)

    def observe(self, evidence: Evidence) -> None:
        self._check(evidence)
        lmax = np.asarray(evidence.log_lik_max, dtype=np.float64)
        if not np.all(np.isfinite(lmax)):
            raise ValueError("interval_kappa: non-finite profile log-likelihood in evidence")
        self._set(*posterior_bounds_log(self._lower, self._upper, lmax + np.log(self.kappa),
                                        lmax))
