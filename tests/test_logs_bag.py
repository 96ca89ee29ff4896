"""ROS 2 bags (poke_gym.logs.bag): a simulated push written with rosbags' own writer and
fitted back by training.fit_log --bag; every bad bag refused with its problem named."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from benchmarks.sim_bag_fit import STORAGES, fit_args, simulated_pushes, write_bags
from poke_gym.logs.bag import POSE_TYPES, BagTopics, read_bag
from poke_gym.logs.bag_write import write_bag
from poke_gym.logs.recording import RecordedPush
from tests.test_logs_recording import synthetic

pytest.importorskip("rosbags")

TOPICS, _ = STORAGES["sqlite3"]
TF, _ = STORAGES["mcap"]


@pytest.fixture(scope="module")
def simulated() -> tuple[list[RecordedPush], dict[str, float]]:
    """Four constant-speed slides of a two-part object whose COM is 33 mm off its marker."""
    return simulated_pushes(0)


def _fit(tmp_path: Path, bags: list[Path], topics: BagTopics, rec: RecordedPush, mass: float,
         extra: tuple[str, ...] = ()) -> dict:
    from training.fit_log import main

    return main([*fit_args(topics, bags, _outline(tmp_path, rec), mass, tmp_path / "fit.json"),
                 *extra])


@pytest.fixture(scope="module")
def bags(simulated: tuple, tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[Path]]:
    folder = tmp_path_factory.mktemp("sim_bags")
    return {storage: write_bags(simulated[0], folder, storage) for storage in STORAGES}


@pytest.mark.parametrize("storage", list(STORAGES))  # sqlite3 PoseStamped; MCAP one TF topic
def test_bag_streams_come_back_as_written(simulated: tuple, bags: dict, storage: str) -> None:
    recs, _ = simulated
    topics = STORAGES[storage][0]
    suffix = ".db3" if storage == "sqlite3" else ".mcap"
    assert {p.suffix for p in bags[storage][0].iterdir()} == {".yaml", suffix}
    for rec, bag in zip(recs, bags[storage], strict=True):
        back = read_bag(bag, topics)
        for k in ("tip", "force", "pose"):  # the values exactly; stamps to the nanosecond
            np.testing.assert_array_equal(getattr(back, k)[:, 1:], getattr(rec, k)[:, 1:])
            np.testing.assert_allclose(getattr(back, k)[:, 0] - back.pose[0, 0],
                                       getattr(rec, k)[:, 0] - rec.pose[0, 0], atol=2e-9)
        assert (back.world_frame, back.object_frame) == ("world", "marker")
    # a bag's storage file names the bag as well as its folder does
    assert read_bag(next(bags[storage][0].glob(f"*{suffix}")), topics).pose.shape[1] == 8


def test_simulated_push_fitted_from_a_bag_covers_the_truth(
        tmp_path: Path, simulated: tuple, bags: dict) -> None:
    """The target: the true COM and mu inside the 95% intervals (both storages hold the
    same streams, previous test, so one fit stands for both)."""
    recs, truth = simulated
    # a bag carries no shape: the outline, the height and the table's z are declared
    out = _fit(tmp_path, bags["sqlite3"], STORAGES["sqlite3"][0], recs[0], truth["mass"])
    for key in ("com_x", "com_y", "mu"):
        lo, hi = out["intervals"][key]
        assert lo <= truth[key] <= hi, (key, lo, hi, truth[key])
    assert out["n_observations"] >= 3 * len(recs)
    assert out["plate"]["tip_height"] == pytest.approx(0.011, abs=1e-3)  # measured
    assert out["plate"]["from"]["tip_height"] == "measured"
    assert all("intervals" in p for p in out["pushes"])  # every push fitted on its own too
    assert (tmp_path / "fit.png").stat().st_size > 1000
    assert (tmp_path / "fit_pushes.png").stat().st_size > 1000
    saved = json.loads((tmp_path / "fit.json").read_text())
    assert saved["intervals"] == out["intervals"]


def _outline(tmp_path: Path, rec: RecordedPush) -> Path:
    """The object's outline (a bag carries none) as an .npy file."""
    p = tmp_path / "outline.npy"
    np.save(p, rec.object_outline())
    return p


