"""E-admissibility (Levi 1980): the acts Bayes-optimal for some member of the credal set.

One linear program per act (scipy's HiGHS), as in Utkin and Augustin (2005), solved by column
generation over members of the credal set with proven lower and upper bounds (stopping as soon
as they decide the act), or as one full LP (``method="lp"``). A failed linear program keeps its
act (with a warning), and the column generation's bounds are recomputed in numpy at actual
members of the credal set, so rounding and solver error can only enlarge the admissible set
(see :mod:`agents.decision_rules`).
"""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse
from scipy.optimize import linprog

from agents.credal_set import CredalSet, FloatArray, _LinearForm
from agents.dominance_relations import maximal
from agents.rule_inputs import HIGHS_OPTIONS, BoolArray, prepare

__all__ = ["e_admissibility_margins", "e_admissible"]


def _scaled(u: FloatArray) -> tuple[FloatArray, float]:
    """Utilities shifted and scaled into [-1, 1] (no rule changes), and the scale."""
    scale = 0.5 * float(u.max() - u.min())
    if scale == 0.0:
        return np.zeros_like(u), 0.0
    return (u - 0.5 * (u.max() + u.min())) / scale, scale


def _lp_margin(us: FloatArray, a: int, form: _LinearForm) -> float:
    """Exact margin of act a (scaled units) by one HiGHS LP over the whole credal set; +inf
    (keep the act) with a RuntimeWarning if the solver fails."""
    n_vars = form.bounds.shape[0]
    c = np.zeros(n_vars + 1)
    c[-1] = -1.0
    a_eq = sparse.hstack((form.a_eq, sparse.csr_array((form.a_eq.shape[0], 1))), format="csr")
    bounds = np.vstack((form.bounds, [[-np.inf, np.inf]]))
    g = np.delete(us, a, axis=0) - us[a]  # (n_acts - 1, n_states): E_p[g] + t <= 0
    a_ub = np.hstack((form.rows(g), np.ones((g.shape[0], 1))))
    res = linprog(c, A_ub=a_ub, b_ub=np.zeros(g.shape[0]), A_eq=a_eq, b_eq=form.b_eq,
                  bounds=bounds, method="highs", options=HIGHS_OPTIONS)
    if res.status != 0 or not np.isfinite(res.fun):
        warnings.warn(f"e_admissibility: LP for act {a} failed ({res.message}); the act is "
                      "kept (sound)", RuntimeWarning, stacklevel=3)
        return np.inf
    return 0.0 - float(res.fun)


def _cg_margin(us: FloatArray, a: int, cs: CredalSet, stop_above: float,
               stop_below: float) -> tuple[float, float] | None:
    """Bounds ``(lo, hi)`` on the margin of act a (scaled units) by column generation.

    The restricted LP maximises t over mixtures of a few members of the credal set (each a
    maximiser of a linear function, :meth:`CredalSet.maximising_member`); its optimum,
    recomputed in numpy at the mixture, is a proven lower bound. Its row duals mu (a
    distribution over the other acts) give the proven upper bound
    ``max_p E_p[sum_b mu_b (u_a - u_b)]``, whose maximiser is the next member to add (Dantzig-
    Wolfe). Stops once ``lo >= stop_above``, ``hi < stop_below`` or the gap closes; None if it
    has not converged after ``_CG_MAX_ITER`` members (the caller then solves the full LP).
    """
    diff = us[a] - np.delete(us, a, axis=0)  # (m, n_states), rows u_a - u_b
    m = diff.shape[0]
    members = [cs.maximising_member(diff.mean(axis=0)), cs.maximising_member(us[a])]
    lo, hi = -np.inf, np.inf
    for _ in range(_CG_MAX_ITER):
        v = np.array(members)  # (k, n_states)
        e = diff @ v.T  # (m, k): E_v[u_a - u_b]
        k = v.shape[0]
        c = np.zeros(k + 1)
        c[-1] = -1.0
        a_ub = np.hstack((-e, np.ones((m, 1))))
        a_eq = np.ones((1, k + 1))
        a_eq[0, -1] = 0.0
        bounds = [(0.0, None)] * k + [(None, None)]
        res = linprog(c, A_ub=a_ub, b_ub=np.zeros(m), A_eq=a_eq, b_eq=[1.0], bounds=bounds,
                      method="highs", options=HIGHS_OPTIONS)
        if res.status != 0:
            return None
        lam = np.clip(res.x[:k], 0.0, None)
        p = lam @ v / lam.sum()
        lo = max(lo, float(np.min(diff @ p)))
        mu = np.clip(-np.asarray(res.ineqlin.marginals), 0.0, None)
        mu = mu / mu.sum() if mu.sum() > 0.0 else np.full(m, 1.0 / m)
        w = mu @ diff
        best = cs.maximising_member(w)
        hi = min(hi, float(w @ best))
        if lo >= stop_above or hi < stop_below or hi - lo <= _CG_GAP:
            return lo, hi
        members.append(best)
    return None


_CG_MAX_ITER = 40
_CG_GAP = 1e-11


