"""A recorded push -> a ROS 2 bag (rosbags' own writer), the inverse of :mod:`poke_gym.logs.bag`.

For tests, and for anyone who wants to try a bag pipeline on recordings they already have
(a simulated push, an MIT file). Each stream becomes one topic; a planar recording gets
z = 0 and the quaternion of its yaw; the messages are logged at their header stamps. The bag
directory is built under a temporary name and renamed into place (nothing half-written).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poke_gym.atomic import atomic_directory
from poke_gym.logs.bag import POSE_TYPES, WRENCH, BagTopics
from poke_gym.logs.recording import RecordedPush

STORAGES: tuple[str, ...] = ("sqlite3", "mcap")


def _pose8(rec: RecordedPush) -> NDArray[np.float64]:
    p = rec.pose
    if rec.is_3d:
        return p
    half = 0.5 * p[:, 3]
    zeros = np.zeros(len(p))
    return np.column_stack([p[:, :3], zeros, np.cos(half), zeros, zeros, np.sin(half)])


def _xyz(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return a if a.shape[1] == 4 else np.column_stack([a, np.zeros(len(a))])


class _Messages:
    """Builds the messages of one typestore."""

    def __init__(self, store: Any) -> None:
        self.t = store.types
        self.store = store

    def header(self, ns: int, frame: str) -> Any:
        t = self.t
        return t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id=frame)

    def vec(self, v: NDArray[np.float64]) -> Any:
        return self.t["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def wrench(self, ns: int, frame: str, f: NDArray[np.float64]) -> Any:
        w = self.t["geometry_msgs/msg/Wrench"](force=self.vec(f), torque=self.vec(np.zeros(3)))
        return self.t[WRENCH](header=self.header(ns, frame), wrench=w)

    def pose(self, msgtype: str, ns: int, frame: str, child: str,
             p: NDArray[np.float64]) -> Any:
        t = self.t
        q = t["geometry_msgs/msg/Quaternion"](x=float(p[4]), y=float(p[5]), z=float(p[6]),
                                              w=float(p[3]))
        if msgtype == POSE_TYPES[0]:
            pos = t["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2]))
            return t[msgtype](header=self.header(ns, frame),
                              pose=t["geometry_msgs/msg/Pose"](position=pos, orientation=q))
        tf = t[POSE_TYPES[1]](header=self.header(ns, frame), child_frame_id=child,
                              transform=t["geometry_msgs/msg/Transform"](
                                  translation=self.vec(p[:3]), rotation=q))
        return tf if msgtype == POSE_TYPES[1] else t[POSE_TYPES[2]](transforms=[tf])


def write_bag(rec: RecordedPush, path: str | Path, topics: BagTopics,
              pose_type: str = POSE_TYPES[0], tip_type: str = POSE_TYPES[0],
              storage: str = "sqlite3", origin_ns: int | None = None,
              stamp_offsets: dict[str, float] | None = None, stamped: bool = True) -> Path:
    """Write a recording as a rosbag2 bag directory.

    Parameters
    ----------
    rec : the recording (its force is written as the force on the object, or minus it when
        ``topics.force_sign == "sensor"``).
    path : the bag directory to create (must not exist).
    topics : topic names and frames (``tip`` None: the tip is written as a second transform
        on the pose topic, which must then be a TF topic).
    pose_type, tip_type : message types of the pose and tip topics (:data:`POSE_TYPES`).
    storage : ``"sqlite3"`` or ``"mcap"``.
    origin_ns : the stamp of the recording's t = 0, ns; default 0 when the recording's times
        look like Unix times (all above 1e8 s), else 1.7e18 (a date in 2023), so that no
        header stamp is zero.
    stamp_offsets : topic -> seconds added to that topic's header stamps (not to its log
        times): a sensor stamping on its own clock.
    stamped : False writes every header stamp as zero (a publisher that does not stamp);
        the log times stay.

    Returns
    -------
    The bag directory.

    Raises
    ------
    ValueError
        For an unknown storage or message type, or a tip without a topic of its own on a
        topic that is not a TF topic.
    FileExistsError
        If ``path`` exists.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    if storage not in STORAGES:
        raise ValueError(f"write_bag: storage {storage!r} is not one of {STORAGES}")
    for kind in (pose_type, tip_type):
        if kind not in POSE_TYPES:
            raise ValueError(f"write_bag: message type {kind!r} is not one of {POSE_TYPES}")
    if topics.tip is None and pose_type != POSE_TYPES[2]:
        raise ValueError("write_bag: without a tip topic the pose topic must be a TF topic")
    store = get_typestore(Stores.ROS2_HUMBLE)
    make = _Messages(store)
    world, obj = topics.world_frame, topics.object_frame or "object"
    tip_frame = topics.tip_frame or "tip"
    sign = -1.0 if topics.force_sign == "sensor" else 1.0
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3

    first = min(float(getattr(rec, k)[:, 0].min()) for k in ("tip", "force", "pose"))
    origin = (0 if first > 1e8 else 1_700_000_000 * 10**9) if origin_ns is None else origin_ns

    offsets = stamp_offsets or {}

    def ns(t: float) -> int:
        return origin + int(round(t * 1e9))

    def stamp(t: float, topic: str) -> int:
        return ns(t + offsets.get(topic, 0.0)) if stamped else 0

    items: list[tuple[int, str, Any, str]] = []  # (stamp, topic, message, type)
    for row in _xyz(rec.force):
        msg = make.wrench(stamp(row[0], topics.force), world, sign * row[1:])
        items.append((ns(row[0]), topics.force, msg, WRENCH))
    for row in _pose8(rec):
        msg = make.pose(pose_type, stamp(row[0], topics.pose), world, obj, row[1:])
        items.append((ns(row[0]), topics.pose, msg, pose_type))
    tip_topic, tip_kind = (topics.tip, tip_type) if topics.tip else (topics.pose, pose_type)
    for row in _xyz(rec.tip):
        p = np.concatenate([row[1:], [1.0, 0.0, 0.0, 0.0]])
        msg = make.pose(tip_kind, stamp(row[0], tip_topic), world, tip_frame, p)
        items.append((ns(row[0]), tip_topic, msg, tip_kind))
    items.sort(key=lambda it: it[0])
    target = Path(path)
    with atomic_directory(target) as tmp:
        with Writer(tmp, version=9, storage_plugin=plugin) as w:
            conns = {}
            for topic, kind in {(it[1], it[3]) for it in items}:
                conns[topic] = w.add_connection(topic, kind, typestore=store)
            for stamp, topic, msg, kind in items:
                w.write(conns[topic], stamp, store.serialize_cdr(msg, kind))
    return target
