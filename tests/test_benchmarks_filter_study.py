"""The synthetic generator obeys its model exactly, and the study command runs end to end.

Oracle for the generator: the table wrench the true parameters imply, computed here from the
observation's fields by Newton-Euler about the centre of mass (written in this file), must lie
in ``N * H`` (the true support wrench hull for the motion case) by an LP membership check
(scipy linprog) on a fine inner sampling of the hull; a wrench pushed just outside the friction
limit must fail the same check, so the check can fail.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import linprog

from benchmarks import synthetic
from poke_gym import PARAMETER_NAMES
from poke_gym.belief.observation import GRAVITY, MOTION_CASES


def _implied_wrench(obs, truth):
    """Table wrench on the object (force; torque about the COM), world frame."""
    m = truth["mass"]
    c_body = np.array([truth["com_x"], truth["com_y"], truth["com_z"]])
    i_body = np.array([[truth["ixx"], truth["ixy"], truth["ixz"]],
                       [truth["ixy"], truth["iyy"], truth["iyz"]],
                       [truth["ixz"], truth["iyz"], truth["izz"]]])
    r = obs.rotation
    arm = r @ c_body
    com = obs.position + arm
    a_com = (obs.acceleration + np.cross(obs.alpha, arm)
             + np.cross(obs.omega, np.cross(obs.omega, arm)))
    i_w = r @ i_body @ r.T
    force = m * a_com - obs.force - m * np.array([0.0, 0.0, -GRAVITY])
    torque = (i_w @ obs.alpha + np.cross(obs.omega, i_w @ obs.omega)
              - np.cross(obs.contact_point - com, obs.force))
    return np.concatenate([force, torque]), com


def _hull_atoms(obs, com, mu, fine=48):
    """Unit-normal wrenches of pressure at footprint points with the case's friction."""
    fp = obs.footprint
    if obs.motion != "rotating":  # friction independent of x: wrench affine in x, vertices
        pts = fp
    else:  # the box's rectangle: a fine grid including the boundary
        u, v = np.meshgrid(np.linspace(0, 1, fine), np.linspace(0, 1, fine))
        e1, e2 = fp[1] - fp[0], fp[3] - fp[0]
        pts = fp[0] + u.reshape(-1, 1) * e1 + v.reshape(-1, 1) * e2
    pts = np.column_stack([pts, np.zeros(len(pts))])
    moving = obs.motion in ("translating", "rotating")
    if moving:
        vel = obs.velocity + np.cross(obs.omega, pts - obs.position)
        speed = np.linalg.norm(vel, axis=1)
        keep = speed > 1e-12
        pts, fr = pts[keep], -mu * vel[keep] / speed[keep, None]
    else:  # friction anywhere in the disk: its rim suffices (and the disk is inscribed)
        ang = np.linspace(0, 2 * np.pi, 97)[:-1]
        rim = np.column_stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)]) * mu
        pts, fr = np.repeat(pts, len(rim), axis=0), np.tile(rim, (len(pts), 1))
    gen = np.array([0.0, 0.0, 1.0]) + fr
    return np.concatenate([gen, np.cross(pts - com, gen)], axis=1)


def _membership_slack(atoms, target):
    """Smallest max-abs residual of target - sum_i w_i atoms_i over w >= 0 (an LP)."""
    n = len(atoms)
    scale = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])  # torques in N dm: comparable units
    a = (atoms * scale).T
    t = target * scale
    # variables w (n), s; minimise s subject to -s <= t - A w <= s
    c = np.zeros(n + 1)
    c[-1] = 1.0
    ones = np.ones((6, 1))
    a_ub = np.block([[-a, -ones], [a, -ones]])
    b_ub = np.concatenate([-t, t])
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=[(0, None)] * (n + 1), method="highs")
    assert res.status == 0
    return res.fun / max(1.0, float(np.abs(t).max()))


@pytest.mark.parametrize("motion", MOTION_CASES)
def test_noiseless_observations_lie_in_the_true_hull(motion):
    rng = np.random.default_rng(11)
    for _ in range(3):
        obj = synthetic.sample_object(rng)
        truth = obj.truth()
        inst = synthetic.exact_instant(obj, motion, rng)
        obs = inst.observation
        w, com = _implied_wrench(obs, truth)
        assert w[2] == pytest.approx(inst.normal_force, rel=1e-9)
        assert w[2] > 0
        atoms = _hull_atoms(obs, com, truth["mu"])
        assert _membership_slack(atoms, w) < 2e-3
        # the check can fail: a horizontal table force 10% beyond the friction limit
        bad = w.copy()
        horiz = np.linalg.norm(w[:2])
        bad[:2] = (w[:2] / horiz if horiz > 0 else np.array([1.0, 0.0])) * 1.1 * truth["mu"] * w[2]
        assert _membership_slack(atoms, bad) > 1e-2


