"""Behaviours against physics oracles: Coulomb sliding force, a box's analytic surface,
finite differences of the true poses, the configured noise, the force limit."""

from __future__ import annotations

import numpy as np
import pytest

from poke_gym.sim.behaviours import KINDS, behaviour_library
from poke_gym.sim.calibration import GRAVITY, calibration_box
from poke_gym.sim.sensors import SensorNoise
from poke_gym.sim.shapes import quat_conj, quat_mul, quat_to_mat
from poke_gym.sim.world import PokeWorld

HALF = np.array([0.04, 0.035, 0.02])


def _world(mu=0.4, mass=0.5, half=HALF, seed=0, **kw):
    return PokeWorld(calibration_box(mu, mass, tuple(half)), np.random.default_rng(seed), **kw)


def _first(world, kind, offset=0.0):
    return next(b for b in world.behaviours if b.kind == kind and b.offset == offset)


def _box_sdf(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    q = np.abs(p) - half
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0)


def _tilt(quats: np.ndarray) -> np.ndarray:
    return np.array([np.arccos(np.clip(quat_to_mat(q)[2, 2], -1, 1)) for q in quats])


def test_library_is_small_and_complete():
    lib = behaviour_library()
    assert len(lib) < 50
    assert {b.kind for b in lib} == set(KINDS)
    assert [b.index for b in lib] == list(range(len(lib)))
    assert len({(b.kind, b.direction, b.offset, b.height) for b in lib}) == len(lib)


def test_slide_push_feels_coulomb_friction():
    mu, mass = 0.4, 0.5
    world = _world(mu, mass)
    r = world.run_behaviour(_first(world, "slide").index)
    assert r.contact_detected
    sliding = (np.linalg.norm(r.true_velocity, axis=1) > 0.02) & r.contact
    assert sliding.sum() > 100
    f = r.true_tip_force[sliding]
    normal = mass * GRAVITY - f[:, 2]  # the table carries weight minus the tip's lift
    # Newton along the table: the tip's push minus the object's m a is the table's friction
    friction = f[:, :2] - mass * r.true_acceleration[sliding, :2]
    ratio = np.linalg.norm(friction, axis=1).mean() / (mu * normal).mean()
    assert ratio == pytest.approx(1.0, abs=0.05)
    # the slide speeds up after its steady part: the inertial share of the push is m a
    u = np.array([np.cos(r.behaviour.direction), np.sin(r.behaviour.direction)])
    speed = np.linalg.norm(r.true_velocity[r.contact, :2], axis=1)
    assert speed.max() > 0.8 * world.motion.slide_top_speed
    fast = sliding & (np.linalg.norm(r.true_velocity[:, :2], axis=1) > 0.15)
    accel = (r.true_acceleration[fast, :2] @ u).mean()
    assert accel > 0.5 * world.motion.slide_accel
    push = (r.true_tip_force[fast, :2] @ u).mean()
    assert push - mu * mass * GRAVITY == pytest.approx(mass * accel, rel=0.3)
    moved = r.true_marker_pos[-1, :2] - r.true_marker_pos[0, :2]
    assert moved @ u > 0.02  # pushed along the ray


def test_heavy_object_cannot_be_slid_within_the_force_limit():
    world = _world(mu=1.0, mass=3.0)  # mu m g = 29 N > f_max = 15 N per axis
    r = world.run_behaviour(_first(world, "slide").index)
    assert np.linalg.norm(r.true_marker_pos[-1] - r.true_marker_pos[0]) < 0.002
    # the push saturates near the limit, never far beyond it (transients allowed 20 %)
    horiz = np.abs(r.true_tip_force[:, :2] @ np.array([np.cos(r.behaviour.direction),
                                                       np.sin(r.behaviour.direction)]))
    assert 0.8 * world.config.f_max < horiz.max() < 1.2 * world.config.f_max