# ------------------------------------------------------------------------------ refusals
@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bag(synthetic(), tmp_path_factory.mktemp("bags") / "ok", TOPICS)


@pytest.mark.parametrize(("change", "message"), [
    ({"force": "/ft"}, r"force topic '/ft' is not in the bag \(topics: /object/pose"),
    ({"force": "/object/pose"}, "has type geometry_msgs/msg/PoseStamped, expected "
                                "geometry_msgs/msg/WrenchStamped"),
    ({"pose": "/tip/wrench"}, "pose topic '/tip/wrench' has type"),
    ({"world_frame": "map"}, "'/object/pose': header.frame_id 'world', but 'map' was declared"),
    ({"tip": None}, "no tip topic given and the pose topic '/object/pose' is not a TF topic"),
])
def test_bad_topics_and_frames_refused(small_bag: Path, change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        read_bag(small_bag, replace(TOPICS, **change))


def test_tf_frames_checked(tmp_path: Path) -> None:
    bag = write_bag(synthetic(), tmp_path / "tf", TF, pose_type=POSE_TYPES[2])
    assert read_bag(bag, TF).pose.shape[1] == 8
    with pytest.raises(ValueError, match=r"no message for frame 'base'.*seen: marker, tip"):
        read_bag(bag, replace(TF, object_frame="base"))
    with pytest.raises(ValueError, match="declare the object_frame"):
        read_bag(bag, replace(TF, object_frame=None))
    with pytest.raises(ValueError, match="parent frame 'world', but 'odom' was declared"):
        read_bag(bag, replace(TF, world_frame="odom"))


def test_time_gap_refused_naming_the_topic(tmp_path: Path) -> None:
    rec = synthetic()
    keep = (rec.force[:, 0] < 10.3) | (rec.force[:, 0] > 10.5)
    bag = write_bag(replace(rec, force=rec.force[keep]), tmp_path / "gap", TOPICS)
    with pytest.raises(ValueError, match=r"topic '/tip/wrench' \(force\): gap of 0\.2"):
        read_bag(bag, TOPICS)


def test_clocks(tmp_path: Path) -> None:
    rec = synthetic()
    # a force sensor stamping on its own clock, 100 s off: the streams do not overlap
    skewed = write_bag(rec, tmp_path / "skew", TOPICS, stamp_offsets={"/tip/wrench": 100.0})
    from poke_gym.logs import align_push

    with pytest.raises(ValueError, match="do not overlap in time.*one clock"):
        align_push(read_bag(skewed, TOPICS))
    logged = read_bag(skewed, replace(TOPICS, clock="log"))  # the bag's receive times agree
    assert align_push(logged).t.size > 100
    unstamped = write_bag(rec, tmp_path / "zero", TOPICS, stamped=False)
    with pytest.raises(ValueError, match="every header stamp is zero.*clock 'log'"):
        read_bag(unstamped, TOPICS)
    np.testing.assert_allclose(read_bag(unstamped, replace(TOPICS, clock="log")).tip,
                               logged.tip, atol=1e-12)


def test_force_on_the_sensor(tmp_path: Path, simulated: tuple) -> None:
    """A bag whose wrench is the force on the sensor: refused as it is (the force opposes
    the motion), fitted with --force-sign sensor."""
    recs, truth = simulated
    sensor = replace(TOPICS, force_sign="sensor")
    bag = write_bag(recs[0], tmp_path / "sensor", sensor)
    np.testing.assert_allclose(read_bag(bag, sensor).force[:, 1:], recs[0].force[:, 1:],
                               atol=1e-12)
    with pytest.raises(ValueError, match="opposes the object's motion"):
        _fit(tmp_path, [bag], TOPICS, recs[0], truth["mass"], ("--no-per-push",))
    out = _fit(tmp_path, [bag], TOPICS, recs[0], truth["mass"],
               ("--no-per-push", "--force-sign", "sensor"))
    assert out["n_observations"] > 0


def test_not_a_bag(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="empty: cannot be read as a ROS 2 bag"):
        read_bag(tmp_path / "empty", TOPICS)
    with pytest.raises(FileExistsError):
        write_bag(synthetic(), tmp_path / "empty", TOPICS)
