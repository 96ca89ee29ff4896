"""Interval dominance and maximality: the two dominance relations between acts, and the
expectation bounds they compare (see :mod:`agents.decision_rules`).

- :func:`interval_dominance` (from bounds alone): drop a if some b has
  ``lower_exp[b] > upper_exp[a]``.
- :func:`maximal` (Walley's maximality): drop a if some b has ``E_lower[u_b - u_a] > 0``
  (the lower expectation *of the difference*, which is at least the difference of bounds).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from agents.credal_set import CredalSet, FloatArray
from agents.rule_inputs import BoolArray, prepare, validate_bounds

__all__ = ["act_bounds", "interval_dominance", "maximal"]


def act_bounds(utilities: ArrayLike, credal: CredalSet | ArrayLike,
               upper: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Lower and upper expected utility of every act.

    Parameters
    ----------
    utilities : (n_acts, n_states) array
        Utility of each act in each state, any unit, finite.
    credal : CredalSet or (n_states,) array
        The credal set, or the lower probabilities of the states (then ``upper`` too).
    upper : (n_states,) array or None
        Upper probabilities when ``credal`` holds the lower ones.

    Returns
    -------
    lower_exp, upper_exp : (n_acts,) float64 arrays
        In the unit of ``utilities``.
    """
    u, cs, _ = prepare(utilities, credal, upper, 0.0)
    return cs.expectation_bounds(u.T)


def interval_dominance(lower_exp: ArrayLike, upper_exp: ArrayLike,
                       tol: float | None = None) -> BoolArray:
    """Acts not interval-dominated: keep a unless some b has ``lower_exp[b] > upper_exp[a]``.

    Parameters
    ----------
    lower_exp, upper_exp : (n_acts,) arrays
        Lower and upper expected utility of each act (any unit), ``lower <= upper`` (within
        ``tol``).
    tol : float or None
        An act is dropped only if ``max_b lower_exp[b] > upper_exp[a] + tol``. None: ``1e-8``
        times the spread of the bounds.

    Returns
    -------
    (n_acts,) bool array
        True for the acts kept; never empty (the act with the highest lower bound is kept).
    """
    lo, hi, t = validate_bounds(lower_exp, upper_exp, tol)
    return hi >= lo.max() - t


def _lower_diff_matrix(u: FloatArray, cs: CredalSet) -> FloatArray:
    """``D[a, b] = E_lower[u_b - u_a]`` for every pair of acts: (n_acts, n_acts)."""
    n_acts = u.shape[0]
    if cs.kind == "extreme_points":
        e = cs.points @ u.T  # (k, n_acts)
        return np.min(e[:, None, :] - e[:, :, None], axis=0)
    d = np.empty((n_acts, n_acts))
    for a in range(n_acts):
        d[a], _ = cs.expectation_bounds((u - u[a]).T)
        d[a, a] = 0.0
    return d


def maximal(utilities: ArrayLike, credal: CredalSet | ArrayLike, upper: ArrayLike | None = None,
            *, tol: float | None = None) -> BoolArray:
    """Maximal acts (Walley 1991, 3.9): a is kept unless some b has ``E_lower[u_b - u_a] > 0``.

    Parameters
    ----------
    utilities : (n_acts, n_states) array
        Utility of each act in each state, any unit, finite.
    credal : CredalSet or (n_states,) array
        The credal set, or the lower probabilities of the states (then ``upper`` too).
    upper : (n_states,) array or None
        Upper probabilities when ``credal`` holds the lower ones.
    tol : float or None
        a is dropped only if some ``E_lower[u_b - u_a] > tol``. None: ``1e-8`` times the
        spread of the utilities.

    Returns
    -------
    (n_acts,) bool array
        True for the maximal acts; never empty.
    """
    u, cs, t = prepare(utilities, credal, upper, tol)
    if cs.kind == "extreme_points":  # vectorised over all pairs at once
        return ~np.any(_lower_diff_matrix(u, cs) > t, axis=1)
    # E_lower[u_b - u_a] <= min(lo_b - lo_a, hi_b - hi_a) (super-additivity of E_lower), so
    # only pairs where b beats a on both bounds can dominate; and b dominates a outright when
    # lo_b > hi_a (then E_lower[u_b - u_a] >= lo_b - hi_a). Both shortcuts are exact.
    lo, hi = cs.expectation_bounds(u.T)
    keep = hi >= lo.max() - t
    for a in np.flatnonzero(keep):
        rivals = np.flatnonzero((lo - lo[a] > t) & (hi - hi[a] > t))
        if rivals.size:
            d, _ = cs.expectation_bounds((u[rivals] - u[a]).T)
            keep[a] = not np.any(d > t)
    return keep
