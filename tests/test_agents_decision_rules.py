"""Tests of the decision rules under imprecise probability (agents/decision_rules.py and the
modules it gathers: rule_inputs, dominance_relations, e_admissibility).

Oracles, all independent of the code under test:

- the published example of Troffaes (2007), with the sets derived by hand (below);
- brute-force vertex enumeration of polytopes written here in H-representation from the
  *definitions* (intervals as boxes, a possibility distribution as ``p(A) <= max_A pi`` for
  every one of the 2^n - 1 events A): lower/upper expectations are minima/maxima over the
  vertices, a pairwise dominance is a minimum over vertices, and an act is E-admissible iff the
  polytope ``credal ∩ {E_p[u_b - u_a] <= 0 for all b}`` has a vertex;
- for two states, a dense grid over P(state 1) and the exact breakpoints of the piecewise
  linear envelope.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

import agents.e_admissibility as e_admissibility
from agents.decision_rules import (
    RULES,
    CredalSet,
    act_bounds,
    admissible,
    as_credal,
    choose,
    choose_from_bounds,
    e_admissibility_margins,
    e_admissible,
    gamma_maximax,
    gamma_maximin,
    hurwicz,
    interval_dominance,
    interval_extreme_points,
    maximal,
)

FEAS = 1e-9

# ---------------------------------------------------------------------------------------------
# the oracle: brute-force vertex enumeration
# ---------------------------------------------------------------------------------------------


def polytope_vertices(a_ub: np.ndarray, b_ub: np.ndarray) -> np.ndarray:
    """Vertices of ``{p : a_ub p <= b_ub, sum p = 1}`` by trying every set of n - 1 rows.

    a_ub (m, n), b_ub (m,). Returns (k, n), k = 0 for an empty polytope. Brute force, batched.
    """
    m, n = a_ub.shape
    if n == 1:
        p = np.ones((1, 1))
        return p if np.all(a_ub @ p[0] <= b_ub + FEAS) else np.zeros((0, 1))
    combos = np.array(list(itertools.combinations(range(m), n - 1)), dtype=np.intp)
    mats = np.concatenate((a_ub[combos], np.ones((combos.shape[0], 1, n))), axis=1)
    rhs = np.concatenate((b_ub[combos], np.ones((combos.shape[0], 1))), axis=1)
    det = np.linalg.det(mats)
    ok = np.abs(det) > 1e-10
    if not ok.any():
        return np.zeros((0, n))
    sol = np.linalg.solve(mats[ok], rhs[ok][..., None])[..., 0]
    feas = np.all(sol @ a_ub.T <= b_ub + FEAS, axis=1)
    return sol[feas]


def interval_h(lo: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = lo.size
    eye = np.eye(n)
    return np.vstack((eye, -eye)), np.concatenate((up, -lo))


def possibility_h(pi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p(A) <= max_{s in A} pi_s for every non-empty event A, and p >= 0."""
    n = pi.size
    rows, rhs = [], []
    for mask in itertools.product((0, 1), repeat=n):
        m = np.array(mask, dtype=bool)
        if m.any():
            rows.append(m.astype(float))
            rhs.append(pi[m].max())
    rows.extend(-np.eye(n))
    rhs.extend(np.zeros(n))
    return np.array(rows), np.array(rhs)


