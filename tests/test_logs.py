"""Recorded pushes (poke_gym.logs) against the shipped MIT files and independent oracles."""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np
import pytest
from matplotlib.path import Path as MplPath
from scipy.interpolate import interp1d

from poke_gym.belief.observation import Observation
from poke_gym.logs import (
    LiftConfig,
    PlateSpec,
    QualityLimits,
    Smoother,
    align_push,
    common_span,
    lift_push,
    load_outline,
    observations_from_file,
    parse_push_name,
    push_kinematics,
    read_push,
)
from poke_gym.logs.planar import (
    convex_footprint,
    nearest_boundary_point,
    polygon_area_centroid,
    signed_distance,
)


def _find_data() -> Path:
    """The MIT pushes: $POKE_GYM_MIT_PUSH, else ../shared/data/mit-push beside the clone."""
    env = os.environ.get("POKE_GYM_MIT_PUSH")
    root = Path(__file__).resolve().parents[1]
    candidates = [Path(env)] if env else []
    candidates += [root.parent / "shared" / "data" / "mit-push", Path("/work/shared/data/mit-push")]
    for c in candidates:
        if (c / "abs" / "train").is_dir():
            return c
    return candidates[0]


DATA = _find_data()
TRAIN = DATA / "abs" / "train"
OBJ = DATA / "obj"

if not TRAIN.is_dir() and os.environ.get("CI"):
    raise RuntimeError(f"MIT push data not found (looked for {TRAIN}); set POKE_GYM_MIT_PUSH")
pytestmark = pytest.mark.skipif(not TRAIN.is_dir(), reason=f"MIT push data not found at {DATA}")

OUTLINE_YAW = {"hex": np.pi / 2, "ellip3": np.pi / 2, "ellip1": 0.0, "rect1": 0.0}


def push_file(shape: str, v: int, s: str, t: str) -> Path:
    a = "0"
    i = {"ellip1": "0.000", "ellip3": "0.000", "hex": "1.000" if v == 100 else "4.000",
         "rect1": "2.000"}[shape]
    return TRAIN / f"motion_surface=abs_shape={shape}_a={a}_v={v}_i={i}_s={s}_t={t}.h5"


HEX = push_file("hex", 50, "0.700", "0.349")
ELLIP1 = push_file("ellip1", 50, "0.175", "-0.349")
ELLIP3 = push_file("ellip3", 75, "0.775", "-0.698")  # object_pose has a 0.8 ms stamp reversal
RECT1 = push_file("rect1", 75, "0.800", "0.000")
FILES = [HEX, ELLIP1, ELLIP3]


def plate_for(path: Path, yaw: float | None = None) -> PlateSpec:
    shape = parse_push_name(path).shape
    return PlateSpec(load_outline(OBJ / f"{shape}_ext.npy",
                                  OUTLINE_YAW[shape] if yaw is None else yaw))


def raw_streams(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        return {k: f[k][()] for k in ("tip_pose", "object_pose", "ft_wrench")}


def write_push(tmp_path: Path, name: str, streams: dict[str, np.ndarray]) -> Path:
    p = tmp_path / name
    with h5py.File(p, "w") as f:
        for k, v in streams.items():
            f[k] = v
    return p


def dense_boundary(poly: np.ndarray, step: float = 2e-5) -> np.ndarray:
    """Points along a closed polygon's edges at most ``step`` apart (brute-force oracle)."""
    out = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + np.linspace(0, 1, n, endpoint=False)[:, None] * (b - a))
    return np.concatenate(out)


def oracle_signed_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    bd = dense_boundary(poly)
    d = np.sqrt(((points[:, None, :] - bd[None, :, :]) ** 2).sum(-1)).min(axis=1)
    inside = MplPath(np.vstack([poly, poly[:1]])).contains_points(points)
    return np.where(inside, -d, d)


# ------------------------------------------------------------------------------ file names
def test_parse_push_name() -> None:
    m = parse_push_name(HEX)
    assert (m.surface, m.shape) == ("abs", "hex")
    assert (m.a, m.v, m.i, m.s, m.t) == (0.0, 50.0, 4.0, 0.7, 0.349)
    assert m.speed == pytest.approx(0.05)
    with pytest.raises(ValueError, match="lacks the field"):
        parse_push_name("motion_surface=abs_shape=hex_v=10.h5")
    with pytest.raises(ValueError, match="not a number"):
        parse_push_name("motion_surface=abs_shape=hex_a=0_v=x_i=0_s=0_t=0.h5")


