"""The recorded-push format (poke_gym.logs.recording, recording_io) and the MIT round trip."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from poke_gym.atomic import atomic_directory, atomic_path
from poke_gym.logs import align_push, read_push
from poke_gym.logs.convert import convert
from poke_gym.logs.recording import RecordedPush, planar_pose, planar_streams
from poke_gym.logs.recording_io import read_recording, write_recording
from tests.test_logs import HEX, OBJ, RECT1, TRAIN, raw_streams

FIXTURE = Path(__file__).parent / "data" / "fit_log_mit.json"
ROUND_TRIP = [HEX, TRAIN / "motion_surface=abs_shape=hex_a=0_v=100_i=1.000_s=0.600_t=-0.349.h5",
              TRAIN / "motion_surface=abs_shape=hex_a=0_v=50_i=4.000_s=0.700_t=1.396.h5"]
FIT_ARGS = ["--outline", str(OBJ / "hex_ext.npy"), "--outline-yaw", "90", "--mass", "0.983",
            "--particles", "64", "--per-push-particles", "32", "--instants", "3"]
"""The command of tests/data/fit_log_mit.json: ``python -m training.fit_log *FIT_ARGS --json OUT
*ROUND_TRIP`` on the MIT files (regenerate it when the filter's figures change on purpose)."""

needs_mit = pytest.mark.skipif(not TRAIN.is_dir(), reason="MIT push data not found")


def synthetic(n: int = 200, rng: np.random.Generator | None = None, tilt: float = 0.0,
              **kw: object) -> RecordedPush:
    """A 3-D recording: object sliding along x and turning, tip behind it, noise."""
    g = rng or np.random.default_rng(0)
    t = 10.0 + 0.004 * np.arange(n)
    yaw = 0.3 + 0.2 * (t - t[0])
    half = 0.5 * yaw
    c, s = np.cos(tilt / 2), np.sin(tilt / 2)
    q = np.column_stack([np.cos(half) * c, -np.sin(half) * s, np.cos(half) * s, np.sin(half) * c])
    x = 0.05 * (t - t[0])
    pose = np.column_stack([t, x + g.normal(0, 1e-4, n), g.normal(0, 1e-4, n),
                            np.full(n, 0.02), q])
    tip = np.column_stack([t, x - 0.05 + g.normal(0, 1e-4, n), g.normal(0, 1e-4, n),
                           0.011 + g.normal(0, 1e-4, n)])
    force = np.column_stack([t, 3.0 + g.normal(0, 0.05, n), g.normal(0, 0.05, n),
                             g.normal(0, 0.05, n)])
    box = np.array([[-0.04, -0.03], [0.04, -0.03], [0.04, 0.03], [-0.04, 0.03]])
    mesh = np.vstack([np.column_stack([box, np.full(4, z)]) for z in (-0.02, 0.0)])
    args = {"mesh": mesh, "world_frame": "world", "object_frame": "marker", "table_z": 0.0,
            "tip_radius": 0.008, **kw}
    return RecordedPush("synthetic", tip, force, pose, **args)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ the format
def test_planar_pose_is_the_heading_of_the_quaternion() -> None:
    rec = synthetic()
    got = planar_pose(rec)
    yaw = 0.3 + 0.2 * (rec.pose[:, 0] - rec.pose[0, 0])  # the constructed heading
    np.testing.assert_allclose(np.angle(np.exp(1j * (got[:, 3] - yaw))), 0.0, atol=1e-12)
    np.testing.assert_array_equal(got[:, :3], rec.pose[:, :3])
    assert rec.object_thickness() == pytest.approx(0.02)
    assert rec.tip_height() == pytest.approx(0.011, abs=1e-4)
    outline = rec.object_outline()
    assert outline is not None and outline.shape == (4, 2)


def test_tilted_or_broken_pose_refused() -> None:
    with pytest.raises(ValueError, match=r"tilts by 0\.200 rad .*flat on the table"):
        planar_streams(synthetic(tilt=0.2))
    rec = synthetic()
    pose = rec.pose.copy()
    pose[7, 4:] *= 1.5
    with pytest.raises(ValueError, match="sample 7 .*not a unit quaternion"):
        planar_pose(replace(rec, pose=pose))


def test_planar_streams_list_every_bad_stream() -> None:
    rec = synthetic()
    tip, force = rec.tip.copy(), rec.force.copy()
    tip[100:, 0] += 0.5  # a gap
    force[20, 1] = np.nan
    with pytest.raises(ValueError) as err:
        planar_streams(replace(rec, tip=tip, force=force))
    text = str(err.value)
    assert "stream 'tip'" in text and "gap" in text and "stream 'force'" in text and "NaN" in text


@pytest.mark.parametrize(("field", "value", "message"), [
    ("pose", np.zeros((5, 5)), r"stream 'pose': expected \(N, 4\|8\)"),
    ("force", np.zeros((5, 2)), "stream 'force'"),
    ("outline", np.zeros((2, 2)), "outline"),
    ("tip_radius", -1.0, "tip_radius must be positive"),
])
def test_recording_fields_validated(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        replace(synthetic(), **{field: value})


@pytest.mark.parametrize("suffix", [".npz", ".csv", ".h5"])
def test_files_read_back_bit_identical(tmp_path: Path, suffix: str) -> None:
    rec = synthetic(outline=np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]]))
    # streams at their own rates: the CSV shares one time column between them
    rec = replace(rec, force=rec.force[::2], tip=rec.tip[1::3])
    got = read_recording(write_recording(rec, tmp_path / f"push{suffix}"))
    for k in ("tip", "force", "pose", "outline", "mesh"):
        np.testing.assert_array_equal(getattr(got, k), getattr(rec, k), err_msg=k)
    for k in ("world_frame", "object_frame", "table_z", "tip_radius", "thickness"):
        assert getattr(got, k) == getattr(rec, k), k
    assert got.source == f"push{suffix}"


