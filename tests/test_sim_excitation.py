"""The ``"v0.2"`` behaviours (poke_gym.sim.excitation) do what they claim, in the simulator.

Oracles: the true streams of the run (tilt, yaw, contact flags, accelerations) and, for the
release, the rigid-body fall about an edge, ``alpha = M_gravity / I_edge`` with ``I_edge``
from the parallel-axis theorem on the compiled inertia.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from poke_gym.sim.behaviours import KINDS_V02, behaviour_library
from poke_gym.sim.calibration import GRAVITY, layered_box, square_up
from poke_gym.sim.excitation import HOLD_TILTS, HOLD_TIME, aimed_offset
from poke_gym.sim.shapes import quat_to_mats
from poke_gym.sim.truth import inertia_matrix
from poke_gym.sim.world import PokeWorld

HALF = (0.04, 0.035, 0.05)


def _world(obj, library="v0.2"):
    return square_up(PokeWorld(obj, np.random.default_rng(0), library=library))


def _run(world, name, **kw):
    b = next(b for b in world.behaviours if b.name == name)
    return world.run_behaviour(b.index, **kw)


def _tilt(r):
    rot = quat_to_mats(r.true_marker_quat)
    return np.arccos(np.clip(rot[:, 2, 2], -1, 1)), rot


def _yaw(r):
    rot = quat_to_mats(r.true_marker_quat[[0, -1]])
    return float(np.arctan2(rot[1, 1, 0], rot[1, 0, 0]) - np.arctan2(rot[0, 1, 0], rot[0, 0, 0]))


def test_libraries():
    v0, v02 = behaviour_library(), behaviour_library(library="v0.2")
    assert len(v0) == 47 and v0 == behaviour_library(library="v0")
    assert len(v02) == 48 < 50
    assert {b.kind for b in v02} == set(KINDS_V02)
    assert [b.index for b in v02] == list(range(48))
    assert len({(b.kind, b.direction, b.offset, b.height) for b in v02}) == 48
    with pytest.raises(ValueError, match="library"):
        behaviour_library(library="v9")
    w = PokeWorld(layered_box(HALF, (0.5, 0.5)), np.random.default_rng(0))
    assert w.library == "v0" and w.behaviours == v0
    w2 = PokeWorld(layered_box(HALF, (0.5, 0.5)), np.random.default_rng(0), library="v0.2")
    assert pickle.loads(pickle.dumps(w2)).behaviours == v02 and w2.copy().library == "v0.2"


def test_topple_hold_holds_each_tilt():
    """Three holds, each starting within 0.02 rad above its target and steady to 0.5 deg
    over 0.3 s; the box is upright again at the end."""
    world = _world(layered_box(HALF, (0.5, 0.5)))
    r = _run(world, "topple_hold_d000_o+0.0")
    tilt, _ = _tilt(r)
    dt = float(r.times[1] - r.times[0])
    still = np.r_[False, np.all(np.diff(r.controls, axis=0) == 0.0, axis=1)] & r.contact
    edges = np.flatnonzero(np.diff(still.astype(int)))
    runs = [(a + 1, b + 1) for a, b in zip(edges[::2], edges[1::2], strict=False)
            if b - a >= int(0.9 * HOLD_TIME / dt)]
    assert len(runs) == len(HOLD_TILTS)
    for (i, j), target in zip(runs, HOLD_TILTS, strict=True):
        steady = tilt[i + int(0.1 / dt):j]
        assert target <= steady.mean() <= target + 0.02
        assert np.rad2deg(np.ptp(steady)) < 0.5
    assert tilt[-1] < 0.01


def test_release_lets_the_object_fall_freely_about_its_edge():
    """After the release the tip is off the object while it falls back; the fall is a clean
    pivot: alpha = M_gravity / I_edge to 2% (median), the edge's speed below 10% of the COM's
    (measured: 4-6%, the edge slips a little)."""
    obj = layered_box(HALF, (0.5, 0.5))
    world = _world(obj)
    truth = world.truth()
    com_b = np.array([truth["com_x"], truth["com_y"], truth["com_z"]])
    r = _run(world, "release_d000_o+0.0")
    tilt, rot = _tilt(r)
    off = np.flatnonzero(np.diff(r.contact.astype(int)) == -1)
    start = next(k + 1 for k in off if tilt[k] > 0.02)
    assert tilt[start] > 0.2
    assert not r.contact[start:].any()  # the tip stays off while it rocks back and settles
    landed = start + int(np.argmax(rot[start:, 0, 2] < 2e-3))
    sl = slice(start + 1, landed - 2)
    e = np.einsum("tij,j->ti", rot, [HALF[0], 0.0, -HALF[2]]) + r.true_marker_pos
    axis = rot[:, :, 1]
    rc = np.einsum("tij,j->ti", rot, com_b) + r.true_marker_pos - e
    m = truth["mass"]
    m_grav = np.einsum("ti,ti->t", axis, np.cross(rc, [0.0, 0.0, -m * GRAVITY]))
    i_world = np.einsum("tij,jk,tlk->til", rot, inertia_matrix(world.model, world.index.body),
                        rot)
    i_edge = (np.einsum("ti,tij,tj->t", axis, i_world, axis)
              + m * (np.einsum("ti,ti->t", rc, rc) - np.einsum("ti,ti->t", rc, axis) ** 2))
    alpha = np.einsum("ti,ti->t", axis, r.true_alpha)
    assert np.median(np.abs(alpha[sl] / (m_grav[sl] / i_edge[sl]) - 1.0)) < 0.02
    v_edge = r.true_velocity + np.cross(r.true_omega, e - r.true_marker_pos)
    v_com = r.true_velocity + np.cross(r.true_omega, rc + e - r.true_marker_pos)
    assert (np.linalg.norm(v_edge[sl], axis=1).max()
            < 0.1 * np.linalg.norm(v_com[sl], axis=1).max())
    assert tilt[-1] < 0.01


def test_spin_accelerates_the_yaw():
    """An off-centre accelerating push turns the box by more than 0.3 rad, with the yaw
    rate growing during the push (mean angular acceleration above 5 rad/s^2)."""
    world = _world(layered_box(HALF, (0.5, 0.5), mu=0.5))
    r = _run(world, "spin_d000_o+0.8")
    assert abs(_yaw(r)) > 0.3
    c = np.flatnonzero(r.contact)
    w = r.true_omega[c, 2]
    k = int(np.argmax(np.abs(w)))
    gain = abs(w[k]) - abs(w[0])
    assert gain / (r.times[c[k]] - r.times[c[0]]) > 5.0


def test_turn_moves_an_object_a_slide_cannot():
    """m mu g = 24.5 N: a straight slide saturates at the 15 N per-axis limit and leaves the
    box in place; the turning push along the diagonal turns it."""
    obj = layered_box((0.04, 0.035, 0.03), (1.25, 1.25), mu=1.0)
    still = _run(_world(obj), "slide_aimed_d000_o+0.0")
    assert np.linalg.norm(still.true_marker_pos[-1] - still.true_marker_pos[0]) < 0.002
    turned = _run(_world(obj), "turn_d045_o+0.9")
    assert abs(_yaw(turned)) > 0.2


def test_aimed_slide_translates_through_the_com():
    """A box whose heavy half is at -y: a slide along +x through the silhouette centroid
    spins it, the same slide aimed at the true COM translates it."""
    obj = layered_box((0.05, 0.03, 0.02), (0.8, 0.2), mu=0.4, axis=1)
    world = _world(obj)
    truth = world.truth()
    pos, quat = world.marker_pose()
    com = quat_to_mats(quat[None])[0] @ [truth["com_x"], truth["com_y"], truth["com_z"]] + pos
    centred = _run(world, "slide_aimed_d000_o+0.0")
    aimed = _run(_world(obj), "slide_aimed_d000_o+0.0", target=com)
    assert abs(_yaw(centred)) > 0.3
    assert abs(_yaw(aimed)) < 0.1
    moved = aimed.true_marker_pos[-1, :2] - aimed.true_marker_pos[0, :2]
    assert moved[0] > 0.1
    with pytest.raises(ValueError, match="slide_aimed"):
        _run(_world(obj), "slide_d000_o+0.4", target=com)
    with pytest.raises(ValueError, match="target"):
        aimed_offset(np.array([np.nan, 0.0]), np.zeros(2), 0.0, 0.05)
    assert aimed_offset(np.array([0.0, 1.0]), np.zeros(2), 0.0, 0.05) == pytest.approx(0.8)
