"""The env's glue and summary against independent oracles (analytic boxes, brute force)."""

from __future__ import annotations

import ast
import dataclasses
import re

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from poke_gym import PARAMETER_NAMES
from poke_gym.envs.experiment import (
    ExperimentConfig,
    add_view,
    enclosing_polygon,
    make_prior,
    pose_error,
    result_observations,
    take_view,
)
from poke_gym.envs.summary import OBS_SIZE, Outcome, axis_offsets, belief_vector
from poke_gym.geometry import GeometryBounds, GeometrySummary
from poke_gym.sim import PokeWorld
from poke_gym.sim.shapes import quat_to_mat

HALF = np.array([0.04, 0.03, 0.02])
SITE = np.array([0.01, 0.0, 0.02])
BOX = f"""<body>
  <geom type="box" size="{HALF[0]} {HALF[1]} {HALF[2]}" density="500" friction=".5"/>
  <site name="marker" pos="{SITE[0]} {SITE[1]} {SITE[2]}"/>
</body>"""


def _corners_marker() -> np.ndarray:
    """(8, 3) box corners in the marker frame (site axes = body axes), m."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return signs * HALF - SITE


def _in_hull(points: np.ndarray, hull_pts: np.ndarray, tol: float) -> np.ndarray:
    h = ConvexHull(hull_pts)
    return np.all(points @ h.equations[:, :3].T + h.equations[:, 3] <= tol, axis=1)


def test_enclosing_polygon_contains_dilated_points():
    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = rng.normal(size=(int(rng.integers(1, 9)), 2)) * 0.05
        pad = float(rng.uniform(0, 0.01))
        poly = enclosing_polygon(pts, pad)
        # brute force: every point of every pad-disk around the points is inside
        ang = np.linspace(0, 2 * np.pi, 721)
        disk = (pts[:, None, :] + pad * np.stack([np.cos(ang), np.sin(ang)], 1)).reshape(-1, 2)
        edges = np.roll(poly, -1, axis=0) - poly
        rel = disk[:, None, :] - poly[None]
        cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
        assert np.all(cross >= -1e-12), "a dilated point lies outside the octagon"
        # and it is not vacuous: its area is at most that of the bounding box of the dilation
        area = ConvexHull(poly).volume if len(pts) else 0.0
        box = np.prod(np.ptp(pts, axis=0) + 2 * pad)
        assert area <= box * 1.0 + 1e-12 + 2 * pad * pad


# a composite 21 cm tall whose 40-degree overhead view at rest is truncated
_WIDE = """<body>
  <geom type="box" size="0.06 0.066 0.072" pos="0.045 0.034 -0.138" density="60"/>
  <geom type="box" size="0.044 0.05 0.033" pos="0.014 -0.013 -0.033" density="60"/>
  <site name="marker" pos="0 0 0"/>
