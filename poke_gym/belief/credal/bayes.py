"""The generalised Bayes rule for probability intervals and interval likelihoods.

For probability intervals ``[l, u]`` over the particles and likelihoods known only within
``[L_min, L_max]`` per particle, :func:`posterior_bounds_log` gives each particle's smallest and
largest posterior probability over the whole credal set (regular extension), in log space and
in O(n log n) for all particles together (see :mod:`poke_gym.belief.credal`, docs/credal.md).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit

from poke_gym.belief.credal.intervals import (
    FloatArray,
    _as_float_array,
    _first,
    _sum_others,
    validate_intervals,
)

LOGLIK_TOL: float = 1e-9
"""Absolute tolerance on ``loglik_min <= loglik_max`` (a relative 1e-9 on likelihoods)."""


# ---------------------------------------------------------------------------------------------
# generalised Bayes rule
# ---------------------------------------------------------------------------------------------


def _log_block_sums(logw: FloatArray) -> list[FloatArray]:
    """Power-of-two block log-sums: ``levels[k][i] = log sum_{t=i}^{i+2^k-1} exp(logw[t])``."""
    levels = [logw]
    size = 1
    while 2 * size <= logw.size:
        prev = levels[-1]
        levels.append(np.logaddexp(prev[:-size], prev[size:]))
        size *= 2
    return levels


def _log_range_sum(levels: list[FloatArray], start: NDArray[np.intp],
                   stop: NDArray[np.intp]) -> FloatArray:
    """``log sum_{t in [start, stop)} exp(logw[t])`` per query, from positive terms only.

    Every range is split into at most one block per power of two, so the result is a sum of
    O(log n) non-negative terms (relative error ~ log2(n) eps, no cancellation).
    """
    acc = np.full(start.shape, -np.inf)
    cur = start.copy()
    for k in range(len(levels) - 1, -1, -1):
        size = 1 << k
        take = cur + size <= stop
        if take.any():
            acc[take] = np.logaddexp(acc[take], levels[k][cur[take]])
            cur[take] += size
    return acc


def _log_rest(lower: FloatArray, cap: FloatArray, logkey: FloatArray, mass: FloatArray,
              cheapest_first: bool) -> FloatArray:
    """``log( sum_{k != b} lower_k key_k + pour_b )`` for every particle b at once.

    ``pour_b`` is the cost of pouring ``mass[b]`` units onto the particles k != b, each up to
    ``cap[k]``, in increasing (``cheapest_first``) or decreasing order of ``key`` (cost
    ``key_k`` per unit). One sort for all b. Excluding b from the sorted sequence: if the mass
    fits into the particles ranked before b the pour is the unexcluded one; otherwise pouring
    it onto the sequence without b fills everything before b and continues after b, which is
    the unexcluded pour of ``mass + cap[b]`` with b's own share removed (taken here as range
    sums that skip b, so no subtraction of large terms occurs).
    """
    n = lower.size
    order = np.argsort(logkey if cheapest_first else -logkey, kind="stable")
    pos = np.empty(n, dtype=np.intp)
    pos[order] = np.arange(n)
    key_s = logkey[order]
    cap_s = cap[order]
    with np.errstate(divide="ignore"):
        log_base_terms = np.log(lower[order]) + key_s
        log_pour_terms = np.log(cap_s) + key_s
    base_lv = _log_block_sums(log_base_terms)
    pour_lv = _log_block_sums(log_pour_terms)
    cum = np.cumsum(cap_s)  # cum[i] = capacity of ranks <= i
    before = np.concatenate(([0.0], cum))  # before[i] = capacity of ranks < i
    zero = np.zeros(n, dtype=np.intp)
    full = np.full(n, n, dtype=np.intp)
    q = pos
    log_base = np.logaddexp(_log_range_sum(base_lv, zero, q), _log_range_sum(base_lv, q + 1, full))

    fits = mass <= before[q]
    # Mass fits before b: unexcluded pour.
    j_a = np.searchsorted(cum, mass, side="left")
    # Mass passes b: pour mass + cap_b on the full sequence, rank of the partly filled one > q.
    j_b = np.maximum(np.searchsorted(cum, mass + cap_s[q], side="left"), q + 1)
    j = np.where(fits, j_a, j_b)
    part = np.where(fits, mass - before[np.minimum(j, n)],
                    mass + cap_s[q] - before[np.minimum(j, n)])
    in_range = j < n
    jc = np.minimum(j, n - 1)
    part = np.where(in_range, np.clip(part, 0.0, cap_s[jc]), 0.0)
    full_a = _log_range_sum(pour_lv, zero, np.minimum(j, q))
    full_b = np.where(fits, -np.inf, _log_range_sum(pour_lv, np.minimum(q + 1, j), j))
    with np.errstate(divide="ignore"):
        log_part = np.where(part > 0.0, np.log(np.where(part > 0.0, part, 1.0)) + key_s[jc],
                            -np.inf)
    log_pour = np.logaddexp(np.logaddexp(full_a, full_b), log_part)
    return np.logaddexp(log_base, log_pour)  # queries are indexed by particle: original order


def _validate_loglik(name_min: str, name_max: str, lmin: ArrayLike, lmax: ArrayLike,
                     n: int) -> tuple[FloatArray, FloatArray]:
    a = _as_float_array(name_min, lmin)
    b = _as_float_array(name_max, lmax)
    for name, x in ((name_min, a), (name_max, b)):
        if x.shape != (n,):
            raise ValueError(f"{name}: expected shape ({n},) to match the intervals, "
                             f"got {x.shape}")
        bad = np.isnan(x) | (x == np.inf)
        if bad.any():
            i = _first(bad)
            raise ValueError(f"{name}: NaN or +inf at index {i}")
    crossed = a > b + LOGLIK_TOL
    if crossed.any():
        i = _first(crossed)
        raise ValueError(f"{name_min} > {name_max} at index {i} ({a[i]!r} > {b[i]!r})")
    return np.minimum(a, b), b


def _ratio(log_num: FloatArray, log_rest: FloatArray, zero_over_zero: float) -> FloatArray:
    """``num / (num + rest)`` from logs; ``zero_over_zero`` where both are 0."""
    both_finite = np.isfinite(log_num) & np.isfinite(log_rest)
    diff = np.where(both_finite, log_num - np.where(both_finite, log_rest, 0.0), 0.0)
    out = expit(diff)
    out = np.where(np.isneginf(log_num) & np.isfinite(log_rest), 0.0, out)
    out = np.where(np.isfinite(log_num) & np.isneginf(log_rest), 1.0, out)
    out = np.where(np.isneginf(log_num) & np.isneginf(log_rest), zero_over_zero, out)
    return out


def posterior_bounds_log(
    lower: ArrayLike, upper: ArrayLike, loglik_min: ArrayLike, loglik_max: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Generalised Bayes rule for probability intervals and interval likelihoods, in log space.

    For each particle b, the smallest and largest posterior probability
    ``p_b L_b / sum_k p_k L_k`` over every p in the credal set and every likelihood vector
    with ``exp(loglik_min) <= L <= exp(loglik_max)``; pairs (p, L) with a zero denominator are
    left out (regular extension). For fixed p the ratio increases with L_b and decreases with
    every other L_k, so the upper bound takes ``L_b = L_max_b`` and ``L_k = L_min_k``; for
    fixed L it increases with p_b and decreases with ``sum_{k != b} p_k L_k``, and
    ``R(s) / s`` with ``R(s)`` the smallest such sum given ``p_b = s`` decreases with s, so the
    optimum of the linear-fractional program is ``p_b = min(u_b, 1 - sum_{k != b} l_k)`` (the
    reachable upper probability) with the remaining mass poured onto the others with the lowest
    L_min first. The lower bound is the mirror image (``L_b = L_min_b``, others at L_max,
    ``p_b`` at its reachable lower probability, the mass poured onto the highest L_max first).
    One sort and O(log n) range sums per particle: O(n log n) for all particles together.

    Only differences of log-likelihoods matter, so values like -1e5 are fine; every sum is
    taken in log space (no underflow to 0/0).

    Parameters
    ----------
    lower, upper : (n,) arrays
        Prior probability intervals, see :func:`validate_intervals`.
    loglik_min, loglik_max : (n,) arrays
        Natural logarithms of the lower and upper likelihood of the observation under each
        particle (any common additive constant). ``-inf`` (likelihood 0) is allowed; NaN and
        ``+inf`` are not; ``loglik_min <= loglik_max`` within :data:`LOGLIK_TOL`.

    Returns
    -------
    post_lower, post_upper : (n,) float64 arrays
        Posterior lower and upper probabilities, ``0 <= post_lower <= post_upper <= 1``.

    Raises
    ------
    ValueError
        On invalid intervals or log-likelihoods, or if the observation has likelihood 0 under
        every member of the credal set (the posterior is then undefined).
    """
    lo, up = validate_intervals(lower, upper)
    n = lo.size
    lmin, lmax = _validate_loglik("loglik_min", "loglik_max", loglik_min, loglik_max, n)
    # With slack = 1 - sum(lower) and cap = upper - lower (no cancellation-prone differences):
    # reachable upper of p_b  = l_b + min(cap_b, slack), the others then share the mass
    #   max(slack - cap_b, 0) above their lowers;
    # reachable lower of p_b  = l_b + max(slack - sum_{k != b} cap_k, 0), the others then
    #   share min(slack, sum_{k != b} cap_k) above their lowers.
    cap = up - lo
    slack = max(0.0, 1.0 - float(lo.sum()))
    cap_others = _sum_others(cap)
    s_hi = lo + np.minimum(cap, slack)
    s_lo = np.minimum(lo + np.maximum(slack - cap_others, 0.0), s_hi)
    extra_hi = np.maximum(slack - cap, 0.0)
    extra_lo = np.minimum(slack, cap_others)
    if not np.any(np.isfinite(lmax) & (s_hi > 0.0)):
        raise ValueError(
            "observation has likelihood 0 under every distribution in the credal set "
            "(loglik_max is -inf wherever the upper probability is positive)"
        )
    with np.errstate(divide="ignore"):
        log_s_hi = np.log(s_hi)
        log_s_lo = np.log(s_lo)
    rest_hi = _log_rest(lo, cap, lmin, extra_hi, cheapest_first=True)
    rest_lo = _log_rest(lo, cap, lmax, extra_lo, cheapest_first=False)
    post_upper = _ratio(log_s_hi + lmax, rest_hi, zero_over_zero=0.0)
    # Lower with both terms 0: every feasible p gives sum_{k != b} p_k L_max_k = 0, so every
    # pair with a positive denominator has posterior 1.
    post_lower = _ratio(log_s_lo + lmin, rest_lo, zero_over_zero=1.0)
    post_lower = np.minimum(post_lower, post_upper)
    return post_lower, post_upper