def test_probe_touches_the_surface_without_moving_it():
    world = _world()
    for kind in ("probe", "probe_top"):
        r = world.run_behaviour(_first(world, kind).index)
        assert r.contact_detected and len(r.contact_points) > 10
        assert np.linalg.norm(r.true_marker_pos[-1] - r.true_marker_pos[0]) < 1e-3
        assert _tilt(r.true_marker_quat).max() < np.deg2rad(1.0)
        # contact points on the box surface (marker frame = box centre frame here)
        assert np.abs(_box_sdf(r.contact_points_marker, HALF)).max() < 1e-3


def test_free_space_is_outside_the_object():
    world = _world()
    for i in (0, 20, 40, 43):
        r = world.run_behaviour(i)
        d = _box_sdf(r.free_space_marker, HALF)
        assert len(d) > 100
        # the tip sphere around every free sample is outside the box (0.5 mm penetration slack)
        assert d.min() > r.tip_radius - 5e-4


def test_topple_tips_a_tall_box_and_probe_does_not():
    world = _world(mu=0.9, mass=0.5, half=np.array([0.03, 0.03, 0.1]))
    r = world.run_behaviour(_first(world, "topple").index)
    assert _tilt(r.true_marker_quat)[-1] > np.deg2rad(60)
    world.reset(np.random.default_rng(1))
    r = world.run_behaviour(_first(world, "probe").index)
    assert _tilt(r.true_marker_quat).max() < np.deg2rad(1.0)


def test_true_kinematics_match_finite_differences():
    world = _world()
    r = world.run_behaviour(_first(world, "slide").index)
    h = world.model.opt.timestep
    # semi-implicit Euler: v[t+1] = v[t] + h a[t], p[t+1] = p[t] + h v[t+1]
    assert np.allclose((r.true_velocity[1:] - r.true_velocity[:-1]) / h,
                       r.true_acceleration[:-1], atol=1e-8)
    assert np.allclose((r.true_marker_pos[1:] - r.true_marker_pos[:-1]) / h,
                       r.true_velocity[1:], atol=1e-8)
    assert np.abs(r.true_velocity).max() > 0.01


def test_noise_has_the_configured_spread():
    noise = SensorNoise(marker_pos=[1e-3, 2e-3, 3e-3], marker_rot=[4e-3, 1e-3, 2e-3],
                        tip_pos=5e-4, tip_force=[0.1, 0.2, 0.05])
    world = _world(noise=noise)
    r = world.run_behaviour(0)
    n = len(r)
    tol = 4.0 / np.sqrt(2 * n)  # ~4 sigma of a sample standard deviation
    for noisy, true, std in ((r.marker_pos, r.true_marker_pos, noise.marker_pos),
                             (r.tip_pos, r.true_tip_pos, noise.tip_pos),
                             (r.tip_force, r.true_tip_force, noise.tip_force)):
        e = noisy - true
        assert np.allclose(e.std(axis=0) / std, 1.0, atol=tol)
        assert np.all(np.abs(e.mean(axis=0)) < 4 * std / np.sqrt(n))
    dq = np.array([quat_mul(quat_conj(a), b) for a, b in zip(r.true_marker_quat,
                                                             r.marker_quat, strict=True)])
    dq *= np.sign(dq[:, :1])
    rotvec = 2 * dq[:, 1:]  # small angles
    assert np.allclose(rotvec.std(axis=0) / noise.marker_rot, 1.0, atol=tol)


def test_noise_free_streams_equal_the_truth():
    world = _world(noise=SensorNoise.none())
    r = world.run_behaviour(3)
    assert np.array_equal(r.marker_pos, r.true_marker_pos)
    assert np.array_equal(r.tip_force, r.true_tip_force)


def test_drifted_object_is_recentred():
    world = _world()
    a = world.index.obj_qpos
    world.data.qpos[a:a + 2] = [0.25, -0.1]
    r = world.run_behaviour(0)
    assert r.recentred
    assert np.linalg.norm(r.true_marker_pos[0, :2]) < 1e-9
    # within the radius the object stays where it is (a slide may carry it past the radius)
    world.data.qpos[a:a + 2] = [0.05, -0.02]
    r = world.run_behaviour(42)
    assert not r.recentred
    np.testing.assert_allclose(r.true_marker_pos[0, :2], [0.05, -0.02], atol=1e-6)


