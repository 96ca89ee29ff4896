"""Chi-square quantiles, the thresholds of the likelihood regions and profile cuts.

:func:`chi2_quantile` is ``scipy.stats.chi2.ppf`` remembered per ``(level, df)``: the same
float, without scipy's argument handling on every call (a planner decision asks for the same
few quantiles about a thousand times; 0.3 ms each, ``python -m cProfile``).
"""

from __future__ import annotations

from functools import lru_cache

from scipy.stats import chi2


def chi2_quantile(level: float, df: int) -> float:
    """``float(scipy.stats.chi2.ppf(level, df))``; ValueError for a level outside (0, 1) or a
    df that is not a positive integer (scipy would return NaN)."""
    try:
        lv, d = float(level), float(df)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"chi2_quantile: level and df must be numbers, got {level!r}, "
                         f"{df!r}") from exc
    if not 0.0 < lv < 1.0:
        raise ValueError(f"chi2_quantile: level must be in (0, 1), got {level}")
    if not (d >= 1 and d == int(d)):
        raise ValueError(f"chi2_quantile: df must be a positive integer, got {df}")
    return _quantile(lv, int(d))


@lru_cache(maxsize=256)
def _quantile(level: float, df: int) -> float:
    return float(chi2.ppf(level, df=df))
