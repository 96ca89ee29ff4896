"""Tests of the nearest-point solvers (poke_gym.belief.nearest) against independent solvers.

Oracles: clarabel (an interior-point conic solver) on an epigraph-free QP written here, a
piqp QP written here from the raw (unwhitened) data, scipy.optimize.nnls for the cone, brute
force over affinely independent vertex subsets for small cases, Monte Carlo over random
convex weights for soundness, and the same two active-set methods written in vectorised numpy
(tests/oracles/active_set_numpy.py). None of them shares code with the library.
"""

from __future__ import annotations

import itertools

import clarabel
import numpy as np
import piqp
import pytest
from scipy import sparse
from scipy.optimize import nnls

import poke_gym.belief.nearest.distance as lik
from poke_gym.belief.likelihood import cone_mahalanobis, hull_mahalanobis
from poke_gym.belief.nearest import active_set
from tests.oracles.active_set_numpy import cone_numpy, simplex_numpy

D = 6


# ----------------------------------------------------------------------------- oracles


def clarabel_d2(verts, point, cov, lo=1.0, hi=1.0):
    """min (V^T x - p)^T cov^-1 (V^T x - p), x >= 0, lo <= sum x <= hi, by clarabel.

    Variables (x, r) with r = L^-1 (V^T x - p) as an equality, cost |r|^2.
    """
    m, d = verts.shape
    linv = np.linalg.inv(np.linalg.cholesky(cov))
    a = linv @ verts.T  # (d, m)
    b = linv @ point
    p_mat = sparse.block_diag([sparse.csc_matrix((m, m)), 2.0 * sparse.eye(d)], format="csc")
    q = np.zeros(m + d)
    rows = [np.hstack([a, -np.eye(d)])]
    rhs = [b]
    cones = [clarabel.ZeroConeT(d)]
    one = np.r_[np.ones(m), np.zeros(d)][None]
    if lo == hi:
        rows.append(one)
        rhs.append(np.array([lo]))
        cones.append(clarabel.ZeroConeT(1))
    nonneg = [-np.hstack([np.eye(m), np.zeros((m, d))])]
    nn_rhs = [np.zeros(m)]
    if lo < hi:
        nonneg.append(-one)
        nn_rhs.append(np.array([-lo]))
        if np.isfinite(hi):
            nonneg.append(one)
            nn_rhs.append(np.array([hi]))
    rows += nonneg
    rhs += nn_rhs
    cones.append(clarabel.NonnegativeConeT(sum(x.shape[0] for x in nonneg)))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-12
    sol = clarabel.DefaultSolver(p_mat, q, sparse.csc_matrix(np.vstack(rows)),
                                 np.concatenate(rhs), cones, settings).solve()
    assert "Solved" in str(sol.status)
    x = np.clip(np.array(sol.x[:m]), 0.0, None)
    if lo == hi:
        x *= lo / x.sum()
    r = linv @ (verts.T @ x - point)
    return float(r @ r)


def piqp_d2(verts, point, cov, lo=1.0, hi=1.0):
    """The same QP by piqp's dense solver, formed from the inverse covariance."""
    m = verts.shape[0]
    icov = np.linalg.inv(cov)
    p_mat = np.asfortranarray(verts @ icov @ verts.T)
    c = np.ascontiguousarray(-(verts @ icov @ point))
    ones = np.asfortranarray(np.ones((1, m)))
    solver = piqp.DenseSolver()
    solver.settings.eps_abs = 1e-12
    solver.settings.eps_rel = 1e-12
    solver.settings.max_iter = 500
    if lo == hi:
        solver.setup(P=p_mat, c=c, A=ones, b=np.array([lo]), G=None, h_l=None, h_u=None,
                     x_l=np.zeros(m), x_u=np.full(m, np.inf))
    else:
        solver.setup(P=p_mat, c=c, A=None, b=None, G=ones, h_l=np.array([lo]),
                     h_u=np.array([hi]), x_l=np.zeros(m), x_u=np.full(m, np.inf))
    assert solver.solve() == piqp.PIQP_SOLVED
    x = np.clip(np.array(solver.result.x), 0.0, None)
    if lo == hi:
        x *= lo / x.sum()
    r = verts.T @ x - point
    return float(r @ icov @ r)