</body>"""


def test_a_truncated_view_bounds_nothing_but_the_table_and_a_wider_one_is_taken():
    """A silhouette touching the image's border is ``truncated``: the object reaches beyond
    the frame and the silhouette's cone, padded as a view's is, cuts it (checked on a
    20-degree view), so ``add_view`` gives the same outer bound as the table alone. The view
    ``take_view`` returns is clear of the border, draws the world's generator exactly as one
    ``silhouette()`` call does when the first view is clear, and its bound holds the
    object while cutting more than the table alone."""
    from poke_gym.sim.scene import object_points

    world = PokeWorld(_WIDE, np.random.default_rng(2))
    cfg = ExperimentConfig()
    p, q = world.marker_pose()
    pose, err = (quat_to_mat(q), p), pose_error(world.noise, cfg, 1)
    pts = object_points(world.obj)  # marker frame, the oracle
    narrow = world.silhouette(fov_deg=20.0)
    assert narrow.truncated and world.silhouette().truncated
    cone = GeometryBounds(workspace=cfg.workspace)
    cone.add_silhouette(viewpoint=narrow.origin, rays=narrow.directions[narrow.mask],
                        pad=np.deg2rad(20.0) / 96 * cfg.pixel_pad, pose=pose)
    assert not np.all(cone.contains_outer(pts, tol=1e-6)), "the truncated cone should cut"
    table = GeometryBounds(workspace=cfg.workspace)
    table.add_halfspaces([[0.0, 0.0, -1.0]], [err], pose)
    geom = GeometryBounds(workspace=cfg.workspace)
    add_view(geom, narrow, pose, err, cfg)
    assert geom.outer_volume() == pytest.approx(table.outer_volume(), rel=1e-12)
    assert np.all(geom.contains_outer(pts, tol=1e-7))
    wide = take_view(world)
    assert not wide.truncated and wide.mask.sum() > 0
    geom = GeometryBounds(workspace=cfg.workspace)
    add_view(geom, wide, pose, err, cfg)
    assert np.all(geom.contains_outer(pts, tol=1e-7))
    assert geom.outer_volume() < 0.5 * table.outer_volume()
    # a clear first view: one draw, as silhouette() alone
    box = PokeWorld(BOX, np.random.default_rng(3))
    twin = PokeWorld(BOX, np.random.default_rng(3))
    assert not take_view(box).truncated
    twin.silhouette()
    assert box.rng.bit_generator.state == twin.rng.bit_generator.state


def test_view_bounds_sandwich_a_known_box():
    rng = np.random.default_rng(1)
    world = PokeWorld(BOX, rng)
    cfg = ExperimentConfig()
    p, q = world.marker_pose()
    geom = GeometryBounds(workspace=cfg.workspace)
    assert add_view(geom, world.silhouette(), (quat_to_mat(q), p), pose_error(world.noise, cfg, 1),
                    cfg)
    corners = _corners_marker()
    assert np.all(geom.contains_outer(corners, tol=1e-7)), "the outer bound cuts the box"
    inner = geom.inner_vertices()
    assert np.all(_in_hull(inner, corners, 1.5e-3)), "inner points outside the box"
    assert geom.inner_volume() <= np.prod(2 * HALF) + 1e-9 <= geom.outer_volume()
    # the prior holds the true COM (the body centre) and rejects a point outside the bound
    prior = make_prior(geom, (0.1, 2.0), (0.1, 1.0))
    assert prior.com_inside(np.array([-SITE, [0.0, 0.0, 0.3]])).tolist() == [True, False]
    off = axis_offsets(geom.directions, geom.outer_offsets())
    truth = np.array([HALF[0] - SITE[0], HALF[0] + SITE[0], HALF[1], HALF[1], 0.0, 2 * HALF[2]])
    assert np.all(off >= truth - 1e-7)


def test_footprints_contain_the_true_bottom_and_observations_are_finite():
    rng = np.random.default_rng(2)
    world = PokeWorld(BOX, rng)
    cfg = ExperimentConfig()
    p, q = world.marker_pose()
    geom = GeometryBounds(workspace=cfg.workspace)
    add_view(geom, world.silhouette(), (quat_to_mat(q), p), 1e-3, cfg)
    result = world.run_behaviour(1)  # a slide
    est = result_observations(result, geom, world.noise, cfg)
    assert est is not None and len(est.observations) > 0
    bottom = _corners_marker()[_corners_marker()[:, 2] < -0.03]
    for o in est.observations:
        assert o.motion in cfg.motions
        i = int(np.argmin(np.abs(result.times - o.time)))
        rot = quat_to_mat(result.true_marker_quat[i])
        world_bottom = bottom @ rot.T + result.true_marker_pos[i]
        fp = o.footprint
        edges = np.roll(fp, -1, axis=0) - fp
        rel = world_bottom[:, None, :2] - fp[None]
        cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
        assert np.all(cross >= -1e-9), "a true contact corner lies outside the footprint"
        assert np.all(np.isfinite(o.kinematics_model_cov))
        assert np.all(np.diag(o.force_model_cov) == cfg.force_floor ** 2)  # the floor
        assert np.all(np.diag(o.force_cov) > 0) and o.d2_cap == cfg.d2_cap


def test_belief_vector_layout_and_nan_guard():
    n = len(PARAMETER_NAMES)
    sup = np.column_stack([np.zeros(n), np.full(n, 2.0)])
    iv = np.column_stack([np.full(n, 0.5), np.full(n, 1.0)])
    geom = GeometrySummary(inner_volume=1.0, outer_volume=4.0, inner_offsets=np.full(6, -np.inf),
                           outer_offsets=np.arange(6.0) / 100,
                           com_box=(np.zeros(3), np.ones(3)), inconsistencies=0)
    dirs = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    v = belief_vector(iv, sup, geom, dirs, 8.0, Outcome(), 47, 0.5, 1.0, False, 64)
    assert v.shape == (OBS_SIZE,) and v.dtype == np.float32
    np.testing.assert_allclose(v[:11], 0.25)
    np.testing.assert_allclose(v[11:22], 0.25)
    np.testing.assert_allclose(v[22:33], 0.5)
    np.testing.assert_allclose(v[33:39], np.arange(6.0) / 10, rtol=1e-6)
    np.testing.assert_array_equal(v[39:45], 0.0)
    np.testing.assert_allclose(v[45:47], [0.25, 0.5])
    bad = iv.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        belief_vector(bad, sup, geom, dirs, 8.0, Outcome(), 47, 0.5, 1.0, False, 64)


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def test_tilted_and_near_pivot_instants_are_dropped_brute_force():
    from poke_gym.envs.instant_guards import untilted

    rng = np.random.default_rng(5)
    yaw = rng.uniform(-np.pi, np.pi, 40)
    tilt = np.where(rng.random(40) < 0.2, rng.uniform(0.03, 0.3, 40), rng.uniform(0, 0.01, 40))
    tilt[0] = 0.0
    rot = np.array([_rot_x(t) @ np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0],
                                          [0, 0, 1]]) for t, y in zip(tilt, yaw, strict=True)])
    labels = ["stationary"] * 40
    labels[17] = "pivoting"
    limit = 0.02
    bad = [tilt[j] > limit or labels[j] == "pivoting" for j in range(40)]  # yaw is not a tilt
    for guard in (0, 3, 50):  # 50: a guard longer than the record
        keep = untilted(rot, labels, limit, guard)
        expect = [not any(bad[max(i - guard, 0): i + guard + 1]) for i in range(40)]
        assert keep.tolist() == expect
    assert not keep[17] and any(bad)


def test_topple_observations_come_from_flat_instants_of_the_true_stream():
    rng = np.random.default_rng(3)
    cube = """<body>
  <geom type="box" size="0.03 0.03 0.04" density="500" friction="0.8"/>
  <site name="marker" pos="0 0 0.02"/>
