"""The recorded-push format: what any robot's recording of one push must hold.

A :class:`RecordedPush` holds three streams, each with its own time stamps (one clock for
all three, seconds; the origin is free), SI units, the world frame (z up, the table a
horizontal plane):

====================  ==========================================================  ========
stream                columns                                                     optional
====================  ==========================================================  ========
``tip``               ``t, x, y`` [, ``z``]: the tip centre, m                    ``z``
``force``             ``t, fx, fy`` [, ``fz``]: force of the tip ON the object, N ``fz``
``pose``              ``t, x, y, yaw`` (planar tracker, yaw in rad) or             --
                      ``t, x, y, z, qw, qx, qy, qz`` (3-D tracker, unit quaternion)
====================  ==========================================================  ========

``pose`` is the world-from-object pose of the tracked object point (the object frame). What
is known about the object and the set-up is optional: its ``outline`` ((K, 2) polygon in the
object frame, m) or ``mesh`` ((V, 3) vertices in the object frame, m: the outline is then the
convex hull of their x, y), the frame names (``world_frame``, ``object_frame``), the table's
height in the world (``table_z``, m), the tip's radius (``tip_radius``, m) and the object's
height (``thickness``, m; from the mesh when one is given).

The filter's lift is planar (:mod:`poke_gym.logs.lift`): :func:`planar_streams` reduces a
recording to ``t, x, y`` of the tip, ``t, fx, fy`` of the force and ``t, x, y, yaw`` of the
object, refusing a 3-D pose that tilts (the object must stay flat on the table), and checks
every stream (:func:`poke_gym.logs.quality.checked_stream`). Files: NPZ, CSV and HDF5
(:mod:`poke_gym.logs.recording_io`), ROS 2 bags (:mod:`poke_gym.logs.bag`), the MIT
dataset's files (:meth:`poke_gym.logs.mit_push.RawPush.to_recording`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym.logs.quality import QualityLimits, checked_stream

FORMAT_VERSION = 1
"""Version of the recorded-push format (stored in every file)."""

COLUMNS: dict[str, dict[int, tuple[str, ...]]] = {
    "tip": {3: ("t", "x", "y"), 4: ("t", "x", "y", "z")},
    "force": {3: ("t", "fx", "fy"), 4: ("t", "fx", "fy", "fz")},
    "pose": {4: ("t", "x", "y", "yaw"), 8: ("t", "x", "y", "z", "qw", "qx", "qy", "qz")},
}
"""The column layouts each stream may have, by column count."""

STREAM_NAMES: tuple[str, ...] = tuple(COLUMNS)

MAX_TILT: float = 0.1
"""Largest tilt of a 3-D pose's z axis from the vertical that the planar lift accepts, rad."""

_UNIT_TOL = 1e-2  # largest | |q| - 1 | of a pose quaternion


def _stream(name: str, data: object, source: str) -> NDArray[np.float64]:
    a = np.array(data, dtype=np.float64)
    layouts = COLUMNS[name]
    if a.ndim != 2 or a.shape[1] not in layouts:
        options = " or ".join(f"({', '.join(c)})" for c in layouts.values())
        raise ValueError(f"{source}: stream {name!r}: expected (N, {'|'.join(map(str, layouts))})"
                         f" columns {options}, got shape {a.shape}")
    return a


