"""Tests of the credal algebra against independent oracles.

Oracles: scipy's HiGHS linear programs (expectations, reachable bounds, lower probabilities,
the Charnes-Cooper form of the generalised Bayes rule), brute force over the vertices of the
credal polytope and of the likelihood box (in floats and in mpmath arbitrary precision), and
brute force over all candidate intervals.
"""

from __future__ import annotations

import itertools

import mpmath
import numpy as np
import pytest
from scipy.optimize import linprog

from poke_gym.belief.credal import (
    credal_interval,
    expectation_bounds,
    lower_probability,
    make_reachable,
    possibility_expectation_bounds,
    posterior_bounds,
    posterior_bounds_log,
    validate_intervals,
)

HIGHS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
KINDS = ("reachable", "loose", "point", "vacuous", "mixed")


# ---------------------------------------------------------------------------------------------
# random credal sets
# ---------------------------------------------------------------------------------------------


def random_intervals(rng: np.random.Generator, n: int, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Valid probability intervals of the given kind (never via the code under test)."""
    p0 = rng.dirichlet(np.full(n, 0.7))
    if kind == "reachable":
        # Envelope of a few distributions: each one lies in the set and attains some bounds.
        ps = np.vstack([p0, rng.dirichlet(np.full(n, 0.7), size=int(rng.integers(1, 4)))])
        return ps.min(axis=0), ps.max(axis=0)
    if kind == "loose":
        # Contains p0; usually not reachable (an upper can exceed 1 - the others' lowers).
        lo = np.clip(p0 - rng.uniform(0, 0.3, n), 0, None)
        up = p0 + rng.uniform(0, 0.6, n)
        return lo, up
    if kind == "point":
        return p0.copy(), p0.copy()
    if kind == "vacuous":
        return np.zeros(n), np.ones(n)
    # mixed: some point masses, some zeros, some loose
    lo = p0 * rng.uniform(0, 1, n)
    up = p0 + rng.uniform(0, 0.2, n)
    pick = rng.random(n)
    lo[pick < 0.3] = p0[pick < 0.3]
    up[pick < 0.3] = p0[pick < 0.3]
    up[(pick > 0.8)] = 1.0
    return lo, up


def random_values(rng: np.random.Generator, n: int, d: int | None = None) -> np.ndarray:
    shape = (n,) if d is None else (n, d)
    if rng.random() < 0.4:
        return rng.integers(-2, 3, size=shape).astype(float)  # many ties
    return rng.normal(0, 3, size=shape)


def cases(seed: int, sizes: tuple[int, ...], per: int):
    rng = np.random.default_rng(seed)
    for n in sizes:
        for i in range(per):
            yield rng, n, KINDS[i % len(KINDS)]


# ---------------------------------------------------------------------------------------------
# LP oracles
# ---------------------------------------------------------------------------------------------


def lp_extreme(c: np.ndarray, lo: np.ndarray, up: np.ndarray, sense: int) -> float:
    """min (sense=+1) or max (sense=-1) of c . p over l <= p <= u, sum p = 1."""
    n = lo.size
    res = linprog(sense * c, A_eq=np.ones((1, n)), b_eq=[1.0],
                  bounds=list(zip(lo, up, strict=True)), method="highs", options=HIGHS)
    assert res.status == 0, res.message
    return float(c @ res.x)


def charnes_cooper(lo, up, num_lik, den_lik, b, sense):
    """Extreme of p_b num_lik_b / (den_lik . p) over the credal set (den_lik_b = num_lik_b).

    Charnes-Cooper: y = t p with t = 1 / (den_lik . p) > 0; the objective becomes linear,
    num_lik_b y_b, subject to den_lik . y = 1, t l <= y <= t u, sum y = t, y, t >= 0.
    """
    n = lo.size
    scale = den_lik.max()
    den = den_lik / scale
    c = np.zeros(n + 1)
    c[b] = den[b]
    a_eq = np.zeros((2, n + 1))
    a_eq[0, :n] = den
    a_eq[1, :n] = 1.0
    a_eq[1, n] = -1.0
    a_ub = np.zeros((2 * n, n + 1))
    a_ub[:n, :n] = np.eye(n)
    a_ub[:n, n] = -up
    a_ub[n:, :n] = -np.eye(n)
    a_ub[n:, n] = lo
    res = linprog(sense * c, A_ub=a_ub, b_ub=np.zeros(2 * n), A_eq=a_eq, b_eq=[1.0, 0.0],
                  bounds=[(0, None)] * (n + 1), method="highs", options=HIGHS)
    assert res.status == 0, res.message
    return float(c @ res.x)


# ---------------------------------------------------------------------------------------------
# expectations and reachability
# ---------------------------------------------------------------------------------------------


def test_expectation_bounds_vs_linprog():
    for rng, n, kind in cases(1, (1, 2, 3, 50), 40):
        lo, up = random_intervals(rng, n, kind)
        v = random_values(rng, n)
        e_lo, e_hi = expectation_bounds(v, lo, up)
        assert isinstance(e_lo, float) and isinstance(e_hi, float)
        tol = 1e-8 * (1 + np.abs(v).max())
        assert e_lo == pytest.approx(lp_extreme(v, lo, up, +1), abs=tol), (n, kind)
        assert e_hi == pytest.approx(lp_extreme(v, lo, up, -1), abs=tol), (n, kind)


def test_expectation_bounds_2d_vs_linprog():
    for rng, n, kind in cases(2, (1, 3, 50), 10):
        lo, up = random_intervals(rng, n, kind)
        v = random_values(rng, n, d=4)
        e_lo, e_hi = expectation_bounds(v, lo, up)
        assert e_lo.shape == (4,) and e_hi.shape == (4,)
        for col in range(4):
            tol = 1e-8 * (1 + np.abs(v).max())
            assert e_lo[col] == pytest.approx(lp_extreme(v[:, col], lo, up, +1), abs=tol)
            assert e_hi[col] == pytest.approx(lp_extreme(v[:, col], lo, up, -1), abs=tol)


def test_make_reachable_vs_linprog():
    for rng, n, kind in cases(3, (1, 2, 3, 50), 30):
        lo, up = random_intervals(rng, n, kind)
        lo_r, up_r = make_reachable(lo, up)
        # Spot-check a handful of coordinates for n = 50 to keep the run short.
        idx = range(n) if n <= 3 else rng.choice(n, 6, replace=False)
        for i in idx:
            e = np.zeros(n)
            e[i] = 1.0
            assert lo_r[i] == pytest.approx(lp_extreme(e, lo, up, +1), abs=1e-9)
            assert up_r[i] == pytest.approx(lp_extreme(e, lo, up, -1), abs=1e-9)


def test_lower_probability_vs_linprog():
    for rng, n, kind in cases(4, (1, 2, 3, 50), 20):
        lo, up = random_intervals(rng, n, kind)
        inside = rng.random(n) < 0.5
        exact = lp_extreme(inside.astype(float), lo, up, +1)
        got = lower_probability(inside, lo, up)
        if kind in ("reachable", "point", "vacuous"):
            assert got == pytest.approx(exact, abs=1e-9)
        assert got <= exact + 1e-9  # conservative for non-reachable intervals


def test_possibility_expectation_vs_linprog():
    """Credal set of a possibility measure: p(A) <= max_{k in A} pi_k for every event A."""
    rng = np.random.default_rng(5)
    for _ in range(40):
        n = int(rng.integers(1, 7))
        pi = rng.random(n)
        pi[rng.integers(n)] = 1.0
        pi[rng.random(n) < 0.2] = 0.0
        pi[rng.integers(n)] = 1.0
        v = random_values(rng, n)
        subsets = [s for r in range(1, n + 1) for s in itertools.combinations(range(n), r)]
        a_ub = np.zeros((len(subsets), n))
        for row, s in enumerate(subsets):
            a_ub[row, list(s)] = 1.0
        b_ub = np.array([pi[list(s)].max() for s in subsets])
        e_lo, e_hi = possibility_expectation_bounds(v, pi)
        for sense, got in ((1, e_lo), (-1, e_hi)):
            res = linprog(sense * v, A_ub=a_ub, b_ub=b_ub, A_eq=np.ones((1, n)), b_eq=[1.0],
                          bounds=[(0, None)] * n, method="highs", options=HIGHS)
            assert res.status == 0
            assert got == pytest.approx(float(v @ res.x), abs=1e-8 * (1 + np.abs(v).max()))


# ---------------------------------------------------------------------------------------------
# generalised Bayes rule
# ---------------------------------------------------------------------------------------------


def random_likelihoods(rng, n, zeros=False):
    lmin = np.exp(rng.uniform(-8, 2, n))
    lmax = lmin * np.exp(rng.uniform(0, 4, n))
    if rng.random() < 0.3:
        tie = rng.random(n) < 0.5  # ties in both bounds exercise the sort order
        lmax[tie] = lmax[0]
        lmin[tie] = np.minimum(lmin[tie], lmin[0])
    if zeros:
        lmin[rng.random(n) < 0.5] = 0.0
        z = rng.random(n) < 0.25
        lmin[z] = 0.0
        lmax[z] = 0.0
    return lmin, lmax


def test_posterior_bounds_vs_charnes_cooper():
    # Worst-case likelihoods: for fixed p the posterior of b, p_b L_b / (p_b L_b + R) with
    # R = sum_{k != b} p_k L_k >= 0, is non-decreasing in L_b and non-increasing in every other
    # L_k, so the upper bound takes L_b = lik_max_b, L_k = lik_min_k, and the lower bound
    # L_b = lik_min_b, L_k = lik_max_k. Over p it is then a linear-fractional program.
    for rng, n, kind in cases(6, (1, 2, 3, 50), 25):
        if n == 50 and kind != "loose" and rng.random() < 0.6:
            continue  # keep the LP count modest
        lo, up = random_intervals(rng, n, kind)
        lmin, lmax = random_likelihoods(rng, n)  # strictly positive: every denominator > 0
        p_lo, p_hi = posterior_bounds(lo, up, lmin, lmax)
        idx = range(n) if n <= 3 else rng.choice(n, 8, replace=False)
        for b in idx:
            l_up = lmin.copy()
            l_up[b] = lmax[b]
            l_lo = lmax.copy()
            l_lo[b] = lmin[b]
            want_hi = charnes_cooper(lo, up, l_up, l_up, b, -1)
            want_lo = charnes_cooper(lo, up, l_lo, l_lo, b, +1)
            assert p_hi[b] == pytest.approx(want_hi, rel=1e-7, abs=1e-10), (n, kind, b)
            assert p_lo[b] == pytest.approx(want_lo, rel=1e-7, abs=1e-10), (n, kind, b)


def polytope_vertices(lo: np.ndarray, up: np.ndarray) -> list[np.ndarray]:
    """All vertices of {l <= p <= u, sum p = 1}: n - 1 coordinates at a bound, one free."""
    n = lo.size
    out = []
    for free in range(n):
        others = [k for k in range(n) if k != free]
        for choice in itertools.product((0, 1), repeat=n - 1):
            p = np.empty(n)
            for k, c in zip(others, choice, strict=True):
                p[k] = up[k] if c else lo[k]
            p[free] = 1.0 - p[others].sum()
            if lo[free] - 1e-12 <= p[free] <= up[free] + 1e-12:
                p[free] = min(max(p[free], lo[free]), up[free])
                if abs(p[free]) < 1e-12:
                    p[free] = 0.0
                out.append(p)
    return out


def brute_force_posterior(lo, up, lmin, lmax):
    """Extremes over (credal vertex, likelihood-box vertex) pairs with D > 0.

    The posterior is linear-fractional in p for fixed L and in L for fixed p, so both extremes
    are attained at a pair of vertices.
    """
    n = lo.size
    best_lo = np.full(n, np.inf)
    best_hi = np.full(n, -np.inf)
    for p in polytope_vertices(lo, up):
        for pick in itertools.product((0, 1), repeat=n):
            lik = np.where(np.array(pick, dtype=bool), lmax, lmin)
            den = p @ lik
            if den <= 0:
                continue
            post = p * lik / den
            best_lo = np.minimum(best_lo, post)
            best_hi = np.maximum(best_hi, post)
    return best_lo, best_hi


def test_posterior_bounds_vs_vertex_brute_force():
    rng = np.random.default_rng(7)
    checked = 0
    for i in range(300):
        n = int(rng.integers(1, 5))
        lo, up = random_intervals(rng, n, KINDS[i % len(KINDS)])
        lmin, lmax = random_likelihoods(rng, n, zeros=rng.random() < 0.5)
        want_lo, want_hi = brute_force_posterior(lo, up, lmin, lmax)
        if not np.isfinite(want_hi).all():  # no pair with D > 0: must be refused
            with pytest.raises(ValueError, match="likelihood 0"):
                posterior_bounds(lo, up, lmin, lmax)
            continue
        got_lo, got_hi = posterior_bounds(lo, up, lmin, lmax)
        np.testing.assert_allclose(got_hi, want_hi, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(got_lo, want_lo, rtol=1e-9, atol=1e-12)
        checked += 1
    assert checked > 200


def test_posterior_bounds_log_extreme_range_vs_mpmath():
    """Log-likelihoods far below exp's range (1e-300 and much smaller) stay exact."""
    rng = np.random.default_rng(8)
    mpmath.mp.dps = 40
    for i in range(60):
        n = int(rng.integers(1, 5))
        lo, up = random_intervals(rng, n, KINDS[i % len(KINDS)])
        base = -rng.uniform(700, 1e5)
        llmin = base - rng.uniform(0, 1500, n)
        llmax = llmin + rng.uniform(0, 800, n)
        if rng.random() < 0.3:
            llmin[rng.random(n) < 0.4] = -np.inf
        got_lo, got_hi = posterior_bounds_log(lo, up, llmin, llmax)
        best_lo = [mpmath.mpf(2)] * n
        best_hi = [mpmath.mpf(-1)] * n
        for p in polytope_vertices(lo, up):
            for pick in itertools.product((0, 1), repeat=n):
                ll = np.where(np.array(pick, dtype=bool), llmax, llmin)
                terms = [mpmath.mpf(float(p[k])) * (mpmath.exp(mpmath.mpf(float(ll[k])))
                                                   if np.isfinite(ll[k]) else 0)
                         for k in range(n)]
                den = mpmath.fsum(terms)
                if den == 0:
                    continue
                for k in range(n):
                    r = terms[k] / den
                    best_lo[k] = min(best_lo[k], r)
                    best_hi[k] = max(best_hi[k], r)
        for k in range(n):
            assert got_hi[k] == pytest.approx(float(best_hi[k]), rel=1e-9, abs=1e-12)
            assert got_lo[k] == pytest.approx(float(best_lo[k]), rel=1e-9, abs=1e-12)


def test_posterior_bounds_analytic_cases():
    # Precise prior, precise likelihood: ordinary Bayes.
    p = np.array([0.2, 0.3, 0.5])
    lik = np.array([1.0, 2.0, 4.0])
    post_lo, post_hi = posterior_bounds(p, p, lik, lik)
    np.testing.assert_allclose(post_lo, p * lik / (p @ lik), rtol=1e-12)
    np.testing.assert_allclose(post_hi, p * lik / (p @ lik), rtol=1e-12)
    # Vacuous prior stays vacuous when every likelihood is positive.
    post_lo, post_hi = posterior_bounds(np.zeros(3), np.ones(3), lik, lik)
    np.testing.assert_allclose(post_lo, 0.0, atol=1e-15)
    np.testing.assert_allclose(post_hi, 1.0, rtol=1e-12)
    # A particle that cannot explain the observation gets posterior 0.
    post_lo, post_hi = posterior_bounds(p, p, np.array([0.0, 1.0, 1.0]), np.array([0.0, 1, 1]))
    assert post_hi[0] == 0.0 and post_lo[0] == 0.0
    assert post_lo[1] == pytest.approx(0.3 / 0.8) and post_hi[2] == pytest.approx(0.5 / 0.8)


# ---------------------------------------------------------------------------------------------
# credal interval
# ---------------------------------------------------------------------------------------------


def brute_force_interval(v, lo, up, level):
    best = None
    for a in np.unique(v):
        for b in np.unique(v):
            if b < a:
                continue
            inside = (v >= a) & (v <= b)
            lp = max(lo[inside].sum(), 1.0 - up[~inside].sum())
            if lp >= level:
                key = (b - a, a)
                if best is None or key < best[0]:
                    best = (key, (a, b))
    return best[1]


def test_credal_interval_vs_brute_force():
    for rng, n, kind in cases(9, (1, 2, 3, 50), 40):
        lo, up = random_intervals(rng, n, kind)
        v = random_values(rng, n)
        level = float(rng.choice([0.5, 0.9, 0.95, rng.uniform(0.05, 1.0)]))
        a, b = credal_interval(v, lo, up, level=level)
        want = brute_force_interval(v, lo, up, level)
        assert a in v and b in v
        inside = (v >= a) & (v <= b)
        assert max(lo[inside].sum(), 1 - up[~inside].sum()) >= level - 1e-12
        assert b - a == pytest.approx(want[1] - want[0], abs=1e-12), (n, kind, level)
        assert a == want[0], "ties broken by the smallest a"


def test_credal_interval_level_one_and_point_mass():
    v = np.array([3.0, 1.0, 2.0, 5.0])
    p = np.array([0.0, 0.25, 0.75, 0.0])
    assert credal_interval(v, p, p, level=0.7) == (2.0, 2.0)
    assert credal_interval(v, p, p, level=0.8) == (1.0, 2.0)
    assert credal_interval(v, np.zeros(4), np.ones(4), level=1.0) == (1.0, 5.0)


# ---------------------------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------------------------


BAD_INTERVALS = [
    ([0.6, 0.2], [0.5, 0.6], r"lower > upper at index 0"),
    ([0.6, 0.6], [0.7, 0.7], r"sum of lower"),
    ([0.1, 0.1], [0.3, 0.3], r"sum of upper"),
    ([0.2, -0.1], [0.5, 1.0], r"lower is negative at index 1"),
    ([0.0, 0.0], [1.0, -0.5], r"upper is negative at index 1"),
    ([0.0, np.nan], [1.0, 1.0], r"lower is not finite .* index 1"),
    ([0.0, 0.0], [np.inf, 1.0], r"upper is not finite .* index 0"),
    ([0.0, 0.0], [1.0, 1.0, 1.0], r"shape mismatch"),
    ([], [], r"empty"),
    ([[0.5, 0.5]], [[0.5, 0.5]], r"1-D"),
    (["a", 0.5], [1.0, 1.0], r"lower: not convertible"),
]


@pytest.mark.parametrize(("lo", "up", "msg"), BAD_INTERVALS)
def test_invalid_intervals_raise(lo, up, msg):
    with pytest.raises(ValueError, match=msg):
        validate_intervals(lo, up)
    with pytest.raises(ValueError, match=msg):
        expectation_bounds(np.zeros(2), lo, up)
    with pytest.raises(ValueError, match=msg):
        make_reachable(lo, up)


def test_invalid_arguments_raise():
    lo, up = np.array([0.2, 0.3]), np.array([0.6, 0.7])
    with pytest.raises(ValueError, match="values: expected shape"):
        expectation_bounds(np.zeros(3), lo, up)
    with pytest.raises(ValueError, match=r"values: not finite .* index 1"):
        expectation_bounds(np.array([0.0, np.nan]), lo, up)
    with pytest.raises(ValueError, match="values: expected shape"):
        credal_interval(np.zeros((2, 2)), lo, up)
    for level in (0.0, 1.5, float("nan"), "x"):
        with pytest.raises(ValueError, match="level"):
            credal_interval(np.zeros(2), lo, up, level=level)
    with pytest.raises(ValueError, match="lik_min > lik_max at index 1"):
        posterior_bounds(lo, up, [1.0, 2.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="lik_max: must be finite and non-negative, index 0"):
        posterior_bounds(lo, up, [0.0, 0.0], [-1.0, 1.0])
    with pytest.raises(ValueError, match="lik_min: must be finite"):
        posterior_bounds(lo, up, [np.nan, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="lik_min: expected shape"):
        posterior_bounds(lo, up, [0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="loglik_max: NaN or \\+inf at index 1"):
        posterior_bounds_log(lo, up, [0.0, 0.0], [0.0, np.inf])
    with pytest.raises(ValueError, match="loglik_min > loglik_max at index 0"):
        posterior_bounds_log(lo, up, [1.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="likelihood 0"):
        posterior_bounds(lo, up, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="likelihood 0"):  # only a particle of probability 0
        posterior_bounds([1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="contour: maximum must be 1"):
        possibility_expectation_bounds(np.zeros(2), [0.5, 0.2])
    with pytest.raises(ValueError, match="contour: must be finite"):
        possibility_expectation_bounds(np.zeros(2), [1.0, np.nan])
    with pytest.raises(ValueError, match="inside"):
        lower_probability([1, 0], lo, up)


def test_tolerance_repairs_enlarge_and_inputs_untouched():
    lo = np.array([0.5 + 5e-10, 0.5])  # sum of lower 1 + 5e-10: within tolerance
    up = np.array([0.5, 0.6])  # lower > upper at index 0 by 5e-10: within tolerance
    lo_c, up_c = lo.copy(), up.copy()
    lo2, up2 = validate_intervals(lo, up)
    np.testing.assert_array_equal(lo, lo_c)
    np.testing.assert_array_equal(up, up_c)
    assert np.all(lo2 <= lo) and np.all(up2 >= up)  # repairs only enlarge the set
    assert np.all(lo2 <= up2) and lo2.sum() <= 1.0 + 1e-15