</body>"""
    world = PokeWorld(cube, rng)
    cfg = ExperimentConfig(tilt_max=0.02, guard=10)  # the tilt drop on (off by default)
    topples = [b.index for b in world.behaviours if b.kind == "topple"]
    for b in topples[:2]:  # the third topple then tilts the cube without tipping it over
        world.run_behaviour(b)
    p, q = world.marker_pose()
    geom = GeometryBounds(workspace=cfg.workspace)
    add_view(geom, world.silhouette(), (quat_to_mat(q), p), 1e-3, cfg)
    result = world.run_behaviour(topples[2])
    z0 = quat_to_mat(result.true_marker_quat[0])[:, 2]
    tilt = np.array([np.arccos(np.clip(quat_to_mat(qq)[:, 2] @ z0, -1, 1))
                     for qq in result.true_marker_quat])
    limit = cfg.tilt_max + 2 * cfg.sigma_margin * float(np.max(world.noise.marker_rot))

    def true_tilts(c: ExperimentConfig) -> list[float]:
        est = result_observations(result, geom, world.noise, c)
        obs = [] if est is None else est.observations
        return [float(tilt[int(np.argmin(np.abs(result.times - o.time)))]) for o in obs]

    # Truth oracle (the simulator's true orientation): without the tilt drop, this topple
    # gives observations of a visibly tilted object; with it, none above the threshold.
    assert max(true_tilts(ExperimentConfig()), default=0.0) > 3 * limit  # the default keeps them
    assert all(t <= limit for t in true_tilts(cfg))


def test_the_noise_covariance_does_not_depend_on_the_mass():
    """The env's observations keep the sensor's force noise as noise and put the kinematics'
    error and the floors into model error, so the noise covariance (the likelihood's
    normaliser) does not depend on the particle's mass while the distance's covariance
    (noise + model error) grows with it, each particle with its own mass. At rest the
    accelerations are exactly zero. Oracle: the numpy reference path on two particles
    differing only in mass."""
    from dataclasses import replace

    from poke_gym.belief.observation import Observation
    from poke_gym.belief.particles import inertia_matrix
    from poke_gym.envs.experiment import model_error_split
    from poke_gym.mechanics.newton_euler import implied_table_wrench

    rng = np.random.default_rng(5)
    base = Observation(
        position=[0.0, 0.0, 0.05], rotation=np.eye(3), velocity=[0.0, 0.0, 0.0],
        omega=[0.0, 0.0, 0.0], acceleration=rng.normal(0, 0.05, 3), alpha=rng.normal(0, 1, 3),
        kinematics_cov=np.eye(6) * 0.3, contact_point=[0.05, 0.0, 0.04], force=[1.0, 0.2, 0.0],
        force_cov=np.eye(3) * 0.01, footprint=np.array([[-0.05, -0.05], [0.05, -0.05],
                                                        [0.05, 0.05], [-0.05, 0.05]]),
        motion="stationary", contact_cov=np.eye(3) * 1e-6)
    z = np.zeros((2, 11))
    z[:, 0] = np.log([0.2, 3.0])
    z[:, 1:4] = [0.01, -0.02, -0.03]
    z[:, 5:8] = np.log(0.03)
    cfg = ExperimentConfig()
    m, cb, ib = np.exp(z[:, 0]), z[:, 1:4], inertia_matrix(z)
    still = model_error_split(base, cfg)
    assert not np.any(still.acceleration) and not np.any(still.alpha)
    assert not np.any(still.kinematics_cov)
    np.testing.assert_array_equal(still.force_cov, base.force_cov)
    np.testing.assert_allclose(np.diag(still.force_model_cov), cfg.force_floor ** 2)
    np.testing.assert_allclose(np.diag(still.kinematics_model_cov)[:3],
                               0.3 + cfg.accel_floor ** 2)
    assert not np.any(still.kinematics_model_cov[3:])
    moving = model_error_split(replace(base, motion="translating", velocity=[0.05, 0.0, 0.0]), cfg)
    assert not np.any(moving.kinematics_cov)
    np.testing.assert_allclose(np.diag(moving.kinematics_model_cov),
                               [0.3 + cfg.accel_floor ** 2] * 3 + [0.3 + cfg.alpha_floor ** 2] * 3)
    for obs in (still, moving):
        noise = implied_table_wrench(obs, m, cb, ib, model=False).cov
        np.testing.assert_allclose(noise[0], noise[1], rtol=1e-12, atol=1e-15)
    full = implied_table_wrench(still, m, cb, ib).cov  # the force block: m^2 (A + floor^2)
    assert full[1, 0, 0] - full[0, 0, 0] == pytest.approx(
        (3.0 ** 2 - 0.2 ** 2) * (0.3 + cfg.accel_floor ** 2), rel=1e-9)


def test_steady_drops_moving_instants_at_a_start_or_stop_only():
    """Hand-made label streams: moving instants within ``guard`` samples of a resting
    instant, or of a refusal run that touches one, are dropped; refusals between two moving
    cases (translating <-> rotating) and at the stream's start are no start or stop."""
    from poke_gym.envs.instant_guards import steady

    s, t, r, n = "stationary", "translating", "rotating", None
    labels = [s, s, n, n, t, t, t, t, t, n, r, r, r, r, n, n, s]
    keep = steady(labels, 2)
    # the refusal runs at 2-3 and 14-15 touch rest: moving instants at 4-5 and 12-13 go;
    # the refusal at 9 sits between translating and rotating: 7, 8, 10, 11 stay
    expected = [True] * 17
    for i in (4, 5, 12, 13):
        expected[i] = False
    assert keep.tolist() == expected
    assert steady(labels, 0).all()
    assert steady([n, n, t, t, t], 1).all()  # refusals at the start touch no rest
    assert steady([t, t, s], 1).tolist() == [True, False, True]