def brute_hull_d2(verts, point, cov):
    """Exact minimum by enumeration: project onto the affine hull of every affinely
    independent vertex subset (size <= d + 1) and keep the projections inside the subset."""
    linv = np.linalg.inv(np.linalg.cholesky(cov))
    pts = (verts - point) @ linv.T
    m, d = pts.shape
    best = np.inf
    for size in range(1, min(m, d + 1) + 1):
        for sub in itertools.combinations(range(m), size):
            q = pts[list(sub)]
            lifted = np.hstack([q, np.ones((size, 1))])
            if np.linalg.matrix_rank(lifted, tol=1e-9 * max(1.0, np.abs(lifted).max())) < size:
                continue
            kkt = np.block([[q @ q.T, np.ones((size, 1))], [np.ones((1, size)), np.zeros((1, 1))]])
            lam = np.linalg.solve(kkt, np.r_[np.zeros(size), 1.0])[:size]
            if lam.min() < -1e-12:
                continue
            x = lam @ q
            best = min(best, float(x @ x))
    return best


def maha(x, point, cov):
    r = x - point
    return float(r @ np.linalg.solve(cov, r))


def farthest(verts, point, cov):
    return max(maha(v, point, cov) for v in verts)


def scale2(verts, point, cov):
    """The problem's squared scale: the farthest vertex plus the point's own magnitude (the
    size of the numbers that rounding acts on)."""
    return farthest(verts, point, cov) + maha(point, np.zeros_like(point), cov)


def close(a, b, s2, rtol=1e-6, floor=1e-9):
    return abs(a - b) <= rtol * abs(b) + floor * s2


# ----------------------------------------------------------------------------- cases


def random_cov(rng, d=D, cond=1e2):
    q, _ = np.linalg.qr(rng.normal(size=(d, d)))
    ev = np.exp(rng.uniform(0.0, np.log(cond), size=d))
    return (q * ev) @ q.T


def embedded(rng, m, dim, d=D):
    """m points spanning a dim-dimensional affine subspace of R^d."""
    basis, _ = np.linalg.qr(rng.normal(size=(d, max(dim, 1))))
    coords = rng.normal(size=(m, max(dim, 1))) * (dim > 0)
    return rng.normal(size=d) + coords @ basis[:, :max(dim, 1)].T


def random_case(rng, kind):
    m = int(rng.integers(1, 20))
    dim = {"full": D, "collinear": 1, "planar": 2, "solid3": 3, "point": 0}[kind]
    verts = embedded(rng, m, dim)
    if rng.random() < 0.3 and m > 1:  # duplicates
        verts = np.vstack([verts, verts[rng.integers(0, m, size=3)]])
    centre = verts.mean(axis=0)
    spread = max(1e-3, float(np.abs(verts - centre).max()))
    if rng.random() < 0.25:
        point = rng.dirichlet(np.ones(verts.shape[0])) @ verts  # inside
    else:
        point = centre + rng.normal(size=D) * spread * rng.uniform(0.1, 5.0)
    return verts, point, random_cov(rng, cond=10.0 ** rng.uniform(0, 6))


KINDS = ["full", "collinear", "planar", "solid3", "point"]


# ----------------------------------------------------------------------------- hull


@pytest.mark.parametrize("kind", KINDS)
def test_hull_matches_clarabel_and_piqp(kind):
    rng = np.random.default_rng(KINDS.index(kind))
    for _ in range(40):
        verts, point, cov = random_case(rng, kind)
        d2, d2max = hull_mahalanobis(verts, point, cov)
        s2 = scale2(verts, point, cov)
        ref_c = clarabel_d2(verts, point, cov)
        ref_p = piqp_d2(verts, point, cov)
        assert close(d2, ref_c, s2), (d2, ref_c, s2)
        assert close(d2, ref_p, s2, floor=1e-9), (d2, ref_p, s2)
        assert d2max == pytest.approx(farthest(verts, point, cov), rel=1e-9, abs=1e-12 * s2)