# ------------------------------------------------------------------------------- alignment
@pytest.mark.parametrize("path", FILES, ids=lambda p: parse_push_name(p).shape)
def test_alignment_against_interp1d(path: Path) -> None:
    raw = raw_streams(path)
    push = read_push(path)
    start, end = common_span(push)
    al = align_push(push)
    assert np.all(np.diff(al.t) > 0)
    assert al.t0 == start and al.t0 + al.t[-1] <= end + 1e-9
    assert al.t[-1] > (end - start) - 2 / 250
    times = al.t0 + al.t
    for key, cols, got, sign in (
        ("tip_pose", [1, 2], al.tip, 1.0),
        ("ft_wrench", [1, 2], al.force, -1.0),
        ("object_pose", [1, 2], al.pose[:, :2], 1.0),
    ):
        r = raw[key][np.argsort(raw[key][:, 0], kind="stable")]
        want = interp1d(r[:, 0], r[:, cols], axis=0)(times)
        np.testing.assert_allclose(got, sign * want, atol=1e-9, err_msg=key)
    # on the object's own (sorted) stamps the aligned pose is the raw pose, yaw included
    r = raw["object_pose"][np.argsort(raw["object_pose"][:, 0], kind="stable")]
    at_obj = align_push(push, base=r[:, 0])
    keep = (r[:, 0] >= start) & (r[:, 0] <= end)
    np.testing.assert_allclose(at_obj.pose[:, :2], r[keep, 1:3], atol=1e-12)
    dyaw = np.angle(np.exp(1j * (at_obj.pose[:, 2] - r[keep, 3])))
    assert np.abs(dyaw).max() < 1e-12


def test_stamp_jitter_is_sorted_not_refused() -> None:
    raw = raw_streams(ELLIP3)["object_pose"]
    assert np.any(np.diff(raw[:, 0]) < 0)  # the shipped file really has a reversal
    push = read_push(ELLIP3)
    assert np.all(np.diff(push.object_pose[:, 0]) > 0)
    assert push.object_pose.shape == raw.shape
    np.testing.assert_array_equal(np.sort(push.object_pose[:, 1]), np.sort(raw[:, 1]))


# -------------------------------------------------------------------------- sign and frames
@pytest.mark.parametrize("path", FILES, ids=lambda p: parse_push_name(p).shape)
def test_force_on_object_pushes_along_velocity(path: Path) -> None:
    # oracle from the raw streams: minus the sensor force, object velocity by a least-squares
    # slope over +-20 ms of raw mocap samples
    raw = raw_streams(path)
    op = raw["object_pose"][np.argsort(raw["object_pose"][:, 0])]
    ft = raw["ft_wrench"]
    dots, speeds = [], []
    for tc in op[25:-25:10, 0]:
        w = np.abs(op[:, 0] - tc) < 0.02
        vel = np.polyfit(op[w, 0] - tc, op[w, 1:3], 1)[0]
        f = -np.array([np.interp(tc, ft[:, 0], ft[:, j]) for j in (1, 2)])
        if np.linalg.norm(vel) > 0.01 and np.linalg.norm(f) > 1.0:
            dots.append(f @ vel / (np.linalg.norm(f) * np.linalg.norm(vel)))
            speeds.append(np.linalg.norm(vel))
    assert len(dots) >= 5
    assert np.median(dots) > 0.8 and np.mean(np.array(dots) > 0) > 0.9
    obs = observations_from_file(path, plate_for(path))
    assert obs
    for o in obs:
        assert o.force @ o.velocity > 0