def test_motion_kinematics_are_rigid_and_consistent():
    rng = np.random.default_rng(5)
    obj = synthetic.sample_object(rng)
    for motion in MOTION_CASES:
        obs = synthetic.exact_instant(obj, motion, rng).observation
        # every box corner stays on or above the table, and the footprint touches it
        corners = obj.corners_body() @ obs.rotation.T + obs.position
        assert corners[:, 2].min() == pytest.approx(0.0, abs=1e-12)
        if motion == "stationary":
            assert not np.any(obs.velocity) and not np.any(obs.omega)
        if motion in ("translating", "rotating", "stationary"):
            assert obs.omega[:2] == pytest.approx([0.0, 0.0]) and obs.velocity[2] == 0.0
            assert len(obs.footprint) == 4
        if motion == "pivoting":
            assert len(obs.footprint) == 2
            for end in obs.footprint:  # the pivot edge is at rest
                x = np.array([*end, 0.0])
                assert np.linalg.norm(obs.velocity + np.cross(obs.omega, x - obs.position)) \
                    < 1e-12


def test_generate_is_seeded_and_checks_input():
    a = synthetic.generate(np.random.default_rng(3), 5)
    b = synthetic.generate(np.random.default_rng(3), 5)
    assert a[2] == b[2] and set(a[2]) >= set(PARAMETER_NAMES)
    for oa, ob in zip(a[1], b[1], strict=True):
        assert np.array_equal(oa.force, ob.force) and np.array_equal(oa.alpha, ob.alpha)
    assert {o.motion for o in a[1]} == set(MOTION_CASES)
    from poke_gym.belief.particles import from_physical

    rng = np.random.default_rng(9)
    for _ in range(30):  # the truth always lies in the support of the study's prior
        obj = synthetic.sample_object(rng)
        theta = np.array([[obj.truth()[k] for k in PARAMETER_NAMES]])
        assert synthetic.make_prior(obj).contains(from_physical(theta))[0]
    with pytest.raises(ValueError, match="n_observations"):
        synthetic.generate(np.random.default_rng(0), 0)
    with pytest.raises(ValueError, match="motion"):
        synthetic.exact_instant(a[0], "flying", np.random.default_rng(0))


def test_small_study_end_to_end(tmp_path):
    from benchmarks import filter_study
    from poke_gym.belief.rules import available_rules

    out, png = tmp_path / "study.json", tmp_path / "widths.png"
    filter_study.main(["--seeds", "2", "--observations", "4", "--particles", "64",
                       "--json", str(out), "--plot", str(png)])
    payload = json.loads(out.read_text())
    assert payload["rule"] == "likelihood"
    assert set(payload["rules"]) == set(available_rules())
    for summary in [payload, *payload["rules"].values()]:
        assert set(summary["coverage"]) == set(PARAMETER_NAMES)
        assert set(summary["width_ratio"]) == set(PARAMETER_NAMES)
        assert all(0.0 <= v <= 1.0 for v in summary["coverage"].values())
        assert all(0.0 <= v <= 1.0 + 1e-9 for v in summary["width_ratio"].values())
    for name, summary in payload["rules"].items():
        assert summary["failures"] == 0, (name, summary["errors"])
        curve = summary["width_vs_observations"]
        assert curve["observations"] == [1, 2, 3, 4]
        assert len(curve["median_normalised_width"]) == 4
    # coverage is the fraction of runs whose truth is inside the final interval
    runs = [r for r in payload["runs"] if r["rule"] == "likelihood"]
    for k in PARAMETER_NAMES:
        inside = [r["intervals"][k][0] <= r["truth"][k] <= r["intervals"][k][1] for r in runs]
        assert payload["coverage"][k] == pytest.approx(np.mean(inside))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob("*.tmp"))  # the atomic write left no temporary behind


def test_filter_newton_euler_agrees_with_the_generator():
    """Cross-check: the filter's implied table wrench at the truth equals this file's."""
    from poke_gym.mechanics.newton_euler import implied_table_wrench

    rng = np.random.default_rng(8)
    for motion in MOTION_CASES:
        obj = synthetic.sample_object(rng)
        truth = obj.truth()
        obs = synthetic.exact_instant(obj, motion, rng).observation
        expected, _ = _implied_wrench(obs, truth)
        got = implied_table_wrench(obs, np.array([obj.mass]), obj.com[None], obj.inertia[None],
                                   gravity=GRAVITY).wrench[0]
        assert got == pytest.approx(expected, rel=1e-9, abs=1e-9 * np.abs(expected).max())
