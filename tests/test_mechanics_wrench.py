"""Tests of the support wrench hull (poke_gym.mechanics.wrench).

Oracles are independent of the library's construction:
* soundness: wrenches of Monte Carlo pressure distributions with Coulomb friction under
  maximum power dissipation (each point's friction opposes its material velocity, computed
  here with ``np.cross``), tested for membership in the hull by a linear programme
  (``scipy.optimize.linprog``: the smallest residual of a convex combination of the rows);
* tightness: the exact set's support function estimated by dense brute-force sampling of
  footprint points x friction, far denser than the hull;
* analytic results: a disk spinning about its centre (friction torque 2/3 mu N R under
  uniform pressure, at most mu N R under any pressure).
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from poke_gym.mechanics.rigid import skew, table_velocity_field
from poke_gym.mechanics.wrench import (
    support_wrench_hull,
    support_wrench_hull_batch,
    validate_footprint,
    wrenches_from_generators,
)

Z_HAT = np.array([0.0, 0.0, 1.0])
RESOLUTION = 16


# ------------------------------------------------------------------------------- oracles


def point_wrenches(x: np.ndarray, t: np.ndarray, com: np.ndarray) -> np.ndarray:
    """(p, 6) wrench of unit pressure at table points x (p, 2) with friction t (p, 2)."""
    f = np.column_stack([t, np.ones(len(x))])
    r = np.column_stack([x, np.zeros(len(x))]) - com
    return np.hstack([f, np.cross(r, f)])


def material_velocity(x: np.ndarray, com: np.ndarray, v: np.ndarray, w: np.ndarray):
    """(p, 2) horizontal velocity of the material points at table points x (p, 2)."""
    r = np.column_stack([x, np.zeros(len(x))]) - com
    return (v + np.cross(w, r))[:, :2]


def hull_residual(rows: np.ndarray, w: np.ndarray) -> float:
    """min_lambda max_i |(rows^T lambda - w)_i| over the simplex, by linear programming."""
    m = len(rows)
    cost = np.zeros(m + 1)
    cost[-1] = 1.0
    a_ub = np.block([[rows.T, -np.ones((6, 1))], [-rows.T, -np.ones((6, 1))]])
    b_ub = np.concatenate([w, -w])
    a_eq = np.concatenate([np.ones(m), [0.0]])[None, :]
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=[1.0],
                  bounds=[(0, None)] * (m + 1), method="highs")
    assert res.status == 0, res.message
    return float(res.x[-1])


def polygon_points(fp: np.ndarray, rng: np.random.Generator, n_bd: int, n_in: int):
    """Vertices, random boundary points and random interior points of a footprint."""
    k = len(fp)
    pts = [fp]
    if k >= 2:
        edges = [(fp[i], fp[(i + 1) % k]) for i in range(k if k >= 3 else 1)]
        idx = rng.integers(len(edges), size=n_bd)
        s = rng.random(n_bd)[:, None]
        pts.append(np.array([edges[i][0] for i in idx]) * (1 - s)
                   + np.array([edges[i][1] for i in idx]) * s)
        lam = rng.dirichlet(np.full(k, 0.3), size=n_in)
        pts.append(lam @ fp)
    return np.vstack(pts)


def true_frictions(x, com, mu, v, w, rng, tolerance=0.0):
    """Friction per unit pressure at points x under maximum power dissipation.

    Sliding points: -mu u/|u|, rotated by a random angle within +-tolerance. Points at rest
    (|u| below 1e-12 of the speed scale): anywhere on the friction disk's rim.
    """
    ang = rng.uniform(0, 2 * np.pi, len(x))
    rim = mu * np.column_stack([np.cos(ang), np.sin(ang)])
    if v is None:
        return rim
    u = material_velocity(x, com, v, w)
    speed = np.linalg.norm(u, axis=1)
    scale = np.linalg.norm(v) + np.linalg.norm(w) * (1 + np.abs(x).max() + np.abs(com).max())
    moving = speed > 1e-12 * scale
    d = -u[moving] / speed[moving, None]
    if tolerance > 0:
        rot = rng.uniform(-tolerance, tolerance, len(d))
        c, s = np.cos(rot), np.sin(rot)
        d = np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])
    t = rim.copy()
    t[moving] = mu * d
    return t


def icr(com, v, w):
    """Table point whose material velocity is horizontally zero (None if omega_z = 0)."""
    u0 = material_velocity(np.zeros((1, 2)), com, v, w)[0]
    ux = material_velocity(np.array([[1.0, 0.0]]), com, v, w)[0] - u0
    uy = material_velocity(np.array([[0.0, 1.0]]), com, v, w)[0] - u0
    jac = np.column_stack([ux, uy])
    if abs(np.linalg.det(jac)) < 1e-14:
        return None
    return np.linalg.solve(jac, -u0)


# ------------------------------------------------------------------------ random scenes


def random_footprint(kind: str, rng: np.random.Generator) -> np.ndarray:
    centre = rng.uniform(-0.3, 0.3, 2)
    if kind == "point":
        return centre[None, :]
    if kind == "segment":
        d = rng.normal(size=2)
        return centre + np.outer([-1, 1], 0.1 * d)
    if kind == "triangle":
        while True:
            p = centre + rng.uniform(-0.15, 0.15, (3, 2))
            e1, e2 = p[1] - p[0], p[2] - p[0]
            if abs(e1[0] * e2[1] - e1[1] * e2[0]) > 2e-3:
                return p
    if kind == "box":
        a, b = rng.uniform(0.03, 0.15, 2)
        th = rng.uniform(0, np.pi)
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        return centre + np.array([[-a, -b], [a, -b], [a, b], [-a, b]]) @ rot.T
    p = centre + rng.normal(scale=0.1, size=(12, 2)) * [1.0, rng.uniform(0.3, 1.0)]
    return p[ConvexHull(p).vertices]


def random_com(fp: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    xy = fp.mean(axis=0) + rng.normal(scale=0.05, size=2)
    return np.array([xy[0], xy[1], rng.uniform(0.0, 0.3)])


def rotation_about(x0, com, rng, tilt=False):
    """(velocity at com, omega) of a rotation about the vertical axis through table point x0."""
    w = np.array([0.0, 0.0, rng.choice([-1, 1]) * rng.uniform(0.5, 3.0)])
    if tilt:
        w[:2] = rng.normal(scale=0.5, size=2)
    v = np.cross(w, com - np.append(x0, 0.0))
    if tilt:
        v[2] = 0.0  # a vertical component of velocity does not change friction
    return v, w


def motion(case: str, fp: np.ndarray, com: np.ndarray, rng: np.random.Generator):
    scale = 0.1 + np.ptp(fp, axis=0).max()
    if case == "stationary":
        return None, None
    if case == "translating":
        v = np.append(rng.normal(size=2), rng.normal() * 0.1)
        return v, np.zeros(3)
    if case == "icr_inside":
        lam = rng.dirichlet(np.ones(len(fp)))
        return rotation_about(lam @ fp, com, rng)
    if case == "icr_outside":
        d = rng.normal(size=2)
        return rotation_about(fp.mean(axis=0) + 2.5 * scale * d / np.linalg.norm(d), com, rng)
    if case == "icr_vertex":
        return rotation_about(fp[rng.integers(len(fp))], com, rng)
    if case == "icr_edge":
        i = rng.integers(len(fp))
        s = rng.uniform(0.2, 0.8)
        return rotation_about((1 - s) * fp[i] + s * fp[(i + 1) % len(fp)], com, rng)
    if case == "icr_far":
        d = rng.normal(size=2)
        return rotation_about(fp.mean(axis=0) + 1e3 * scale * d / np.linalg.norm(d), com, rng)
    if case == "tilted":
        lam = rng.dirichlet(np.ones(len(fp)))
        return rotation_about(lam @ fp + rng.normal(scale=0.05, size=2), com, rng, tilt=True)
    raise AssertionError(case)


KINDS = ["point", "segment", "triangle", "box", "polygon"]
CASES = ["stationary", "translating", "icr_inside", "icr_outside", "icr_vertex", "icr_edge",
         "icr_far", "tilted"]


# ------------------------------------------------------------------------------- soundness


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("kind", KINDS)
def test_sound_monte_carlo_pressure(kind, case):
    """Every pressure distribution's wrench (single points and random mixtures) is inside."""
    rng = np.random.default_rng(zlib.crc32(f"{kind}/{case}".encode()))
    for _ in range(2):
        fp = random_footprint(kind, rng)
        com = random_com(fp, rng)
        mu = rng.uniform(0.05, 1.2)
        v, w = motion(case, fp, com, rng)
        rows = support_wrench_hull(fp, com, mu, v, w, resolution=RESOLUTION)
        assert rows.shape[1] == 6 and np.all(np.isfinite(rows))
        x = polygon_points(fp, rng, n_bd=12, n_in=6)
        x0 = icr(com, v, w) if v is not None else None
        if x0 is not None:
            x = np.vstack([x, x0[None, :]])  # inside the footprint or not, it is harmless
        t = true_frictions(x, com, mu, v, w, rng)
        inside = np.array([_in_region(fp, p) for p in x])
        point_w = point_wrenches(x[inside], t[inside], com)
        weights = rng.exponential(size=(4, len(point_w)))
        weights[:, rng.random(len(point_w)) < 0.5] = 0.0
        weights[:, 0] += 1e-3
        mixtures = (weights / weights.sum(axis=1, keepdims=True)) @ point_w
        tol = 1e-4 * max(1.0, np.abs(rows).max())
        for wr in np.vstack([point_w, mixtures]):
            assert hull_residual(rows, wr) <= tol