@pytest.mark.parametrize("shape", ["hex", "ellip3"])
def test_tip_sits_a_tip_radius_outside_rotated_outline(shape: str) -> None:
    paths = sorted(TRAIN.glob(f"*shape={shape}_*_v=75*")) + sorted(
        TRAIN.glob(f"*shape={shape}_*_v=50*"))
    paths = [p for p in paths if parse_push_name(p).t in (0.0, 0.349, -0.349)][:2]
    assert paths
    for path in paths:
        kin = push_kinematics(align_push(read_push(path)))
        moving = (kin.speed > 0.3 * kin.tip_speed.max()) & (kin.force_norm > 1.0)
        idx = np.nonzero(moving)[0][::5]
        assert idx.size >= 10
        outline = load_outline(OBJ / f"{shape}_ext.npy", np.pi / 2)
        body_tip = np.array([
            _to_body(kin.tip[i], kin.pose[i]) for i in idx
        ])
        d = oracle_signed_distance(body_tip, outline)
        assert 3e-3 <= np.median(d) <= 6.5e-3, (path.name, np.median(d))
        if shape == "ellip3":  # without the rotation the tip is 20-30 mm off the outline
            wrong = load_outline(OBJ / f"{shape}_ext.npy", 0.0)
            assert np.abs(np.median(oracle_signed_distance(body_tip, wrong))) > 15e-3