def test_bad_index_is_rejected():
    world = _world()
    with pytest.raises(ValueError, match="outside"):
        world.run_behaviour(len(world.behaviours))
    with pytest.raises(ValueError, match="rng"):
        world.reset(0)  # type: ignore[arg-type]


def test_contact_point_estimate_is_within_the_tip_radius():
    world = _world(noise=SensorNoise.none())
    r = world.run_behaviour(_first(world, "slide").index)
    assert np.all(np.isfinite(r.true_contact_point))
    firm = r.contact & (np.linalg.norm(r.true_tip_force, axis=1) > 0.2)
    est = r.contact_point_estimate()
    err = np.linalg.norm(est[firm] - r.true_contact_point[firm], axis=1)
    # the true contact point is on the tip sphere (up to the contact's penetration) ...
    gap = np.linalg.norm(r.true_contact_point[firm] - r.true_tip_pos[firm], axis=1)
    assert np.allclose(gap, r.tip_radius, atol=5e-4)
    # ... and so is the estimate, off by the force's lean from the normal, which Coulomb's
    # cone (tip friction) bounds by atan(mu_tip): chord 2 r sin(lean / 2)
    lean = np.arctan(world.config.tip_friction)
    assert firm.sum() > 100 and err.max() < 2 * r.tip_radius * np.sin(lean / 2) + 5e-4


def test_slides_touch_low_topples_high_and_the_tip_clears_the_table():
    """Oracle: the box's analytic faces (contacts at the planned fraction of its height) and
    the table plane z = 0 against the true tip positions."""
    from poke_gym.sim.behaviours import SLIDE_HEIGHT, TABLE_CLEARANCE, TOP_MARGIN, TOPPLE_HEIGHT

    half = np.array([0.04, 0.035, 0.06])
    top = 2 * half[2]
    world = _world(mu=0.9, mass=2.0, half=half)
    r = world.run_behaviour(_first(world, "slide").index)
    floor = r.tip_radius + TABLE_CLEARANCE
    assert r.true_tip_pos[:, 2].min() > floor - 5e-4  # the tip sphere never nears the table
    z = r.contact_points[:, 2]
    want = np.clip(SLIDE_HEIGHT * top, floor, top - TOP_MARGIN)
    assert len(z) > 10 and np.abs(z - want).max() < 2e-3  # contacts at the planned height
    world.reset(np.random.default_rng(2))
    r = world.run_behaviour(_first(world, "topple").index)
    first = r.contact_points[:10, 2]  # before the box tips
    want = np.clip(TOPPLE_HEIGHT * top, floor, top - TOP_MARGIN)
    assert np.abs(first - want).max() < 2e-3


def test_push_steps_profile_and_motion_validation():
    """The slide's commanded speed: push_speed for the steady time, then a ramp of slope
    slide_accel to the top speed; topples and slide_accel = 0 keep the constant push."""
    from poke_gym.sim.behaviours import Motion, push_steps

    m, dt = Motion(), 0.002
    speed = push_steps("slide", m, dt) / dt
    steady = int(np.ceil(m.slide_steady_time / dt))
    np.testing.assert_allclose(speed[:steady], m.push_speed)
    np.testing.assert_allclose(np.diff(speed[steady:]) / dt, m.slide_accel, rtol=1e-9)
    assert speed[-1] == pytest.approx(m.slide_top_speed, abs=m.slide_accel * dt)
    topple = push_steps("topple", m, dt)
    assert topple.sum() == pytest.approx(m.topple_distance, abs=m.push_speed * dt)
    np.testing.assert_allclose(topple, m.push_speed * dt)
    flat = push_steps("slide", Motion(slide_accel=0.0), dt)
    assert flat.sum() == pytest.approx(m.push_distance, abs=m.push_speed * dt)
    for bad in ({"push_speed": 0.0}, {"slide_accel": -1.0}, {"settle_time": float("nan")},
                {"slide_top_speed": 0.01}):
        with pytest.raises(ValueError, match="Motion." + next(iter(bad))):
            Motion(**bad)
