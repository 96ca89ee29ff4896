"""What ``training.fit_log`` reads: recordings from files and bags, and the plate they imply.

Every input becomes a :class:`~poke_gym.logs.recording.RecordedPush`: MIT ``.h5`` files through
their reader's converter, recorded-push files (``.npz``, ``.csv``, ``.h5``) directly, ROS 2
bags through :func:`poke_gym.logs.bag.read_bag`. A recording that cannot be read, or whose
frames differ from the declared ones, is refused with its reason and not fitted; the others
are fitted together.

The plate (:class:`~poke_gym.logs.lift.PlateSpec`) is what the user declares, else what the
recordings carry, else the MIT set-up's values: the outline (``--outline``, else the one every
recording with an outline or mesh agrees on), the thickness (``--thickness``, else the
recordings', else 13 mm), the tip radius (``--tip-radius``, else the recordings', else
4.76 mm) and the tip's contact height (``--tip-height``, else the median measured height of
the tip above the table over the recordings that have a tip ``z`` and a table height, else
half the thickness).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from poke_gym.logs import PLATE_THICKNESS, TIP_RADIUS, PlateSpec, load_outline
from poke_gym.logs.recording import RecordedPush
from poke_gym.logs.recording_io import read_recording


@dataclass
class Source:
    """One input as read: its recording, or why it was refused."""

    path: Path
    recording: RecordedPush | None
    reason: str = ""


def bag_topics(args: argparse.Namespace) -> object:
    """The :class:`~poke_gym.logs.bag.BagTopics` of the command line (ValueError without
    ``--force-topic`` and ``--pose-topic``)."""
    from poke_gym.logs.bag import BagTopics

    if not args.force_topic or not args.pose_topic:
        raise ValueError("fit_log: --bag needs --force-topic and --pose-topic")
    return BagTopics(force=args.force_topic, pose=args.pose_topic, tip=args.tip_topic,
                     world_frame=args.world_frame or "world", object_frame=args.object_frame,
                     tip_frame=args.tip_frame, force_sign=args.force_sign, clock=args.clock)


def _frame_problem(rec: RecordedPush, args: argparse.Namespace) -> str:
    for kind, got, want in (("world", rec.world_frame, args.world_frame),
                            ("object", rec.object_frame, args.object_frame)):
        if want and got and got != want:
            return f"refused: its {kind} frame is {got!r}, but {want!r} was declared"
    return ""


def read_sources(args: argparse.Namespace) -> list[Source]:
    """Every file and bag of the command line, files first (sorted), then bags (sorted)."""
    out: list[Source] = []
    topics = bag_topics(args) if args.bag else None
    for path in sorted(args.files):
        try:
            rec = read_recording(path)
        except ValueError as err:
            out.append(Source(path, None, f"refused: {err}"))
            continue
        problem = _frame_problem(rec, args)
        out.append(Source(path, None if problem else rec, problem))
    for path in sorted(args.bag or []):
        from poke_gym.logs.bag import read_bag

        try:
            out.append(Source(path, read_bag(path, topics)))  # type: ignore[arg-type]
        except ValueError as err:
            out.append(Source(path, None, f"refused: {err}"))
    return out


def _agreed(values: list[object], what: str) -> object | None:
    """The one value all recordings agree on, None if none records it."""
    if not values:
        return None
    first = values[0]
    for v in values[1:]:
        same = np.array_equal(v, first) if isinstance(first, np.ndarray) else v == first
        if not same:
            raise ValueError(f"fit_log: the recordings carry different {what}s; declare one "
                             f"(--{what.replace(' ', '-')})")
    return first


def _ccw(outline: NDArray[np.float64]) -> NDArray[np.float64]:
    x, y = outline[:, 0], outline[:, 1]
    area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    if abs(area2) < 1e-12:
        raise ValueError("fit_log: the recorded outline has zero area")
    return outline if area2 > 0 else outline[::-1].copy()


def plate_of(args: argparse.Namespace, sources: list[Source]) -> tuple[PlateSpec, dict]:
    """The plate and a record of where each of its values came from.

    Raises
    ------
    ValueError
        Without an outline (none declared, none recorded), for recordings that disagree on
        a value that is not declared, or for values the plate refuses.
    """
    recs = [s.recording for s in sources if s.recording is not None]
    origin: dict[str, str] = {}
    if args.outline is not None:
        outline = load_outline(args.outline, np.deg2rad(args.outline_yaw))
        origin["outline"] = str(args.outline)
    else:
        found = _agreed([o for r in recs if (o := r.object_outline()) is not None], "outline")
        if found is None:
            raise ValueError("fit_log: no outline: give --outline, or record the object's "
                             "outline or mesh with the pushes")
        outline = _ccw(np.asarray(found, dtype=np.float64))
        origin["outline"] = "recorded"

    def pick(name: str, declared: float | None, recorded: list[float], default: float) -> float:
        if declared is not None:
            origin[name] = "declared"
            return float(declared)
        value = _agreed(recorded, name.replace("_", " "))
        origin[name] = "default" if value is None else "recorded"
        return float(default if value is None else value)  # type: ignore[arg-type]

    thickness = pick("thickness", args.thickness,
                     [t for r in recs if (t := r.object_thickness()) is not None],
                     PLATE_THICKNESS)
    radius = pick("tip_radius", args.tip_radius,
                  [r.tip_radius for r in recs if r.tip_radius is not None], TIP_RADIUS)
    if args.tip_height is not None:
        tip_h, origin["tip_height"] = float(args.tip_height), "declared"
    else:
        heights = [h for r in recs if (h := _tip_height(r, args.table_z)) is not None]
        tip_h = float(np.median(heights)) if heights else thickness / 2
        origin["tip_height"] = "measured" if heights else "half the thickness"
    plate = PlateSpec(outline, thickness=thickness, tip_height=tip_h, tip_radius=radius)
    return plate, {"thickness": thickness, "tip_height": tip_h, "tip_radius": radius,
                   "from": origin}


def _tip_height(rec: RecordedPush, table_z: float | None) -> float | None:
    """The recording's measured tip height, with the declared table height if there is one."""
    return (replace(rec, table_z=table_z) if table_z is not None else rec).tip_height()
