"""training.stats against independent oracles: rliable's and scipy's own functions, brute-force
bootstrap loops, exact enumeration of all resamples, the analytic stratified bootstrap
variance, Monte Carlo coverage, and the Clopper-Pearson interval's defining tail equations."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from rliable import library, metrics
from scipy import stats as sps

from training.stats import (
    IndependentStratifiedBootstrap,
    StratifiedBootstrap,
    binomial_ci,
    experiments_to_reach,
    first_below,
    interval,
    iqm,
    iqm_points,
    iqm_ratio,
    probability_of_improvement,
    reach_estimates,
)


def _mean(x: np.ndarray) -> np.ndarray:
    return np.array([x.mean()])


def _iqm(x: np.ndarray) -> np.ndarray:
    return np.array([metrics.aggregate_iqm(x)])


def _own_iqm(x: np.ndarray) -> np.ndarray:
    return np.array([iqm(x)])  # equal to rliable's (tested below), without scipy's wrapper


# --- IQM --------------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 8, 9, 10, 13, 40, 101])
def test_iqm_matches_rliable_and_scipy(n: int) -> None:
    x = np.random.default_rng(n).standard_t(2, size=n)
    assert iqm(x) == pytest.approx(metrics.aggregate_iqm(x), rel=1e-12, abs=1e-12)
    assert iqm(x) == pytest.approx(sps.trim_mean(x, 0.25), rel=1e-12, abs=1e-12)


def test_iqm_by_hand_ignores_outliers() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 1e9])  # floor(8 / 4) = 2 cut each end
    assert iqm(x) == pytest.approx(4.5)


def test_iqm_points_is_rliables_iqm_at_each_point() -> None:
    x = np.random.default_rng(1).exponential(size=(5, 3, 2, 7))
    got = iqm_points(x)
    assert got.shape == (2, 7)
    for c, t in itertools.product(range(2), range(7)):
        assert got[c, t] == pytest.approx(metrics.aggregate_iqm(x[:, :, c, t]), rel=1e-12)


@pytest.mark.parametrize("bad", [[], [1.0, np.nan], [np.inf, 1.0]])
def test_iqm_rejects_bad_input(bad: list[float]) -> None:
    with pytest.raises(ValueError, match="iqm"):
        iqm(bad)


# --- the stratified bootstrap -----------------------------------------------------------------
def _brute_force_replicates(scores: np.ndarray, n_boot: int, rng: np.random.Generator,
                            stat) -> np.ndarray:
    """One replicate at a time, one draw at a time, stratum (column) by stratum."""
    n, m = scores.shape
    reps = np.empty(n_boot)
    for b in range(n_boot):
        pooled = [scores[rng.integers(n), j] for j in range(m) for _ in range(n)]
        reps[b] = stat(np.array(pooled))
    return reps


def test_replicates_match_a_brute_force_loop_in_distribution() -> None:
    rng = np.random.default_rng(5)
    scores = np.stack([rng.normal(0.0, 1.0, 6), rng.normal(4.0, 0.5, 6),
                       rng.normal(-2.0, 2.0, 6)], axis=1)  # 6 seeds x 3 objects
    ours = StratifiedBootstrap(scores, seed=np.random.default_rng(11)).apply(_own_iqm,
                                                                             2000)[:, 0]
    brute = _brute_force_replicates(scores, 2000, np.random.default_rng(12),
                                    lambda v: sps.trim_mean(v, 0.25))
    assert sps.ks_2samp(ours, brute).pvalue > 1e-3
    # and a resampling that ignored the objects would be detectably different
    pooled = scores.ravel()
    idx = np.random.default_rng(13).integers(0, pooled.size, (2000, pooled.size))
    unstratified = sps.trim_mean(pooled[idx], 0.25, axis=1)
    assert sps.ks_2samp(ours, unstratified).pvalue < 1e-3


def test_interval_matches_exact_enumeration() -> None:
    """Two objects of 3 seeds: all 27 x 27 equally likely resamples enumerated exactly."""
    a = np.array([0.0, 1.0, 5.0])
    b = np.array([10.0, 12.0, 20.0])
    exact = np.array([np.concatenate([a[list(ia)], b[list(ib)]]).mean()
                      for ia in itertools.product(range(3), repeat=3)
                      for ib in itertools.product(range(3), repeat=3)])
    value, lo, hi = interval(np.stack([a, b], axis=1), _mean, np.random.default_rng(0),
                             n_boot=40000)
    assert value[0] == pytest.approx(np.concatenate([a, b]).mean())
    # a lattice: the ends are its 2.5% and 97.5% quantiles in the CDF sense,
    # P(X < q) <= p <= P(X <= q), up to Monte Carlo error (sd ~0.0008)
    eps = 1e-9
    for q, p in [(lo[0], 0.025), (hi[0], 0.975)]:
        assert np.mean(exact < q - eps) <= p + 0.004
        assert np.mean(exact <= q + eps) >= p - 0.004


def test_bootstrap_variance_matches_analytic_stratified_value() -> None:
    """Var of the bootstrap mean = sum_s n var0_s / N^2 (var0: population variance)."""
    rng = np.random.default_rng(2)
    scores = np.stack([rng.normal(m, s, 6) for m, s in [(0, 1), (10, 3), (-5, 0.5)]], axis=1)
    analytic = sum(6 * np.var(scores[:, j]) for j in range(3)) / scores.size**2
    reps = StratifiedBootstrap(scores, seed=np.random.default_rng(3)).apply(_mean, 20000)
    assert reps.mean() == pytest.approx(scores.mean(), abs=4 * np.sqrt(analytic / 20000))
    assert reps.var() == pytest.approx(analytic, rel=0.05)


@pytest.mark.parametrize(("func", "means"), [(_mean, (0.0, 3.0, -2.0, 7.0)),
                                             (_own_iqm, (1.0, 1.0, 1.0, 1.0, 1.0))])
def test_interval_coverage_on_normal_data(func, means: tuple[float, ...]) -> None:
    """Monte Carlo: the 95% interval contains the true value in roughly 95% of data sets."""
    rng = np.random.default_rng(17)
    truth = float(np.mean(means))  # equal object sizes; the IQM of a normal is its mean
    trials, hits = 200, 0
    for _ in range(trials):
        scores = np.stack([rng.normal(m, 2.0, 10) for m in means], axis=1)
        _, lo, hi = interval(scores, func, rng, n_boot=400)
        hits += lo[0] <= truth <= hi[0]
    rate = hits / trials
    # binomial sd at 0.95 with 200 trials is 0.0154; percentile intervals undercover slightly
    assert 0.89 <= rate <= 0.99, rate


def test_whole_episodes_are_resampled() -> None:
    """Every episode's curve rises by exactly 1 from point 0 to point 1: a replicate made of
    whole curves keeps mean(point 1) - mean(point 0) = 1; point-by-point draws would not."""
    rng = np.random.default_rng(4)
    start = rng.normal(size=(5, 3, 1))
    curves = np.concatenate([start, start + 1.0], axis=2)  # (seeds, objects, 2 points)
    reps = StratifiedBootstrap(curves, seed=rng).apply(
        lambda c: c.mean(axis=(0, 1)), 500)
    np.testing.assert_allclose(reps[:, 1] - reps[:, 0], 1.0, atol=1e-12)
    assert reps[:, 0].std() > 0.05


@pytest.mark.filterwarnings("ignore:random_state is deprecated:FutureWarning")
def test_rliable_ignores_its_random_state() -> None:
    """Why StratifiedBootstrap overrides rliable's index draw: rliable's gives different
    intervals for the same random_state (it draws from numpy's global generator); ours are
    fixed by the generator. If rliable fixes this, its own class can replace the override."""
    x = np.random.default_rng(0).normal(size=(5, 4))
    theirs = [library.get_interval_estimates(
        {"a": x}, _iqm, reps=300, random_state=np.random.RandomState(1))[1]["a"]
        for _ in range(2)]
    assert not np.array_equal(theirs[0], theirs[1])
    ours = [interval(x, _iqm, np.random.default_rng(1), 300) for _ in range(2)]
    assert all(np.array_equal(u, v) for u, v in zip(ours[0], ours[1], strict=True))


def test_interval_rejects_bad_input() -> None:
    rng = np.random.default_rng(0)
    good = np.ones((3, 2))
    with pytest.raises(ValueError, match="finite"):
        interval(np.array([[1.0, np.nan]]), _mean, rng)
    with pytest.raises(ValueError, match="n_runs, n_tasks"):
        interval(np.ones(3), _mean, rng)
    with pytest.raises(ValueError, match="level"):
        interval(good, _mean, rng, level=1.5)
    with pytest.raises(ValueError, match="n_boot"):
        interval(good, _mean, rng, n_boot=0)
    with pytest.raises(ValueError, match="Generator"):
        interval(good, _mean, 3)
    with pytest.raises(ValueError, match="n_tasks"):
        interval((good, np.ones((3, 3))), lambda a, b: _mean(a), rng)


# --- probability of improvement ----------------------------------------------------------------
def test_probability_of_improvement_matches_rliable_and_a_pair_count() -> None:
    rng = np.random.default_rng(8)
    x = rng.integers(0, 4, size=(5, 3)).astype(float)  # small integers: many ties
    y = rng.integers(0, 4, size=(4, 3)).astype(float)
    got = float(probability_of_improvement(x, y))
    assert got == pytest.approx(metrics.probability_of_improvement(x, y), abs=1e-12)
    count = np.mean([np.mean([(a > b) + 0.5 * (a == b) for a in x[:, j] for b in y[:, j]])
                     for j in range(3)])
    assert got == pytest.approx(count, abs=1e-12)
    assert float(probability_of_improvement(x, x)) == 0.5
    cols = rng.normal(size=(4, 3, 6))
    other = rng.normal(size=(4, 3, 6))
    np.testing.assert_allclose(probability_of_improvement(cols, other), [
        metrics.probability_of_improvement(cols[..., c], other[..., c]) for c in range(6)],
        atol=1e-12)


def test_improvement_interval_matches_rliable_replicates_in_distribution() -> None:
    """The independent bootstrap of the PoI against a loop of rliable's PoI on independent
    stratified resamples drawn one at a time."""
    rng = np.random.default_rng(9)
    x, y = rng.normal(0.5, 1.0, size=(6, 3)), rng.normal(0.0, 1.0, size=(6, 3))
    ours = IndependentStratifiedBootstrap(x, y, seed=np.random.default_rng(1)).apply(
        lambda a, b: np.array([probability_of_improvement(a, b)]), 2000)[:, 0]
    loop = np.random.default_rng(2)
    brute = []
    for _ in range(500):
        ix, iy = loop.integers(0, 6, size=(6, 3)), loop.integers(0, 6, size=(6, 3))
        cols = np.arange(3)
        brute.append(metrics.probability_of_improvement(x[ix, cols], y[iy, cols]))
    assert sps.ks_2samp(ours, brute).pvalue > 1e-3


# --- Clopper-Pearson ---------------------------------------------------------------------------
@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (47, 50), (1, 1)])
def test_binomial_ci_solves_the_tail_equations(k: int, n: int) -> None:
    """Clopper-Pearson by definition: P(X >= k | lo) = 2.5% and P(X <= k | hi) = 2.5%."""
    est = binomial_ci(k, n)
    assert est.value == pytest.approx(k / n)
    if k == 0:
        assert est.lo == 0.0
    else:
        assert sps.binom.sf(k - 1, n, est.lo) == pytest.approx(0.025, abs=1e-9)
    if k == n:
        assert est.hi == 1.0
    else:
        assert sps.binom.cdf(k, n, est.hi) == pytest.approx(0.025, abs=1e-9)


def test_binomial_ci_rejects_bad_counts() -> None:
    with pytest.raises(ValueError, match="successes"):
        binomial_ci(5, 3)
    with pytest.raises(ValueError, match="successes"):
        binomial_ci(0, 0)


# --- halving and reaching a width --------------------------------------------------------------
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
    np.testing.assert_array_equal(first_below(curves.reshape(5, 10, 9)), got.reshape(5, 10))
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
    # one seed per object: every stratified resample is the sample itself, so the interval
    # collapses onto the value, which is computed by hand here.
    ref = np.array([[[10.0, 8.0, 6.0, 4.0, 2.0], [10.0, 6.0, 4.0, 4.0, 4.0]]])
    agent = np.array([[[10.0, 4.0, 2.0, 2.0, 2.0], [10.0, 6.0, 2.0, 2.0, 2.0]]])
    # reference final IQM of {2, 4} (n = 2: nothing trimmed) = 3; agent's IQM curve
    # [10, 5, 2, 2, 2] crosses 3 between 1 and 2 experiments: 1 + (5 - 3) / (5 - 2) = 5/3.
    exps, ratio = reach_estimates(ref, agent, np.random.default_rng(0), n_boot=50)
    assert (exps.value, exps.lo, exps.hi) == pytest.approx((5 / 3, 5 / 3, 5 / 3))
    assert (ratio.value, ratio.lo, ratio.hi) == pytest.approx((5 / 12,) * 3)
    # the reference against itself needs its whole budget (its curve ends at the target)
    own, own_ratio = reach_estimates(ref, ref, np.random.default_rng(0), n_boot=50)
    assert own.value == pytest.approx(4.0) and own_ratio.value == pytest.approx(1.0)
    # an agent that never comes down to 3 is censored
    slow = np.array([[[10.0, 9.0, 8.0, 7.0, 6.0]] * 2])
    never, never_ratio = reach_estimates(ref, slow, np.random.default_rng(0), n_boot=50)
    assert np.isinf(never.value) and np.isinf(never.hi) and np.isinf(never_ratio.value)


def test_reach_interval_matches_a_brute_force_loop() -> None:
    """The replicates: a loop drawing, per replicate, the reference's and then the agent's
    resample (whole curves, within each object) from the same generator, with scipy's
    trim_mean and the crossing computed by hand."""
    rng = np.random.default_rng(7)
    ref = np.sort(rng.uniform(1, 11, size=(3, 2, 6)), axis=2)[..., ::-1]
    agent = np.sort(rng.uniform(0.5, 11, size=(3, 2, 6)), axis=2)[..., ::-1]
    n_boot = 400
    exps, _ = reach_estimates(ref, agent, np.random.default_rng(1), n_boot=n_boot)
    loop, cols, reps = np.random.default_rng(1), np.arange(2)[None, :], []
    for _ in range(n_boot):
        r = ref[loop.integers(0, 3, size=(3, 2)), cols]  # (3 seeds, 2 objects, 6)
        a = agent[loop.integers(0, 3, size=(3, 2)), cols]
        target = sps.trim_mean(r[..., -1].ravel(), 0.25)
        curve = sps.trim_mean(a.reshape(6, 6), 0.25, axis=0)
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


def test_iqm_ratio_against_its_definition_and_a_zero_reference() -> None:
    """The final score's ratio to the reference's: rliable's IQM of each over the other; a
    reference at zero gives NaN (value and bounds), not inf or a warning."""
    rng = np.random.default_rng(3)
    a, r = rng.uniform(0.2, 1.0, (3, 5)), rng.uniform(0.5, 1.5, (3, 5))
    want = metrics.aggregate_iqm(a) / metrics.aggregate_iqm(r)
    assert iqm_ratio(a, r)[0] == pytest.approx(want, rel=1e-12)
    with np.errstate(all="raise"):
        value, lo, hi = interval((a, np.zeros_like(r)), iqm_ratio, np.random.default_rng(0),
                                 n_boot=20)
    assert np.isnan(value[0]) and np.isnan(lo[0]) and np.isnan(hi[0])