def posterior_bounds(
    lower: ArrayLike, upper: ArrayLike, lik_min: ArrayLike, lik_max: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Generalised Bayes rule for probability intervals and interval likelihoods.

    The same as :func:`posterior_bounds_log` with ``log(lik_min)`` and ``log(lik_max)``.

    Parameters
    ----------
    lower, upper : (n,) arrays
        Prior probability intervals, see :func:`validate_intervals`.
    lik_min, lik_max : (n,) arrays
        Lower and upper likelihood of the observation under each particle (any common unit,
        e.g. a density), finite, ``0 <= lik_min <= lik_max`` (relative tolerance
        :data:`LOGLIK_TOL`).

    Returns
    -------
    post_lower, post_upper : (n,) float64 arrays
        Posterior lower and upper probabilities.
    """
    lo, up = validate_intervals(lower, upper)
    n = lo.size
    a = _as_float_array("lik_min", lik_min)
    b = _as_float_array("lik_max", lik_max)
    for name, x in (("lik_min", a), ("lik_max", b)):
        if x.shape != (n,):
            raise ValueError(f"{name}: expected shape ({n},) to match the intervals, "
                             f"got {x.shape}")
        bad = ~np.isfinite(x) | (x < 0.0)
        if bad.any():
            i = _first(bad)
            raise ValueError(f"{name}: must be finite and non-negative, index {i} is {x[i]!r}")
    crossed = a > b * (1.0 + LOGLIK_TOL)
    if crossed.any():
        i = _first(crossed)
        raise ValueError(f"lik_min > lik_max at index {i} ({a[i]!r} > {b[i]!r})")
    with np.errstate(divide="ignore"):
        return posterior_bounds_log(lo, up, np.log(np.minimum(a, b)), np.log(b))