def _to_body(p: np.ndarray, pose: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    d = p - pose[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


# ------------------------------------------------------------------------------ refusals
def test_rect1_force_stream_refused() -> None:
    with pytest.raises(ValueError) as err:
        read_push(RECT1)
    assert RECT1.name in str(err.value) and "ft_wrench" in str(err.value)
    assert "distinct values" in str(err.value)


def _good_streams(n: int = 200, rng: np.random.Generator | None = None) -> dict:
    g = rng or np.random.default_rng(0)
    t = 1000.0 + np.arange(n) * 0.004
    out = {}
    for k in ("tip_pose", "object_pose", "ft_wrench"):
        out[k] = np.column_stack([t + g.uniform(0, 1e-4, n), g.normal(size=(n, 3))])
    return out


NAME = "motion_surface=abs_shape=hex_a=0_v=50_i=0.000_s=0.500_t=0.000.h5"


@pytest.mark.parametrize(
    ("problem", "stream", "message"),
    [
        ("gap", "object_pose", "gap"),
        ("nan", "tip_pose", "NaN"),
        ("backwards", "ft_wrench", "non-monotone"),
        ("stuck", "ft_wrench", "distinct values"),
        ("missing", "object_pose", "missing"),
        ("shape", "tip_pose", "shape"),
    ],
)
def test_bad_files_refused(tmp_path: Path, problem: str, stream: str, message: str) -> None:
    s = _good_streams()
    read_push(write_push(tmp_path, "ok_" + NAME, s))  # the untouched file is accepted
    if problem == "gap":
        s[stream][100:, 0] += 0.05
    elif problem == "nan":
        s[stream][50, 2] = np.nan
    elif problem == "backwards":
        s[stream][[80, 81], 0] = s[stream][[81, 80], 0] + np.array([0.0, -0.008])
    elif problem == "stuck":
        s[stream][:, 1] = np.where(np.arange(200) % 50 == 0, 3.0, 0.1)
    elif problem == "missing":
        del s[stream]
    elif problem == "shape":
        s[stream] = s[stream][:, :3]
    p = write_push(tmp_path, NAME, s)
    with pytest.raises(ValueError) as err:
        read_push(p)
    text = str(err.value)
    assert NAME in text and stream in text and message in text, text


def test_not_hdf5_refused(tmp_path: Path) -> None:
    p = tmp_path / NAME
    p.write_text("not an hdf5 file")
    with pytest.raises(ValueError, match="cannot be opened"):
        read_push(p)


def test_quality_limits_validated() -> None:
    with pytest.raises(ValueError, match="max_gap_ratio"):
        QualityLimits(max_gap_ratio=0.5)
    with pytest.raises(ValueError, match="min_distinct"):
        QualityLimits(min_distinct=1)


# ---------------------------------------------------------------------------- smoothing
def test_smoother_against_analytic_sines() -> None:
    dt, sm = 0.004, Smoother(cutoff=6.0)
    t = np.arange(2000) * dt
    mid = slice(300, -300)
    slow = np.sin(2 * np.pi * 1.0 * t)
    s, ds, dds = sm.derivatives(slow, dt)
    w = 2 * np.pi
    np.testing.assert_allclose(s[mid], slow[mid], atol=0.01)
    np.testing.assert_allclose(ds[mid], w * np.cos(w * t[mid]), atol=0.01 * w)
    np.testing.assert_allclose(dds[mid], -(w**2) * slow[mid], atol=0.02 * w**2)
    fast = np.sin(2 * np.pi * 12.0 * t)  # the push oscillation's lower end
    assert np.abs(sm.smooth(fast, dt)[mid]).max() < 0.02
    with pytest.raises(ValueError, match="Nyquist"):
        Smoother(cutoff=200.0).smooth(slow, dt)
    with pytest.raises(ValueError, match="NaN"):
        sm.smooth(np.full(100, np.nan), dt)


def test_noise_gain_against_monte_carlo() -> None:
    dt, n, sm = 0.004, 300, Smoother()
    gain = sm.noise_gain(n, dt)
    rng = np.random.default_rng(1)
    x = rng.normal(size=(n, 4000))
    s, ds, dds = sm.derivatives(x, dt)
    for row, out in enumerate((s, ds, dds)):
        np.testing.assert_allclose(out.std(axis=1), gain[row], rtol=0.08)


# ------------------------------------------------------------------------------- geometry
def test_signed_distance_against_brute_force() -> None:
    rng = np.random.default_rng(2)
    poly = load_outline(OBJ / "hex_ext.npy", np.pi / 2)
    pts = rng.uniform(-0.09, 0.09, size=(120, 2))
    np.testing.assert_allclose(signed_distance(pts, poly), oracle_signed_distance(pts, poly),
                               atol=3e-5)


def test_nearest_boundary_point_against_brute_force() -> None:
    rng = np.random.default_rng(4)
    poly = load_outline(OBJ / "ellip3_ext.npy", np.pi / 2)
    pts = rng.uniform(-0.09, 0.09, size=(100, 2))
    got = nearest_boundary_point(pts, poly)
    bd = dense_boundary(poly)
    dist = np.sqrt(((pts[:, None, :] - bd[None, :, :]) ** 2).sum(-1))
    np.testing.assert_allclose(np.linalg.norm(got - pts, axis=1), dist.min(axis=1), atol=3e-5)
    np.testing.assert_allclose(got, bd[dist.argmin(axis=1)], atol=3e-5)  # unique nearest


@pytest.mark.parametrize("shape", ["circle", "hex"])
def test_outline_offset_recovers_constructed_shift(shape: str) -> None:
    from poke_gym.logs.outline_offset import fit_outline_offset

    rng = np.random.default_rng(5)
    r, shift, grow = 4.76e-3, np.array([1.4e-3, -1.7e-3]), 0.6e-3
    if shape == "circle":  # normals in every direction: shift and growth identified
        th = np.linspace(0, 2 * np.pi, 720, endpoint=False)
        poly = 0.05 * np.column_stack([np.cos(th), np.sin(th)])
        a = rng.uniform(-2.0, 2.5, 80)
        tips = (0.05 + grow + r) * np.column_stack([np.cos(a), np.sin(a)]) + shift
    else:  # contacts on the two y faces only: the x shift is not identified
        poly = load_outline(OBJ / "hex_ext.npy", np.pi / 2)
        top = rng.random(60) < 0.5
        y = np.where(top, poly[:, 1].max() + grow + r, poly[:, 1].min() - grow - r)
        tips = np.column_stack([rng.uniform(-0.02, 0.02, 60), y]) + shift
    tips = tips + rng.normal(0, 2e-5, tips.shape)
    fit = fit_outline_offset(tips, poly, r)
    assert fit.growth == pytest.approx(grow, abs=5e-5)
    if shape == "circle":
        np.testing.assert_allclose(fit.shift, shift, atol=5e-5)
    else:
        assert np.isnan(fit.shift[0]) and fit.shift[1] == pytest.approx(shift[1], abs=5e-5)
    with pytest.raises(ValueError, match="tip centres"):
        fit_outline_offset(tips[:2], poly, r)


def test_footprint_contains_grown_outline() -> None:
    rng = np.random.default_rng(3)
    outline = load_outline(OBJ / "ellip3_ext.npy", np.pi / 2)
    margin = 1.5e-3
    fp = convex_footprint(outline, margin)
    _, ctr = polygon_area_centroid(fp)
    path = MplPath(np.vstack([fp, fp[:1]]))
    bd = dense_boundary(outline, 1e-3)
    ang = rng.uniform(0, 2 * np.pi, bd.shape[0])
    grown = bd + 0.999 * margin * np.column_stack([np.cos(ang), np.sin(ang)])
    assert path.contains_points(grown).all()
    assert not path.contains_points(ctr + 1.2 * (bd - ctr) + 3 * margin).all()


def test_outline_rotation_and_orientation() -> None:
    raw = np.load(OBJ / "ellip3_ext.npy")
    rot = load_outline(OBJ / "ellip3_ext.npy", np.pi / 2)
    np.testing.assert_allclose(np.ptp(rot, axis=0), np.ptp(raw, axis=0)[::-1], atol=1e-9)
    x, y = rot[:, 0], rot[:, 1]
    assert np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) > 0  # counter-clockwise


# ---------------------------------------------------------------------------- observations
@pytest.mark.parametrize("path", FILES, ids=lambda p: parse_push_name(p).shape)
def test_observations_valid(path: Path) -> None:
    plate = plate_for(path)
    cfg = LiftConfig(n_instants=4)
    obs = observations_from_file(path, plate, cfg)
    kin = push_kinematics(align_push(read_push(path)), cfg.smoother)
    assert 1 <= len(obs) <= 4
    raw = raw_streams(path)
    op = raw["object_pose"][np.argsort(raw["object_pose"][:, 0])]
    t0 = common_span(read_push(path))[0]
    times = [o.time for o in obs]
    assert times == sorted(times) and min(times) >= 0.1
    for o in obs:
        assert isinstance(o, Observation)
        assert o.motion in ("translating", "rotating")
        assert np.hypot(*o.force[:2]) > cfg.min_force and o.force[2] == 0.0
        # pose against a local linear fit of the raw mocap samples over +-60 ms (about one
        # period of the 12-14 Hz stick-slip oscillation, which the smoother removes)
        tc = t0 + o.time
        w = np.abs(op[:, 0] - tc) < 0.06
        coef = np.polyfit(op[w, 0] - tc, op[w, 1:4], 1)
        np.testing.assert_allclose(o.position[:2], coef[1, :2], atol=1e-3)
        yaw = np.arctan2(o.rotation[1, 0], o.rotation[0, 0])
        assert abs(np.angle(np.exp(1j * (yaw - coef[1, 2])))) < 0.02
        assert np.linalg.norm(o.velocity[:2] - coef[0, :2]) < 0.1 * np.linalg.norm(coef[0, :2])
        assert abs(o.omega[2] - coef[0, 2]) < 0.1 * abs(coef[0, 2]) + 0.03
        # footprint: world image of the outline, grown; contains the marker and the outline
        c, s = np.cos(yaw), np.sin(yaw)
        world_outline = plate.outline @ np.array([[c, s], [-s, c]]) + o.position[:2]
        fp_path = MplPath(np.vstack([o.footprint, o.footprint[:1]]))
        assert fp_path.contains_points(world_outline).all()
        assert fp_path.contains_point(o.position[:2])
        # contact point: tip height, on the outline, where it is nearest the tip centre (the
        # brute-force minimum over a dense boundary); the covariance holds the mocap offset
        assert o.contact_point[2] == pytest.approx(plate.tip_height)
        d = oracle_signed_distance(o.contact_point[None, :2], world_outline)[0]
        assert abs(d) < 3e-5, d
        tip = kin.tip[np.argmin(np.abs(kin.t - o.time))]
        bd = dense_boundary(world_outline)
        gap = np.linalg.norm(bd - tip, axis=1).min()
        assert np.linalg.norm(o.contact_point[:2] - tip) == pytest.approx(gap, abs=3e-5)
        assert np.all(np.diag(o.contact_cov)[:2] >= plate.outline_offset_std**2)
        assert not np.any(o.force_cov) and not np.any(o.kinematics_cov)  # all model error
        assert np.all(np.linalg.eigvalsh(o.force_model_cov) > 0)
        assert np.all(np.diag(o.kinematics_model_cov) > 0)


def test_lift_is_deterministic_and_copies() -> None:
    plate = plate_for(HEX)
    kin = push_kinematics(align_push(read_push(HEX)))
    a, b = lift_push(kin, plate), lift_push(kin, plate)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.force_cov, y.force_cov)
        np.testing.assert_array_equal(x.footprint, y.footprint)
        assert not np.may_share_memory(x.footprint, plate.footprint)


