"""Put a push's three streams on one time base.

Each stream is interpolated linearly (yaw after unwrapping, so no 2*pi jump is averaged) at
instants inside the span all three streams cover: nothing is extrapolated. The input is a
recording in the recorded-push format (:mod:`poke_gym.logs.recording`), already reduced to
checked planar streams, or anything that converts to one (an MIT ``RawPush``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poke_gym.logs.recording import PlanarStreams, RecordedPush, planar_streams

Push = PlanarStreams | RecordedPush | Any
"""What :func:`align_push` takes: planar streams, a recording, or an object with a
``to_recording()`` method (``poke_gym.logs.mit_push.RawPush``)."""


@dataclass(frozen=True)
class AlignedPush:
    """A push's streams on one time base.

    Attributes
    ----------
    source : file name the push came from.
    t : (n,) time since the first common instant, s, strictly increasing.
    t0 : absolute time of ``t == 0`` (the file's clock), s.
    tip : (n, 2) tip centre x, y, world frame, m.
    pose : (n, 3) object frame x [m], y [m], yaw [rad, unwrapped], world frame.
    force : (n, 2) force of the tip ON the object, x, y, world frame, N.
    """

    source: str
    t: NDArray[np.float64]
    t0: float
    tip: NDArray[np.float64]
    pose: NDArray[np.float64]
    force: NDArray[np.float64]

    @property
    def dt(self) -> float:
        """Median interval of the time base, s."""
        return float(np.median(np.diff(self.t)))


def as_planar(push: Push) -> PlanarStreams:
    """The checked planar streams of ``push`` (see :data:`Push`)."""
    if isinstance(push, PlanarStreams):
        return push
    if not isinstance(push, RecordedPush):
        push = push.to_recording()
    return planar_streams(push)


def common_span(push: Push) -> tuple[float, float]:
    """Start and end (s, the recording's clock) of the interval all three streams cover."""
    p = as_planar(push)
    streams = (p.tip, p.pose, p.force)
    return max(float(s[0, 0]) for s in streams), min(float(s[-1, 0]) for s in streams)


def align_push(
    push: Push, rate: float = 250.0, base: NDArray[np.float64] | None = None
) -> AlignedPush:
    """Interpolate a push's streams onto one time base inside their common span.

    Parameters
    ----------
    push : a recording (see :data:`Push`), e.g. ``read_push(path)``.
    rate : sampling rate of the uniform time base, Hz (ignored when ``base`` is given).
    base : optional (n,) strictly increasing absolute instants (file clock, s) to use
        instead; those outside the common span are dropped.

    Returns
    -------
    The aligned push.

    Raises
    ------
    ValueError
        If the streams do not overlap, the rate is not positive, or fewer than 2 instants
        fall in the common span.
    """
    push = as_planar(push)
    start, end = common_span(push)
    if not end > start:
        spans = ", ".join(f"{k} [{s[0, 0]:.3f}, {s[-1, 0]:.3f}] s"
                          for k, s in (("tip", push.tip), ("force", push.force),
                                       ("pose", push.pose)))
        raise ValueError(f"{push.source}: the three streams do not overlap in time ({spans}): "
                         "are they stamped by one clock?")
    if base is None:
        if not (np.isfinite(rate) and rate > 0.0):
            raise ValueError(f"align_push: rate must be positive and finite, got {rate}")
        n = int(np.floor((end - start) * rate + 1e-9)) + 1
        times = start + np.arange(n) / rate
    else:
        times = np.asarray(base, dtype=np.float64)
        if times.ndim != 1 or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ValueError("align_push: base must be a finite, strictly increasing (n,) array")
        times = times[(times >= start) & (times <= end)]
    if times.size < 2:
        raise ValueError(f"{push.source}: fewer than 2 instants in the common span")

    def at(stream: NDArray[np.float64], col: int, unwrap: bool = False) -> NDArray[np.float64]:
        y = np.unwrap(stream[:, col]) if unwrap else stream[:, col]
        return np.interp(times, stream[:, 0], y)

    tp, op, fw = push.tip, push.pose, push.force
    return AlignedPush(
        source=push.source,
        t=times - start,
        t0=start,
        tip=np.column_stack([at(tp, 1), at(tp, 2)]),
        pose=np.column_stack([at(op, 1), at(op, 2), at(op, 3, unwrap=True)]),
        force=np.column_stack([at(fw, 1), at(fw, 2)]),
    )
