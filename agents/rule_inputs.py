"""The inputs every decision rule checks, and the tolerance they share (agents.decision_rules).

Every comparison uses ``tol`` (absolute, in the unit of the utilities; default
:data:`DEFAULT_RTOL` times their spread ``max - min``) in favour of keeping an act; see
:mod:`agents.decision_rules`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.credal_set import CredalSet, FloatArray, _float_array, as_credal

__all__ = [
    "DEFAULT_RTOL",
    "HIGHS_OPTIONS",
    "BoolArray",
    "prepare",
    "tolerance",
    "validate_alpha",
    "validate_bounds",
    "validate_utilities",
]

BoolArray = NDArray[np.bool_]

DEFAULT_RTOL: float = 1e-8
"""Default tolerance relative to the spread of the utilities (see :mod:`agents.decision_rules`)."""

HIGHS_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
"""HiGHS settings of the rules' linear programs."""


def validate_utilities(utilities: ArrayLike, n_states: int) -> FloatArray:
    """(n_acts, n_states) finite float64 utilities, or a ValueError naming the problem."""
    u = _float_array("utilities", utilities)
    if u.ndim != 2 or u.shape[0] == 0 or u.shape[1] != n_states:
        raise ValueError(f"utilities: expected shape (n_acts >= 1, n_states = {n_states}) to "
                         f"match the credal set, got {u.shape}")
    bad = ~np.isfinite(u)
    if bad.any():
        a, s = (int(v) for v in np.argwhere(bad)[0])
        raise ValueError(f"utilities: not finite (NaN or inf) at act {a}, state {s}")
    return u


def tolerance(tol: float | None, spread: float) -> float:
    """The absolute tolerance: ``tol``, or :data:`DEFAULT_RTOL` times ``spread`` for None."""
    if tol is None:
        return DEFAULT_RTOL * spread
    if not (isinstance(tol, (int, float, np.floating)) and np.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"tol: must be a finite number >= 0 or None, got {tol!r}")
    return float(tol)


def prepare(utilities: ArrayLike, credal: CredalSet | ArrayLike, upper: ArrayLike | None,
            tol: float | None) -> tuple[FloatArray, CredalSet, float]:
    """The checked utilities, the credal set and the absolute tolerance of a rule's call."""
    cs = as_credal(credal, upper)
    u = validate_utilities(utilities, cs.n_states)
    return u, cs, tolerance(tol, float(u.max() - u.min()))


def validate_bounds(lower_exp: ArrayLike, upper_exp: ArrayLike,
                    tol: float | None) -> tuple[FloatArray, FloatArray, float]:
    """Checked (n_acts,) lower and upper expectations (upper raised to lower where they cross
    by at most the tolerance) and the absolute tolerance."""
    lo = _float_array("lower_exp", lower_exp)
    hi = _float_array("upper_exp", upper_exp)
    if lo.ndim != 1 or lo.size == 0 or lo.shape != hi.shape:
        raise ValueError(f"lower_exp, upper_exp: expected two non-empty 1-D arrays of the same "
                         f"shape (n_acts,), got {lo.shape} and {hi.shape}")
    for name, x in (("lower_exp", lo), ("upper_exp", hi)):
        if not np.all(np.isfinite(x)):
            i = int(np.flatnonzero(~np.isfinite(x))[0])
            raise ValueError(f"{name}: not finite (NaN or inf) at act {i}")
    spread = float(max(hi.max(), lo.max()) - min(hi.min(), lo.min()))
    t = tolerance(tol, spread)
    crossed = lo > hi + t
    if crossed.any():
        i = int(np.flatnonzero(crossed)[0])
        raise ValueError(f"lower_exp > upper_exp at act {i} ({lo[i]!r} > {hi[i]!r})")
    return lo, np.maximum(hi, lo), t


def validate_alpha(alpha: float) -> float:
    """The Hurwicz pessimism index as a float in [0, 1], or a ValueError."""
    if not (isinstance(alpha, (int, float, np.floating)) and 0.0 <= float(alpha) <= 1.0):
        raise ValueError(f"alpha: must be a number in [0, 1], got {alpha!r}")
    return float(alpha)
