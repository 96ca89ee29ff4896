"""The pivoting case of the support wrench hull (poke_gym.mechanics.pivot).

Oracles, independent of the construction: the true contact (an edge or a vertex on the
table, anywhere within ``position_error`` of the nominal one in 3-D) and its friction under
maximum power dissipation (computed here with ``np.cross``), tested for membership by the
linear programme of ``tests/test_mechanics_wrench.py``; tightness against a dense
brute-force sample of the exact set (the dilated contact x the friction disk).
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from poke_gym.belief.hull_generators import hull_generators
from poke_gym.belief.observation import Observation
from poke_gym.mechanics.pivot import contact_footprint, contact_slip, pivot_generators
from poke_gym.mechanics.wrench import friction_generators, wrenches_from_generators
from tests.test_mechanics_wrench import hull_residual, point_wrenches, true_frictions

RES = 16


def _edge(rng):
    a = rng.uniform(-0.2, 0.2, 2)
    d = rng.normal(size=2)
    b = a + rng.uniform(0.03, 0.15) * d / np.linalg.norm(d)
    return np.array([[*a, 0.0], [*b, 0.0]])


def _true_contact(nominal, err, rng, n):
    """Points of a true contact within ``err`` of the nominal one (3-D ball), on the table:
    a rigid shift of the whole edge (or vertex) and points along it."""
    shift = rng.normal(size=3)
    shift *= err * rng.uniform(0, 1) ** (1 / 3) / np.linalg.norm(shift)
    true = nominal + shift
    true[:, 2] = 0.0
    s = rng.random(n)[:, None]
    pts = true[0] + s * (true[-1] - true[0])
    return true, np.vstack([true[:, :2], pts[:, :2]])


def _com(nominal, rng):
    c = nominal[:, :2].mean(axis=0) + rng.normal(scale=0.04, size=2)
    return np.array([*c, rng.uniform(0.02, 0.2)])


def _motion(case, true, com, rng):
    """(velocity at the COM, omega) of each pivoting motion about the *true* contact."""
    e = true[0]
    if case == "held":
        return None, None
    if case == "edge_pivot":  # rotation about the true edge's axis: the edge is at rest
        axis = true[-1] - true[0]
        w = rng.choice([-1, 1]) * rng.uniform(0.5, 5.0) * axis / np.linalg.norm(axis)
        return np.cross(w, com - e), w
    if case == "vertex_pivot":  # any rotation about the true vertex
        w = rng.normal(size=3) * 2.0
        return np.cross(w, com - e), w
    if case == "slipping_pivot":  # rotation about the edge while the edge slides and turns
        axis = true[-1] - true[0]
        w = rng.uniform(0.5, 5.0) * axis / np.linalg.norm(axis)
        w[2] = rng.normal() * 0.5
        slip = np.append(rng.normal(scale=0.05, size=2), 0.0)
        return slip + np.cross(w, com - e), w
    raise AssertionError(case)


CASES = [("edge", "held"), ("edge", "edge_pivot"), ("edge", "slipping_pivot"),
         ("vertex", "held"), ("vertex", "vertex_pivot")]


@pytest.mark.parametrize("err", [0.0, 0.004])
@pytest.mark.parametrize(("shape", "case"), CASES)
def test_pivot_hull_is_sound(shape, case, err):
    """Every pressure on the true contact, and mixtures, lies in the hull (LP oracle)."""
    rng = np.random.default_rng(zlib.crc32(f"{shape}/{case}/{err}".encode()))
    for _ in range(3):
        nominal = _edge(rng)[: 1 if shape == "vertex" else 2]
        com, mu = _com(nominal, rng), rng.uniform(0.05, 1.2)
        true, x = _true_contact(nominal, err, rng, 10)
        v, w = _motion(case, true, com, rng)
        phi = pivot_generators(nominal, v, w, reference=None if v is None else com,
                               position_error=err, resolution=RES)
        rows = wrenches_from_generators(phi, com[None], np.array([mu]))[0]
        pw = point_wrenches(x, true_frictions(x, com, mu, v, w, rng), com)
        weights = rng.exponential(size=(4, len(pw)))
        mixtures = (weights / weights.sum(axis=1, keepdims=True)) @ pw
        for wr in np.vstack([pw, mixtures]):
            assert hull_residual(rows, wr) <= 1e-6


def test_dilation_is_needed():
    """Without position_error, a contact 4 mm off the nominal edge falls outside."""
    rng = np.random.default_rng(4)
    nominal = _edge(rng)
    com = _com(nominal, rng)
    n = np.array([-(nominal[1, 1] - nominal[0, 1]), nominal[1, 0] - nominal[0, 0]])
    off = nominal[:, :2].mean(axis=0) + 0.004 * n / np.linalg.norm(n)
    wr = point_wrenches(off[None], np.zeros((1, 2)), com)[0]
    tight = wrenches_from_generators(pivot_generators(nominal), com[None], np.array([0.5]))[0]
    wide = wrenches_from_generators(pivot_generators(nominal, position_error=0.004), com[None],
                                    np.array([0.5]))[0]
    assert hull_residual(tight, wr) > 1e-4
    assert hull_residual(wide, wr) <= 1e-9


@pytest.mark.parametrize(("shape", "err"), [("edge", 0.0), ("edge", 0.004), ("vertex", 0.004)])
def test_pivot_hull_is_tight(shape, err):
    """The hull's support exceeds the exact set's by < 3% of its diameter (K = 16, a
    16-sided dilation), the exact set sampled densely: the stadium (disk) x the rim."""
    rng = np.random.default_rng(zlib.crc32(f"tight/{shape}/{err}".encode()))
    nominal = _edge(rng)[: 1 if shape == "vertex" else 2]
    com, mu = _com(nominal, rng), 0.6
    phi = pivot_generators(nominal, position_error=err, footprint_resolution=16,
                           resolution=RES)
    rows = wrenches_from_generators(phi, com[None], np.array([mu]))[0]
    s = rng.random(400)[:, None]
    along = nominal[0, :2] + s * (nominal[-1, :2] - nominal[0, :2])
    ang = rng.uniform(0, 2 * np.pi, 400)
    x = along + err * np.column_stack([np.cos(ang), np.sin(ang)])  # the stadium's rim
    x = np.vstack([x, along])
    rim = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    xs = np.repeat(x, len(rim), axis=0)
    t = mu * np.tile(np.column_stack([np.cos(rim), np.sin(rim)]), (len(x), 1))
    exact = point_wrenches(xs, t, com)
    g = rng.normal(size=(300, 6))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    proj = exact @ g.T
    diameter = (proj.max(axis=0) - proj.min(axis=0)).max()
    excess = (rows @ g.T).max(axis=0) - proj.max(axis=0)
    assert np.all(excess >= -1e-9)
    assert excess.max() < 0.03 * diameter


def test_clean_edge_pivot_is_the_held_hull():
    """A rotation about a horizontal axis in the table plane moves no table point
    horizontally: the pivot's generators are the stationary ones."""
    rng = np.random.default_rng(8)
    nominal = _edge(rng)
    com = _com(nominal, rng)
    v, w = _motion("edge_pivot", nominal, com, rng)
    moving = pivot_generators(nominal, v, w, reference=com, position_error=0.003)
    held = pivot_generators(nominal, position_error=0.003)
    g = rng.normal(size=(200, 5))
    assert np.allclose((moving @ g.T).max(axis=0), (held @ g.T).max(axis=0), atol=1e-12)
    assert contact_slip(nominal, v, w, com) < 1e-12


