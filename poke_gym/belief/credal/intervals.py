"""Probability intervals: validation, reachability, expectations and credal intervals.

The credal set ``P(l, u) = { p : l <= p <= u, sum(p) = 1 }`` over ``n`` particles (see
:mod:`poke_gym.belief.credal`); everything here is exact for it and costs O(n log n).

Tolerance: sums and elementwise comparisons of probabilities are checked to
:data:`PROB_TOL` (absolute). Violations within it are repaired by *enlarging* the credal
set (lowering a lower bound, raising an upper bound), never by shrinking it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

PROB_TOL: float = 1e-9
"""Absolute tolerance on probabilities and their sums (see :func:`validate_intervals`)."""

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------


def _as_float_array(name: str, x: ArrayLike) -> FloatArray:
    try:
        a = np.array(x, dtype=np.float64)  # a copy: never alias (or mutate) caller memory
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not convertible to a float array ({exc})") from exc
    return a


def _first(mask: NDArray[np.bool_]) -> int:
    return int(np.flatnonzero(mask)[0])


def validate_intervals(lower: ArrayLike, upper: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Check probability intervals and return clean float copies.

    Parameters
    ----------
    lower : (n,) array
        Lower probabilities of the n particles, dimensionless, in [0, 1].
    upper : (n,) array
        Upper probabilities of the n particles, dimensionless, ``>= lower``. Values above 1
        are allowed (they are simply not reachable).

    Returns
    -------
    lower, upper : (n,) float64 arrays
        New arrays (the inputs are never modified). Violations within :data:`PROB_TOL` are
        repaired outward: negative bounds within tolerance are set to 0, a lower bound above
        its upper bound by at most the tolerance is lowered to it, a sum of lower bounds in
        (1, 1 + tol] is scaled down to 1, and a sum of upper bounds in [1 - tol, 1) is scaled
        up to 1. Each repair enlarges the credal set.

    Raises
    ------
    ValueError
        On a shape mismatch, non-1-D or empty input, NaN or inf, a negative bound, a lower
        bound above its upper bound, a sum of lower bounds above 1 or a sum of upper bounds
        below 1 (each beyond the tolerance). The message names the problem and, for
        elementwise problems, the first offending index.
    """
    lo = _as_float_array("lower", lower)
    up = _as_float_array("upper", upper)
    if lo.ndim != 1 or up.ndim != 1:
        raise ValueError(
            f"intervals: lower and upper must be 1-D, got shapes {lo.shape} and {up.shape}"
        )
    if lo.shape != up.shape:
        raise ValueError(f"intervals: shape mismatch, lower {lo.shape} vs upper {up.shape}")
    if lo.size == 0:
        raise ValueError("intervals: empty (no particles)")
    for name, a in (("lower", lo), ("upper", up)):
        bad = ~np.isfinite(a)
        if bad.any():
            i = _first(bad)
            raise ValueError(f"intervals: {name} is not finite (NaN or inf) at index {i}")
        neg = a < -PROB_TOL
        if neg.any():
            i = _first(neg)
            raise ValueError(f"intervals: {name} is negative at index {i} ({a[i]!r})")
    crossed = lo > up + PROB_TOL
    if crossed.any():
        i = _first(crossed)
        raise ValueError(
            f"intervals: lower > upper at index {i} ({lo[i]!r} > {up[i]!r})"
        )
    lo = np.clip(lo, 0.0, None)
    up = np.clip(up, 0.0, None)
    lo = np.minimum(lo, up)
    s_lo = float(lo.sum())
    if s_lo > 1.0 + PROB_TOL:
        raise ValueError(f"intervals: sum of lower probabilities {s_lo!r} exceeds 1")
    s_up = float(up.sum())
    if s_up < 1.0 - PROB_TOL:
        raise ValueError(f"intervals: sum of upper probabilities {s_up!r} is below 1")
    if s_lo > 1.0:
        lo = lo / s_lo
    if s_up < 1.0:
        up = up / s_up
    return lo, up


def _validate_values(values: ArrayLike, n: int, allow_2d: bool) -> FloatArray:
    v = _as_float_array("values", values)
    ok_ndim = v.ndim in ((1, 2) if allow_2d else (1,))
    if not ok_ndim or v.shape[0] != n:
        want = f"({n},) or ({n}, d)" if allow_2d else f"({n},)"
        raise ValueError(f"values: expected shape {want}, got {v.shape}")
    bad = ~np.isfinite(v)
    if bad.any():
        i = int(np.argwhere(bad)[0][0])
        raise ValueError(f"values: not finite (NaN or inf) at index {i}")
    return v


def _sum_others(x: FloatArray) -> FloatArray:
    """``out[i] = sum_{j != i} x[j]`` from prefix and suffix sums (no cancellation)."""
    pre = np.concatenate(([0.0], np.cumsum(x)[:-1]))
    suf = np.concatenate((np.cumsum(x[::-1])[::-1][1:], [0.0]))
    return pre + suf