def test_clear_of_drops_moving_instants_near_a_contact_change_only():
    """Brute force over small streams: a moving instant is kept exactly when every sample
    within ``guard`` of it is touching; resting and refused instants are always kept."""
    from poke_gym.envs.instant_guards import clear_of

    cases = ("stationary", "translating", "rotating", None)
    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(1, 12))
        labels = [cases[i] for i in rng.integers(0, 4, n)]
        touching = rng.random(n) < 0.7
        for guard in (0, 1, 3):
            keep = clear_of(labels, ~touching, guard)
            for i, lab in enumerate(labels):
                window = touching[max(i - guard, 0):i + guard + 1]
                moving = lab in ("translating", "rotating")
                assert keep[i] == (not moving or guard == 0 or bool(window.all()))
    assert clear_of(["translating"] * 3, np.zeros(3, dtype=bool), 5).all()


def test_unrocked_sees_tilt_changes_not_turns():
    """Rotations Rz(yaw_j) Rx(tilt_j) R0 with a fast turn: a moving instant is dropped
    exactly when some |tilt_j - tilt_i| in its window exceeds the tolerance (analytic), for
    any fixed marker mounting R0; resting instants are kept."""
    from scipy.spatial.transform import Rotation

    from poke_gym.envs.instant_guards import unrocked

    rng = np.random.default_rng(11)
    n, h, tol = 40, 3, 0.01
    for trial in range(20):
        r0 = Rotation.random(random_state=trial)
        yaw = np.cumsum(rng.uniform(0.0, 0.2, n))  # up to 8 rad of turning
        tilt = np.where(rng.random(n) < 0.15, rng.uniform(0.0, 0.03, n), 0.0)
        rot = (Rotation.from_euler("z", yaw[:, None]) * Rotation.from_euler("x", tilt[:, None])
               * r0).as_matrix()
        labels = ["rotating" if k % 3 else "stationary" for k in range(n)]
        keep = unrocked(rot, labels, h, tol)
        for i in range(n):
            w = tilt[max(i - h, 0):i + h + 1]
            expected = labels[i] == "stationary" or bool(np.abs(w - tilt[i]).max() <= tol)
            assert keep[i] == expected, (trial, i)


