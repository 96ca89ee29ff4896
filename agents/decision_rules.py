"""Decision rules under imprecise probability, for the planners (docs/decision_rules.md).

An *act* (a behaviour) has a utility in every *state* (a particle of the belief): a row of
``utilities``, shape ``(n_acts, n_states)``, in any unit (e.g. the learning gain of the act if
that particle were the truth). The belief is a *credal set* of probability vectors over the
states (:class:`CredalSet`): probability intervals, a possibility distribution, or the convex
hull of a list of distributions. Expectations over it are only bounded, so "the best act" is
replaced by one of these rules (Troffaes 2007):

- :func:`interval_dominance` (from bounds alone): drop a if some b has
  ``lower_exp[b] > upper_exp[a]``.
- :func:`maximal` (Walley's maximality): drop a if some b has ``E_lower[u_b - u_a] > 0``
  (the lower expectation *of the difference*, which is at least the difference of bounds).
- :func:`e_admissible` (Levi): keep a iff some p in the credal set makes a Bayes-optimal; one
  linear program per act (scipy's HiGHS), as in Utkin and Augustin (2005), solved by column
  generation over members of the credal set with proven lower and upper bounds (stopping as
  soon as they decide the act), or as one full LP (``method="lp"``).
- :func:`gamma_maximin`, :func:`gamma_maximax`, :func:`hurwicz`: one act maximising the lower
  expectation, the upper one, or ``alpha * lower + (1 - alpha) * upper``.
- :func:`choose`: one deterministic act by any rule, with a documented tie-break.

Known relations, true here with the same tolerance (and checked by the tests):
E-admissible ⊆ maximal ⊆ interval-undominated; every Gamma-maximin act is maximal; every
Gamma-maximax act is E-admissible.

Tolerance and soundness. Every comparison uses ``tol`` (absolute, in the unit of the
utilities; default ``1e-8`` times their spread ``max - min``) *in favour of keeping an act*:
an act is dropped only if it loses by more than ``tol``. A failed linear program keeps its act
(with a warning), and the column generation's bounds are recomputed in numpy at actual members
of the credal set. So, for any ``tol`` above the LP accuracy (~1e-10 of the spread), rounding
and solver error can only enlarge the admissible sets, never exclude an act that the exact
rule would keep.

Where each part lives (all re-exported here): the credal sets (:class:`CredalSet`,
:func:`as_credal`, :func:`interval_extreme_points`) in :mod:`agents.credal_set`; the input
checks and the tolerance in :mod:`agents.rule_inputs`; :func:`act_bounds`,
:func:`interval_dominance` and :func:`maximal` in :mod:`agents.dominance_relations`;
:func:`e_admissible` and :func:`e_admissibility_margins` in :mod:`agents.e_admissibility`;
the scoring rules, :func:`admissible` and :func:`choose` here.

Definitions and references: ``docs/decision_rules.md``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from agents.credal_set import (
    MAX_ENUMERATED_STATES,
    CredalSet,
    FloatArray,
    as_credal,
    interval_extreme_points,
)
from agents.dominance_relations import act_bounds, interval_dominance, maximal
from agents.e_admissibility import e_admissibility_margins, e_admissible
from agents.rule_inputs import DEFAULT_RTOL, BoolArray, prepare, validate_alpha, validate_bounds

__all__ = [
    "DEFAULT_RTOL",
    "MAX_ENUMERATED_STATES",
    "RULES",
    "TIE_BREAKS",
    "CredalSet",
    "act_bounds",
    "admissible",
    "as_credal",
    "choose",
    "choose_from_bounds",
    "e_admissibility_margins",
    "e_admissible",
    "gamma_maximax",
    "gamma_maximin",
    "hurwicz",
    "interval_dominance",
    "interval_extreme_points",
    "maximal",
]

Rule = Literal[
    "gamma_maximin", "gamma_maximax", "hurwicz", "interval_dominance", "maximality",
    "e_admissibility",
]
TieBreak = Literal["midpoint", "lower", "index"]

RULES: tuple[str, ...] = (
    "gamma_maximin", "gamma_maximax", "hurwicz", "interval_dominance", "maximality",
    "e_admissibility",
)
"""Rule names accepted by :func:`admissible` and :func:`choose`."""

TIE_BREAKS: tuple[str, ...] = ("midpoint", "lower", "index")
"""Tie-breaks accepted by :func:`choose` (see there)."""


# ---------------------------------------------------------------------------------------------
# the scoring rules and the choice
# ---------------------------------------------------------------------------------------------


def _best(score: FloatArray, t: float) -> BoolArray:
    return score >= score.max() - t


def _pick(cand: BoolArray, lo: FloatArray, hi: FloatArray, tie_break: str, t: float) -> int:
    """One act among ``cand``: see :func:`choose` for the tie-breaks."""
    if tie_break not in TIE_BREAKS:
        raise ValueError(f"tie_break: must be one of {TIE_BREAKS}, got {tie_break!r}")
    idx = np.flatnonzero(cand)
    if tie_break == "midpoint":
        keys = [0.5 * (lo + hi)]
    elif tie_break == "lower":
        keys = [lo, hi]
    else:
        keys = []
    for key in keys:  # lexicographic: keep the best (within t) by each key in turn
        idx = idx[_best(key[idx], t)]
    return int(idx[0])


def _scores(rule: str, lo: FloatArray, hi: FloatArray, alpha: float) -> FloatArray:
    if rule == "gamma_maximin":
        return lo
    if rule == "gamma_maximax":
        return hi
    return alpha * lo + (1.0 - alpha) * hi


def gamma_maximin(utilities: ArrayLike, credal: CredalSet | ArrayLike,
                  upper: ArrayLike | None = None, *, tol: float | None = None,
                  tie_break: TieBreak = "midpoint") -> int:
    """The act with the highest lower expected utility (Gamma-maximin).

    Parameters
    ----------
    utilities : (n_acts, n_states) array
        Utility of each act in each state, any unit, finite.
    credal : CredalSet or (n_states,) array
        The credal set, or the lower probabilities of the states (then ``upper`` too).
    upper : (n_states,) array or None
        Upper probabilities when ``credal`` holds the lower ones.
    tol : float or None
        Lower expectations within ``tol`` of the best tie. None: ``1e-8`` times the spread.
    tie_break : {"midpoint", "lower", "index"}
        Among tied acts, see :func:`choose`.

    Returns
    -------
    int
        Index of the chosen act.
    """
    return choose(utilities, credal, upper, rule="gamma_maximin", tol=tol, tie_break=tie_break)


def gamma_maximax(utilities: ArrayLike, credal: CredalSet | ArrayLike,
                  upper: ArrayLike | None = None, *, tol: float | None = None,
                  tie_break: TieBreak = "midpoint") -> int:
    """The act with the highest upper expected utility (Gamma-maximax).

    Parameters as :func:`gamma_maximin`; returns the index of the chosen act.
    """
    return choose(utilities, credal, upper, rule="gamma_maximax", tol=tol, tie_break=tie_break)


def hurwicz(utilities: ArrayLike, credal: CredalSet | ArrayLike, upper: ArrayLike | None = None,
            alpha: float = 0.5, *, tol: float | None = None,
            tie_break: TieBreak = "midpoint") -> int:
    """The act maximising ``alpha * lower + (1 - alpha) * upper`` expected utility (Hurwicz).

    ``alpha`` is the pessimism index in [0, 1]: 1 is Gamma-maximin, 0 Gamma-maximax, 0.5 the
    midpoint of the bounds. Other parameters as :func:`gamma_maximin`; returns an act index.
    """
    return choose(utilities, credal, upper, rule="hurwicz", alpha=alpha, tol=tol,
                  tie_break=tie_break)


def admissible(utilities: ArrayLike, credal: CredalSet | ArrayLike,
               upper: ArrayLike | None = None, *, rule: Rule = "gamma_maximin",
               alpha: float = 0.5, tol: float | None = None) -> BoolArray:
    """The set of acts a rule admits.

    Parameters
    ----------
    utilities : (n_acts, n_states) array
        Utility of each act in each state, any unit, finite.
    credal : CredalSet or (n_states,) array
        The credal set, or the lower probabilities of the states (then ``upper`` too).
    upper : (n_states,) array or None
        Upper probabilities when ``credal`` holds the lower ones.
    rule : str
        One of :data:`RULES`. For the three scoring rules (Gamma-maximin, Gamma-maximax,
        Hurwicz) the set is every act whose score is within ``tol`` of the best.
    alpha : float
        Hurwicz pessimism index in [0, 1] (used by ``rule="hurwicz"`` only).
    tol : float or None
        See the module docstring; None: ``1e-8`` times the spread of the utilities.

    Returns
    -------
    (n_acts,) bool array
        True for the admitted acts; never empty.
    """
    if rule not in RULES:
        raise ValueError(f"rule: must be one of {RULES}, got {rule!r}")
    a = validate_alpha(alpha)
    u, cs, t = prepare(utilities, credal, upper, tol)
    if rule == "maximality":
        return maximal(u, cs, tol=t)
    if rule == "e_admissibility":
        return e_admissible(u, cs, tol=t)
    lo, hi = cs.expectation_bounds(u.T)
    if rule == "interval_dominance":
        return interval_dominance(lo, hi, tol=t)
    return _best(_scores(rule, lo, hi, a), t)


def choose(utilities: ArrayLike, credal: CredalSet | ArrayLike, upper: ArrayLike | None = None,
           *, rule: Rule = "gamma_maximin", tie_break: TieBreak = "midpoint",
           alpha: float = 0.5, tol: float | None = None) -> int:
    """One act, chosen deterministically among those ``rule`` admits.

    Tie-breaks among the admitted acts (ties within ``tol``):

    - ``"midpoint"`` (default): the highest midpoint ``(lower + upper) / 2`` of the act's
      expected-utility bounds, then the lowest index;
    - ``"lower"``: the highest lower expectation, then the highest upper one, then the lowest
      index (Gamma-maximin within the admitted set);
    - ``"index"``: the lowest index.

    Parameters
    ----------
    utilities : (n_acts, n_states) array
        Utility of each act in each state, any unit, finite.
    credal : CredalSet or (n_states,) array
        The credal set, or the lower probabilities of the states (then ``upper`` too).
    upper : (n_states,) array or None
        Upper probabilities when ``credal`` holds the lower ones.
    rule : str
        One of :data:`RULES` (see :func:`admissible`).
    tie_break : {"midpoint", "lower", "index"}
        As above.
    alpha : float
        Hurwicz pessimism index in [0, 1] (``rule="hurwicz"`` only).
    tol : float or None
        See the module docstring; None: ``1e-8`` times the spread of the utilities.

    Returns
    -------
    int
        Index of the chosen act (same input, same answer).
    """
    if tie_break not in TIE_BREAKS:
        raise ValueError(f"tie_break: must be one of {TIE_BREAKS}, got {tie_break!r}")
    u, cs, t = prepare(utilities, credal, upper, tol)
    cand = admissible(u, cs, rule=rule, alpha=alpha, tol=t)
    lo, hi = cs.expectation_bounds(u.T)
    return _pick(cand, lo, hi, tie_break, t)


def choose_from_bounds(lower_exp: ArrayLike, upper_exp: ArrayLike, *,
                       rule: Literal["gamma_maximin", "gamma_maximax", "hurwicz",
                                     "interval_dominance"] = "gamma_maximin",
                       tie_break: TieBreak = "midpoint", alpha: float = 0.5,
                       tol: float | None = None) -> int:
    """:func:`choose` for a planner that has only each act's expected-utility bounds.

    Maximality and E-admissibility need the utilities themselves (the lower expectation of a
    difference is not a function of the bounds), so only the bound-based rules are offered.

    Parameters
    ----------
    lower_exp, upper_exp : (n_acts,) arrays
        Lower and upper expected utility of each act (any unit).
    rule, tie_break, alpha, tol
        As in :func:`choose`; ``tol`` None is ``1e-8`` times the spread of the bounds.

    Returns
    -------
    int
        Index of the chosen act.
    """
    allowed = ("gamma_maximin", "gamma_maximax", "hurwicz", "interval_dominance")
    if rule not in allowed:
        raise ValueError(f"rule: choose_from_bounds supports {allowed}, got {rule!r} "
                         "(maximality and e_admissibility need the utilities: use choose)")
    if tie_break not in TIE_BREAKS:
        raise ValueError(f"tie_break: must be one of {TIE_BREAKS}, got {tie_break!r}")
    a = validate_alpha(alpha)
    lo, hi, t = validate_bounds(lower_exp, upper_exp, tol)
    if rule == "interval_dominance":
        cand = interval_dominance(lo, hi, tol=t)
    else:
        cand = _best(_scores(rule, lo, hi, a), t)
    return _pick(cand, lo, hi, tie_break, t)
