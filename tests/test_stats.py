"""training.stats against independent oracles: scipy, brute force, exact enumeration,
analytic bootstrap variance and Monte Carlo coverage."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats as sps

from training.stats import (
    binomial_ci,
    bootstrap_ci,
    experiments_to_reach,
    first_below,
    iqm,
    reach_estimates,
    stratified_bootstrap,
)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 8, 9, 10, 13, 40, 101])
def test_iqm_matches_scipy_trim_mean(n: int) -> None:
    rng = np.random.default_rng(n)
    x = rng.standard_t(2, size=n)
    assert iqm(x) == pytest.approx(sps.trim_mean(x, 0.25), rel=1e-12, abs=1e-12)


def test_iqm_along_axis_matches_scipy() -> None:
    x = np.random.default_rng(1).exponential(size=(6, 11))
    np.testing.assert_allclose(iqm(x, axis=1), sps.trim_mean(x, 0.25, axis=1), rtol=1e-12)
    np.testing.assert_allclose(iqm(x, axis=0), sps.trim_mean(x, 0.25, axis=0), rtol=1e-12)


def test_iqm_ignores_outliers() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 1e9])
    assert iqm(x) == pytest.approx(np.mean([3.0, 4.0, 5.0, 6.0]))


@pytest.mark.parametrize("bad", [[], [1.0, np.nan], [np.inf, 1.0]])
def test_iqm_rejects_bad_input(bad: list[float]) -> None:
    with pytest.raises(ValueError, match="iqm"):
        iqm(bad)


def _brute_force_replicates(strata: list[np.ndarray], n_boot: int, rng: np.random.Generator,
                            stat) -> np.ndarray:
    """One replicate at a time, one draw at a time (the textbook loop)."""
    reps = np.empty(n_boot)
    for b in range(n_boot):
        pooled = []
        for s in strata:
            for _ in range(len(s)):
                pooled.append(s[rng.integers(len(s))])
        reps[b] = stat(np.array(pooled))
    return reps


def test_bootstrap_replicates_match_brute_force_loop_in_distribution() -> None:
    rng = np.random.default_rng(5)
    strata = [rng.normal(0.0, 1.0, 5), rng.normal(4.0, 0.5, 3), rng.normal(-2.0, 2.0, 6)]
    ours = stratified_bootstrap(strata, "iqm", 4000, np.random.default_rng(11))
    brute = _brute_force_replicates(strata, 4000, np.random.default_rng(12),
                                    lambda v: sps.trim_mean(v, 0.25))
    assert sps.ks_2samp(ours, brute).pvalue > 1e-3
    # and a resampling that ignored the strata would be detectably different
    pooled = np.concatenate(strata)
    idx = np.random.default_rng(13).integers(0, pooled.size, (4000, pooled.size))
    unstratified = sps.trim_mean(pooled[idx], 0.25, axis=1)
    assert sps.ks_2samp(ours, unstratified).pvalue < 1e-3


def test_bootstrap_ci_matches_exact_enumeration() -> None:
    """Two strata of 3: all 27 x 27 equally likely resamples enumerated exactly."""
    a = np.array([0.0, 1.0, 5.0])
    b = np.array([10.0, 12.0, 20.0])
    exact = []
    for ia in itertools.product(range(3), repeat=3):
        for ib in itertools.product(range(3), repeat=3):
            exact.append(np.concatenate([a[list(ia)], b[list(ib)]]).mean())
    exact = np.array(exact)
    est = bootstrap_ci([a, b], "mean", np.random.default_rng(0), n_boot=40000)
    assert est.value == pytest.approx(np.concatenate([a, b]).mean())
    # the exact distribution is a lattice: check the ends are its 2.5% and 97.5% quantiles in
    # the CDF sense, P(X < q) <= p <= P(X <= q), up to Monte Carlo error (sd ~0.0008)
    eps = 1e-9
    for q, p in [(est.lo, 0.025), (est.hi, 0.975)]:
        assert np.mean(exact < q - eps) <= p + 0.004
        assert np.mean(exact <= q + eps) >= p - 0.004
    assert est.n == 6 and est.level == 0.95


def test_bootstrap_variance_matches_analytic_stratified_value() -> None:
    """Var of the bootstrap mean = sum_s n_s var0_s / N^2 (var0: population variance)."""
    rng = np.random.default_rng(2)
    strata = [rng.normal(m, s, n) for m, s, n in [(0, 1, 4), (10, 3, 7), (-5, 0.5, 5)]]
    n_total = sum(len(s) for s in strata)
    analytic = sum(len(s) * np.var(s) for s in strata) / n_total**2
    reps = stratified_bootstrap(strata, "mean", 20000, np.random.default_rng(3))
    assert reps.mean() == pytest.approx(np.concatenate(strata).mean(), abs=4 * np.sqrt(
        analytic / 20000))
    assert reps.var() == pytest.approx(analytic, rel=0.05)


@pytest.mark.parametrize(("statistic", "means"), [
    ("mean", (0.0, 3.0, -2.0, 7.0)),
    ("iqm", (1.0, 1.0, 1.0, 1.0, 1.0)),
])
def test_ci_coverage_on_normal_data(statistic: str, means: tuple[float, ...]) -> None:
    """Monte Carlo: the 95% interval contains the true value in roughly 95% of data sets."""
    rng = np.random.default_rng(17)
    truth = float(np.mean(means))  # equal stratum sizes; the IQM of a normal is its mean
    trials, hits = 300, 0
    for _ in range(trials):
        strata = [rng.normal(m, 2.0, 10) for m in means]
        est = bootstrap_ci(strata, statistic, rng, n_boot=600)
        hits += est.lo <= truth <= est.hi
    rate = hits / trials
    # binomial sd at 0.95 with 300 trials is 0.0126; percentile intervals undercover slightly
    assert 0.89 <= rate <= 0.99, rate


def test_bootstrap_is_bit_reproducible() -> None:
    strata = [np.arange(5.0), np.arange(3.0) * 2]
    a = stratified_bootstrap(strata, "median", 100, np.random.default_rng(9))
    b = stratified_bootstrap(strata, "median", 100, np.random.default_rng(9))
    assert np.array_equal(a, b)


def test_bootstrap_rejects_bad_input() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="stratum 1"):
        bootstrap_ci([[1.0, 2.0], [np.nan]], "mean", rng)
    with pytest.raises(ValueError, match="stratum 0"):
        bootstrap_ci([[]], "mean", rng)
    with pytest.raises(ValueError, match="no strata"):
        bootstrap_ci([], "mean", rng)
    with pytest.raises(ValueError, match="unknown statistic"):
        bootstrap_ci([[1.0]], "mode", rng)
    with pytest.raises(ValueError, match="level"):
        bootstrap_ci([[1.0]], "mean", rng, level=1.5)
    with pytest.raises(ValueError, match="n_boot"):
        stratified_bootstrap([[1.0]], "mean", 0, rng)


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (47, 50), (1, 1)])
def test_binomial_ci_matches_scipy_exact(k: int, n: int) -> None:
    est = binomial_ci(k, n)
    ref = sps.binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    assert est.value == pytest.approx(k / n)
    assert est.lo == pytest.approx(ref.low, abs=1e-10)
    assert est.hi == pytest.approx(ref.high, abs=1e-10)


def test_binomial_ci_rejects_bad_counts() -> None:
    with pytest.raises(ValueError, match="successes"):
        binomial_ci(5, 3)
    with pytest.raises(ValueError, match="successes"):
        binomial_ci(0, 0)


def test_first_below_matches_loop() -> None:
    rng = np.random.default_rng(4)
    curves = np.cumprod(rng.uniform(0.6, 1.05, size=(50, 9)), axis=1) * 11.0
    got = first_below(curves, 0.5)
    for row, g in zip(curves, got, strict=True):
        expect = 9.0  # censored: n_experiments + 1
        for k in range(1, 9):
            if row[k] <= 0.5 * row[0]:
                expect = float(k)
                break
        assert g == expect
    with pytest.raises(ValueError, match="prior width"):
        first_below(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        first_below(np.array([[1.0, np.nan]]))


@pytest.mark.parametrize(("target", "expect"), [
    (5.0, 2.5),     # between 6 (after 2) and 4 (after 3): 2 + (6 - 5) / (6 - 4)
    (6.0, 2.0),     # exactly the point after 2 experiments
    (7.5, 1.25),    # between 8 (after 1) and 6 (after 2): 1 + (8 - 7.5) / (8 - 6)
    (11.0, 0.0),    # the prior already is at the target
    (3.0, 4.0),     # the last point
    (2.0, np.inf),  # never within the budget
])
def test_experiments_to_reach_by_hand(target: float, expect: float) -> None:
    curve = np.array([11.0, 8.0, 6.0, 4.0, 3.0])
    assert experiments_to_reach(curve, target) == pytest.approx(expect, abs=1e-12)


def test_experiments_to_reach_takes_the_first_crossing_per_row() -> None:
    # a non-monotone curve: it dips below the target after 1 experiment, rises, falls again
    curves = np.array([[10.0, 4.0, 7.0, 3.0], [10.0, 9.0, 9.0, 9.0]])
    got = experiments_to_reach(curves, np.array([5.0, 9.5]))
    np.testing.assert_allclose(got, [(10.0 - 5.0) / (10.0 - 4.0), 0.5], atol=1e-12)
    with pytest.raises(ValueError, match="targets"):
        experiments_to_reach(curves, np.array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="finite"):
        experiments_to_reach(np.array([1.0, np.nan]), 1.0)


def test_reach_estimates_hand_case() -> None:
    # one episode per object: every stratified resample is the sample itself, so the
    # interval collapses onto the value, which is computed by hand here.
    ref = [np.array([[10.0, 8.0, 6.0, 4.0, 2.0]]), np.array([[10.0, 6.0, 4.0, 4.0, 4.0]])]
    agent = [np.array([[10.0, 4.0, 2.0, 2.0, 2.0]]), np.array([[10.0, 6.0, 2.0, 2.0, 2.0]])]
    # reference final IQM of {2, 4} (n = 2: nothing trimmed) = 3; agent's IQM curve
    # [10, 5, 2, 2, 2] crosses 3 between 1 and 2 experiments: 1 + (5 - 3) / (5 - 2) = 5/3.
    exps, ratio = reach_estimates(ref, agent, np.random.default_rng(0),
                                  np.random.default_rng(1), n_boot=50)
    assert (exps.value, exps.lo, exps.hi) == pytest.approx((5 / 3, 5 / 3, 5 / 3))
    assert (ratio.value, ratio.lo, ratio.hi) == pytest.approx((5 / 12,) * 3)
    # the reference against itself needs its whole budget (its curve ends at the target)
    own, own_ratio = reach_estimates(ref, ref, np.random.default_rng(0),
                                     np.random.default_rng(0), n_boot=50)
    assert own.value == pytest.approx(4.0) and own_ratio.value == pytest.approx(1.0)
    # an agent that never comes down to 3 is censored
    slow = [np.array([[10.0, 9.0, 8.0, 7.0, 6.0]])] * 2
    never, never_ratio = reach_estimates(ref, slow, np.random.default_rng(0),
                                         np.random.default_rng(1), n_boot=50)
    assert np.isinf(never.value) and np.isinf(never.hi) and np.isinf(never_ratio.value)


def test_reach_interval_matches_a_brute_force_loop() -> None:
    """The replicates: a loop drawing one resample of each agent at a time, same streams."""
    rng = np.random.default_rng(7)
    ref = [np.sort(rng.uniform(1, 11, size=(3, 6)), axis=1)[:, ::-1] for _ in range(2)]
    agent = [np.sort(rng.uniform(0.5, 11, size=(3, 6)), axis=1)[:, ::-1] for _ in range(2)]
    n_boot = 400
    exps, _ = reach_estimates(ref, agent, np.random.default_rng(1), np.random.default_rng(2),
                              n_boot=n_boot)
    r1, r2 = np.random.default_rng(1), np.random.default_rng(2)
    idx_ref = [r1.integers(0, 3, size=(n_boot, 3)) for _ in ref]
    idx_own = [r2.integers(0, 3, size=(n_boot, 3)) for _ in agent]
    reps = []
    for b in range(n_boot):
        target = sps.trim_mean(np.concatenate([s[i[b]] for s, i in zip(ref, idx_ref,
                                                                        strict=True)])[:, -1],
                               0.25)
        curve = sps.trim_mean(np.concatenate([s[i[b]] for s, i in zip(agent, idx_own,
                                                                      strict=True)]), 0.25,
                              axis=0)
        k = next((k for k in range(6) if curve[k] <= target), None)
        if k is None:
            reps.append(6.0)
        elif k == 0:
            reps.append(0.0)
        else:
            reps.append(k - 1 + (curve[k - 1] - target) / (curve[k - 1] - curve[k]))
    lo, hi = np.quantile(reps, [0.025, 0.975])
    assert exps.lo == pytest.approx(lo, abs=1e-9)
    assert (np.isinf(exps.hi) and hi > 5) or exps.hi == pytest.approx(hi, abs=1e-9)