def _in_region(fp: np.ndarray, p: np.ndarray) -> bool:
    """Is p in the closed footprint (point/segment/polygon), to 1e-12?"""
    if len(fp) == 1:
        return bool(np.linalg.norm(p - fp[0]) <= 1e-12)
    if len(fp) == 2:
        a, b = fp
        s = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        return bool(np.linalg.norm(a + s * (b - a) - p) <= 1e-12)
    hull = ConvexHull(fp)
    return bool(np.all(hull.equations[:, :2] @ p + hull.equations[:, 2] <= 1e-12))


def test_sound_with_direction_tolerance():
    """Directions off by up to direction_tolerance stay inside; without it, some fall out."""
    rng = np.random.default_rng(7)
    fp = random_footprint("box", rng)
    com = random_com(fp, rng)
    mu, tol_angle = 0.6, 0.2
    v, w = motion("icr_outside", fp, com, rng)
    x = polygon_points(fp, rng, n_bd=30, n_in=0)
    t = true_frictions(x, com, mu, v, w, rng, tolerance=tol_angle)
    wide = support_wrench_hull(fp, com, mu, v, w, direction_tolerance=tol_angle)
    plain = support_wrench_hull(fp, com, mu, v, w)
    res_wide = [hull_residual(wide, wr) for wr in point_wrenches(x, t, com)]
    res_plain = [hull_residual(plain, wr) for wr in point_wrenches(x, t, com)]
    assert max(res_wide) <= 1e-4
    assert max(res_plain) > 1e-3  # the tolerance is what admits them