def oracle_bounds(u: np.ndarray, verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    e = verts @ u.T
    return e.min(axis=0), e.max(axis=0)


def oracle_maximal(u: np.ndarray, verts: np.ndarray) -> np.ndarray:
    e = verts @ u.T  # (k, n_acts)
    d = np.min(e[:, None, :] - e[:, :, None], axis=0)  # d[a, b] = lower E[u_b - u_a]
    np.fill_diagonal(d, 0.0)
    return ~np.any(d > FEAS, axis=1)


def oracle_e_admissible(u: np.ndarray, a_ub: np.ndarray, b_ub: np.ndarray) -> np.ndarray:
    """a E-admissible iff credal ∩ {(u_b - u_a) p <= 0 for all b} has a vertex."""
    out = np.zeros(u.shape[0], dtype=bool)
    for a in range(u.shape[0]):
        g = np.delete(u, a, axis=0) - u[a]
        verts = polytope_vertices(np.vstack((a_ub, g)), np.concatenate((b_ub, np.zeros(len(g)))))
        out[a] = verts.shape[0] > 0
    return out


def random_intervals(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    p0 = rng.dirichlet(np.full(n, 0.8))
    lo = np.clip(p0 - rng.uniform(0.0, 0.3, n), 0.0, None)
    up = np.minimum(p0 + rng.uniform(0.0, 0.3, n), 1.0)
    if rng.random() < 0.15:  # some point probabilities
        k = rng.integers(n)
        lo[k] = up[k] = p0[k]
    return lo, up


def random_contour(rng: np.random.Generator, n: int) -> np.ndarray:
    pi = rng.uniform(0.0, 1.0, n)
    pi[rng.integers(n)] = 1.0
    return pi


def random_case(rng: np.random.Generator, kind: str, n: int
                ) -> tuple[CredalSet, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """A credal set, its vertices (oracle) and its H-representation (None for point lists)."""
    if kind == "intervals":
        lo, up = random_intervals(rng, n)
        a_ub, b_ub = interval_h(lo, up)
        return CredalSet.from_intervals(lo, up), polytope_vertices(a_ub, b_ub), a_ub, b_ub
    if kind == "possibility":
        pi = random_contour(rng, n)
        a_ub, b_ub = possibility_h(pi)
        return CredalSet.from_possibility(pi), polytope_vertices(a_ub, b_ub), a_ub, b_ub
    pts = rng.dirichlet(np.full(n, 0.7), size=int(rng.integers(1, 5)))
    return CredalSet.from_extreme_points(pts), pts, None, None


def oracle_e_admissible_any(u, verts, a_ub, b_ub) -> np.ndarray:
    if a_ub is not None:
        return oracle_e_admissible(u, a_ub, b_ub)
    # Point list: work on the mixture weights lambda (simplex), utilities u @ verts.T.
    k = verts.shape[0]
    return oracle_e_admissible(u @ verts.T, -np.eye(k), np.zeros(k))


# ---------------------------------------------------------------------------------------------
# the published example
# ---------------------------------------------------------------------------------------------

TROFFAES_U = np.array([[4.0, 0.0], [0.0, 4.0], [3.0, 2.0], [0.5, 3.0], [2.35, 2.35], [4.1, -0.3]])
TROFFAES_LO = np.array([0.28, 0.30])
TROFFAES_UP = np.array([0.70, 0.72])


def test_troffaes_2007_example():
    """Troffaes (2007), "Decision making under uncertainty using imprecise probabilities",
    IJAR 45(1):17-29, numerical example: two states, P(state 1) = p in [0.28, 0.70], six acts
    with gains (state 1, state 2) d1 (4, 0), d2 (0, 4), d3 (3, 2), d4 (1/2, 3),
    d5 (47/20, 47/20), d6 (41/10, -3/10). (The acts and the interval as in the doctest of
    Troffaes' own library improb, docs/decision/opt.rst, which asserts the maximal set
    {d1, d2, d3, d5}; the paper's text itself could not be retrieved here, so every set below
    is derived by hand from the lines E_p[d]:)

    d1 = 4p in [1.12, 2.80]; d2 = 4 - 4p in [1.20, 2.88]; d3 = 2 + p in [2.28, 2.70];
    d4 = 3 - 2.5p in [1.25, 2.30]; d5 = 2.35; d6 = 4.4p - 0.3 in [0.932, 2.78].
    - Gamma-maximin: d5 (2.35 is the highest lower bound); Gamma-maximax: d2 (2.88).
    - Interval dominance: only d4 has an upper bound (2.30) below a lower bound (d5's 2.35):
      {d1, d2, d3, d5, d6}.
    - Maximality: d1 - d6 = (-0.1, 0.3) has lower expectation 0.3 - 0.4 * 0.70 = 0.02 > 0,
      so d6 goes although its upper bound beats every lower bound: {d1, d2, d3, d5}.
    - E-admissibility: the upper envelope is d2 on [0.28, 0.40], d3 on [0.40, 2/3], d1 on
      [2/3, 0.70]; d5 (flat 2.35) is below it everywhere (d3 is 2.35 only at p = 0.35, where d2
      is 2.6): {d1, d2, d3}.
    So E-admissible ⊂ maximal ⊂ interval-undominated strictly, and Gamma-maximin (d5) is
    maximal but not E-admissible.
    """
    want_id = np.array([1, 1, 1, 0, 1, 1], dtype=bool)
    want_max = np.array([1, 1, 1, 0, 1, 0], dtype=bool)
    want_e = np.array([1, 1, 1, 0, 0, 0], dtype=bool)
    by_intervals = CredalSet.from_intervals(TROFFAES_LO, TROFFAES_UP)
    by_points = CredalSet.from_extreme_points([[0.28, 0.72], [0.70, 0.30]])
    for cs in (by_intervals, by_points):
        lo, hi = act_bounds(TROFFAES_U, cs)
        np.testing.assert_allclose(lo, [1.12, 1.20, 2.28, 1.25, 2.35, 0.932], atol=1e-12)
        np.testing.assert_allclose(hi, [2.80, 2.88, 2.70, 2.30, 2.35, 2.78], atol=1e-12)
        np.testing.assert_array_equal(interval_dominance(lo, hi), want_id)
        np.testing.assert_array_equal(maximal(TROFFAES_U, cs), want_max)
        np.testing.assert_array_equal(e_admissible(TROFFAES_U, cs), want_e)
        np.testing.assert_array_equal(e_admissible(TROFFAES_U, cs, prefilter=False), want_e)
        assert gamma_maximin(TROFFAES_U, cs) == 4
        assert gamma_maximax(TROFFAES_U, cs) == 1
        np.testing.assert_array_equal(admissible(TROFFAES_U, cs, rule="interval_dominance"),
                                      want_id)
    # The (lower, upper) call form of the brief.
    assert gamma_maximin(TROFFAES_U, TROFFAES_LO, TROFFAES_UP) == 4
    np.testing.assert_array_equal(maximal(TROFFAES_U, TROFFAES_LO, TROFFAES_UP), want_max)
    # Hurwicz with alpha = 1/2 is the highest midpoint: d3 (2.49) beats d1 (1.96), d2 (2.04).
    assert hurwicz(TROFFAES_U, TROFFAES_LO, TROFFAES_UP, 0.5) == 2


def test_troffaes_margins_against_breakpoints():
    """E-admissibility margins max_p min_b E_p[u_a - u_b] against the exact maximum of a
    concave piecewise-linear function of p = P(state 1): it lies at an end point of [0.28,
    0.70] or where two of the lines u_a - u_b cross."""
    u = TROFFAES_U
    margins = e_admissibility_margins(u, TROFFAES_LO, TROFFAES_UP)
    margins_cg = e_admissibility_margins(u, TROFFAES_LO, TROFFAES_UP, method="cg")
    for a in range(u.shape[0]):
        g = u[a] - np.delete(u, a, axis=0)  # rows: (g1, g2), E_p = g1 p + g2 (1 - p)
        slope, icpt = g[:, 0] - g[:, 1], g[:, 1]
        cand = [0.28, 0.70]
        for i, j in itertools.combinations(range(len(g)), 2):
            if slope[i] != slope[j]:
                x = (icpt[j] - icpt[i]) / (slope[i] - slope[j])
                if 0.28 <= x <= 0.70:
                    cand.append(x)
        cand = np.array(cand)
        best = np.max(np.min(slope[:, None] * cand[None, :] + icpt[:, None], axis=0))
        assert margins[a] == pytest.approx(best, abs=1e-9)
        assert margins_cg[a] == pytest.approx(best, abs=1e-9)


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
def test_troffaes_invariant_to_affine_utilities(scale):
    """Positive scaling and a shift change no rule (checked against the hand-derived sets)."""
    u = scale * TROFFAES_U + 17.0 * scale
    cs = CredalSet.from_intervals(TROFFAES_LO, TROFFAES_UP)
    np.testing.assert_array_equal(maximal(u, cs), [1, 1, 1, 0, 1, 0])
    np.testing.assert_array_equal(e_admissible(u, cs), [1, 1, 1, 0, 0, 0])
    assert gamma_maximin(u, cs) == 4
    assert gamma_maximax(u, cs) == 1


# ---------------------------------------------------------------------------------------------
# random cases against the brute-force oracle
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["intervals", "possibility", "extreme_points"])
def test_rules_against_vertex_enumeration(kind):
    rng = np.random.default_rng({"intervals": 1, "possibility": 2, "extreme_points": 3}[kind])
    for _ in range(30):
        n = int(rng.integers(2, 5))
        n_acts = int(rng.integers(1, 7))
        cs, verts, a_ub, b_ub = random_case(rng, kind, n)
        u = rng.normal(size=(n_acts, n))
        lo_o, hi_o = oracle_bounds(u, verts)
        lo, hi = act_bounds(u, cs)
        np.testing.assert_allclose(lo, lo_o, atol=1e-9)
        np.testing.assert_allclose(hi, hi_o, atol=1e-9)
        np.testing.assert_array_equal(interval_dominance(lo, hi), hi_o >= lo_o.max() - 1e-12)
        np.testing.assert_array_equal(maximal(u, cs), oracle_maximal(u, verts))
        want_e = oracle_e_admissible_any(u, verts, a_ub, b_ub)
        np.testing.assert_array_equal(e_admissible(u, cs), want_e)
        np.testing.assert_array_equal(e_admissible(u, cs, prefilter=False), want_e)
        np.testing.assert_array_equal(e_admissible(u, cs, method="lp", prefilter=False), want_e)
        assert gamma_maximin(u, cs) == int(np.argmax(lo_o))
        assert gamma_maximax(u, cs) == int(np.argmax(hi_o))
        alpha = float(rng.uniform())
        assert hurwicz(u, cs, alpha=alpha) == int(np.argmax(alpha * lo_o + (1 - alpha) * hi_o))


def test_nesting_on_random_cases():
    """E-admissible ⊆ maximal ⊆ interval-undominated, Gamma-maximin ∈ maximal,
    Gamma-maximax ∈ E-admissible, no set empty: 240 random cases of all three kinds, some with
    exact ties (integer utilities)."""
    rng = np.random.default_rng(7)
    strict_e_max = strict_max_id = 0
    for case in range(240):
        kind = ("intervals", "possibility", "extreme_points")[case % 3]
        n = int(rng.integers(2, 7))
        n_acts = int(rng.integers(2, 9))
        if kind == "intervals":
            cs = CredalSet.from_intervals(*random_intervals(rng, n))
        elif kind == "possibility":
            cs = CredalSet.from_possibility(random_contour(rng, n))
        else:
            cs = CredalSet.from_extreme_points(
                rng.dirichlet(np.ones(n), size=int(rng.integers(1, 6))))
        u = rng.integers(-3, 4, size=(n_acts, n)).astype(float) if case % 5 == 0 else \
            rng.normal(size=(n_acts, n))
        lo, hi = act_bounds(u, cs)
        ida = interval_dominance(lo, hi)
        mx = maximal(u, cs)
        ea = e_admissible(u, cs)
        assert ea.any()
        assert np.all(~ea | mx), "E-admissible not maximal"
        assert np.all(~mx | ida), "maximal not interval-undominated"
        assert mx[gamma_maximin(u, cs)]
        assert ea[gamma_maximax(u, cs)]
        strict_e_max += int(mx.sum() > ea.sum())
        strict_max_id += int(ida.sum() > mx.sum())
    assert strict_e_max > 10 and strict_max_id > 10  # the inclusions are often strict


def test_many_states_against_scipy_lp():
    """300 states, 12 acts with act-specific offsets (a mix of admissible and not): the
    column-generation answer against an E-admissibility LP written here (p-space, HiGHS)."""
    rng = np.random.default_rng(17)
    n, n_acts = 300, 12
    n_strict = 0
    for _ in range(4):
        u = 0.5 * rng.normal(size=(n_acts, 1)) + rng.normal(size=(n_acts, n))
        lo = 0.6 * rng.dirichlet(np.ones(n))
        up = 2.5 * lo + 2e-3
        want = np.zeros(n_acts, dtype=bool)
        for a in range(n_acts):
            g = np.delete(u, a, axis=0) - u[a]
            c = np.r_[np.zeros(n), -1.0]
            res = linprog(c, A_ub=np.c_[g, np.ones(n_acts - 1)], b_ub=np.zeros(n_acts - 1),
                          A_eq=np.r_[np.ones(n), 0.0][None, :], b_eq=[1.0],
                          bounds=[*zip(lo, up, strict=True), (None, None)], method="highs")
            assert res.status == 0
            want[a] = -res.fun >= -1e-9
        np.testing.assert_array_equal(e_admissible(u, lo, up), want)
        n_strict += int(want.sum() < n_acts)
    assert n_strict >= 3


def test_column_generation_fallback(monkeypatch):
    """With one column-generation round only, undecided acts go to the full LP: still exact."""
    monkeypatch.setattr(e_admissibility, "_CG_MAX_ITER", 1)
    rng = np.random.default_rng(19)
    for kind in ("intervals", "possibility", "extreme_points"):
        for _ in range(10):
            cs, verts, a_ub, b_ub = random_case(rng, kind, 3)
            u = rng.normal(size=(5, 3))
            np.testing.assert_array_equal(e_admissible(u, cs, prefilter=False),
                                          oracle_e_admissible_any(u, verts, a_ub, b_ub))


@pytest.mark.parametrize("kind", ["intervals", "possibility", "extreme_points"])
def test_maximising_member_against_vertices(kind):
    rng = np.random.default_rng(23)
    for _ in range(30):
        n = int(rng.integers(1, 5))
        cs, verts, a_ub, b_ub = random_case(rng, kind, n)
        w = rng.normal(size=n)
        p = cs.maximising_member(w)
        assert p.sum() == pytest.approx(1.0, abs=1e-12)
        assert w @ p == pytest.approx(np.max(verts @ w), abs=1e-12)
        if a_ub is not None:
            assert np.all(a_ub @ p <= b_ub + 1e-12)  # a member of the set as defined


def test_two_states_dense_grid():
    """Two states: an act that is optimal at some grid value of p = P(state 1) is E-admissible,
    and an E-admissible act is within the grid's resolution of optimal at some grid value."""
    rng = np.random.default_rng(11)
    for _ in range(60):
        lo, up = random_intervals(rng, 2)
        p_lo, p_hi = max(lo[0], 1 - up[1]), min(up[0], 1 - lo[1])  # the reachable range of p
        grid = np.linspace(p_lo, p_hi, 4001)
        u = rng.normal(size=(int(rng.integers(2, 8)), 2))
        e = np.outer(grid, u[:, 0]) + np.outer(1 - grid, u[:, 1])  # (grid, acts)
        best = e.max(axis=1, keepdims=True)
        ea = e_admissible(u, lo, up)
        assert np.all(ea[np.unique(np.argmax(e, axis=1))])
        step = (p_hi - p_lo) / 4000 * np.abs(u[:, 0] - u[:, 1]).max() * 2 + 1e-12
        near = np.any(e >= best - step, axis=0)
        assert np.all(near[ea])


def test_interval_extreme_points_against_enumeration():
    rng = np.random.default_rng(5)
    for _ in range(40):
        n = int(rng.integers(1, 6))
        lo, up = random_intervals(rng, n)
        got = interval_extreme_points(lo, up)
        want = polytope_vertices(*interval_h(lo, up))
        want = np.unique(np.round(want, 9), axis=0)
        np.testing.assert_allclose(np.unique(np.round(got, 9), axis=0), want, atol=1e-9)


def test_extreme_point_form_matches_interval_form():
    """The same set given as intervals and as its (oracle-enumerated) vertices: same answers."""
    rng = np.random.default_rng(9)
    for _ in range(20):
        n = int(rng.integers(2, 5))
        lo, up = random_intervals(rng, n)
        verts = polytope_vertices(*interval_h(lo, up))
        by_i, by_p = CredalSet.from_intervals(lo, up), CredalSet.from_extreme_points(verts)
        u = rng.normal(size=(5, n))
        for rule in RULES:
            np.testing.assert_array_equal(admissible(u, by_i, rule=rule),
                                          admissible(u, by_p, rule=rule))
            assert choose(u, by_i, rule=rule) == choose(u, by_p, rule=rule)


# ---------------------------------------------------------------------------------------------
# ties, tie-breaks, determinism
# ---------------------------------------------------------------------------------------------


def test_identical_acts_tie_to_lowest_index():
    u = np.vstack((TROFFAES_U[[0, 1]], TROFFAES_U[[2]], TROFFAES_U[[2]]))  # acts 2 and 3 equal
    for rule in RULES:
        mask = admissible(u, TROFFAES_LO, TROFFAES_UP, rule=rule)
        assert mask[2] == mask[3], rule
        assert choose(u, TROFFAES_LO, TROFFAES_UP, rule=rule) != 3, rule
    assert choose(u, TROFFAES_LO, TROFFAES_UP, rule="maximality") == 2  # best midpoint 2.49


def test_tie_breaks_against_oracle_bounds():
    """Among the admitted acts, "midpoint" picks the highest (lo + hi) / 2, "lower" the highest
    lower bound, "index" the lowest index (bounds from the vertex oracle)."""
    rng = np.random.default_rng(13)
    for _ in range(25):
        lo_p, up_p = random_intervals(rng, 3)
        verts = polytope_vertices(*interval_h(lo_p, up_p))
        u = rng.normal(size=(6, 3))
        lo, hi = oracle_bounds(u, verts)
        for rule in ("maximality", "e_admissibility", "interval_dominance"):
            idx = np.flatnonzero(admissible(u, lo_p, up_p, rule=rule))
            mid = 0.5 * (lo + hi)
            assert choose(u, lo_p, up_p, rule=rule) == idx[np.argmax(mid[idx])]
            assert choose(u, lo_p, up_p, rule=rule, tie_break="lower") == idx[np.argmax(lo[idx])]
            assert choose(u, lo_p, up_p, rule=rule, tie_break="index") == idx[0]


def test_choose_from_bounds():
    lo = np.array([1.0, 2.0, 0.5, 1.9])
    hi = np.array([1.5, 2.2, 3.0, 2.6])
    assert choose_from_bounds(lo, hi) == 1  # highest lower bound
    assert choose_from_bounds(lo, hi, rule="gamma_maximax") == 2
    # Interval dominance drops act 0 (1.5 < 2.0); best midpoint of the rest: act 3 (2.25).
    assert choose_from_bounds(lo, hi, rule="interval_dominance") == 3
    np.testing.assert_array_equal(interval_dominance(lo, hi), [False, True, True, True])
    with pytest.raises(ValueError, match="need the utilities"):
        choose_from_bounds(lo, hi, rule="maximality")


def test_single_act_and_constant_utilities():
    cs = CredalSet.from_intervals([0.2, 0.3, 0.1], [0.6, 0.6, 0.5])
    for rule in RULES:
        assert choose(np.array([[1.0, -2.0, 0.5]]), cs, rule=rule) == 0
        np.testing.assert_array_equal(admissible(np.full((3, 3), 2.0), cs, rule=rule), True)
        assert choose(np.full((3, 3), 2.0), cs, rule=rule) == 0


def test_deterministic_and_no_aliasing():
    rng = np.random.default_rng(21)
    lo, up = random_intervals(rng, 4)
    u = rng.normal(size=(7, 4))
    cs = CredalSet.from_intervals(lo, up)
    first = [choose(u, cs, rule=r) for r in RULES]
    lo[:] = 0.0  # the caller's arrays are copied, so this changes nothing
    assert [choose(u.copy(), cs, rule=r) for r in RULES] == first
    with pytest.raises(ValueError):
        cs.lower[0] = 0.5  # read-only


# ---------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------


def test_validation_errors():
    cs = CredalSet.from_intervals(TROFFAES_LO, TROFFAES_UP)
    bad = TROFFAES_U.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"utilities: not finite .* act 3, state 1"):
        maximal(bad, cs)
    with pytest.raises(ValueError, match="utilities: expected shape"):
        e_admissible(np.ones((3, 4)), cs)
    with pytest.raises(ValueError, match="utilities: expected shape"):
        choose(np.ones(2), cs)
    with pytest.raises(ValueError, match="empty credal set"):
        CredalSet.from_intervals([0.6, 0.6], [0.9, 0.9])
    with pytest.raises(ValueError, match="empty credal set"):
        CredalSet.from_intervals([0.1, 0.1], [0.3, 0.4])
    with pytest.raises(ValueError, match="empty credal set"):
        CredalSet.from_extreme_points(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="empty credal set"):
        CredalSet.from_possibility([0.5, 0.2])
    with pytest.raises(ValueError, match="empty credal set"):
        gamma_maximin(TROFFAES_U, [0.8, 0.8], [0.9, 0.9])
    with pytest.raises(ValueError, match="sums to"):
        CredalSet.from_extreme_points([[0.5, 0.4]])
    with pytest.raises(ValueError, match="negative"):
        CredalSet.from_extreme_points([[1.5, -0.5]])
    with pytest.raises(ValueError, match="lower > upper"):
        CredalSet.from_intervals([0.6, 0.2], [0.5, 0.8])
    with pytest.raises(ValueError, match="lower_exp > upper_exp"):
        interval_dominance([1.0, 2.0], [1.5, 1.0])
    with pytest.raises(ValueError, match="not finite"):
        interval_dominance([1.0, np.nan], [1.5, 3.0])
    with pytest.raises(ValueError, match="same shape"):
        interval_dominance([1.0, 2.0], [1.5, 3.0, 4.0])
    with pytest.raises(ValueError, match="rule"):
        choose(TROFFAES_U, cs, rule="bayes")
    with pytest.raises(ValueError, match="tie_break"):
        choose(TROFFAES_U, cs, tie_break="random")
    with pytest.raises(ValueError, match="alpha"):
        hurwicz(TROFFAES_U, cs, alpha=1.5)
    with pytest.raises(ValueError, match="upper probabilities are needed"):
        maximal(TROFFAES_U, TROFFAES_LO)
    with pytest.raises(ValueError, match="not both"):
        as_credal(cs, TROFFAES_UP)
    with pytest.raises(ValueError, match="tol"):
        maximal(TROFFAES_U, cs, tol=-1.0)