@pytest.mark.parametrize("d", [1, 3, D])
def test_hull_matches_brute_force_small(d):
    rng = np.random.default_rng(7 + d)
    for trial in range(40):
        m = int(rng.integers(1, 9))
        dim = int(rng.integers(0, d + 1))
        verts = embedded(rng, m, dim, d)
        if trial % 5 == 0:
            verts = np.vstack([verts, verts[:1]])
        point = verts.mean(axis=0) + rng.normal(size=d) * rng.uniform(0.0, 3.0)
        cov = random_cov(rng, d)
        d2, _ = hull_mahalanobis(verts, point, cov)
        ref = brute_hull_d2(verts, point, cov)
        assert close(d2, ref, scale2(verts, point, cov), rtol=1e-8, floor=1e-11), (d2, ref)


def test_hull_is_a_lower_bound_monte_carlo():
    """No point of the hull (random convex weights) is nearer than d2_min; none farther than
    d2_max."""
    rng = np.random.default_rng(3)
    for _ in range(30):
        verts, point, cov = random_case(rng, "full")
        d2, d2max = hull_mahalanobis(verts, point, cov)
        lam = rng.dirichlet(np.full(verts.shape[0], 0.5), size=200)
        r = lam @ verts - point
        mc = np.einsum("kd,kd->k", r, np.linalg.solve(cov, r.T).T)
        assert mc.min() >= d2 * (1.0 - 1e-9) - 1e-12
        assert mc.max() <= d2max * (1.0 + 1e-9) + 1e-12


def test_hull_inside_is_zero_and_weights_are_consistent():
    rng = np.random.default_rng(11)
    for kind in KINDS:
        verts, _, cov = random_case(rng, kind)
        point = rng.dirichlet(np.ones(verts.shape[0])) @ verts
        d2, _, lam = hull_mahalanobis(verts, point, cov, return_weights=True)
        assert d2 <= 1e-10 * scale2(verts, point, cov) + 1e-300
        assert lam.shape == (verts.shape[0],)
        assert lam.min() >= 0.0 and lam.sum() == pytest.approx(1.0, abs=1e-12)
    for _ in range(20):
        verts, point, cov = random_case(rng, "full")
        d2, _, lam = hull_mahalanobis(verts, point, cov, return_weights=True)
        assert lam.min() >= 0.0 and lam.sum() == pytest.approx(1.0, abs=1e-12)
        assert maha(lam @ verts, point, cov) == pytest.approx(
            d2, rel=1e-9, abs=1e-12 * scale2(verts, point, cov))


def test_single_vertex_and_duplicates():
    rng = np.random.default_rng(5)
    cov = random_cov(rng)
    v = rng.normal(size=(1, D))
    p = rng.normal(size=D)
    d2, d2max = hull_mahalanobis(v, p, cov)
    assert d2 == pytest.approx(maha(v[0], p, cov), rel=1e-12)
    assert d2max == pytest.approx(d2, rel=1e-12)
    dup = np.repeat(v, 5, axis=0)
    assert hull_mahalanobis(dup, p, cov)[0] == pytest.approx(d2, rel=1e-12)


def test_ill_conditioned_covariance():
    rng = np.random.default_rng(13)
    for _ in range(20):
        verts, point, _ = random_case(rng, "full")
        cov = random_cov(rng, cond=1e10)
        d2, _ = hull_mahalanobis(verts, point, cov)
        assert close(d2, clarabel_d2(verts, point, cov), scale2(verts, point, cov))