def test_footprint_and_slip_against_direct_forms():
    rng = np.random.default_rng(3)
    nominal = _edge(rng)
    assert np.array_equal(pivot_generators(nominal),
                          friction_generators(nominal[:, :2], resolution=16))
    fp = contact_footprint(nominal, 0.005)  # the rectangle
    assert len(fp) >= 4
    t = nominal[1, :2] - nominal[0, :2]
    t /= np.linalg.norm(t)
    n = np.array([-t[1], t[0]])
    corners = [nominal[i, :2] + sa * 0.005 * t + sb * 0.005 * n
               for i, sa in ((0, -1), (1, 1)) for sb in (-1, 1)]
    for c in corners:
        assert np.min(np.linalg.norm(fp - c, axis=1)) < 1e-12
    # a vertex dilates to its circumscribed polygon: every vertex at r / cos(pi / k)
    vfp = contact_footprint(nominal[:1], 0.005, footprint_resolution=8)
    assert np.allclose(np.linalg.norm(vfp - nominal[0, :2], axis=1), 0.005 / np.cos(np.pi / 8))
    v, w = rng.normal(size=(2, 3))
    ref = rng.normal(size=3)
    direct = [np.linalg.norm((v + np.cross(w, p - ref))[:2]) for p in nominal]
    assert contact_slip(nominal, v, w, ref) == pytest.approx(max(direct), rel=1e-12)


def test_filter_takes_a_pivot_footprint_without_special_cases():
    """An Observation labelled pivoting, whose footprint is the dilated edge, gets its
    generators from hull_generators (twist noise included) and they contain the truth."""
    rng = np.random.default_rng(11)
    nominal = _edge(rng)
    com, mu = _com(nominal, rng), 0.7
    v, w = _motion("edge_pivot", nominal, com, rng)
    obs = Observation(position=com, rotation=np.eye(3), velocity=v, omega=w,
                      acceleration=np.zeros(3), alpha=np.zeros(3),
                      kinematics_cov=np.eye(6) * 1e-4, contact_point=com + [0.05, 0, 0],
                      force=np.zeros(3), force_cov=np.eye(3) * 1e-2,
                      footprint=contact_footprint(nominal, 0.003), motion="pivoting",
                      twist_cov=np.eye(6) * 1e-6)
    gens = hull_generators(obs, resolution=RES)
    rows = wrenches_from_generators(gens.features, com[None], np.array([mu]))[0]
    x = nominal[:, :2]
    for wr in point_wrenches(x, true_frictions(x, com, mu, None, None, rng), com):
        assert hull_residual(rows, wr) <= 1e-6


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"contact": np.zeros((3, 3))}, "contact"),
    ({"contact": [[0, 0, np.nan]]}, "NaN"),
    ({"contact": [[0, 0, 0]], "position_error": -1.0}, "position_error"),
    ({"contact": [[0, 0, 0]], "footprint_resolution": 2}, "footprint_resolution"),
])
def test_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        contact_footprint(**kwargs)