def test_push_that_never_slides_gives_no_observation() -> None:
    path = push_file("hex", 50, "0.600", "-1.396")  # the tip slides along the side
    assert observations_from_file(path, plate_for(path)) == []


def test_plate_spec_validated() -> None:
    outline = load_outline(OBJ / "hex_ext.npy", np.pi / 2)
    with pytest.raises(ValueError, match="tip_height"):
        PlateSpec(outline, tip_height=0.02)
    with pytest.raises(ValueError, match="thickness"):
        PlateSpec(outline, thickness=-1.0)
    with pytest.raises(ValueError, match="outline_offset_std"):
        PlateSpec(outline, outline_offset_std=float("nan"))
    with pytest.raises(ValueError, match="contact_model"):
        LiftConfig(contact_model="nearest")


def test_force_contact_model_is_tip_radius_along_force() -> None:
    plate = plate_for(HEX)
    kin = push_kinematics(align_push(read_push(HEX)))
    for o in lift_push(kin, plate, LiftConfig(contact_model="force", n_instants=3)):
        i = int(np.argmin(np.abs(kin.t - o.time)))
        off = o.contact_point[:2] - kin.tip[i]
        assert np.linalg.norm(off) == pytest.approx(plate.tip_radius, rel=1e-9)
        assert np.dot(off, o.force[:2]) == pytest.approx(np.linalg.norm(off)
                                                         * np.linalg.norm(o.force[:2]))