def wrench_batch(rng, n, m_dir=8):
    """Stationary box support wrench hulls (4 corners x m_dir friction directions)."""
    out = np.empty((n, 4 * m_dir, D))
    ang = 2 * np.pi * np.arange(m_dir) / m_dir
    for i in range(n):
        half = rng.uniform(0.03, 0.15, size=2)
        corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half
        com = np.r_[rng.uniform(-0.5, 0.5, 2) * half, rng.uniform(0.01, 0.1)]
        mu = rng.uniform(0.1, 1.0)
        f = np.stack([mu * np.cos(ang), mu * np.sin(ang), np.ones(m_dir)], axis=1)
        x = np.c_[corners, np.zeros(4)] - com
        tq = np.cross(x[:, None, :], f[None])
        out[i] = np.concatenate([np.broadcast_to(f, (4, m_dir, 3)), tq], axis=2).reshape(-1, D)
    return out * rng.uniform(5, 20)


def test_batched_equals_unbatched_and_oracle():
    rng = np.random.default_rng(17)
    n = 48
    verts = wrench_batch(rng, n)
    truth = rng.dirichlet(np.ones(verts.shape[1]) * 0.3) @ verts[0]
    sd = np.array([0.05, 0.05, 0.05, 0.005, 0.005, 0.005])
    points = truth + rng.normal(size=(n, D)) * sd * rng.uniform(0.1, 50, size=(n, 1))
    cov = np.diag(sd**2)
    d2, d2max, lam = hull_mahalanobis(verts, points, cov, return_weights=True)
    assert d2.shape == d2max.shape == (n,) and lam.shape == verts.shape[:2]
    for i in range(n):
        one = hull_mahalanobis(verts[i], points[i], cov, return_weights=True)
        assert one[0] == pytest.approx(d2[i], rel=1e-9, abs=1e-12 * d2max[i])
        assert one[1] == pytest.approx(d2max[i], rel=1e-12)
        assert close(d2[i], clarabel_d2(verts[i], points[i], cov), d2max[i])
    # per-case covariances
    covs = np.stack([random_cov(rng, cond=1e4) for _ in range(n)])
    d2c, d2maxc = hull_mahalanobis(verts, points, covs)
    for i in range(0, n, 4):
        s2 = scale2(verts[i], points[i], covs[i])
        assert close(d2c[i], clarabel_d2(verts[i], points[i], covs[i]), s2)
        assert d2maxc[i] == pytest.approx(farthest(verts[i], points[i], covs[i]), rel=1e-9)


def test_large_hulls_match_oracle():
    """m = 64 (16 friction directions), the top of the filter's range, hull and cone."""
    rng = np.random.default_rng(53)
    n = 16
    verts = wrench_batch(rng, n, m_dir=16)
    points = verts.mean(axis=1) + rng.normal(size=(n, D)) * np.array([1, 1, 1, .1, .1, .1])
    cov = random_cov(rng, cond=1e3) * 1e-2
    d2, d2max = hull_mahalanobis(verts, points, cov)
    cone = cone_mahalanobis(verts / 10.0, points, cov, scale_bounds=(5.0, 15.0))
    for i in range(n):
        assert close(d2[i], clarabel_d2(verts[i], points[i], cov), d2max[i])
        ref = clarabel_d2(verts[i] / 10.0, points[i], cov, 5.0, 15.0)
        assert close(cone[i], ref, scale2(verts[i] * 1.5, points[i], cov))


def test_deterministic():
    rng = np.random.default_rng(19)
    verts = wrench_batch(rng, 64)
    points = verts.mean(axis=1) + rng.normal(size=(64, D))
    cov = random_cov(rng)
    a = hull_mahalanobis(verts, points, cov, return_weights=True)
    b = hull_mahalanobis(verts.copy(), points.copy(), cov.copy(), return_weights=True)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x, y)


def count_calls(monkeypatch, module, name: str) -> list[int]:
    """Route ``module.name`` through a counter; returns the list that collects calls."""
    calls: list[int] = []
    real = getattr(module, name)

    def counted(*args):
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(module, name, counted)
    return calls