# ---------------------------------------------------------------------------------------------
# reachability, lower probability, expectations
# ---------------------------------------------------------------------------------------------


def make_reachable(lower: ArrayLike, upper: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Tighten probability intervals to reachable (coherent) ones.

    ``upper_i <- min(upper_i, 1 - sum_{j != i} lower_j)`` and
    ``lower_i <- max(lower_i, 1 - sum_{j != i} upper_j)``, both from the original
    intervals (de Campos, Huete and Moral 1994, prop. 4). The credal set is unchanged; every
    new bound is attained by some member of it.

    Parameters
    ----------
    lower, upper : (n,) arrays
        Probability intervals, see :func:`validate_intervals`.

    Returns
    -------
    lower, upper : (n,) float64 arrays
        The reachable intervals (new arrays), ``0 <= lower <= upper <= 1``.
    """
    lo, up = validate_intervals(lower, upper)
    up_r = np.minimum(up, 1.0 - _sum_others(lo))
    lo_r = np.maximum(lo, 1.0 - _sum_others(up))
    up_r = np.clip(up_r, 0.0, 1.0)
    lo_r = np.clip(np.minimum(lo_r, up_r), 0.0, 1.0)
    return lo_r, up_r


def lower_probability(inside: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> float:
    """Lower probability ``max(sum_A lower, 1 - sum_{not A} upper)`` of an event A.

    Exact for reachable intervals; for non-reachable ones it is a lower bound of the exact
    value (conservative). Apply :func:`make_reachable` first for the exact value.

    Parameters
    ----------
    inside : (n,) bool array
        Membership of each particle in the event A.
    lower, upper : (n,) arrays
        Probability intervals, see :func:`validate_intervals`.

    Returns
    -------
    float
        The lower probability, in [0, 1].
    """
    lo, up = validate_intervals(lower, upper)
    m = np.asarray(inside)
    if m.shape != lo.shape or m.dtype != np.bool_:
        raise ValueError(f"inside: expected a bool array of shape {lo.shape}, got {m.dtype} "
                         f"{m.shape}")
    return float(min(1.0, max(lo[m].sum(), 1.0 - up[~m].sum(), 0.0)))


def _greedy_expectation(v: FloatArray, lo: FloatArray, cap: FloatArray, slack: float,
                        descending: bool) -> FloatArray:
    """Expectation of each column of ``v`` (n, d) with the slack poured greedily."""
    order = np.argsort(-v if descending else v, axis=0, kind="stable")
    vs = np.take_along_axis(v, order, axis=0)
    cs = cap[order]
    before = np.cumsum(cs, axis=0) - cs
    alloc = np.clip(slack - before, 0.0, cs)
    return lo @ v + np.sum(alloc * vs, axis=0)


def expectation_bounds(
    values: ArrayLike, lower: ArrayLike, upper: ArrayLike
) -> tuple[float | FloatArray, float | FloatArray]:
    """Lower and upper expectation of ``values`` over the credal set of probability intervals.

    Greedy mass assignment (de Campos, Huete and Moral 1994): every particle gets its lower
    probability, then the remaining mass ``1 - sum(lower)`` is poured onto the particles with
    the smallest (for the lower expectation) or largest (for the upper) values, each up to its
    upper probability. Exact (the optimum of the linear program), O(n log n) per column.

    Parameters
    ----------
    values : (n,) or (n, d) array
        A function of the particles (any unit), one column per function.
    lower, upper : (n,) arrays
        Probability intervals, see :func:`validate_intervals`.

    Returns
    -------
    lo, hi : float, or (d,) float64 arrays for 2-D values
        Lower and upper expectations, in the unit of ``values``.
    """
    lo, up = validate_intervals(lower, upper)
    v = _validate_values(values, lo.size, allow_2d=True)
    v2 = v.reshape(lo.size, -1)
    cap = up - lo
    slack = max(0.0, 1.0 - float(lo.sum()))
    e_lo = _greedy_expectation(v2, lo, cap, slack, descending=False)
    e_hi = _greedy_expectation(v2, lo, cap, slack, descending=True)
    e_lo = np.minimum(e_lo, e_hi)
    if v.ndim == 1:
        return float(e_lo[0]), float(e_hi[0])
    return e_lo, e_hi


def possibility_expectation_bounds(
    values: ArrayLike, contour: ArrayLike
) -> tuple[float | FloatArray, float | FloatArray]:
    """Lower and upper expectation (Choquet integrals) under a possibility distribution.

    The possibility measure is ``Pi(A) = max_{k in A} contour_k`` (normalised so that
    ``max contour = 1``), its necessity ``N(A) = 1 - Pi(not A)``; the credal set is every p with
    ``p(A) <= Pi(A)`` for all events A. The upper expectation is the Choquet integral with
    respect to Pi: with values sorted decreasingly, ``sum_i v_(i) (Pi(top i) - Pi(top i-1))``;
    the lower expectation is ``-upper(-values)`` (Choquet integral with respect to N).

    Parameters
    ----------
    values : (n,) or (n, d) array
        A function of the particles (any unit), one column per function.
    contour : (n,) array
        Possibility of each particle (e.g. the relative profile likelihood
        ``exp(l_k - max_j l_j)``), in [0, 1] with maximum exactly 1 (within
        :data:`PROB_TOL`; it is then renormalised by its maximum).

    Returns
    -------
    lo, hi : float, or (d,) float64 arrays for 2-D values
        Lower and upper expectations, in the unit of ``values``.
    """
    pi = _as_float_array("contour", contour)
    if pi.ndim != 1 or pi.size == 0:
        raise ValueError(f"contour: expected a non-empty 1-D array, got shape {pi.shape}")
    bad = ~np.isfinite(pi) | (pi < 0.0) | (pi > 1.0 + PROB_TOL)
    if bad.any():
        i = _first(bad)
        raise ValueError(f"contour: must be finite and in [0, 1], index {i} is {pi[i]!r}")
    top = float(pi.max())
    if abs(top - 1.0) > PROB_TOL:
        raise ValueError(f"contour: maximum must be 1 (normalised), got {top!r}")
    pi = pi / top
    v = _validate_values(values, pi.size, allow_2d=True)
    v2 = v.reshape(pi.size, -1)

    def upper_choquet(w: FloatArray) -> FloatArray:
        order = np.argsort(-w, axis=0, kind="stable")
        ws = np.take_along_axis(w, order, axis=0)
        cum = np.maximum.accumulate(pi[order], axis=0)
        mass = np.diff(cum, axis=0, prepend=0.0)
        return np.sum(mass * ws, axis=0)

    e_hi = upper_choquet(v2)
    e_lo = np.minimum(-upper_choquet(-v2), e_hi)
    if v.ndim == 1:
        return float(e_lo[0]), float(e_hi[0])
    return e_lo, e_hi


# ---------------------------------------------------------------------------------------------
# credal interval
# ---------------------------------------------------------------------------------------------


def credal_interval(
    values: ArrayLike, lower: ArrayLike, upper: ArrayLike, level: float = 0.95
) -> tuple[float, float]:
    """Shortest interval of values whose lower probability is at least ``level``.

    Among all ``[a, b]`` with ``a <= b`` both taken from ``values``, the event
    ``A = {k : a <= values_k <= b}`` has lower probability
    ``max(sum_A lower, 1 - sum_{not A} upper)`` (exact for reachable intervals, conservative,
    i.e. a wider interval, otherwise). The returned interval is the shortest one with lower
    probability ``>= level`` (no tolerance in the favourable direction); among several
    shortest, the one with the smallest ``a``. The whole range always qualifies, so an answer
    always exists. O(n log n): sort, prefix sums, and a binary search per left end.

    Parameters
    ----------
    values : (n,) array
        A scalar function of the particles (e.g. mass in kg).
    lower, upper : (n,) arrays
        Probability intervals, see :func:`validate_intervals`.
    level : float
        Required lower probability, in (0, 1].

    Returns
    -------
    a, b : float
        Interval end points, in the unit of ``values``.
    """
    lo, up = validate_intervals(lower, upper)
    v = _validate_values(values, lo.size, allow_2d=False)
    if not (isinstance(level, (int, float, np.floating)) and 0.0 < float(level) <= 1.0):
        raise ValueError(f"level: must be a number in (0, 1], got {level!r}")
    level = float(level)
    uniq, group = np.unique(v, return_inverse=True)
    m = uniq.size
    lo_g = np.bincount(group, weights=lo, minlength=m)
    up_g = np.bincount(group, weights=up, minlength=m)
    lo_pre = np.concatenate(([0.0], np.cumsum(lo_g)))  # lo_pre[i] = sum over groups < i
    up_pre = np.concatenate(([0.0], np.cumsum(up_g)))
    up_suf = np.concatenate((np.cumsum(up_g[::-1])[::-1], [0.0]))  # up_suf[i]: groups >= i
    left = np.arange(m)
    # Condition 1: sum of lower inside [i, j] >= level  <=>  lo_pre[j + 1] >= level + lo_pre[i].
    j1 = np.searchsorted(lo_pre, level + lo_pre[left], side="left") - 1
    # Condition 2: 1 - upper outside >= level  <=>  up_suf[j + 1] <= 1 - level - up_pre[i].
    # up_suf is non-increasing: search its negation.
    j2 = np.searchsorted(-up_suf, -(1.0 - level - up_pre[left]), side="left") - 1
    j = np.minimum(j1, j2)
    j = np.maximum(j, left)  # an interval [i, j] needs j >= i; either condition then holds
    ok = j < m
    if not ok.any():  # the whole range always qualifies: only reachable through rounding
        return float(uniq[0]), float(uniq[-1])
    width = np.where(ok, uniq[np.minimum(j, m - 1)] - uniq, np.inf)
    i_best = int(np.argmin(width))  # first minimum: the smallest a
    return float(uniq[i_best]), float(uniq[j[i_best]])
