"""The source work's behaviour planner: simulated particles plus behavioural heuristics.

Every decision simulates the push of every behaviour for a few representative particles
(:func:`agents.prediction.predict_ratios`), scores each prediction by the decrease of the
summed normalised bound widths after the simulated observations, bounds the expected
decrease over the representatives' possibility distribution, and chooses by the bounds'
midpoint plus the source work's behavioural heuristics:

- *slides first*: while the mass or friction interval is wide (width ratio above
  ``narrow``), slides get a bonus; once both are narrow, topples get it instead (they tilt
  the object and inform the centre of mass height and the inertia);
- *do not repeat what taught nothing*: a behaviour that already ran without decreasing the
  width loses ``repeat_penalty`` (times the score scale) per such run;
- a small penalty for the behaviour run last, so that near-ties rotate.

The bonuses are relative to the largest |midpoint| (the score scale): the kind bonus decides
near-ties only, while the repeat penalty (``repeat_penalty`` times the scale per useless run)
can override a gap of up to that much.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from agents.planner import PredictivePlanner
from agents.prediction import GainTable, PredictionConfig
from poke_gym import PARAMETER_NAMES

_MASS, _MU = PARAMETER_NAMES.index("mass"), PARAMETER_NAMES.index("mu")


class HeuristicAgent(PredictivePlanner):
    """Midpoint of the expected width decrease plus the behavioural heuristics.

    Parameters
    ----------
    config : prediction settings (:class:`agents.prediction.PredictionConfig`).
    narrow : width ratio below which mass and friction count as learned (switch from slides
        to topples), in (0, 1].
    kind_bonus : bonus of the preferred kind, fraction of the score scale (>= 0).
    repeat_penalty : penalty per earlier uninformative run of the same behaviour, fraction
        of the score scale (>= 0).
    last_penalty : penalty of the behaviour run last, fraction of the score scale (>= 0).
    """

    name = "heuristic"

    def __init__(self, *, config: PredictionConfig | None = None, narrow: float = 0.3,
                 kind_bonus: float = 0.15, repeat_penalty: float = 0.5,
                 last_penalty: float = 0.1) -> None:
        super().__init__(config=config)
        if not 0.0 < float(narrow) <= 1.0:
            raise ValueError("HeuristicAgent: narrow must be in (0, 1]")
        for key, val in (("kind_bonus", kind_bonus), ("repeat_penalty", repeat_penalty),
                         ("last_penalty", last_penalty)):
            if not (np.isfinite(val) and val >= 0):
                raise ValueError(f"HeuristicAgent: {key} must be finite and >= 0")
        self.narrow = float(narrow)
        self.kind_bonus = float(kind_bonus)
        self.repeat_penalty = float(repeat_penalty)
        self.last_penalty = float(last_penalty)

    def preferred_kind(self, current: NDArray[np.float64]) -> str:
        """``"slide"`` while mass or mu is wider than ``narrow``, else ``"topple"``.

        Parameters
        ----------
        current : (11,) current width ratios.
        """
        wide = max(float(current[_MASS]), float(current[_MU])) > self.narrow
        return "slide" if wide else "topple"

    def scores(self, lower: NDArray[np.float64], upper: NDArray[np.float64],
               table: GainTable) -> NDArray[np.float64]:
        """(n_behaviours,) midpoint of the bounds plus the heuristic terms."""
        mid = 0.5 * (lower + upper)
        scale = max(float(np.max(np.abs(mid))), 1e-6)
        kinds = [b.kind for b in self.world.behaviours]
        want = self.preferred_kind(table.current)
        bonus = np.array([self.kind_bonus if k == want else 0.0 for k in kinds])
        bad = np.array([self.uninformative.get(i, 0) for i in range(len(kinds))], float)
        last = np.zeros(len(kinds))
        if self.last_action is not None:
            last[self.last_action] = self.last_penalty
        return mid + scale * (bonus - self.repeat_penalty * bad - last)

    def pick(self, utilities: NDArray[np.float64], lower: NDArray[np.float64],
             upper: NDArray[np.float64], table: GainTable) -> int:
        """The highest score (the lowest index among exact ties)."""
        return int(np.argmax(self.scores(lower, upper, table)))