def test_command_changes_marks_the_blocks_of_phase_changes_only():
    """A commanded profile with known phases (rest, constant speed, a 2 m/s^2 ramp, a stop):
    with a 1 m/s^2 threshold the blocks of the three changes are marked, with 100 m/s^2 only
    the stop (0.6 m/s to 0 in one 2 ms step); a constant-speed push marks nothing."""
    from poke_gym.envs.instant_guards import command_changes

    dt, b = 0.002, 5
    speed = np.concatenate([np.zeros(100), np.full(150, 0.05),
                            0.05 + 2.0 * dt * np.arange(1, 276), np.zeros(100)])
    x = np.cumsum(speed * dt)
    controls = np.column_stack([x, np.zeros_like(x), np.full_like(x, 0.02)])
    n = len(x) // b
    # the speed changes at steps 100 (rest -> 0.05 m/s), 250 (ramp), 525 (stop); a jump of
    # the speed is a spike of the acceleration, marked on both of its sides (one step each)
    changes = (100, 250, 525)

    def near(marked, steps):
        return all(any(abs(m - s // b) <= 1 for m in marked) for s in steps) and all(
            any(abs(m - s // b) <= 1 for s in steps) for m in marked)

    assert near(np.flatnonzero(command_changes(controls, n, b, dt, 1.0)), changes)
    assert near(np.flatnonzero(command_changes(controls, n, b, dt, 100.0)), (525,))
    steady = np.cumsum(np.full(400, 0.05 * dt))
    flat = np.column_stack([steady, np.zeros(400), np.zeros(400)])
    assert not command_changes(flat, 80, b, dt, 1.0).any()


@pytest.mark.parametrize("field, bad", [("rock_max", 0.0), ("rock_max", float("nan")),
                                        ("command_jump", -1.0), ("command_jump", float("inf"))])
def test_experiment_config_refuses_bad_guards(field, bad):
    from poke_gym.envs.experiment import ExperimentConfig

    with pytest.raises(ValueError, match=f"ExperimentConfig.{field}"):
        ExperimentConfig(**{field: bad})


def _documented_defaults(doc: str) -> dict[str, str]:
    """{field: default text} from ``name[, name] : default[, default]; meaning`` entries."""
    out: dict[str, str] = {}
    for names, defaults in re.findall(r"^    (\w+(?:, \w+)*) : ([^;\n]*);", doc, re.M):
        keys = names.split(", ")
        vals = defaults.split(", ") if len(keys) > 1 else [defaults]
        out.update(zip(keys, vals, strict=True))
    return out


def test_experiment_config_docstring_gives_every_field_and_its_default():
    cfg = ExperimentConfig()
    doc = ExperimentConfig.__doc__ or ""
    documented = _documented_defaults(doc)
    assert re.search(r"^    estimation : ", doc, re.M)
    assert set(documented) | {"estimation"} == {f.name for f in dataclasses.fields(cfg)}
    for name, text in documented.items():
        literal = re.match(r"\(.*\)|[\w.+-]+", text).group(0)  # the value, without units
        value = {"pi": np.pi, "inf": np.inf}.get(literal) or ast.literal_eval(literal)
        assert value == getattr(cfg, name), (name, text)
    est = cfg.estimation  # the estimation entry's words
    assert (est.half_window, est.degree, est.rotation_noise_frame, est.max_instants,
            est.matched_force) == (10, 2, "body", 3, True)