def test_icr_on_boundary_gets_whole_disk():
    """A material point at rest on an edge or vertex may carry friction in any direction."""
    rng = np.random.default_rng(21)
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    rim = np.column_stack([np.cos(ang), np.sin(ang)])
    for trial in range(12):
        fp = random_footprint("polygon" if trial % 2 else "box", rng)
        com = random_com(fp, rng)
        i = rng.integers(len(fp))
        s = rng.uniform(0.0, 1.0) if trial % 3 else 0.0
        x0 = (1 - s) * fp[i] + s * fp[(i + 1) % len(fp)]
        v, w = rotation_about(x0, com, rng)
        mu = rng.uniform(0.1, 1.0)
        rows = support_wrench_hull(fp, com, mu, v, w, resolution=int(rng.choice([4, 8, 16])))
        for wr in point_wrenches(np.repeat(x0[None], len(rim), axis=0), mu * rim, com):
            assert hull_residual(rows, wr) <= 1e-6


def test_pivot_on_segment_gets_whole_disk():
    """Rotation about the footprint segment itself: every point is at rest."""
    rng = np.random.default_rng(3)
    fp = np.array([[0.0, 0.0], [0.2, 0.1]])
    com = np.array([0.05, 0.1, 0.1])
    axis = np.append(fp[1] - fp[0], 0.0)
    w = 2.0 * axis / np.linalg.norm(axis)
    v = np.cross(w, com - np.append(fp[0], 0.0))
    rows = support_wrench_hull(fp, com, 0.5, v, w)
    x = polygon_points(fp, rng, 10, 0)
    t = true_frictions(x, com, 0.5, None, None, rng)  # anywhere on the rim
    for wr in point_wrenches(x, t, com):
        assert hull_residual(rows, wr) <= 1e-4


