"""The information-gain planner: expected reduction of an entropy-like measure.

The credal belief's uncertainty is measured by the log-volume of its credal box (the sum of
the logs of the 11 width ratios, each floored at ``floor`` so that a parameter already
pinned down cannot dominate): the differential entropy of a uniform distribution on the box,
up to a constant. For every behaviour and representative particle the planner predicts that
measure after the simulated observations (:mod:`agents.prediction`); the behaviour with the
largest expected reduction wins, the expectation taken as the midpoint of its lower and
upper (Choquet) expectation over the representatives' possibility distribution.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from agents.planner import PredictivePlanner
from agents.prediction import GainTable, PredictionConfig


def log_volume(ratios: NDArray[np.float64], floor: float) -> NDArray[np.float64]:
    """Log-volume of credal boxes: ``sum log(max(ratio, floor))`` over the last axis.

    Parameters
    ----------
    ratios : (..., 11) width ratios (dimensionless).
    floor : smallest ratio counted, in (0, 1).

    Returns
    -------
    (...) log-volumes relative to the prior's box (0 at the prior, negative after learning).
    """
    r = np.asarray(ratios, dtype=np.float64)
    if not np.all(np.isfinite(r)) or np.any(r < 0):
        raise ValueError("log_volume: ratios must be finite and >= 0")
    return np.log(np.maximum(r, floor)).sum(axis=-1)


class InfoGainAgent(PredictivePlanner):
    """Largest expected reduction of the credal box's log-volume.

    Parameters
    ----------
    config : prediction settings (:class:`agents.prediction.PredictionConfig`).
    floor : smallest width ratio counted in the log-volume, in (0, 1).
    """

    name = "info_gain"

    def __init__(self, *, config: PredictionConfig | None = None, floor: float = 0.01) -> None:
        super().__init__(config=config)
        if not 0.0 < float(floor) < 1.0:
            raise ValueError("InfoGainAgent: floor must be in (0, 1)")
        self.floor = float(floor)

    def utilities(self, table: GainTable) -> NDArray[np.float64]:
        """(n_behaviours, k) predicted decrease of the log-volume (nats)."""
        return log_volume(table.current, self.floor) - log_volume(table.ratios, self.floor)

    def pick(self, utilities: NDArray[np.float64], lower: NDArray[np.float64],
             upper: NDArray[np.float64], table: GainTable) -> int:
        """The highest midpoint of the expectation bounds; among exact ties, a behaviour
        not yet found uninformative, then the lowest index."""
        mid = 0.5 * (lower + upper)
        bad = np.array([i in self.uninformative for i in range(mid.size)])
        best = np.flatnonzero(mid >= mid.max())
        fresh = best[~bad[best]]
        return int((fresh if fresh.size else best)[0])