def _points(name: str, data: object, dim: int, rows: int, source: str) -> NDArray[np.float64]:
    """``data`` as a finite (K >= rows, dim) float array; ValueError naming ``name``."""
    a = np.array(data, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != dim or a.shape[0] < rows or not np.isfinite(a).all():
        raise ValueError(f"{source}: {name} must be a finite (K >= {rows}, {dim}) array, got "
                         f"shape {a.shape}")
    return a


def _optional_length(name: str, v: float | None, source: str) -> float | None:
    if v is None:
        return None
    v = float(v)
    if not (np.isfinite(v) and v > 0.0):
        raise ValueError(f"{source}: {name} must be positive and finite, got {v}")
    return v


@dataclass(frozen=True)
class RecordedPush:
    """One recorded push in the format of this module (see the module docstring).

    Attributes
    ----------
    source : name of the recording (for messages), e.g. its file name.
    tip : (N1, 3 | 4) ``t [s], x, y [, z]`` of the tip centre, world frame, m.
    force : (N2, 3 | 4) ``t [s], fx, fy [, fz]``: force of the tip on the object, world, N.
    pose : (N3, 4) ``t, x, y, yaw`` or (N3, 8) ``t, x, y, z, qw, qx, qy, qz``: world-from-
        object pose of the tracked point, m, rad.
    outline : (K, 2) object outline in the object frame, m, or None.
    mesh : (V, 3) object mesh vertices in the object frame, m, or None.
    world_frame, object_frame : frame names ("" when not recorded).
    table_z : height of the table surface in the world frame, m, or None.
    tip_radius : tip radius, m, or None.
    thickness : object height, m, or None (taken from ``mesh`` when that is given).
    """

    source: str
    tip: NDArray[np.float64]
    force: NDArray[np.float64]
    pose: NDArray[np.float64]
    outline: NDArray[np.float64] | None = None
    mesh: NDArray[np.float64] | None = None
    world_frame: str = ""
    object_frame: str = ""
    table_z: float | None = None
    tip_radius: float | None = None
    thickness: float | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        for name in STREAM_NAMES:
            put(self, name, _stream(name, getattr(self, name), self.source))
        for name, dim, rows in (("outline", 2, 3), ("mesh", 3, 4)):
            if getattr(self, name) is not None:
                put(self, name, _points(name, getattr(self, name), dim, rows, self.source))
        if self.table_z is not None:
            if not np.isfinite(float(self.table_z)):
                raise ValueError(f"{self.source}: table_z must be finite, got {self.table_z}")
            put(self, "table_z", float(self.table_z))
        for name in ("tip_radius", "thickness"):
            put(self, name, _optional_length(name, getattr(self, name), self.source))

    @property
    def is_3d(self) -> bool:
        """Whether the pose is a 3-D one (position and quaternion)."""
        return self.pose.shape[1] == 8

    def object_outline(self) -> NDArray[np.float64] | None:
        """(K, 2) outline in the object frame, m: ``outline``, else the convex hull of the
        mesh's x, y (counter-clockwise), else None."""
        if self.outline is not None:
            return self.outline.copy()
        if self.mesh is None:
            return None
        from scipy.spatial import ConvexHull

        xy = self.mesh[:, :2]
        return xy[ConvexHull(xy).vertices].copy()

    def object_thickness(self) -> float | None:
        """Object height, m: ``thickness``, else the mesh's z extent, else None."""
        if self.thickness is not None:
            return self.thickness
        return None if self.mesh is None else float(np.ptp(self.mesh[:, 2]))

    def tip_height(self, min_force: float = 0.5) -> float | None:
        """Median height of the tip centre above the table while it pushes, m, or None.

        Needs a tip ``z`` column and ``table_z``. The instants used are the tip samples
        nearest in time to force samples above ``min_force`` N (all samples if there are
        none).
        """
        if self.tip.shape[1] < 4 or self.table_z is None:
            return None
        f = np.hypot(self.force[:, 1], self.force[:, 2])
        pushing = self.force[f > min_force, 0]
        z = self.tip[:, 3] - self.table_z
        if pushing.size == 0:
            return float(np.median(z))
        idx = np.clip(np.searchsorted(self.tip[:, 0], pushing), 0, len(z) - 1)
        return float(np.median(z[idx]))


@dataclass(frozen=True)
class PlanarStreams:
    """A push's checked planar streams (what :func:`poke_gym.logs.align.align_push` reads).

    Attributes
    ----------
    source : name of the recording.
    tip : (N1, 3) ``t [s], x, y [m]`` of the tip centre, world frame.
    force : (N2, 3) ``t [s], fx, fy [N]``: force of the tip on the object, world frame.
    pose : (N3, 4) ``t [s], x, y [m], yaw [rad]`` of the object frame, world frame.

    Each stream has strictly increasing stamps.
    """

    source: str
    tip: NDArray[np.float64]
    force: NDArray[np.float64]
    pose: NDArray[np.float64]


def quaternion_yaw_tilt(q: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                         NDArray[np.float64]]:
    """Heading and tilt of unit quaternions.

    Parameters
    ----------
    q : (n, 4) world-from-body unit quaternions (w, x, y, z).

    Returns
    -------
    yaw : (n,) angle of the body x axis projected on the table, from world x, rad.
    tilt : (n,) angle between the body z axis and world z, rad.
    """
    w, x, y, z = q.T
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r10 = 2.0 * (x * y + w * z)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    return np.arctan2(r10, r00), np.arccos(np.clip(r22, -1.0, 1.0))


def planar_pose(rec: RecordedPush, max_tilt: float = MAX_TILT) -> NDArray[np.float64]:
    """(N3, 4) ``t, x, y, yaw`` of a recording's pose stream.

    A planar pose is returned as it is (a copy); a 3-D one is reduced to its position's x, y
    and the heading of its x axis, after checking the quaternions.

    Raises
    ------
    ValueError
        If the quaternions are not unit (to 1%) or hold NaN, or the object frame tilts by
        more than ``max_tilt`` rad (the message names the sample, its time and its tilt).
    """
    p = rec.pose
    if not rec.is_3d:
        return p.copy()
    q = p[:, 4:8]
    norm = np.linalg.norm(q, axis=1)
    bad = ~(np.abs(norm - 1.0) <= _UNIT_TOL)  # NaN is bad too
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{rec.source}: stream 'pose': sample {i} (t={p[i, 0]:.3f} s) has a "
                         f"quaternion of norm {norm[i]:.4g}, not a unit quaternion")
    yaw, tilt = quaternion_yaw_tilt(q / norm[:, None])
    if tilt.max() > max_tilt:
        i = int(np.argmax(tilt))
        raise ValueError(f"{rec.source}: stream 'pose': the object tilts by {tilt[i]:.3f} rad at "
                         f"sample {i} (t={p[i, 0]:.3f} s), more than {max_tilt:g} rad: the "
                         f"planar fit needs the object flat on the table")
    return np.column_stack([p[:, 0], p[:, 1], p[:, 2], yaw])


def planar_streams(rec: RecordedPush, limits: QualityLimits | None = None,
                   max_tilt: float = MAX_TILT) -> PlanarStreams:
    """Reduce a recording to checked planar streams.

    Parameters
    ----------
    rec : the recording.
    limits : stream-quality thresholds (see :class:`~poke_gym.logs.quality.QualityLimits`).
    max_tilt : largest tilt of a 3-D pose, rad.

    Returns
    -------
    The planar streams, each sorted by time with equal stamps merged.

    Raises
    ------
    ValueError
        Naming the recording, each failing stream and its problem (all streams are checked
        before raising).
    """
    out: dict[str, NDArray[np.float64]] = {}
    problems: list[str] = []
    for name in STREAM_NAMES:
        try:
            data = planar_pose(rec, max_tilt) if name == "pose" else getattr(rec, name)[:, :3]
            out[name] = checked_stream(data, name, rec.source, limits)
        except ValueError as err:
            problems.append(str(err))
    if problems:
        raise ValueError("; ".join(problems))
    return PlanarStreams(source=rec.source, **out)
