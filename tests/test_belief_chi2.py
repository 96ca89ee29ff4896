"""The remembered chi-square quantile (poke_gym/belief/chi2.py) against scipy's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from poke_gym.belief.chi2 import chi2_quantile


@pytest.mark.parametrize("level", [0.5, 0.8, 0.95, np.float64(0.99)])
@pytest.mark.parametrize("df", [1, 5, 11])
def test_equals_scipys_quantile_bit_for_bit(level, df):
    first = chi2_quantile(level, df)
    assert first == float(chi2.ppf(level, df=df))
    assert chi2_quantile(level, df) == first  # the remembered value
    assert chi2_quantile(np.asarray(level), float(df)) == first  # a 0-d array, a float df


@pytest.mark.parametrize("level, df", [(0.0, 1), (1.0, 1), (0.95, 0), (0.95, 1.5),
                                       (0.95, float("nan")), ("high", 1)])
def test_bad_arguments_raise(level, df):
    with pytest.raises(ValueError, match="chi2_quantile"):
        chi2_quantile(level, df)
