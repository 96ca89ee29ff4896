"""Geometry bounds on simulated objects against the compiled model's truth (issue #4).

Small version of ``benchmarks.geometry_study``: the oracle is the convex hull of the compiled
MuJoCo geoms (``poke_gym.sim.truth.body_points`` + scipy ``ConvexHull``), sampled densely;
the bounds must satisfy inner <= truth <= outer at every check point (1 mm).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from benchmarks import geometry_study as gs
from poke_gym.geometry import GeometryBounds
from poke_gym.sim import PokeWorld, random_object
from poke_gym.sim.truth import body_points

SMALL = gs.StudySettings(pixels=96, n_check=1500, side_views=2)


@pytest.mark.parametrize("index", [1, 2, 3])  # cylinder, prism, composite
def test_bounds_contain_the_true_object(index):
    r = gs.study_object(index, seed=0, n_behaviours=3, settings=SMALL)
    assert r.n_check > 1500 and r.contacts > 10 and r.views_used > 0
    assert r.outer_violations == 0
    assert r.inner_violations == 0
    # volumes are an independent consequence of containment (Qhull of the truth)
    assert r.inner_volume <= r.true_volume * 1.001
    assert r.outer_volume >= r.true_volume * 0.999


def test_cli_writes_per_object_volumes_and_no_violations(tmp_path):
    out = tmp_path / "geo.json"
    code = gs.main(["--objects", "1", "--behaviours", "2", "--json", str(out),
                    "--pixels", "96"])
    data = json.loads(out.read_text())
    obj = data["objects"][0]
    assert obj["family"] == "box" and obj["violations"] == 0
    assert obj["inner_volume"] <= obj["true_volume"] <= obj["outer_volume"]
    assert data["summary"]["objects"] == 1 and code in (0, 1)


def test_violation_count_detects_a_bound_that_excludes_the_truth():
    # the checker itself must be able to fail: a workspace smaller than the object
    rng = np.random.default_rng(5)
    world = PokeWorld(random_object(rng, "box"), rng)
    g = GeometryBounds(workspace=((-0.01, -0.01, -0.01), (0.01, 0.01, 0.01)))
    g.add_surface_points(np.zeros((1, 3)))
    r = gs._report(0, "box", [], world, g, SMALL, rng, 1, 0, 0, 0, 0.0)
    assert r.outer_violations > 0.5 * r.n_check
    # and an inner point outside the truth is caught
    hull = ConvexHull(body_points(world.model, world.index.body))
    far = hull.points.max(axis=0) + 0.01
    g.add_surface_points(far[None])
    assert gs._report(0, "box", [], world, g, SMALL, rng, 1, 0, 0, 0, 0.0).inner_violations >= 1


def test_thin_keeps_one_point_per_cube():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 0.03, size=(2000, 3))
    out = gs.thin(pts, 0.01)
    keys = np.floor(out / 0.01)
    assert len(np.unique(keys, axis=0)) == len(out) == 27
    assert all(any(np.all(np.isclose(p, q)) for q in pts) for p in out[:5])


def test_same_seed_gives_identical_bounds():
    tiny = gs.StudySettings(pixels=64, n_check=200, side_views=1, free_space=False)
    a = gs.study_object(0, seed=7, n_behaviours=1, settings=tiny)
    b = gs.study_object(0, seed=7, n_behaviours=1, settings=tiny)
    assert a.behaviours == b.behaviours
    assert (a.inner_volume, a.outer_volume, a.contacts) == (b.inner_volume, b.outer_volume,
                                                           b.contacts)


def test_eroded_depth_hull_stays_inside_the_true_points_hull():
    """Oracle: the true points' own Qhull facets; noise bounded by the pad (uniform in a ball
    of radius pad), and, for the check to be able to fail, the same hull without erosion."""
    rng = np.random.default_rng(4)
    true = rng.normal(size=(400, 3))
    true = 0.04 * true / np.linalg.norm(true, axis=1, keepdims=True)  # on a 4 cm sphere
    pad = 1e-3
    u = rng.normal(size=true.shape)
    u *= pad * rng.random((len(true), 1)) ** (1 / 3) / np.linalg.norm(u, axis=1, keepdims=True)
    noisy = true + u
    hull = ConvexHull(true)
    excess = lambda v: (v @ hull.equations[:, :3].T + hull.equations[:, 3]).max()  # noqa: E731
    assert excess(gs.eroded_hull(noisy, pad)) <= 1e-12
    assert excess(noisy) > 1e-4  # without the pad the noisy hull pokes out
    assert ConvexHull(gs.eroded_hull(noisy, pad)).volume > 0.8 * hull.volume
    assert len(gs.eroded_hull(noisy[:3], pad)) == 0