def test_fallback_path_is_exact(monkeypatch):
    """With the active set capped at one iteration almost every case goes to piqp; the
    answers must still match the oracle."""
    monkeypatch.setattr(lik, "_MAX_MAJOR", 1)
    calls = count_calls(monkeypatch, lik, "piqp_nearest")
    rng = np.random.default_rng(23)
    verts = wrench_batch(rng, 12)
    points = verts.mean(axis=1) + rng.normal(size=(12, D)) * 0.5
    cov = random_cov(rng)
    d2, d2max = hull_mahalanobis(verts, points, cov)
    assert len(calls) >= 6
    for i in range(12):
        assert close(d2[i], clarabel_d2(verts[i], points[i], cov), d2max[i])
        assert d2max[i] == pytest.approx(farthest(verts[i], points[i], cov), rel=1e-9)


@pytest.mark.parametrize("stage", ["nnls", "piqp"])
def test_cone_fallback_path_is_exact(monkeypatch, stage):
    """Capped active set: the unbounded cone goes to the certified NNLS stage first (or, with
    that stage refusing, to piqp), bounded scales to piqp; answers match clarabel."""
    monkeypatch.setattr(lik, "_MAX_MAJOR", 1)
    calls = count_calls(monkeypatch, lik, "piqp_nearest")
    nnls_calls = []
    real_nnls = lik.nnls_certified

    def counted_nnls(*args):
        nnls_calls.append(1)
        return real_nnls(*args) if stage == "nnls" else None

    monkeypatch.setattr(lik, "nnls_certified", counted_nnls)
    rng = np.random.default_rng(24)
    unit = wrench_batch(rng, 10) / 10.0
    points = 8.0 * unit.mean(axis=1) + rng.normal(size=(10, D)) * 0.3
    cov = random_cov(rng)
    for bounds in [(0.0, np.inf), (5.0, 6.0), (7.0, 7.0)]:
        calls.clear()
        nnls_calls.clear()
        d2 = cone_mahalanobis(unit, points, cov, scale_bounds=bounds)
        cone = bounds == (0.0, np.inf)
        assert len(nnls_calls) >= (5 if cone else 0) and (cone or not nnls_calls)
        assert len(calls) >= (5 if stage == "piqp" or not cone else 0)
        for i in range(10):
            s2 = scale2(unit[i] * max(bounds[1] if np.isfinite(bounds[1]) else 10.0, 1.0),
                        points[i], cov)
            assert close(d2[i], clarabel_d2(unit[i], points[i], cov, *bounds), s2)


# ----------------------------------------------------------------------------- cone


@pytest.mark.parametrize("kind", KINDS)
def test_nnls_stage_matches_clarabel_and_refuses_near_optimal_answers(monkeypatch, kind):
    """The certified NNLS stage: its distance equals clarabel's (an independent conic solver)
    when it accepts, and it refuses answers that are feasible but slightly off the optimum."""
    from poke_gym.belief.nearest import qp_fallback

    rng = np.random.default_rng(41)
    verts, point, cov = random_case(rng, kind)
    linv = np.linalg.inv(np.linalg.cholesky(cov))
    a = verts @ linv.T
    t = 1.5 * a[0] + 0.3 * rng.normal(size=D) * np.linalg.norm(a[0])  # some weight > 0
    x = qp_fallback.nnls_certified(a, t)
    oracle = clarabel_d2(a, t, np.eye(D), 0.0, np.inf)
    s2 = max(scale2(a, np.zeros(D), np.eye(D)), float(t @ t))
    assert x is not None and x.min() >= 0.0 and x.max() > 0.0
    assert close(float(np.sum((x @ a - t) ** 2)), oracle, s2)
    real = qp_fallback.nnls
    for bad in (lambda z: z * (1.0 + 1e-6),  # the optimum scaled
                lambda z: z + np.eye(len(z))[int(np.argmin(z))] * 1e-6):  # an inactive weight
        monkeypatch.setattr(qp_fallback, "nnls", lambda m, b, maxiter=None, f=bad: (
            f(real(m, b, maxiter=maxiter)[0]), 0.0))
        assert qp_fallback.nnls_certified(a, t) is None
    monkeypatch.setattr(qp_fallback, "nnls", real)


