"""The bounds-dominance planner (docs/planners.md).

Same predictions as the behaviour planner (:mod:`agents.prediction`): for every behaviour
and representative particle, the predicted decrease of the summed normalised bound widths.
Its expectation over the representatives' possibility distribution is only bounded; every
behaviour whose upper expected decrease is below another's lower one is dropped (interval
dominance), and among the rest the decision rule chooses (Gamma-maximin by default, which
does not chase an attractive upper bound; ``"maximality"`` and ``"e_admissibility"`` use the
utilities themselves through :func:`agents.decision_rules.choose`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from agents.credal_set import CredalSet
from agents.decision_rules import choose, interval_dominance
from agents.planner import PredictivePlanner
from agents.prediction import GainTable, PredictionConfig

RULES: tuple[str, ...] = ("gamma_maximin", "maximality", "e_admissibility", "hurwicz")
"""Decision rules the planner accepts after the dominance filter."""


class DominanceAgent(PredictivePlanner):
    """Interval dominance, then a decision rule among the undominated behaviours.

    Parameters
    ----------
    config : prediction settings (:class:`agents.prediction.PredictionConfig`).
    rule : one of :data:`RULES` (default ``"gamma_maximin"``).
    alpha : Hurwicz pessimism index in [0, 1] (``rule="hurwicz"`` only).

    Attributes
    ----------
    last_undominated : (n_behaviours,) bool, the behaviours kept by interval dominance at the
        last decision.
    """

    name = "dominance"

    def __init__(self, *, config: PredictionConfig | None = None, rule: str = "gamma_maximin",
                 alpha: float = 0.5) -> None:
        super().__init__(config=config)
        if rule not in RULES:
            raise ValueError(f"DominanceAgent: rule must be one of {RULES}, got {rule!r}")
        if not 0.0 <= float(alpha) <= 1.0:
            raise ValueError("DominanceAgent: alpha must be in [0, 1]")
        self.rule = rule
        self.alpha = float(alpha)
        self.last_undominated: NDArray[np.bool_] | None = None

    def pick(self, utilities: NDArray[np.float64], lower: NDArray[np.float64],
             upper: NDArray[np.float64], table: GainTable) -> int:
        """Drop the interval-dominated behaviours, then apply the rule to the others.

        Ties are broken by the highest bounds' midpoint, then the lowest index.
        """
        keep = interval_dominance(lower, upper, tol=0.0)
        self.last_undominated = keep
        idx = np.flatnonzero(keep)
        credal = CredalSet.from_possibility(table.contour)
        j = choose(utilities[idx], credal, rule=self.rule, alpha=self.alpha,  # type: ignore
                   tie_break="midpoint")
        return int(idx[j])
