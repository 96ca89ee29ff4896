"""Data-quality checks for one recorded sensor stream.

A stream is an ``(N, c)`` array whose first column is a time stamp (s) and whose other columns
are samples (c = 4 in the MIT files: three sample columns). Streams that cannot be trusted
are refused with a ``ValueError`` naming the file, the stream and the problem; small
time-stamp jitter (motion-capture stamps that step back by less than a fraction of the
sampling interval) is repaired by sorting, since the samples themselves are continuous in the
sorted order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class QualityLimits:
    """Thresholds of the stream checks.

    Attributes
    ----------
    min_samples : fewest samples a stream may have.
    min_distinct : fewest distinct values each sample column must take (a stuck or broken
        sensor repeats a handful of values).
    max_gap_ratio : largest allowed interval between consecutive stamps, in multiples of the
        stream's median interval.
    max_jitter_ratio : largest backward step of a stamp that is treated as jitter and repaired
        by sorting, in multiples of the median interval; a larger one is refused.
    """

    min_samples: int = 20
    min_distinct: int = 10
    max_gap_ratio: float = 5.0
    max_jitter_ratio: float = 0.5

    def __post_init__(self) -> None:
        if self.min_samples < 4:
            raise ValueError("QualityLimits.min_samples: must be at least 4")
        if self.min_distinct < 2:
            raise ValueError("QualityLimits.min_distinct: must be at least 2")
        if not self.max_gap_ratio > 1.0:
            raise ValueError("QualityLimits.max_gap_ratio: must exceed 1")
        if not 0.0 <= self.max_jitter_ratio < 1.0:
            raise ValueError("QualityLimits.max_jitter_ratio: must be in [0, 1)")


def checked_stream(
    data: object, stream: str, source: str, limits: QualityLimits | None = None,
    columns: int | None = None,
) -> NDArray[np.float64]:
    """Validate one stream and return a clean copy with strictly increasing stamps.

    Parameters
    ----------
    data : (N, c) array, columns (t [s], c - 1 sample columns in their own units).
    stream : name of the stream (for messages), e.g. ``"ft_wrench"``.
    source : name of the file it came from (for messages).
    limits : thresholds; defaults to ``QualityLimits()``.
    columns : the number of columns c the stream must have (None: its own width, at least 2).

    Returns
    -------
    (M, c) float64 array, M <= N: sorted by time, with samples of exactly equal stamps
    averaged into one.

    Raises
    ------
    ValueError
        If the array has the wrong shape, too few samples, non-finite values, a sample column
        with too few distinct values, a backward time step beyond the jitter tolerance, or a
        gap beyond ``limits.max_gap_ratio`` median intervals.
    """
    lim = limits or QualityLimits()
    where = f"{source}: stream {stream!r}"
    a = np.array(data, dtype=np.float64)
    if columns is not None and (a.ndim != 2 or a.shape[1] != columns):
        raise ValueError(f"{where}: expected an (N, {columns}) array, got shape {a.shape}")
    if a.ndim != 2 or a.shape[1] < 2:
        raise ValueError(f"{where}: expected an (N, c >= 2) array, got shape {a.shape}")
    if a.shape[0] < lim.min_samples:
        raise ValueError(f"{where}: only {a.shape[0]} samples (need {lim.min_samples})")
    bad = ~np.isfinite(a)
    if bad.any():
        rows = np.unique(np.nonzero(bad)[0])
        raise ValueError(
            f"{where}: {rows.size} samples hold NaN or inf (first at row {int(rows[0])})"
        )
    for j in range(1, a.shape[1]):
        n_distinct = np.unique(a[:, j]).size
        if n_distinct < lim.min_distinct:
            raise ValueError(
                f"{where}: column {j} takes only {n_distinct} distinct values "
                f"(need {lim.min_distinct}): the sensor stream looks broken"
            )
    dt = np.diff(a[:, 0])
    med = float(np.median(dt))
    if not med > 0.0:
        raise ValueError(f"{where}: time stamps are not increasing (median step {med:g} s)")
    back = -float(dt.min())
    if back > lim.max_jitter_ratio * med:
        i = int(np.argmin(dt))
        raise ValueError(
            f"{where}: non-monotone time: stamp {i + 1} steps back by {back:.3g} s "
            f"(tolerance {lim.max_jitter_ratio * med:.3g} s)"
        )
    a = a[np.argsort(a[:, 0], kind="stable")]
    a = _merge_equal_stamps(a)
    if a.shape[0] < lim.min_samples:
        raise ValueError(f"{where}: only {a.shape[0]} distinct stamps (need {lim.min_samples})")
    dt = np.diff(a[:, 0])
    gap = float(dt.max())
    if gap > lim.max_gap_ratio * med:
        i = int(np.argmax(dt))
        raise ValueError(
            f"{where}: gap of {gap:.3g} s after stamp {i} ({gap / med:.1f} median intervals, "
            f"limit {lim.max_gap_ratio:g})"
        )
    return a


def _merge_equal_stamps(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Average rows of a time-sorted (N, 4) array that share exactly the same stamp."""
    t, first = np.unique(a[:, 0], return_index=True)
    if t.size == a.shape[0]:
        return a
    counts = np.diff(np.append(first, a.shape[0]))
    sums = np.add.reduceat(a[:, 1:], first, axis=0)
    return np.column_stack([t, sums / counts[:, None]])