def _csv(tmp_path: Path, body: str, meta: str = "{}") -> Path:
    p = tmp_path / "bad.csv"
    p.write_text(f"# poke-gym recorded push, version 1\n# {meta}\n{body}")
    return p


@pytest.mark.parametrize(("body", "meta", "message"), [
    ("t,tip_x,tip_y,force_x,force_y,pose_x,pose_y\n", "{}", "stream 'pose'.*lacks its columns"),
    ("t,tip_x,tip_y,force_x,force_y,pose_x,pose_y,pose_yaw,extra\n", "{}", "unknown CSV column"),
    ("t,tip_x,tip_y,force_x,force_y,pose_x,pose_y,pose_yaw\n1,2,,,,,,\n", "{}",
     "line 4: stream 'tip' has empty cell"),
    ("t,tip_x,tip_y,force_x,force_y,pose_x,pose_y,pose_yaw\n1,a,2,,,,,\n", "{}",
     "line 4, column tip_x: 'a' is not a number"),
    ("t,tip_x,tip_y,force_x,force_y,pose_x,pose_y,pose_yaw\n1,2\n", "{}", "line 4 has 2 cells"),
    ("t,tip_x,tip_y,force_x,force_y,pose_x,pose_y,pose_yaw\n", '{"colour": 1}',
     "unknown metadata colour"),
    ("t,tip_x,tip_y,force_x,force_y,pose_x,pose_y,pose_yaw\n", "{not json", "not valid JSON"),
])
def test_bad_csv_refused_with_its_problem(tmp_path: Path, body: str, meta: str,
                                          message: str) -> None:
    with pytest.raises(ValueError, match=message):
        read_recording(_csv(tmp_path, body, meta))