def test_cone_default_matches_nnls():
    rng = np.random.default_rng(29)
    for trial in range(80):
        kind = KINDS[trial % len(KINDS)]
        verts, point, cov = random_case(rng, kind)
        if trial % 2:
            point = -point  # often outside the cone
        d2, mu = cone_mahalanobis(verts, point, cov, return_weights=True)
        linv = np.linalg.inv(np.linalg.cholesky(cov))
        _, res = nnls(linv @ verts.T, linv @ point)
        s2 = max(scale2(verts, np.zeros(D), cov), maha(point, np.zeros(D), cov))
        assert close(d2, res**2, s2), (d2, res**2)
        assert mu.min() >= 0.0
        assert maha(mu @ verts, point, cov) == pytest.approx(d2, rel=1e-8, abs=1e-11 * s2)


def test_cone_bounds_match_clarabel_and_piqp():
    rng = np.random.default_rng(31)
    for trial in range(80):
        kind = KINDS[trial % len(KINDS)]
        verts, point, cov = random_case(rng, kind)
        point = point * rng.uniform(0.2, 3.0)
        lo = float(rng.uniform(0.0, 2.0))
        hi = lo if trial % 7 == 0 else lo + float(rng.exponential(1.0))
        d2, mu = cone_mahalanobis(verts, point, cov, scale_bounds=(lo, hi), return_weights=True)
        s2 = max(scale2(verts * max(hi, 1.0), np.zeros(D), cov), maha(point, np.zeros(D), cov))
        assert close(d2, clarabel_d2(verts, point, cov, lo, hi), s2)
        if lo > 0.0:  # piqp's interior point needs a non-trivial box
            # piqp on the Gram form loses ~1e-8 of the scale when cov is ill-conditioned
            assert close(d2, piqp_d2(verts, point, cov, lo, hi), s2, floor=1e-7)
        assert mu.min() >= 0.0
        assert lo - 1e-9 * max(lo, 1.0) <= mu.sum() <= hi + 1e-9 * max(hi, 1.0)


