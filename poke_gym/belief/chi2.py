"""Chi-square quantiles, the thresholds of the likelihood regions and profile cuts.

:func:`chi2_quantile` is ``scipy.stats.chi2.ppf`` remembered per ``(level, df)``: the same
float, without scipy's argument handling on every call (a planner decision asks for the same
few quantiles about a thousand times; 0.3 ms each, ``python -m cProfile``).
"""

from __future__ import annotations

from functools import lru_cache

from scipy.stats import chi2


@lru_cache(maxsize=256)
def chi2_quantile(level: float, df: int) -> float:
    """``float(scipy.stats.chi2.ppf(level, df))``; ValueError for a level outside (0, 1) or a
    df below 1 (scipy would return NaN)."""
    if not 0.0 < float(level) < 1.0:
        raise ValueError(f"chi2_quantile: level must be in (0, 1), got {level}")
    if int(df) < 1 or int(df) != df:
        raise ValueError(f"chi2_quantile: df must be a positive integer, got {df}")
    return float(chi2.ppf(level, df=df))