def test_bad_files_refused_with_their_problem(tmp_path: Path) -> None:
    rec = synthetic()
    p = write_recording(rec, tmp_path / "ok.npz")
    with np.load(p) as z:
        arrays = dict(z)
    np.savez(tmp_path / "nostream.npz", **{k: v for k, v in arrays.items() if k != "force"})
    with pytest.raises(ValueError, match="stream.* force missing"):
        read_recording(tmp_path / "nostream.npz")
    np.savez(tmp_path / "extra.npz", colour=np.ones(3), **arrays)
    with pytest.raises(ValueError, match="unknown array.* colour"):
        read_recording(tmp_path / "extra.npz")
    meta = json.loads(str(arrays["meta"]))
    np.savez(tmp_path / "v2.npz", **{**arrays, "meta": np.array(json.dumps({**meta,
                                                                             "version": 2}))})
    with pytest.raises(ValueError, match="version 2 is not supported"):
        read_recording(tmp_path / "v2.npz")
    (tmp_path / "junk.npz").write_text("junk")
    with pytest.raises(ValueError, match="junk.npz: cannot be read as NPZ"):
        read_recording(tmp_path / "junk.npz")
    with pytest.raises(ValueError, match="unknown recording type"):
        read_recording(p.rename(tmp_path / "push.txt"))
    with pytest.raises(ValueError, match="no such file"):
        read_recording(tmp_path / "absent.npz")
    with pytest.raises(ValueError, match="is written as"):
        write_recording(rec, tmp_path / "push.json")


def test_atomic_writes_leave_nothing_half_written(tmp_path: Path) -> None:
    target = tmp_path / "out.csv"
    target.write_text("old")
    for exc in (RuntimeError("disk full"), KeyboardInterrupt()):
        with pytest.raises(type(exc)), atomic_path(target) as tmp:
            tmp.write_text("half of the new")
            raise exc
        assert target.read_text() == "old"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]
    folder = tmp_path / "bag"
    with pytest.raises(KeyboardInterrupt), atomic_directory(folder) as tmp:
        tmp.mkdir()
        (tmp / "part.db3").write_text("x")
        raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]
    with pytest.raises(FileExistsError), atomic_directory(target):
        pass


# ------------------------------------------------------------------------- MIT round trip
@needs_mit
def test_mit_conversion_keeps_the_streams_bit_for_bit() -> None:
    raw = raw_streams(HEX)
    rec = read_push(HEX).to_recording()
    order = np.argsort(raw["ft_wrench"][:, 0], kind="stable")
    np.testing.assert_array_equal(rec.force[:, 1:], -raw["ft_wrench"][order][:, 1:3])
    # aligned by hand from the raw streams (the force negated after interpolating) as the
    # reader did before the format existed: the same bits
    al = align_push(rec)
    times = al.t0 + al.t
    ft = raw["ft_wrench"][order]
    want = -np.column_stack([np.interp(times, ft[:, 0], ft[:, j]) for j in (1, 2)])
    np.testing.assert_array_equal(al.force, want)
    with pytest.raises(ValueError, match="ft_wrench"):  # refusals stay the MIT reader's
        read_recording(RECT1)


@needs_mit
def test_mit_round_trip_reproduces_the_mit_files_figures(tmp_path: Path) -> None:
    """fit_log on the MIT files, and on the same files converted to NPZ, CSV and HDF5,
    gives exactly the fixture's figures (fit_log on the MIT files themselves)."""
    from training.fit_log import main

    want = json.loads(FIXTURE.read_text())
    for suffix in ("npz", "csv", "h5"):
        (tmp_path / suffix).mkdir()
        converted = [convert(f, suffix, tmp_path / suffix) for f in ROUND_TRIP]
        for a, b in zip(ROUND_TRIP, converted, strict=True):  # the files hold the same push
            ra, rb = read_recording(a), read_recording(b)
            for k in ("tip", "force", "pose"):
                np.testing.assert_array_equal(getattr(ra, k), getattr(rb, k))
    runs = {"h5 (MIT)": [str(f) for f in ROUND_TRIP],
            "npz": [str(tmp_path / "npz" / f"{f.stem}.npz") for f in ROUND_TRIP]}
    for name, files in runs.items():
        out = tmp_path / f"{name.split()[0]}.json"
        got = main([*FIT_ARGS, "--json", str(out), *files])
        text = json.dumps({k: got[k] for k in want}, default=float).replace(".npz", ".h5")
        assert json.loads(text) == want, name
    assert (tmp_path / "npz.png").stat().st_size > 1000
    assert (tmp_path / "npz_pushes.png").stat().st_size > 1000
