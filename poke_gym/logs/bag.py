"""ROS 2 bags (rosbag2, sqlite3 or MCAP storage) -> the recorded-push format.

Read with ``rosbags`` (pure Python, no ROS install; ``pip install poke-gym[ros]``). Three
topics make one push:

- the tip force: ``geometry_msgs/msg/WrenchStamped`` (its force; the torque is not used),
  expressed in the declared world frame (``header.frame_id``);
- the tracked object point: ``geometry_msgs/msg/PoseStamped`` (``header.frame_id`` the world
  frame), ``geometry_msgs/msg/TransformStamped`` or ``tf2_msgs/msg/TFMessage`` (the transform
  whose ``child_frame_id`` is the declared object frame and whose parent is the world frame);
- the tip centre: the same three pose types (a TF child ``tip_frame``); without a tip topic
  the tip's transform is looked for on the pose topic when that is a TF topic.

Time stamps (:attr:`BagTopics.clock`): the messages' ``header.stamp`` (default; every sensor
must then stamp on one clock) or the bag's log time (when each message was recorded). They are
put on one time base starting at the earliest stamp of the three topics, in integer
nanoseconds before the conversion to seconds. Frames are checked against the declared names,
and every stream goes through the quality checks of :mod:`poke_gym.logs.quality` under its
topic's name (a gap, a stamp running backwards, a stuck sensor).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poke_gym.logs.quality import QualityLimits
from poke_gym.logs.recording import RecordedPush, planar_streams

WRENCH = "geometry_msgs/msg/WrenchStamped"
POSE_TYPES: tuple[str, ...] = ("geometry_msgs/msg/PoseStamped",
                               "geometry_msgs/msg/TransformStamped", "tf2_msgs/msg/TFMessage")
"""Message types accepted for the tracked point and the tip."""
CLOCKS: tuple[str, ...] = ("header", "log")
FORCE_SIGNS: tuple[str, ...] = ("object", "sensor")


@dataclass(frozen=True)
class BagTopics:
    """Which topics and frames of a bag make a push.

    Attributes
    ----------
    force : topic of the tip force (``WrenchStamped``).
    pose : topic of the tracked object point (one of :data:`POSE_TYPES`).
    tip : topic of the tip centre, or None (then the pose topic, which must be a TF topic).
    world_frame : the frame every stream must be expressed in.
    object_frame : the tracked point's frame (the TF child; required for TF topics, checked
        for ``TransformStamped``; a ``PoseStamped`` carries no child frame).
    tip_frame : the tip's frame (as ``object_frame``, for the tip topic).
    force_sign : ``"object"``: the wrench is the force of the tip on the object;
        ``"sensor"``: the force on the sensor (as the MIT files record it), so minus it.
    clock : ``"header"`` (the messages' stamps) or ``"log"`` (the bag's receive times).
    """

    force: str
    pose: str
    tip: str | None = None
    world_frame: str = "world"
    object_frame: str | None = None
    tip_frame: str | None = None
    force_sign: str = "object"
    clock: str = "header"

    def __post_init__(self) -> None:
        if self.clock not in CLOCKS:
            raise ValueError(f"BagTopics.clock: {self.clock!r} is not one of {CLOCKS}")
        if self.force_sign not in FORCE_SIGNS:
            raise ValueError(f"BagTopics.force_sign: {self.force_sign!r} is not one of "
                             f"{FORCE_SIGNS}")
        if not self.world_frame:
            raise ValueError("BagTopics.world_frame: must be a frame name")


def _reader_class() -> Any:
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:  # pragma: no cover - the dev extra installs it
        raise ImportError("reading ROS 2 bags needs rosbags: pip install 'poke-gym[ros]'") \
            from None
    return AnyReader


@dataclass
class _Samples:
    """Stamps (ns) and values of one stream as read."""

    stamps: list[int]
    values: list[list[float]]


def _stamp(msg: Any, log_ns: int, clock: str) -> int:
    if clock == "log":
        return int(log_ns)
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _check_frame(where: str, kind: str, got: str, want: str | None) -> None:
    if want is not None and got != want:
        raise ValueError(f"{where}: {kind} {got!r}, but {want!r} was declared")


def _pose_values(msg: Any, msgtype: str, where: str, topics: BagTopics,
                 child: str | None) -> list[tuple[Any, list[float]]]:
    """(message with the header, [x, y, z, qw, qx, qy, qz]) of the transforms of one message
    that belong to ``child`` (a TFMessage may hold none or several)."""
    if msgtype == POSE_TYPES[0]:
        _check_frame(where, "header.frame_id", msg.header.frame_id, topics.world_frame)
        p, q = msg.pose.position, msg.pose.orientation
        return [(msg, [p.x, p.y, p.z, q.w, q.x, q.y, q.z])]
    transforms = msg.transforms if msgtype == POSE_TYPES[2] else [msg]
    out = []
    for tf in transforms:
        if child is not None and tf.child_frame_id != child:
            continue
        _check_frame(f"{where} (child frame {tf.child_frame_id!r})", "parent frame",
                     tf.header.frame_id, topics.world_frame)
        p, q = tf.transform.translation, tf.transform.rotation
        out.append((tf, [p.x, p.y, p.z, q.w, q.x, q.y, q.z]))
    return out


def _read_topic(reader: Any, topic: str, msgtype: str, topics: BagTopics, child: str | None,
                source: str) -> _Samples:
    where = f"{source}: topic {topic!r}"
    conns = [c for c in reader.connections if c.topic == topic]
    out = _Samples([], [])
    children: set[str] = set()
    for conn, log_ns, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, conn.msgtype)
        if msgtype == WRENCH:
            _check_frame(where, "header.frame_id", msg.header.frame_id, topics.world_frame)
            f = msg.wrench.force
            out.stamps.append(_stamp(msg, log_ns, topics.clock))
            out.values.append([f.x, f.y, f.z])
            continue
        if msgtype == POSE_TYPES[2]:
            children.update(tf.child_frame_id for tf in msg.transforms)
        for stamped, vals in _pose_values(msg, msgtype, where, topics, child):
            out.stamps.append(_stamp(stamped, log_ns, topics.clock))
            out.values.append(vals)
    if not out.stamps:
        seen = f" (child frames seen: {', '.join(sorted(children))})" if children else ""
        raise ValueError(f"{where}: no message for frame {child!r}{seen}" if child
                         else f"{where}: holds no message")
    if topics.clock == "header" and max(out.stamps) == 0:
        raise ValueError(f"{where}: every header stamp is zero (the publisher did not stamp "
                         "its messages): use the bag's log time instead (clock 'log')")
    return out


def _check_topics(types: dict[str, str], topics: BagTopics, source: str) -> str:
    """The tip topic to read; ValueError for a missing topic or a wrong message type."""
    tip = topics.tip or topics.pose
    listing = ", ".join(f"{t} ({m})" for t, m in sorted(types.items())) or "none"
    for role, topic, allowed in (("force", topics.force, (WRENCH,)),
                                 ("pose", topics.pose, POSE_TYPES), ("tip", tip, POSE_TYPES)):
        if topic not in types:
            raise ValueError(f"{source}: {role} topic {topic!r} is not in the bag (topics: "
                             f"{listing})")
        if types[topic] not in allowed:
            raise ValueError(f"{source}: {role} topic {topic!r} has type {types[topic]}, "
                             f"expected {' or '.join(allowed)}")
    for topic, frame, name in ((topics.pose, topics.object_frame, "object_frame"),
                               (tip, topics.tip_frame, "tip_frame")):
        if types[topic] == POSE_TYPES[2] and frame is None:
            raise ValueError(f"{source}: topic {topic!r} is a TF topic: declare the {name} "
                             "to read from it")
    if topics.tip is None and types[topics.pose] != POSE_TYPES[2]:
        raise ValueError(f"{source}: no tip topic given and the pose topic {topics.pose!r} is "
                         f"not a TF topic: give the tip's topic")
    if tip == topics.pose and topics.tip_frame == topics.object_frame:
        raise ValueError(f"{source}: the tip and the object are read from the same frame "
                         f"{topics.object_frame!r} of {tip!r}")
    return tip


def read_bag(path: str | Path, topics: BagTopics,
             limits: QualityLimits | None = None) -> RecordedPush:
    """Read one push from a rosbag2 recording (a bag directory, or its ``.db3``/``.mcap``).

    Parameters
    ----------
    path : the bag.
    topics : which topics and frames (see :class:`BagTopics`).
    limits : stream-quality thresholds.

    Returns
    -------
    The push: tip (N1, 4) ``t, x, y, z``, force (N2, 4) on the object, pose (N3, 8)
    ``t, x, y, z, qw, qx, qy, qz``, times in s from the earliest stamp, ``world_frame`` and
    ``object_frame`` as declared.

    Raises
    ------
    ValueError
        Naming the bag and the problem: not a bag, a missing topic (with the topics there), a
        wrong message type, a frame other than the declared one, no message for a declared
        TF frame, unset header stamps, or a stream failing a quality check (a time gap, a
        stamp running backwards, a stuck sensor).
    """
    p = Path(path)
    if p.is_file() and p.suffix in (".db3", ".mcap") and (p.parent / "metadata.yaml").is_file():
        p = p.parent  # the storage file of a bag directory: read the bag
    source = p.name
    reader_cls = _reader_class()
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag2 import ReaderError

    try:
        reader = reader_cls([p])
        reader.open()
    except (AnyReaderError, ReaderError, OSError) as err:
        raise ValueError(f"{source}: cannot be read as a ROS 2 bag ({err})") from None
    try:
        types = {c.topic: c.msgtype for c in reader.connections}
        tip_topic = _check_topics(types, topics, source)
        pose = _read_topic(reader, topics.pose, types[topics.pose], topics,
                           topics.object_frame, source)
        tip = _read_topic(reader, tip_topic, types[tip_topic], topics, topics.tip_frame, source)
        force = _read_topic(reader, topics.force, WRENCH, topics, None, source)
    finally:
        reader.close()
    origin = min(min(s.stamps) for s in (force, pose, tip))

    def stream(s: _Samples, cols: slice) -> NDArray[np.float64]:
        t = (np.array(s.stamps, dtype=np.int64) - origin) / 1e9
        return np.column_stack([t, np.array(s.values, dtype=np.float64)[:, cols]])

    f = stream(force, slice(0, 3))
    if topics.force_sign == "sensor":
        f[:, 1:] = -f[:, 1:]
    rec = RecordedPush(source=source, tip=stream(tip, slice(0, 3)), force=f,
                       pose=stream(pose, slice(0, 7)), world_frame=topics.world_frame,
                       object_frame=topics.object_frame or "")
    try:  # the checks the fit will make, with the topics' names in the message
        planar_streams(rec, limits)
    except ValueError as err:
        text = str(err)
        for name, topic in (("tip", tip_topic), ("force", topics.force), ("pose", topics.pose)):
            text = text.replace(f"stream {name!r}", f"topic {topic!r} ({name})")
        raise ValueError(text) from None
    return rec