# ------------------------------------------------------------------------------- tightness


def exact_samples(fp, com, mu, v, w, rng):
    """Dense brute-force sample of the exact set of point wrenches."""
    x = polygon_points(fp, rng, n_bd=3000, n_in=1500)
    n_rim = 720
    if v is None:
        xs = np.repeat(x[: len(fp)], n_rim, axis=0)  # vertices x dense rim
        ang = np.tile(np.linspace(0, 2 * np.pi, n_rim, endpoint=False), len(fp))
        t = mu * np.column_stack([np.cos(ang), np.sin(ang)])
        return point_wrenches(np.vstack([xs, x]), np.vstack([t, true_frictions(
            x, com, mu, v, w, rng)]), com)
    samples = [point_wrenches(x, true_frictions(x, com, mu, v, w, rng), com)]
    x0 = icr(com, v, w)
    if x0 is not None:
        # the documented model: a point whose speed is below 1e-3 of the speed scale
        # |v| + |omega| max |x_i - c| is at rest (whole friction disk)
        fp3 = np.column_stack([fp, np.zeros(len(fp))])
        eps = 1e-3 * (np.linalg.norm(v)
                      + np.linalg.norm(w) * np.linalg.norm(fp3 - com, axis=1).max())
        p = closest_point(fp, x0)
        if np.linalg.norm(material_velocity(p[None], com, v, w)) <= eps:
            ang = np.linspace(0, 2 * np.pi, n_rim, endpoint=False)
            t = mu * np.column_stack([np.cos(ang), np.sin(ang)])
            samples.append(point_wrenches(np.repeat(p[None], n_rim, axis=0), t, com))
    return np.vstack(samples)


