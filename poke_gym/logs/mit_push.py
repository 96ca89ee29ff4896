"""Reader for the MIT pushing dataset's HDF5 files (Yu et al., IROS 2016).

Each file holds one push: three ``(N, 4)`` float64 streams with their own time stamps,

- ``tip_pose``: (t [s], x [m], y [m], yaw [rad]) of the pusher tip, world frame;
- ``object_pose``: (t, x, y, yaw) of the object frame, world frame;
- ``ft_wrench``: (t, fx [N], fy [N], torque [N m]) measured by the tip sensor, world frame:
  the force ON THE SENSOR, so the force the tip applies to the object is minus it.

:meth:`RawPush.to_recording` converts a push into the recorded-push format
(:mod:`poke_gym.logs.recording`), which the rest of :mod:`poke_gym.logs` reads.

The file name carries the push's metadata,
``motion_surface=S_shape=SH_a=A_v=V_i=I_s=P_t=T.h5`` (V pusher speed in mm/s, P contact
position along the side in [0, 1], T push angle in rad).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
from numpy.typing import NDArray

from poke_gym.logs.quality import QualityLimits, checked_stream
from poke_gym.logs.recording import RecordedPush

STREAMS: tuple[str, ...] = ("tip_pose", "object_pose", "ft_wrench")
"""The three stream names every file must hold."""

_FIELD = re.compile(r"([A-Za-z]+)=([^_]+)")
_FLOAT_KEYS = ("a", "v", "i", "s", "t")


@dataclass(frozen=True)
class PushMeta:
    """Metadata parsed from a push file's name.

    Attributes
    ----------
    surface : surface material, e.g. ``"abs"``.
    shape : object name, e.g. ``"hex"``.
    a : acceleration field of the name (0 for constant-speed pushes).
    v : pusher speed, mm/s.
    i : side index of the contact.
    s : contact position along the side, in [0, 1].
    t : push angle relative to the side normal, rad.
    """

    surface: str
    shape: str
    a: float
    v: float
    i: float
    s: float
    t: float

    @property
    def speed(self) -> float:
        """Pusher speed, m/s."""
        return self.v * 1e-3


@dataclass(frozen=True)
class RawPush:
    """One push file's checked streams, each with strictly increasing stamps.

    Attributes
    ----------
    source : the file's name.
    meta : metadata from the name.
    tip_pose : (N1, 4) (t [s], x [m], y [m], yaw [rad]) of the tip, world frame.
    object_pose : (N2, 4) (t [s], x [m], y [m], yaw [rad]) of the object frame, world frame.
    ft_wrench : (N3, 4) (t [s], fx [N], fy [N], torque [N m]) on the sensor, world frame.
    """

    source: str
    meta: PushMeta
    tip_pose: NDArray[np.float64]
    object_pose: NDArray[np.float64]
    ft_wrench: NDArray[np.float64]

    def to_recording(self) -> RecordedPush:
        """The push in the recorded-push format (:mod:`poke_gym.logs.recording`).

        The tip's x, y and the object's planar pose are kept as they are; the force becomes
        the force ON THE OBJECT (minus the sensor's), world frame; the tip's yaw and the
        sensor's torque, which the lift does not use, are dropped. No height is recorded
        (the files are planar).
        """
        fw = self.ft_wrench
        return RecordedPush(source=self.source, tip=self.tip_pose[:, :3].copy(),
                            force=np.column_stack([fw[:, 0], -fw[:, 1], -fw[:, 2]]),
                            pose=self.object_pose.copy())


def parse_push_name(path: str | Path) -> PushMeta:
    """Parse the metadata in a push file's name.

    Parameters
    ----------
    path : file path or name, ``motion_surface=..._shape=..._a=..._v=..._i=..._s=..._t=....h5``.

    Returns
    -------
    The parsed ``PushMeta``.

    Raises
    ------
    ValueError
        If a field is missing or a numeric field does not parse.
    """
    name = Path(path).name
    stem = name[:-3] if name.endswith(".h5") else name
    fields = dict(_FIELD.findall(stem))
    missing = [k for k in ("surface", "shape", *_FLOAT_KEYS) if k not in fields]
    if missing:
        raise ValueError(f"{name}: file name lacks the field(s) {', '.join(missing)}")
    values: dict[str, float] = {}
    for k in _FLOAT_KEYS:
        try:
            values[k] = float(fields[k])
        except ValueError:
            raise ValueError(f"{name}: field {k}={fields[k]!r} is not a number") from None
    return PushMeta(surface=fields["surface"], shape=fields["shape"], **values)


def read_push(path: str | Path, limits: QualityLimits | None = None) -> RawPush:
    """Read and check one push file.

    Parameters
    ----------
    path : the ``.h5`` file.
    limits : stream-quality thresholds (see ``QualityLimits``).

    Returns
    -------
    The push's checked streams and metadata.

    Raises
    ------
    ValueError
        If the name does not parse, the file is not HDF5, a stream is missing, or a stream
        fails a quality check (the message names the file, each failing stream and its
        problem).
    """
    p = Path(path)
    meta = parse_push_name(p)
    streams: dict[str, NDArray[np.float64]] = {}
    problems: list[str] = []
    try:
        f = h5py.File(p, "r")
    except OSError as err:
        raise ValueError(f"{p.name}: cannot be opened as HDF5 ({err})") from None
    with f:
        for name in STREAMS:
            if name not in f:
                problems.append(f"{p.name}: stream {name!r} is missing")
                continue
            try:
                streams[name] = checked_stream(f[name][()], name, p.name, limits, columns=4)
            except ValueError as err:
                problems.append(str(err))
    if problems:  # every stream is checked, so one message lists all that is wrong
        raise ValueError("; ".join(problems))
    return RawPush(source=p.name, meta=meta, **streams)


def load_outline(path: str | Path, yaw: float = 0.0) -> NDArray[np.float64]:
    """Load an object outline (``obj/S_ext.npy``), optionally rotated, counter-clockwise.

    Parameters
    ----------
    path : ``.npy`` file with a (K, 2) polygon in the object's own frame, m.
    yaw : rotation about z applied to the outline, rad (the hex and ellip3 outlines need
        pi/2 to match the ``object_pose`` frame).

    Returns
    -------
    (K, 2) outline in the object_pose (body) frame, m, counter-clockwise, no repeated
    closing vertex.

    Raises
    ------
    ValueError
        If the array is not (K, 2) with K >= 3, not finite, or has zero area.
    """
    p = Path(path)
    pts = np.array(np.load(p), dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{p.name}: expected a (K, 2) outline, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{p.name}: outline contains NaN or inf")
    if pts.shape[0] > 3 and np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]
    if pts.shape[0] < 3:
        raise ValueError(f"{p.name}: outline needs at least 3 vertices")
    c, s = np.cos(yaw), np.sin(yaw)
    pts = pts @ np.array([[c, s], [-s, c]])
    x, y = pts[:, 0], pts[:, 1]
    area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    if abs(area2) < 1e-12:
        raise ValueError(f"{p.name}: outline has zero area")
    return pts if area2 > 0 else pts[::-1].copy()