# ----------------------------------------------------------------- set-membership check
def _synthetic_obs(rng: np.random.Generator, mu: float, mass: float, rotating: bool):
    """An exact quasi-static push built by hand: three support points with random pressures,
    Coulomb friction opposing each point's velocity, the COM solved from the tilt balance and
    the tip's line of action from the yaw balance. Returns (observation, true body COM)."""
    from poke_gym.logs.planar import rot_z

    g, h = 9.81, 6.5e-3
    yaw = rng.uniform(-np.pi, np.pi)
    pos = np.array([*rng.uniform(-0.5, 0.5, 2), 0.0])
    rot = rot_z(yaw)
    half = 0.04
    square = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    footprint = square @ rot[:2, :2].T + pos[:2]
    x = rng.uniform(-0.8 * half, 0.8 * half, (3, 2)) @ rot[:2, :2].T  # relative to the marker
    w = mass * g * rng.dirichlet(np.ones(3) * 3)
    vel = np.array([*(0.05 * np.array([np.cos(yaw + 0.3), np.sin(yaw + 0.3)])), 0.0])
    omega = 0.8 if rotating else 0.0
    pv = vel[:2] + omega * np.column_stack([-x[:, 1], x[:, 0]])
    t = -pv / np.linalg.norm(pv, axis=1, keepdims=True)
    x3 = np.column_stack([x, np.zeros(3)])
    table = np.column_stack([mu * w[:, None] * t, w])  # (3, 3) forces at the points
    f = -table.sum(axis=0)
    f[2] = 0.0  # sum w = m g exactly
    tau = np.cross(x3, table).sum(axis=0)
    # tilt balance (x, y rows) of arm x f + tau - m r x (g z) = 0 with arm z = h: solve r_xy
    # -m r x g z = -m g (r_y, -r_x, 0), and (arm x f)_xy = (-h f_y, h f_x)
    r_xy = np.array([-(tau[1] + h * f[0]), tau[0] - h * f[1]]) / (mass * g)
    # yaw balance: a_x f_y - a_y f_x = -(tau_z - m (r x g z)_z) = -tau_z ; pick the minimal arm
    fx, fy = f[0], f[1]
    k = -tau[2] / (fx**2 + fy**2)
    arm = np.array([k * fy, -k * fx, h])
    com_body = rot[:2, :2].T @ r_xy
    obs = Observation(
        position=pos, rotation=rot, velocity=vel, omega=np.array([0.0, 0.0, omega]),
        acceleration=np.zeros(3), alpha=np.zeros(3), kinematics_cov=np.eye(6) * 1e-8,
        contact_point=pos + arm, force=f, force_cov=np.eye(3) * 0.05**2,
        footprint=footprint, motion="rotating" if rotating else "translating",
        contact_cov=np.eye(3) * 1e-6,
    )
    return obs, com_body