def closest_point(fp: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Point of the footprint nearest to p (brute force over its edges)."""
    if len(fp) > 2 and _in_region(fp, p):
        return p
    best, best_d = fp[0], np.inf
    for i in range(len(fp)):
        a, b = fp[i], fp[(i + 1) % len(fp)]
        s = np.clip((p - a) @ (b - a) / max((b - a) @ (b - a), 1e-300), 0, 1)
        q = a + s * (b - a)
        if np.linalg.norm(q - p) < best_d:
            best, best_d = q, np.linalg.norm(q - p)
    return best


@pytest.mark.parametrize("case", ["stationary", "translating", "icr_inside", "icr_outside",
                                  "icr_vertex", "icr_edge", "tilted"])
@pytest.mark.parametrize("kind", ["segment", "triangle", "box", "polygon"])
def test_tight_support_function(kind, case):
    """Hull support exceeds the exact support by < 5% of the exact set's diameter."""
    rng = np.random.default_rng(zlib.crc32(f"tight/{kind}/{case}".encode()))
    fp = random_footprint(kind, rng)
    com = random_com(fp, rng)
    mu = rng.uniform(0.1, 1.0)
    v, w = motion(case, fp, com, rng)
    rows = support_wrench_hull(fp, com, mu, v, w, resolution=RESOLUTION)
    exact = exact_samples(fp, com, mu, v, w, rng)
    g = rng.normal(size=(400, 6))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    proj = exact @ g.T
    exact_sup = proj.max(axis=0)
    diameter = (proj.max(axis=0) - proj.min(axis=0)).max()  # a lower bound: stricter
    hull_sup = (rows @ g.T).max(axis=0)
    assert np.all(hull_sup >= exact_sup - 1e-9)
    assert np.max(hull_sup - exact_sup) < 0.05 * diameter


def test_tight_with_direction_tolerance():
    rng = np.random.default_rng(17)
    tol_angle = 0.15
    for kind, case in [("box", "icr_inside"), ("polygon", "icr_outside")]:
        fp = random_footprint(kind, rng)
        com = random_com(fp, rng)
        mu = rng.uniform(0.2, 1.0)
        v, w = motion(case, fp, com, rng)
        rows = support_wrench_hull(fp, com, mu, v, w, direction_tolerance=tol_angle)
        x = np.repeat(polygon_points(fp, rng, n_bd=1500, n_in=200), 3, axis=0)
        t = true_frictions(x, com, mu, v, w, rng, tolerance=tol_angle)
        t[::3] = true_frictions(x[::3], com, mu, v, w, rng)  # nominal directions too
        exact = point_wrenches(x, t, com)
        x0 = icr(com, v, w)
        if _in_region(fp, x0):
            ang = np.linspace(0, 2 * np.pi, 720, endpoint=False)
            rim = mu * np.column_stack([np.cos(ang), np.sin(ang)])
            exact = np.vstack([exact, point_wrenches(np.repeat(x0[None], 720, axis=0), rim,
                                                     com)])
        g = rng.normal(size=(300, 6))
        proj = exact @ g.T
        diameter = (proj.max(axis=0) - proj.min(axis=0)).max()
        excess = (rows @ g.T).max(axis=0) - proj.max(axis=0)
        assert np.all(excess >= -1e-9) and excess.max() < 0.05 * diameter


def test_translation_is_exact():
    """Pure translation: the rows are exactly the footprint vertices' wrenches."""
    rng = np.random.default_rng(4)
    for kind in ("segment", "triangle", "polygon"):
        fp = random_footprint(kind, rng)
        com = random_com(fp, rng)
        v = np.array([0.3, -0.2, 0.05])
        rows = support_wrench_hull(fp, com, 0.6, v, np.zeros(3))
        expected = point_wrenches(fp, np.tile(-0.6 * v[:2] / np.linalg.norm(v[:2]),
                                              (len(fp), 1)), com)
        assert len(rows) == len(fp)
        for e in expected:
            assert np.min(np.abs(rows - e).max(axis=1)) < 1e-12


@pytest.mark.parametrize("resolution", [3, 8, 12, 16])
def test_stationary_friction_bound(resolution):
    """Stationary hull: friction reaches mu in every direction, never beyond mu/cos(pi/K)."""
    rng = np.random.default_rng(resolution)
    fp = random_footprint("box", rng)
    com = random_com(fp, rng)
    mu = 0.7
    rows = support_wrench_hull(fp, com, mu, resolution=resolution)
    ang = rng.uniform(0, 2 * np.pi, 200)
    g = np.column_stack([np.cos(ang), np.sin(ang)])
    support = (rows[:, :2] @ g.T).max(axis=0)
    assert np.all(support >= mu * (1 - 1e-12))
    assert np.all(support <= mu / np.cos(np.pi / resolution) * (1 + 1e-12))


# ---------------------------------------------------------------------------- analytic


def test_spinning_disk_friction_torque():
    """Disk of radius R spinning about its centre: 2/3 mu R inside, max |tau_z| = mu R."""
    radius, mu, n_sides = 0.1, 0.4, 128
    ang = 2 * np.pi * np.arange(n_sides) / n_sides
    fp = radius * np.column_stack([np.cos(ang), np.sin(ang)])
    com = np.array([0.0, 0.0, 0.07])
    w = np.array([0.0, 0.0, 1.5])
    rows = support_wrench_hull(fp, com, mu, np.zeros(3), w)
    torque_z = np.abs(rows[:, 5]).max()
    bound = mu * radius / np.cos(np.pi / RESOLUTION)  # documented outer tolerance
    assert mu * radius * (1 - 1e-9) <= torque_z <= bound
    # uniform pressure on the disk: friction opposes velocity, torque -2/3 mu R (analytic)
    expected = np.array([0, 0, 1, 0, 0, -2.0 / 3.0 * mu * radius])
    assert hull_residual(rows, expected) <= 1e-6
    # and the same computed by midpoint quadrature over the 128-gon itself (uniform pressure)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-radius, radius, (40000, 2))
    pts = pts[np.linalg.norm(pts, axis=1) <= radius * np.cos(np.pi / n_sides)]
    t = true_frictions(pts, com, mu, np.zeros(3), w, rng)
    mean_w = point_wrenches(pts, t, com).mean(axis=0)
    assert abs(mean_w[5] + 2 / 3 * mu * radius) < 0.02 * mu * radius
    assert hull_residual(rows, mean_w) <= 1e-6
    # nothing beyond mu R: the pure torque slightly beyond the bound is excluded
    beyond = np.array([0, 0, 1, 0, 0, -1.05 * bound])
    assert hull_residual(rows, beyond) > 1e-4


# -------------------------------------------------------------------------- degenerate


def test_far_icr_approaches_translation():
    """ICR receding to infinity: the hull's support converges to the translating hull's."""
    rng = np.random.default_rng(11)
    fp = random_footprint("box", rng)
    com = random_com(fp, rng)
    mu, wz = 0.5, 1.0
    direction = np.array([0.0, 1.0])  # ICR along +y, spinning +z: material moves along +x
    g = rng.normal(size=(200, 6))
    trans = support_wrench_hull(fp, com, mu, np.array([1.0, 0.0, 0.0]), np.zeros(3))
    sup_t = (trans @ g.T).max(axis=0)
    gaps = []
    for dist in (1.0, 10.0, 100.0, 1e4):
        x0 = fp.mean(axis=0) + dist * direction
        w = np.array([0.0, 0.0, wz])
        v = np.cross(w, com - np.append(x0, 0.0))
        rows = support_wrench_hull(fp, com, mu, v, w)
        gaps.append(np.abs((rows @ g.T).max(axis=0) - sup_t).max())
    assert gaps[-1] < 1e-3 and gaps[-1] < gaps[1] < gaps[0]


def test_zero_motion_is_stationary():
    """velocity = omega = 0 (or below the zero-speed threshold) gives the stationary hull."""
    rng = np.random.default_rng(12)
    fp = random_footprint("polygon", rng)
    com = random_com(fp, rng)
    g = rng.normal(size=(200, 6))
    stat = (support_wrench_hull(fp, com, 0.4) @ g.T).max(axis=0)
    for v in (np.zeros(3), np.array([1e-8, -1e-8, 0.0])):
        rows = support_wrench_hull(fp, com, 0.4, v, np.zeros(3))
        assert np.allclose((rows @ g.T).max(axis=0), stat, atol=1e-12)


def test_mu_zero_is_footprint_vertices():
    rng = np.random.default_rng(5)
    fp = random_footprint("polygon", rng)
    com = random_com(fp, rng)
    for v, w in [(None, None), motion("icr_inside", fp, com, rng)]:
        rows = support_wrench_hull(fp, com, 0.0, v, w)
        verts = point_wrenches(fp, np.zeros_like(fp), com)
        g = rng.normal(size=(100, 6))
        assert np.allclose((rows @ g.T).max(axis=0), (verts @ g.T).max(axis=0), atol=1e-12)


def test_point_footprint():
    com = np.array([0.0, 0.0, 0.1])
    p = np.array([[0.05, 0.0]])
    # sliding: a single friction direction, exactly
    rows = support_wrench_hull(p, com, 0.5, np.array([0.0, 1.0, 0.0]), np.zeros(3))
    exact = point_wrenches(p, np.array([[0.0, -0.5]]), com)
    assert np.allclose(rows, exact, atol=1e-12)
    # pivoting on the point: whole disk (friction +-mu in x and y all reachable)
    w = np.array([0.3, -0.2, 0.0])
    v = np.cross(w, com - np.array([0.05, 0.0, 0.0]))
    rows = support_wrench_hull(p, com, 0.5, v, w)
    for t in ([0.5, 0], [-0.5, 0], [0, 0.5], [0, -0.5]):
        assert hull_residual(rows, point_wrenches(p, np.array([t]), com)[0]) <= 1e-9


def test_segment_collinear_icr():
    """ICR on the segment's line, inside and outside the segment."""
    rng = np.random.default_rng(2)
    fp = np.array([[0.0, 0.0], [0.2, 0.0]])
    com = np.array([0.1, 0.05, 0.1])
    for x0 in ([0.05, 0.0], [0.4, 0.0], [0.0, 0.0]):
        v, w = rotation_about(np.array(x0), com, rng)
        rows = support_wrench_hull(fp, com, 0.7, v, w)
        x = polygon_points(fp, rng, 20, 0)
        x = np.vstack([x, [x0]]) if x0[0] <= 0.2 else x
        for wr in point_wrenches(x, true_frictions(x, com, 0.7, v, w, rng), com):
            assert hull_residual(rows, wr) <= 1e-4


# ------------------------------------------------------------------------------- batch


def test_batch_matches_single():
    rng = np.random.default_rng(9)
    fp = random_footprint("polygon", rng)
    coms = np.array([random_com(fp, rng) for _ in range(5)])
    mus = rng.uniform(0.1, 1.0, 5)
    marker = np.array([0.02, -0.01, 0.04])
    w = np.array([0.2, -0.1, 1.3])
    v_marker = np.array([0.1, 0.05, 0.0])
    batch = support_wrench_hull_batch(fp, coms, mus, v_marker, w, reference=marker,
                                      zero_speed_rtol=0.0)
    assert batch.shape[0] == 5 and batch.shape[2] == 6
    g = rng.normal(size=(300, 6))
    for i in range(5):
        v_com = v_marker + np.cross(w, coms[i] - marker)  # rigid-body velocity transport
        single = support_wrench_hull(fp, coms[i], mus[i], v_com, w, zero_speed_rtol=0.0)
        assert np.allclose((batch[i] @ g.T).max(axis=0), (single @ g.T).max(axis=0),
                           atol=1e-9)
    # reference=None: velocity is at each particle's own com, rows padded to a common m
    per_com = support_wrench_hull_batch(fp, coms, mus, v_marker, w)
    for i in range(5):
        single = support_wrench_hull(fp, coms[i], mus[i], v_marker, w)
        assert np.array_equal(np.unique(per_com[i], axis=0), np.unique(single, axis=0))
    # stationary
    stat = support_wrench_hull_batch(fp, coms, mus)
    for i in range(5):
        assert np.array_equal(stat[i], support_wrench_hull(fp, coms[i], mus[i]))


def test_deterministic_and_no_aliasing():
    fp = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1]])
    com = np.array([0.05, 0.03, 0.02])
    v, w = np.array([0.0, 0.1, 0.0]), np.array([0.0, 0.0, 1.0])
    a = support_wrench_hull(fp, com, 0.3, v, w)
    b = support_wrench_hull(fp.copy(), com.copy(), 0.3, v.copy(), w.copy())
    assert np.array_equal(a, b)
    assert not np.may_share_memory(a, fp)