def test_cone_batched_with_per_case_bounds():
    rng = np.random.default_rng(37)
    n = 40
    unit = wrench_batch(rng, n) / 10.0
    normal = rng.uniform(5.0, 15.0, size=n)
    truth = 10.0 * rng.dirichlet(np.ones(unit.shape[1])) @ unit[0]
    sd = np.array([0.05, 0.05, 0.05, 0.005, 0.005, 0.005])
    points = truth + rng.normal(size=(n, D)) * sd * 5.0
    cov = np.diag(sd**2)
    lo, hi = 0.9 * normal, 1.1 * normal
    d2 = cone_mahalanobis(unit, points, cov, scale_bounds=(lo, hi))
    for i in range(n):
        single = cone_mahalanobis(unit[i], points[i], cov, scale_bounds=(lo[i], hi[i]))
        ref = clarabel_d2(unit[i], points[i], cov, lo[i], hi[i])
        s2 = scale2(unit[i] * hi[i], points[i], cov)
        assert single == pytest.approx(d2[i], rel=1e-9, abs=1e-12 * s2)
        assert close(d2[i], ref, s2)
    # the cone with free scale is never farther than the fixed-scale hull
    hull = hull_mahalanobis(unit * normal[:, None, None], points, cov)[0]
    assert np.all(d2 <= hull * (1 + 1e-9) + 1e-12)


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize("fn", [hull_mahalanobis, cone_mahalanobis])
def test_bad_input_raises(fn):
    rng = np.random.default_rng(41)
    v = rng.normal(size=(5, 3))
    p = rng.normal(size=3)
    cov = np.eye(3)
    bad_v = v.copy()
    bad_v[1, 2] = np.nan
    with pytest.raises(ValueError, match="vertices contains NaN"):
        fn(bad_v, p, cov)
    with pytest.raises(ValueError, match="point contains NaN"):
        fn(v, np.array([0.0, np.inf, 0.0]), cov)
    with pytest.raises(ValueError, match="cov contains NaN"):
        fn(v, p, np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="point must have shape"):
        fn(v, rng.normal(size=4), cov)
    with pytest.raises(ValueError, match="point must have shape"):
        fn(v[None].repeat(2, 0), rng.normal(size=(3, 3)), cov)
    with pytest.raises(ValueError, match="vertices must have shape"):
        fn(rng.normal(size=5), p, cov)
    with pytest.raises(ValueError, match="empty"):
        fn(np.zeros((0, 3)), p, cov)
    with pytest.raises(ValueError, match="cov must have shape"):
        fn(v, p, np.eye(4))
    with pytest.raises(ValueError, match="cov must have shape"):
        fn(v, p, np.eye(3)[None])  # per-case covariances need the batched form
    with pytest.raises(ValueError, match="not symmetric"):
        fn(v, p, np.eye(3) + np.triu(np.ones((3, 3)), 1) * 0.1)
    with pytest.raises(ValueError, match="not positive definite"):
        fn(v, p, np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="not positive definite"):
        fn(v, p, np.diag([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="overflow"):
        fn(v * 1e200, -p * 1e200, cov)
    with pytest.raises(ValueError, match="overflow"):
        fn(v * 1e140, -p * 1e140, cov)  # finite coordinates whose squares overflow


@pytest.mark.parametrize("fn", [hull_mahalanobis, cone_mahalanobis])
def test_bad_per_case_covariance_raises(fn):
    rng = np.random.default_rng(43)
    v = rng.normal(size=(4, 5, 3))
    p = rng.normal(size=(4, 3))
    covs = np.stack([random_cov(rng, 3) for _ in range(4)])
    fn(v, p, covs)  # fine
    asym = covs.copy()
    asym[2, 0, 1] += 0.5
    with pytest.raises(ValueError, match="not symmetric"):
        fn(v, p, asym)
    indef = covs.copy()
    indef[3] = np.diag([1.0, 2.0, -1e-3])
    with pytest.raises(ValueError, match="not positive definite"):
        fn(v, p, indef)
    with pytest.raises(ValueError, match="cov must have shape"):
        fn(v, p, covs[:3])


def test_per_case_whitening_matches_cholesky():
    """The whitener must satisfy W^T cov W = I for every case (checked with numpy)."""
    rng = np.random.default_rng(47)
    covs = np.stack([random_cov(rng, D, cond=1e8) for _ in range(30)])
    wt = lik._whitener(covs, 30, D, True, "test")
    for c, w in zip(covs, wt, strict=True):
        assert np.abs(w.T @ c @ w - np.eye(D)).max() < 1e-6
        assert np.all(np.tril(w, -1) == 0.0)  # the whitening kernels use only the upper part
    shared = lik._whitener(covs[0], 30, D, True, "test")
    assert np.all(np.tril(shared, -1) == 0.0)


def test_bad_scale_bounds_raise():
    v = np.eye(3)
    p = np.ones(3)
    for bounds, msg in [((np.nan, 1.0), "NaN"), ((-1.0, 1.0), ">= 0"), ((2.0, 1.0), "below"),
                        ((np.inf, np.inf), "finite"), ((1.0,), "pair")]:
        with pytest.raises(ValueError, match=msg):
            cone_mahalanobis(v, p, np.eye(3), scale_bounds=bounds)
    with pytest.raises(ValueError, match="scale_bounds entries"):
        cone_mahalanobis(v[None].repeat(2, 0), p[None].repeat(2, 0), np.eye(3),
                         scale_bounds=(np.zeros(3), 1.0))


def test_compiled_solvers_match_the_vectorised_numpy_methods():
    """The compiled Wolfe and Lawson-Hanson solvers and the same methods vectorised across the
    batch in numpy (an independent implementation, tests/oracles) agree on whitened cases:
    the same squared distances (to the certificates' tolerance) and lower bounds."""
    rng = np.random.default_rng(61)
    n = 64
    verts = wrench_batch(rng, n)
    points = verts.mean(axis=1) + rng.normal(size=(n, D)) * rng.uniform(0.1, 3.0, size=(n, 1))
    wt = lik._whitener(random_cov(rng, cond=1e3), n, D, True, "test")
    centre = verts.mean(axis=1)
    edges = active_set.whiten(verts - centre[:, None, :], wt)
    offset = active_set.whiten(centre - points, wt)
    cap = 3 * verts.shape[1] + 20
    tol = (active_set.RTOL, active_set.ATOL, active_set.LOOSE_RTOL, active_set.LOOSE_ATOL)
    got = active_set.simplex_nearest(edges, offset)
    lam, d2, lower, ok, _ = simplex_numpy(edges, offset, cap, tol)
    both = got.ok & ok  # (a case not certified goes to piqp in the library)
    assert got.ok.all() and both.sum() >= n // 2
    s2 = np.einsum("nmd,nmd->nm", edges + offset[:, None], edges + offset[:, None]).max(axis=1)
    assert np.all(np.abs(got.d2[both] - d2[both]) <= 1e-8 * d2[both] + 1e-11 * s2[both])
    assert np.all(got.d2_lower[both] <= d2[both] * (1 + 1e-8) + 1e-11 * s2[both])
    gens = active_set.whiten(verts / 10.0, wt)
    target = active_set.whiten(points, wt)
    got = active_set.cone_nearest(gens, target)
    mu, d2, ok = cone_numpy(gens, target, cap, tol)
    both = got.ok & ok
    assert got.ok.all() and both.sum() >= n // 2
    s2 = np.maximum(np.einsum("nmd,nmd->nm", gens, gens).max(axis=1),
                    np.einsum("nd,nd->n", target, target))
    assert np.all(np.abs(got.d2[both] - d2[both]) <= 1e-8 * d2[both] + 1e-11 * s2[both])


def test_kernel_files_that_call_other_kernel_files_are_listed_and_follow_their_stamps(tmp_path):
    """numba's disk cache of a function follows only its own file: every compiled-kernel file
    that imports kernels of another file is listed in ``_KERNEL_CALLS`` (read from the source),
    and a listed caller older than a file it calls gets that file's modification time."""
    import ast
    import os
    from pathlib import Path

    import poke_gym.belief as belief_pkg
    from poke_gym.belief import nearest

    found: dict[str, set[str]] = {}
    root = Path(belief_pkg.__file__).parent
    for path in sorted(root.rglob("*_jit.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.endswith("_jit"):
                callee = root.joinpath(*node.module.split(".")[2:]).with_suffix(".py")
                assert callee.parent == path.parent == root / "nearest", (path, callee)
                found.setdefault(path.name, set()).add(callee.name)
    assert found == {k: set(v) for k, v in nearest._KERNEL_CALLS.items()}
    for name in ("a.py", "b.py", "c.py"):
        (tmp_path / name).write_text("x = 1\n")
    os.utime(tmp_path / "a.py", ns=(0, 1_000_000_000))
    os.utime(tmp_path / "b.py", ns=(0, 5_000_000_000))
    os.utime(tmp_path / "c.py", ns=(0, 9_000_000_000))
    calls = {"a.py": ("b.py",), "c.py": ("b.py",), "d.py": ("b.py",)}  # d.py: missing
    assert nearest.refresh_kernel_stamps(tmp_path, calls) == ["a.py"]
    assert os.stat(tmp_path / "a.py").st_mtime_ns == 5_000_000_000  # caught up with b.py
    assert os.stat(tmp_path / "c.py").st_mtime_ns == 9_000_000_000  # newer: left alone
    assert nearest.refresh_kernel_stamps(tmp_path, calls) == []
