"""Tests of poke_gym.geometry on random convex objects with synthetic measurements.

Oracles: the true object's own vertices and facets (from scipy ConvexHull of its generating
points), analytic box volumes, Monte Carlo point checks, and direct angle computations for
silhouette padding. Measurements are sampled from the truth independently of the code.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from poke_gym.estimation.rotations import so3_exp
from poke_gym.geometry import (
    GeometryBounds,
    support_directions,
    top_silhouette_halfspaces,
    view_silhouette_halfspaces,
)

TOL = 1e-3  # 1 mm containment tolerance at checked points
WORKSPACE = ((-0.6, -0.6, -0.6), (0.6, 0.6, 0.6))


class Body:
    """A true convex object: vertices (v, 3), facets a . x <= b, on the table (min z = 0)."""

    def __init__(self, points: np.ndarray) -> None:
        points = points - np.array([0.0, 0.0, points[:, 2].min()])
        hull = ConvexHull(points)
        self.vertices = points[hull.vertices]
        self.a, self.b = hull.equations[:, :3], -hull.equations[:, 3]
        self.volume = hull.volume
        self.hull = hull
        self.points = points

    def inside(self, x: np.ndarray, tol: float = TOL) -> np.ndarray:
        return np.all(x @ self.a.T <= self.b + tol, axis=1)

    def distance_lower_bound(self, x: np.ndarray) -> np.ndarray:
        """max facet distance: a lower bound of the Euclidean distance for outside points."""
        return (x @ self.a.T - self.b).max(axis=1)

    def surface_samples(self, rng: np.random.Generator, n: int) -> np.ndarray:
        tri = self.points[self.hull.simplices]  # (f, 3, 3)
        area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        pick = rng.choice(len(tri), size=n, p=area / area.sum())
        w = rng.dirichlet(np.ones(3), size=n)
        return np.einsum("nk,nkj->nj", w, tri[pick])

    def interior_samples(self, rng: np.random.Generator, n: int) -> np.ndarray:
        w = rng.dirichlet(np.ones(len(self.vertices)) * 0.3, size=n)
        return w @ self.vertices


def random_box(rng: np.random.Generator) -> tuple[Body, np.ndarray]:
    dims = rng.uniform(0.03, 0.15, 3)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]) * dims
    corners -= np.array([dims[0] / 2, dims[1] / 2, 0.0])
    rot = so3_exp(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]))
    shift = np.array([*rng.uniform(-0.1, 0.1, 2), 0.0])
    return Body(corners @ rot.T + shift), dims


def random_cloud(rng: np.random.Generator) -> Body:
    pts = rng.normal(size=(14, 3)) * rng.uniform(0.02, 0.07, 3)
    pts = pts @ so3_exp(rng.normal(size=3)).T
    return Body(pts + np.array([*rng.uniform(-0.1, 0.1, 2), 0.0]))


def bodies(seed: int, n: int = 3) -> list[Body]:
    rng = np.random.default_rng(seed)
    return [random_box(rng)[0] if k % 2 == 0 else random_cloud(rng) for k in range(n)]


def free_tips(rng: np.random.Generator, body: Body, n: int, radius: float) -> np.ndarray:
    """Tip centres whose ball of ``radius`` misses the body (provably) and the table."""
    lo, hi = body.vertices.min(axis=0) - 0.03, body.vertices.max(axis=0) + 0.03
    out = np.zeros((0, 3))
    while out.shape[0] < n:
        x = rng.uniform(lo, hi, size=(4 * n, 3))
        ok = (body.distance_lower_bound(x) > radius) & (x[:, 2] > radius)
        out = np.concatenate([out, x[ok]])
    return out[:n]


def view_rays(body: Body, viewpoint: np.ndarray) -> np.ndarray:
    return body.vertices - viewpoint


def check_bounds(g: GeometryBounds, body: Body, rng: np.random.Generator) -> None:
    """inner inside true inside outer, at vertices and many sampled points."""
    assert np.all(g.contains_outer(body.vertices, tol=1e-6))
    assert np.all(g.contains_outer(body.interior_samples(rng, 500), tol=TOL))
    inner = g.inner_vertices()
    if inner.shape[0]:
        assert np.all(body.inside(inner, tol=1e-6))
        w = rng.dirichlet(np.ones(len(inner)) * 0.3, size=500)
        assert np.all(body.inside(w @ inner))
    assert g.inner_volume() <= body.volume * (1 + 1e-9)
    assert g.outer_volume() >= body.volume * (1 - 1e-9)


# ----------------------------------------------------------------------------- directions


def test_directions_are_antipodal_quasi_uniform():
    d = support_directions(100)
    assert d.shape == (200, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(d[100:], -d[:100], atol=0)
    assert np.any(np.all(np.isclose(d, [0, 0, -1]), axis=1))
    # covering radius: every direction of the sphere within 15 degrees of the set
    rng = np.random.default_rng(0)
    s = rng.normal(size=(20000, 3))
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    worst = np.degrees(np.arccos(np.clip((s @ d.T).max(axis=1), -1, 1))).max()
    assert worst < 15.0
    # no two directions nearly coincide
    dots = d @ d.T - 2 * np.eye(200)
    assert np.degrees(np.arccos(dots.max())) > 5.0


# ----------------------------------------------------------------------------- soundness


@pytest.mark.parametrize("seed", [1, 2])
def test_inner_true_outer_nested_and_outer_shrinks(seed):
    rng = np.random.default_rng(100 + seed)
    for body in bodies(seed, 2):
        g = GeometryBounds(WORKSPACE)
        vols = [g.outer_volume()]
        g.add_table()
        vols.append(g.outer_volume())
        g.add_silhouette(outline=body.vertices[:, :2])
        vols.append(g.outer_volume())
        check_bounds(g, body, rng)
        centre = body.vertices.mean(axis=0)
        for k in range(3):
            az = 2 * np.pi * k / 3 + 0.3
            vp = centre + 0.4 * np.array([np.cos(az), np.sin(az), 0.6])
            g.add_silhouette(viewpoint=vp, rays=view_rays(body, vp))
            vols.append(g.outer_volume())
            check_bounds(g, body, rng)
        g.add_surface_points(body.surface_samples(rng, 30))
        g.add_free_space(free_tips(rng, body, 8, 0.005), 0.005)
        vols.append(g.outer_volume())
        check_bounds(g, body, rng)
        assert g.inconsistencies == 0
        assert np.all(np.diff(vols) <= 1e-9)
        assert vols[2] < 0.5 * vols[1] and vols[-1] < vols[2]
        print(f"\nvolumes: true {body.volume:.3e}, inner {g.inner_volume():.3e}, "
              f"outer {vols[-1]:.3e} (steps {np.round(vols, 6)})")


def test_free_space_sweep_over_top_cuts_soundly():
    """A tip rastered just above a box's top lowers the outer bound's top, soundly."""
    rng = np.random.default_rng(7)
    body, dims = random_box(rng)
    g = GeometryBounds(WORKSPACE)
    g.add_table()
    g.add_silhouette(outline=body.vertices[:, :2])
    g.add_surface_points(body.surface_samples(rng, 20))
    before = g.outer_volume()
    top_before = g.com_box()[1][2]
    r = 0.005
    lo, hi = body.vertices[:, :2].min(axis=0), body.vertices[:, :2].max(axis=0)
    xs, ys = np.linspace(lo[0], hi[0], 5), np.linspace(lo[1], hi[1], 5)
    tips = np.array([[x, y, dims[2] + r + 1e-3] for x in xs for y in ys])
    assert np.all(body.distance_lower_bound(tips) > r)
    g.add_free_space(tips, r)
    check_bounds(g, body, rng)
    assert g.outer_volume() < before
    assert g.com_box()[1][2] < top_before
    assert g.inconsistencies == 0


@pytest.mark.parametrize("seed", [3, 4])
def test_free_space_near_surface_is_sound_and_cuts(seed):
    """Tips hovering just off every face (distance r + 0..3 mm) tighten the bound, soundly."""
    rng = np.random.default_rng(200 + seed)
    for body in bodies(seed, 2):
        g = GeometryBounds(WORKSPACE)
        g.add_table()
        g.add_silhouette(outline=body.vertices[:, :2])
        g.add_surface_points(body.surface_samples(rng, 25))
        before = g.outer_volume()
        r = 0.004
        tri = body.hull.simplices
        pick = rng.integers(0, len(tri), 80)
        w = rng.dirichlet(np.ones(3), size=80)
        on = np.einsum("nk,nkj->nj", w, body.points[tri[pick]])
        tips = on + body.a[pick] * (r + rng.uniform(1e-4, 3e-3, 80))[:, None]
        tips = tips[(tips[:, 2] > r) & (body.distance_lower_bound(tips) > r)]
        g.add_free_space(tips, r)
        check_bounds(g, body, rng)
        assert g.inconsistencies == 0
        assert g.outer_volume() < 0.9 * before
        print(f"\nfree space: outer {before:.3e} -> {g.outer_volume():.3e}, true {body.volume:.3e}")


def test_free_space_without_known_points_cuts_nothing():
    rng = np.random.default_rng(8)
    body = bodies(8, 1)[0]
    g = GeometryBounds(WORKSPACE)
    g.add_table()
    v0 = g.outer_volume()
    g.add_free_space(free_tips(rng, body, 5, 0.01), 0.01)
    assert g.outer_volume() == pytest.approx(v0, rel=1e-9)


# ----------------------------------------------------------------------------- volumes


def test_box_volumes_analytic():
    rng = np.random.default_rng(9)
    body, dims = random_box(rng)
    g = GeometryBounds(WORKSPACE)
    g.add_surface_points(body.vertices)
    assert g.inner_volume() == pytest.approx(np.prod(dims), rel=1e-9)
    g.add_table()
    g.add_silhouette(outline=body.vertices[:, :2])
    # four far, horizontal side views (nearly orthographic): the outer bound nears the box
    centre = body.vertices.mean(axis=0)
    for az in (0.0, np.pi / 2, np.pi, 1.5 * np.pi):
        vp = centre + 50.0 * np.array([np.cos(az), np.sin(az), 0.0])
        g.add_silhouette(viewpoint=vp, rays=view_rays(body, vp))
    vol = g.outer_volume()
    assert np.prod(dims) <= vol <= 1.01 * np.prod(dims)
    check_bounds(g, body, rng)


def test_dense_surface_sampling_matches_true_hull_volume():
    rng = np.random.default_rng(10)
    body = random_cloud(rng)
    g = GeometryBounds(WORKSPACE)
    g.add_surface_points(body.surface_samples(rng, 3000))
    ratio = g.inner_volume() / body.volume
    assert 0.97 < ratio <= 1.0 + 1e-9


def test_outer_volume_monte_carlo():
    """Outer volume (Qhull) against the hit fraction of its own half-spaces in its box."""
    rng = np.random.default_rng(11)
    body = random_cloud(rng)
    g = GeometryBounds(WORKSPACE)
    g.add_table()
    g.add_silhouette(outline=body.vertices[:, :2])
    vp = body.vertices.mean(axis=0) + np.array([0.3, -0.2, 0.3])
    g.add_silhouette(viewpoint=vp, rays=view_rays(body, vp))
    lo, hi = g.com_box()
    x = rng.uniform(lo, hi, size=(200000, 3))
    n, b = g.outer_halfspaces()
    frac = np.mean(np.all(x @ n.T <= b, axis=1))
    mc = frac * np.prod(hi - lo)
    sd = np.sqrt(frac * (1 - frac) / len(x)) * np.prod(hi - lo)
    assert abs(g.outer_volume() - mc) < 5 * sd


# ----------------------------------------------------------------------------- footprint


def _in_polygon(poly: np.ndarray, pts: np.ndarray, tol: float) -> np.ndarray:
    """Points inside a CCW convex polygon (k >= 3), by edge cross products."""
    e = np.roll(poly, -1, axis=0) - poly
    rel = pts[:, None, :] - poly[None]
    cross = e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0]
    return np.all(cross >= -tol * np.linalg.norm(e, axis=1)[None], axis=1)


@pytest.mark.parametrize("z_tol", [0.0, 0.01])
def test_footprint_is_superset(z_tol):
    rng = np.random.default_rng(12)
    for body in bodies(12, 4):
        g = GeometryBounds(WORKSPACE)
        g.add_table()
        g.add_silhouette(outline=body.vertices[:, :2])
        vp = body.vertices.mean(axis=0) + np.array([0.25, 0.25, 0.3])
        g.add_silhouette(viewpoint=vp, rays=view_rays(body, vp))
        g.add_surface_points(body.surface_samples(rng, 20))
        fp = g.footprint(z_tol)
        assert fp.shape[0] >= 3
        # signed area > 0: counter-clockwise
        x, y = fp[:, 0], fp[:, 1]
        assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
        low = body.vertices[body.vertices[:, 2] <= z_tol + 1e-12]
        pts = body.interior_samples(rng, 20000)
        pts = np.concatenate([low, pts[pts[:, 2] <= z_tol]])
        assert pts.shape[0] > 0
        assert np.all(_in_polygon(fp, pts[:, :2], 1e-9))


def test_footprint_pad_covers_disk_neighbourhood():
    """Every point within pad of the footprint (sampled on circles) is in the padded one."""
    rng = np.random.default_rng(16)
    body = random_cloud(rng)
    g = GeometryBounds(WORKSPACE)
    g.add_table()
    g.add_silhouette(outline=body.vertices[:, :2])
    fp = g.footprint(0.005)
    pad = 0.003
    big = g.footprint(0.005, pad=pad)
    ang = rng.uniform(0, 2 * np.pi, (len(fp), 64))
    ring = fp[:, None, :] + pad * 0.999 * np.stack([np.cos(ang), np.sin(ang)], axis=2)
    assert np.all(_in_polygon(big, ring.reshape(-1, 2), 1e-12))
    # the padded polygon stays close: its vertices are within pad / cos(half exterior angle)
    assert np.max(np.min(np.linalg.norm(big[:, None] - fp[None], axis=2), axis=1)) < 10 * pad


def test_pose_transforms_world_measurements():
    """Bounds kept in a moved body frame from world measurements, footprint back in world."""
    rng = np.random.default_rng(13)
    body_b, _ = random_box(rng)  # body-frame geometry (on the plane z_b = 0)
    rot = so3_exp(np.array([0.0, 0.0, 0.7]))
    pos = np.array([0.05, -0.02, 0.0])
    world = body_b.vertices @ rot.T + pos
    g = GeometryBounds(WORKSPACE)
    g.add_table(pose=(rot, pos))
    g.add_silhouette(outline=world[:, :2], pose=(rot, pos))
    g.add_surface_points(world[:4], pose=(rot, pos))
    assert np.all(g.contains_outer(body_b.vertices, tol=1e-6))
    assert np.all(body_b.inside(g.inner_vertices(), tol=1e-6))
    fp = g.footprint(0.0, pose=(rot, pos))
    bottom = world[world[:, 2] < 1e-9]
    assert np.all(_in_polygon(fp, bottom[:, :2], 1e-9))
    lo, hi = g.com_box()
    assert np.all(body_b.vertices >= lo - 1e-9) and np.all(body_b.vertices <= hi + 1e-9)
    centroid = body_b.vertices.mean(axis=0)
    assert g.satisfies_outer(centroid)
    assert not g.satisfies_outer(centroid - np.array([0.0, 0.0, centroid[2] + 0.01]))  # under table


# ----------------------------------------------------------------------------- silhouettes


def test_view_silhouette_pad_keeps_every_direction_within_pad():
    rng = np.random.default_rng(14)
    body = random_cloud(rng)
    vp = np.array([0.3, 0.2, 0.25])
    rays = view_rays(body, vp)
    pad = 0.02
    n, b = view_silhouette_halfspaces(vp, rays, pad=pad)
    # directions rotated from the true rays by just under pad, about random axes
    u = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    for _ in range(50):
        axis = np.cross(u, rng.normal(size=u.shape))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        moved = np.einsum("nij,nj->ni", so3_exp(axis * 0.999 * pad), u)
        pts = vp + moved * 0.4
        assert np.all(pts @ n.T <= b + 1e-12)
    n0, b0 = view_silhouette_halfspaces(vp, rays)
    assert np.all(body.vertices @ n0.T <= b0 + 1e-9)
    # without pad the cone is tight: the vertices touch it
    assert np.min(np.abs(body.vertices @ n0.T - b0)) < 1e-9


def test_top_silhouette_is_exact_support_horizontally():
    rng = np.random.default_rng(15)
    body = random_cloud(rng)
    n, b = top_silhouette_halfspaces(body.vertices[:, :2])
    support = (body.vertices @ n.T).max(axis=0)
    np.testing.assert_allclose(support, b, atol=1e-12)


# ----------------------------------------------------------------------------- bad input


def test_bad_inputs_raise():
    g = GeometryBounds(WORKSPACE)
    with pytest.raises(ValueError, match="points"):
        g.add_surface_points(np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(ValueError, match="radius"):
        g.add_free_space(np.zeros(3), -1.0)
    with pytest.raises(ValueError, match="either"):
        g.add_silhouette()
    with pytest.raises(ValueError, match="area"):
        g.add_silhouette(outline=[[0, 0], [1, 1], [2, 2]])
    with pytest.raises(ValueError, match="workspace"):
        GeometryBounds(((0, 0, 0), (0, 1, 1)))
    with pytest.raises(ValueError, match="z_tol"):
        g.footprint(-1.0)
    with pytest.raises(ValueError, match="rotation"):
        g.add_table(pose=(np.ones((3, 3)), np.zeros(3)))
    g.add_table()
    v = g.outer_volume()
    with pytest.raises(ValueError, match="inconsistent"):
        g.add_halfspaces([[0.0, 0.0, 1.0]], [-0.1])  # z <= -0.1 against the table
    assert g.outer_volume() == pytest.approx(v)  # a failed update leaves the bound unchanged


# ----------------------------------------------------------------------------- facet growth


def _raw_cone_and_tables(n_rays: int, n_tables: int):
    """A curved silhouette cone and tilted table planes, as raw half-spaces (numpy only)."""
    ang = np.linspace(0, 2 * np.pi, n_rays, endpoint=False)
    rim = np.stack([0.05 * np.cos(ang), 0.05 * np.sin(ang), np.zeros_like(ang)], 1)
    cam = np.array([0.0, 0.0, 0.5])
    tables = []
    for k in range(n_tables):
        rot = so3_exp(np.array([0.02 * k, 0.01 * k, 0.0]))
        # bounds frame at (rot, p) in the world: z_world >= 0 <=> -(R^T z) . x <= p_z
        tables.append((rot, np.array([0.0, 0.0, 0.03])))
    return cam, rim - cam, tables


def test_repeated_single_planes_keep_the_constraint_count_bounded_and_exact():
    """Regression (issue #4): adding planes one at a time after a 200-ray silhouette used to
    multiply near-duplicate facets (437 -> 114,222) until Qhull failed. Oracle: the raw
    half-spaces themselves, evaluated directly at random points."""
    n_rays, n_tables = 200, 25
    cam, rays, tables = _raw_cone_and_tables(n_rays, n_tables)
    g = GeometryBounds(workspace=((-0.4,) * 3, (0.4,) * 3))
    g.add_silhouette(viewpoint=cam, rays=rays, pad=0.003)
    raw_n, raw_b = view_silhouette_halfspaces(cam, rays, 0.003)
    raw_n = list(raw_n) + [np.eye(3)[i] * s for s in (1, -1) for i in range(3)]
    raw_b = list(raw_b) + [0.4] * 6
    counts = []
    for rot, p in tables:
        g.add_table(pose=(rot, p))
        z_b = rot.T @ np.array([0.0, 0.0, 1.0])
        raw_n.append(-z_b)
        raw_b.append(p[2])
        counts.append(len(g.outer_halfspaces()[1]))
    a, b = np.array(raw_n), np.array(raw_b)
    assert max(counts) <= len(b)  # never more constraints than were given
    # the same set as the raw constraints: every raw-feasible point inside (superset), every
    # point violating a raw constraint by more than 1e-6 m outside (no needless loss)
    rng = np.random.default_rng(3)
    lo, hi = g.com_box()
    x = rng.uniform(lo - 0.01, hi + 0.01, size=(20000, 3))
    viol = (x @ a.T - b).max(axis=1)
    inside = g.contains_outer(x, tol=1e-9)
    assert np.all(inside[viol <= 0]) and (viol <= 0).sum() > 1000
    assert not np.any(inside[viol > 1e-6])
    verts = g.outer_vertices()
    assert np.all((verts @ a.T - b).max(axis=1) < 1e-7)  # vertices satisfy every raw plane


def test_qhull_failure_falls_back_to_a_superset():
    """Nearly parallel planes that trouble Qhull are thinned to a subset: still a superset of
    the raw constraint set (oracle: direct evaluation)."""
    g = GeometryBounds(workspace=((-0.1,) * 3, (0.1,) * 3))
    rng = np.random.default_rng(5)
    n = np.tile([0.0, 0.0, -1.0], (40, 1)) + rng.normal(0, 1e-9, (40, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    b = rng.uniform(0.0, 1e-10, 40)
    g.add_halfspaces(n, b)
    x = rng.uniform(-0.1, 0.1, size=(5000, 3))
    feasible = np.all(x @ n.T <= b, axis=1)
    assert feasible.sum() > 1000
    assert np.all(g.contains_outer(x[feasible], tol=1e-9))
    assert len(g.outer_halfspaces()[1]) <= 46


def test_balls_flagged_as_missing_the_outer_bound_do_miss_it():
    """Oracle: Monte Carlo points of each ball tested against the raw constraints."""
    from poke_gym.geometry.free_space import touching_balls

    rng = np.random.default_rng(8)
    body, _ = random_box(rng)
    a, b = body.a, body.b
    centres = rng.uniform(-0.15, 0.15, size=(300, 3))
    radii = rng.uniform(0.005, 0.03, size=300)
    flag = touching_balls(a, b, centres, radii)
    u = rng.normal(size=(300, 2000, 3))
    u *= (rng.random((300, 2000, 1)) ** (1 / 3)) / np.linalg.norm(u, axis=2, keepdims=True)
    pts = centres[:, None, :] + radii[:, None, None] * u
    hits = np.any(np.all(pts @ a.T <= b, axis=2), axis=1)
    assert not np.any(hits & ~flag)  # never drops a ball that meets the polytope
    assert (~flag).sum() > 50 and hits.sum() > 20  # both cases occur


def test_summary_is_a_typed_record_of_the_bounds():
    """The summary holds what the bounds' own queries return (a box: oracle by hand)."""
    import dataclasses

    from poke_gym.geometry import GeometrySummary

    g = GeometryBounds(workspace=((-0.1, -0.2, 0.0), (0.1, 0.2, 0.3)))
    g.add_surface_points(np.array([[0.0, 0.0, 0.1], [0.05, 0.0, 0.1], [0.0, 0.05, 0.1],
                                   [0.0, 0.0, 0.15]]))
    s = g.summary()
    assert isinstance(s, GeometrySummary)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.inner_volume = 0.0  # type: ignore[misc]
    assert s.outer_volume == pytest.approx(0.2 * 0.4 * 0.3)
    assert s.inner_volume == pytest.approx(0.05 ** 3 / 6)
    np.testing.assert_allclose(s.com_box[0], [-0.1, -0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.com_box[1], [0.1, 0.2, 0.3], atol=1e-12)
    np.testing.assert_array_equal(s.outer_offsets, g.outer_offsets())
    np.testing.assert_array_equal(s.inner_offsets, g.inner_offsets())
    assert s.inconsistencies == g.inconsistencies == 0