# -------------------------------------------------------------------------- validation


def test_skew_matches_cross():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 3))
    assert np.allclose(skew(a) @ b, np.cross(a, b))


def test_table_velocity_field_matches_rigid_motion():
    rng = np.random.default_rng(8)
    v, w, p = rng.normal(size=(3, 3))
    a, omega_z = table_velocity_field(v, w, p)
    x = rng.normal(size=(5, 2))
    expected = material_velocity(x, p, v, w)
    assert np.allclose(a + omega_z * np.column_stack([-x[:, 1], x[:, 0]]), expected)


def test_feature_map_matches_cross_product():
    """Physical features (d, x, x1 d2 - x2 d1) map to [z + mu d; (x - c) x (z + mu d)]."""
    rng = np.random.default_rng(6)
    x, d = rng.normal(size=(7, 2)), rng.normal(size=(7, 2))
    phi = np.column_stack([d, x, x[:, 0] * d[:, 1] - x[:, 1] * d[:, 0]])
    coms, mus = rng.normal(size=(3, 3)), rng.uniform(0, 2, 3)
    out = wrenches_from_generators(phi, coms, mus)
    for i in range(3):
        assert np.allclose(out[i], point_wrenches(x, mus[i] * d, coms[i]), atol=1e-12)
    with pytest.raises(ValueError, match="features"):
        wrenches_from_generators(phi[:, :4], coms, mus)
    with pytest.raises(ValueError, match="mus"):
        wrenches_from_generators(phi, coms, -mus)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"footprint": [[0, 0], [1, np.nan], [0, 1]]}, "NaN"),
        ({"footprint": [[0, 0, 0]]}, "shape"),
        ({"footprint": np.zeros((0, 2))}, "shape"),
        ({"com": [0, 0]}, "com"),
        ({"com": [0, np.inf, 0]}, "com"),
        ({"mu": -0.1}, "mu"),
        ({"mu": np.nan}, "mu"),
        ({"footprint": [[0, 0], [1, 0], [0.2, 0.2], [0, 1]]}, "convex"),  # non-convex
        ({"footprint": [[0, 0], [1, 1], [1, 0], [0, 1]]}, "convex"),  # self-intersecting
        ({"footprint": [[1, 0], [-0.81, 0.59], [0.31, -0.95], [0.31, 0.95], [-0.81, -0.59]]},
         "convex"),  # pentagram: all turns left, winds twice
        ({"velocity": [1, 0, 0]}, "omega"),
        ({"omega": [0, 0, 1]}, "velocity"),
        ({"velocity": [1, 0], "omega": [0, 0, 1]}, "velocity"),
        ({"velocity": [1, 0, 0], "omega": [0, 0, np.nan]}, "omega"),
        ({"resolution": 2}, "resolution"),
        ({"direction_tolerance": -1.0}, "direction_tolerance"),
    ],
)
def test_bad_input_raises(kwargs, message):
    args = {"footprint": [[0, 0], [1, 0], [0, 1]], "com": [0.2, 0.2, 0.1], "mu": 0.5}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        support_wrench_hull(**args)