@pytest.mark.parametrize("rotating", [False, True])
def test_com_box_contains_constructed_truth(rotating: bool) -> None:
    from poke_gym.logs.consistency import com_box

    rng = np.random.default_rng(7 + rotating)
    mu, mass = 0.45, 1.0
    pairs = [_synthetic_obs(rng, mu, mass, rotating) for _ in range(3)]
    box = (np.full(2, -0.04), np.full(2, 0.04))
    for obs, com in pairs:  # one object per observation here (different COMs)
        assert np.all(np.abs(com) < 0.04)
        got = com_box([obs], mass, (mu - 0.02, mu + 0.02), 6.5e-3, box, spacing=2e-3)
        assert got is not None
        assert np.all(got.lo <= com + 1e-6) and np.all(com <= got.hi + 1e-6), (got, com)
        # |tip force| <= mu m g in quasi-static sliding: too little friction is refused
        low = float(np.linalg.norm(obs.force)) / (mass * 9.81)
        assert com_box([obs], mass, (0.5 * low, 0.7 * low), 6.5e-3, box) is None
        if not rotating:  # translating: |f| = mu m g, so too much friction is refused too
            assert com_box([obs], mass, (1.5 * mu, 1.7 * mu), 6.5e-3, box) is None


# ------------------------------------------------------------------------------- fit_log
def test_fit_log_end_to_end(tmp_path: Path) -> None:
    from training.fit_log import main

    out = tmp_path / "fit.json"
    files = [str(ELLIP1), str(RECT1)]
    res = main(["--outline", str(OBJ / "ellip1_ext.npy"), "--json", str(out),
                "--particles", "32", "--instants", "2", "--no-per-push", *files])
    import json

    saved = json.loads(out.read_text())
    assert saved["intervals"].keys() == res["intervals"].keys()
    for key in ("com_x", "com_y", "mu_m"):  # no --mass: mu * m is what is identifiable
        lo, hi = saved["intervals"][key]
        assert np.isfinite(lo) and np.isfinite(hi) and lo <= hi
    assert "mu" not in saved["intervals"]
    assert saved["n_observations"] == 2
    refused = [p for p in saved["pushes"] if "skipped" in p]
    assert len(refused) == 1 and "ft_wrench" in refused[0]["skipped"]
    assert (tmp_path / "fit.png").stat().st_size > 1000
    off = saved["outline_offset"]
    assert off["n_contacts"] > 3 and off["residual_std"] < 2e-3
    for key in ("com_x", "com_y"):  # the intervals hold the ranges they are built from
        b = saved["width_budget"][key]
        lo, hi = saved["intervals"][key]
        assert lo <= b["extent"][0] <= b["wilks_range"][0] <= b["wilks_range"][1]
        assert b["wilks_range"][1] <= b["extent"][1] <= hi
        jlo, jhi = saved["joint_intervals"][key]
        assert jlo <= b["region_range"][0] <= b["wilks_range"][0]
        assert b["wilks_range"][1] <= b["region_range"][1] <= jhi
        assert min(b["padding"]) >= 0.0


def test_disagreements_found_by_overlap() -> None:
    from training.fit_log import disagreements

    per = {"a": {"mu": [0.2, 0.3], "com_x": [0.0, 1.0], "com_y": [0.0, 1.0]},
           "b": {"mu": [0.31, 0.4], "com_x": [0.5, 2.0], "com_y": [0.0, 1.0]},
           "c": {"mu": [0.25, 0.35], "com_x": [1.5, 3.0], "com_y": [0.0, 1.0]}}
    got = {(d["parameter"], *d["pushes"]) for d in disagreements(per, "mu")}
    assert got == {("mu", "a", "b"), ("com_x", "a", "c")}