def e_admissibility_margins(utilities: ArrayLike, credal: CredalSet | ArrayLike,
                            upper: ArrayLike | None = None, acts: ArrayLike | None = None,
                            *, method: Literal["cg", "lp"] = "lp") -> FloatArray:
    """For each act a, the margin ``max_{p in credal} min_{b != a} E_p[u_a - u_b]``.

    a is E-admissible iff its margin is ``>= 0``: it is the value of the linear program
    "maximise t subject to ``E_p[u_b - u_a] + t <= 0`` for every b != a, p in the credal set"
    (Utkin and Augustin 2005).

    Parameters
    ----------
    utilities : (n_acts, n_states) array
        Utility of each act in each state, any unit, finite.
    credal : CredalSet or (n_states,) array
        The credal set, or the lower probabilities of the states (then ``upper`` too).
    upper : (n_states,) array or None
        Upper probabilities when ``credal`` holds the lower ones.
    acts : (m,) int array or None
        Acts to solve for (default all); the others get NaN.
    method : {"cg", "lp"}
        ``"lp"``: one HiGHS LP per act over the whole credal set (p, or the weights of the
        extreme points, plus t; the possibility set in a sparse form with 2 n_states
        variables), the default. ``"cg"``: column generation to a gap of 1e-11 (see
        ``_cg_margin``), with the full LP as fallback if it does not converge in
        ``_CG_MAX_ITER`` members; its tail convergence can be slow, so it pays mostly in
        :func:`e_admissible`, which stops as soon as the act is decided.

    Returns
    -------
    (n_acts,) float64 array
        Margins in the unit of the utilities (``+inf`` for a single act; ``+inf`` also, with a
        RuntimeWarning, where the LP failed: the act is then kept, the sound choice).
    """
    if method not in ("cg", "lp"):
        raise ValueError(f"method: must be 'cg' or 'lp', got {method!r}")
    u, cs, _ = prepare(utilities, credal, upper, 0.0)
    idx = _act_indices(acts, u.shape[0])
    out = np.full(u.shape[0], np.nan)
    us, scale = _scaled(u)
    if u.shape[0] == 1 or scale == 0.0:
        out[idx] = np.inf if u.shape[0] == 1 else 0.0  # a constant: every act always optimal
        return out
    for a in idx:
        got = _cg_margin(us, a, cs, np.inf, -np.inf) if method == "cg" else None
        if got is not None:
            out[a] = 0.5 * (got[0] + got[1]) * scale  # gap below 1e-11 (scaled units)
        else:
            out[a] = _lp_margin(us, a, cs._lp_form()) * scale
    return out


def _act_indices(acts: ArrayLike | None, n_acts: int) -> NDArray[np.intp]:
    idx = np.arange(n_acts) if acts is None else np.unique(np.asarray(acts, dtype=np.intp))
    if idx.size and (idx.min() < 0 or idx.max() >= n_acts):
        raise ValueError(f"acts: indices must be in [0, {n_acts}), got {idx.tolist()}")
    return idx


def e_admissible(utilities: ArrayLike, credal: CredalSet | ArrayLike,
                 upper: ArrayLike | None = None, *, tol: float | None = None,
                 prefilter: bool = True, method: Literal["cg", "lp"] = "cg") -> BoolArray:
    """E-admissible acts (Levi 1980): Bayes-optimal for at least one p in the credal set.

    Parameters
    ----------
    utilities : (n_acts, n_states) array
        Utility of each act in each state, any unit, finite.
    credal : CredalSet or (n_states,) array
        The credal set, or the lower probabilities of the states (then ``upper`` too).
    upper : (n_states,) array or None
        Upper probabilities when ``credal`` holds the lower ones.
    tol : float or None
        a is kept iff its margin (:func:`e_admissibility_margins`) is ``>= -tol``. None:
        ``1e-8`` times the spread of the utilities.
    prefilter : bool
        Test only the maximal acts (with the same ``tol``): an act that is not maximal is not
        E-admissible, so the answer is the same, with fewer LPs.
    method : {"cg", "lp"}
        As in :func:`e_admissibility_margins`; ``"cg"`` also stops as soon as a proven bound
        on the margin decides the act.

    Returns
    -------
    (n_acts,) bool array
        True for the E-admissible acts; never empty.
    """
    if method not in ("cg", "lp"):
        raise ValueError(f"method: must be 'cg' or 'lp', got {method!r}")
    u, cs, t = prepare(utilities, credal, upper, tol)
    cand = maximal(u, cs, tol=t) if prefilter else np.ones(u.shape[0], dtype=bool)
    us, scale = _scaled(u)
    if u.shape[0] == 1 or scale == 0.0:
        return cand
    t_s = t / scale
    keep = np.zeros(u.shape[0], dtype=bool)
    for a in np.flatnonzero(cand):
        got = _cg_margin(us, a, cs, -t_s, -t_s) if method == "cg" else None
        if got is not None:
            keep[a] = got[0] >= -t_s or got[1] >= -t_s  # undecided within the gap: keep
        else:
            keep[a] = _lp_margin(us, a, cs._lp_form()) >= -t_s
    if not keep.any():  # impossible in exact arithmetic (a Bayes act exists): stay sound
        keep = cand
    return keep