def test_footprint_orientation_and_convexify():
    sq = np.array([[0, 0], [0, 1], [1, 1], [1, 0]], dtype=float)  # clockwise
    out = validate_footprint(sq)
    area2 = np.sum(out[:, 0] * np.roll(out[:, 1], -1) - np.roll(out[:, 0], -1) * out[:, 1])
    assert area2 > 0 and len(out) == 4
    blob = np.array([[0, 0], [1, 0], [0.2, 0.2], [0, 1]], dtype=float)
    hull = validate_footprint(blob, convexify=True)
    assert {tuple(p) for p in hull} == {(0, 0), (1, 0), (0, 1)}
    collinear = validate_footprint([[0, 0], [1, 1], [2, 2]])
    assert {tuple(p) for p in collinear} == {(0, 0), (2, 2)}


def test_batch_bad_input():
    fp = [[0, 0], [1, 0], [0, 1]]
    with pytest.raises(ValueError, match="coms"):
        support_wrench_hull_batch(fp, np.zeros((3, 2)), np.ones(3))
    with pytest.raises(ValueError, match="mus"):
        support_wrench_hull_batch(fp, np.zeros((3, 3)), np.ones(2))
    with pytest.raises(ValueError, match="mus"):
        support_wrench_hull_batch(fp, np.zeros((3, 3)), -np.ones(3))
    with pytest.raises(ValueError, match="omega"):
        support_wrench_hull_batch(fp, np.zeros((3, 3)), np.ones(3), velocity=np.ones(3))
