"""Twist and acceleration of the marker frame from noisy poses, with covariance.

Each instant's derivatives come from a local polynomial least-squares fit (Savitzky-Golay
style, but on the actual, possibly non-uniform, time stamps) over a window of samples
around it. Positions are fitted directly; rotations through the rotation vector of
``R_j @ R_ref.T`` (SO(3) log map) around a reference that is re-centred on the fit. The fit is
linear in the data, so the covariance of the estimates follows exactly from the pose noise:
``cov = H Sigma H^T`` (to first order in the rotation noise, through the log map's Jacobian).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poke_gym.estimation.rotations import left_jacobian_inverse, quat_to_matrix, so3_exp, so3_log

_MAX_WINDOW_ANGLE = 2.0
"""Largest rotation (rad) allowed between a window's samples and its reference."""


class TooFastError(ValueError):
    """The object turns too far within a fit window for the rotation fit (a tumble)."""


@dataclass(frozen=True)
class Kinematics:
    """Per-instant kinematics of the marker frame, world frame, SI units.

    Attributes
    ----------
    times : (T,) time stamps, s, strictly increasing.
    position : (T, 3) fitted marker position, m.
    rotation : (T, 3, 3) fitted rotation, world-from-body.
    velocity : (T, 3) linear velocity of the marker origin, m/s.
    omega : (T, 3) angular velocity, rad/s.
    acceleration : (T, 3) linear acceleration of the marker origin, m/s^2.
    alpha : (T, 3) angular acceleration, rad/s^2.
    cov : (T, 12, 12) covariance of (velocity, omega, acceleration, alpha), in that order,
        SI units squared.
    window : (T, 2) int, [start, stop) sample indices of each instant's fit window.
    interior : (T,) bool, True where the window is centred on the instant (edge instants
        use a shifted window: larger variance and bias).
    degree : the local fit's polynomial degree.
    """

    times: NDArray[np.float64]
    position: NDArray[np.float64]
    rotation: NDArray[np.float64]
    velocity: NDArray[np.float64]
    omega: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    alpha: NDArray[np.float64]
    cov: NDArray[np.float64]
    window: NDArray[np.int64]
    interior: NDArray[np.bool_]
    degree: int = 2

    @property
    def twist_cov(self) -> NDArray[np.float64]:
        """(T, 6, 6) covariance of (velocity, omega)."""
        return self.cov[:, :6, :6]

    @property
    def accel_cov(self) -> NDArray[np.float64]:
        """(T, 6, 6) covariance of (acceleration, alpha), as ``Observation.kinematics_cov``."""
        return self.cov[:, 6:, 6:]


def _std3(name: str, std: ArrayLike) -> NDArray[np.float64]:
    s = np.broadcast_to(np.asarray(std, dtype=np.float64), (3,)).copy()
    if not np.all(np.isfinite(s)) or np.any(s < 0):
        raise ValueError(f"estimate_kinematics: {name} must be finite and >= 0, got {s}")
    return s


def _rotations(rotations: ArrayLike, n: int) -> NDArray[np.float64]:
    r = np.asarray(rotations, dtype=np.float64)
    if r.shape == (n, 4):
        return quat_to_matrix(r)
    if r.shape != (n, 3, 3):
        raise ValueError(
            f"estimate_kinematics: rotations must be (T, 4) quaternions or (T, 3, 3) matrices "
            f"with T = {n}, got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("estimate_kinematics: rotations contain NaN or inf")
    err = np.abs(r @ np.swapaxes(r, -1, -2) - np.eye(3)).max()
    if err > 1e-5 or np.any(np.linalg.det(r) < 0):
        raise ValueError("estimate_kinematics: rotations are not proper rotation matrices")
    return r


def _checked(times: ArrayLike, half_window: int, degree: int
             ) -> tuple[NDArray[np.float64], int]:
    """The times as an array and the window's length, after the checks of
    :func:`fit_filters`."""
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ValueError("estimate_kinematics: times must be a finite 1-D array")
    if np.any(np.diff(t) <= 0):
        raise ValueError("estimate_kinematics: times must be strictly increasing")
    if degree not in (2, 3):
        raise ValueError(f"estimate_kinematics: degree must be 2 or 3, got {degree}")
    w = 2 * int(half_window) + 1
    if w < degree + 2:
        raise ValueError(
            f"estimate_kinematics: half_window {half_window} too small for degree {degree} "
            f"(need at least {degree + 2} samples per window)")
    if t.shape[0] < w:
        raise ValueError(f"estimate_kinematics: {t.shape[0]} samples, fewer than the "
                         f"window's {w}")
    return t, w


def fit_filters(
    times: ArrayLike, half_window: int, degree: int
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Linear filters of the local polynomial fit at every instant.

    Parameters
    ----------
    times : (T,) strictly increasing time stamps, s.
    half_window : samples on each side of an instant; the window has ``2 h + 1`` samples
        (shifted inward at the ends of the record).
    degree : polynomial degree, 2 or 3.

    Returns
    -------
    idx : (T, W) int, the window's sample indices per instant.
    filters : (T, 3, W) rows giving, from the window's samples, the fitted value (unit of the
        data), first derivative (per s) and second derivative (per s^2) at the instant.

    Raises
    ------
    ValueError
        If the times are not finite and strictly increasing, the degree is not 2 or 3, or the
        record is shorter than a window.
    """
    t, w = _checked(times, half_window, degree)
    n = t.shape[0]
    start = np.clip(np.arange(n) - half_window, 0, n - w)
    idx = start[:, None] + np.arange(w)[None, :]
    dt = t[idx] - t[:, None]
    scale = np.abs(dt).max(axis=1)
    x = dt / scale[:, None]
    # Instants whose normalised offsets are the same bits (regular sampling) share their fit:
    # the pseudo-inverse is computed once per distinct row (each matrix of a stacked pinv is
    # solved on its own, so the rows are those of the full stack) and broadcast back.
    rows = np.ascontiguousarray(x).view(np.dtype((np.void, x.dtype.itemsize * w))).ravel()
    _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
    xu = x[first]
    design = xu[:, :, None] ** np.arange(degree + 1)[None, None, :]
    pinv = np.linalg.pinv(design)[inverse.ravel()]  # (T, degree + 1, W)
    filters = np.stack(
        [pinv[:, 0, :], pinv[:, 1, :] / scale[:, None],
         2.0 * pinv[:, 2, :] / scale[:, None] ** 2], axis=1)
    return idx, filters


def window_filter(times: ArrayLike, at: int, degree: int) -> NDArray[np.float64]:
    """Row ``at`` of ``fit_filters(times, (len(times) - 1) // 2, degree)[1]`` for a record
    of one window (``2 h + 1`` samples, each instant's fit on all of them): (3, W), the
    same bits (the same operations on that row; the pseudo-inverse of one matrix).

    Parameters
    ----------
    times : (W,) strictly increasing time stamps of the window, s (W odd, >= degree + 2).
    at : the instant, 0 <= at < W.
    degree : polynomial degree, 2 or 3.
    """
    n = np.shape(times)[0]
    if n % 2 != 1 or not 0 <= at < n:
        raise ValueError(f"window_filter: need an odd window and 0 <= at < {n}, got {n}, {at}")
    t, _ = _checked(times, (n - 1) // 2, degree)
    dt = t - t[at]
    scale = np.abs(dt).max()
    x = dt / scale
    pinv = np.linalg.pinv((x[:, None] ** np.arange(degree + 1)[None, :])[None])[0]
    return np.stack([pinv[0], pinv[1] / scale, 2.0 * pinv[2] / scale ** 2])


def _rotation_fit(
    rot: NDArray[np.float64], idx: NDArray[np.int64], filters: NDArray[np.float64],
    iterations: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotation vectors (T, W, 3) about the re-centred references (T, 3, 3)."""
    ref = rot.copy()
    windows = rot[idx]  # (T, W, 3, 3), the same in every pass
    for _ in range(iterations + 1):
        r = so3_log(windows @ np.swapaxes(ref, -1, -2)[:, None])
        if np.linalg.norm(r, axis=-1).max() > _MAX_WINDOW_ANGLE:
            raise TooFastError(
                "estimate_kinematics: the object turns by more than "
                f"{_MAX_WINDOW_ANGLE} rad within a window: use a smaller half_window")
        c0 = np.einsum("tw,twk->tk", filters[:, 0], r)
        ref = so3_exp(c0) @ ref
    return so3_log(windows @ np.swapaxes(ref, -1, -2)[:, None]), ref


def estimate_kinematics(
    times: ArrayLike,
    positions: ArrayLike,
    rotations: ArrayLike,
    position_std: ArrayLike,
    rotation_std: ArrayLike,
    half_window: int = 5,
    degree: int = 2,
    rotation_noise_frame: Literal["world", "body"] = "world",
    iterations: int = 2,
) -> Kinematics:
    """Velocity, angular velocity and their derivatives from noisy marker poses.

    Parameters
    ----------
    times : (T,) strictly increasing time stamps, s (non-uniform spacing allowed).
    positions : (T, 3) measured marker positions, world frame, m.
    rotations : (T, 4) quaternions (w, x, y, z) or (T, 3, 3) matrices, world-from-body.
    position_std : scalar or (3,) noise standard deviation per world axis, m.
    rotation_std : scalar or (3,) noise standard deviation per axis of the rotation-vector
        perturbation e of the measurement, rad: ``R_meas = exp(e) R`` for
        ``rotation_noise_frame="world"``, ``R_meas = R exp(e)`` for ``"body"``.
    half_window : samples on each side of an instant in the fit window.
    degree : degree of the local polynomial, 2 (quadratic) or 3 (cubic).
    rotation_noise_frame : frame of ``rotation_std``'s axes, "world" or "body".
    iterations : re-centring passes of the rotation reference (0 keeps the measured one).

    Returns
    -------
    Kinematics
        Per-instant estimates and the (T, 12, 12) covariance of (v, omega, a, alpha); noise of
        positions and rotations is taken independent and white.

    Raises
    ------
    ValueError
        On wrong shapes, NaN/inf, non-increasing times, a too-short record, or windows in
        which the object turns by more than 2 rad.
    """
    t = np.asarray(times, dtype=np.float64)
    idx, filt = fit_filters(t, half_window, degree)
    n, w = idx.shape
    pos = np.asarray(positions, dtype=np.float64)
    if pos.shape != (n, 3) or not np.all(np.isfinite(pos)):
        raise ValueError(f"estimate_kinematics: positions must be finite (T, 3) = ({n}, 3), "
                         f"got {pos.shape}")
    rot = _rotations(rotations, n)
    sp, sr = _std3("position_std", position_std), _std3("rotation_std", rotation_std)
    if rotation_noise_frame not in ("world", "body"):
        raise ValueError(f"estimate_kinematics: rotation_noise_frame {rotation_noise_frame!r} "
                         "is not 'world' or 'body'")

    pw = pos[idx]  # (T, W, 3)
    fitted = np.einsum("tdw,twk->tdk", filt, pw)  # (T, 3, 3): value, first, second
    r, ref = _rotation_fit(rot, idx, filt, iterations)
    rfit = np.einsum("tdw,twk->tdk", filt, r)

    # Covariance: positions, independent per axis.
    g = np.einsum("tdw,tew->tde", filt[:, 1:], filt[:, 1:])  # (T, 2, 2) Gram of h1, h2
    cov = np.zeros((n, 12, 12))
    sig_p = np.diag(sp**2)
    for a_, ia in enumerate((0, 6)):
        for b_, ib in enumerate((0, 6)):
            cov[:, ia:ia + 3, ib:ib + 3] = g[:, a_, b_, None, None] * sig_p
    # Rotations: world-frame perturbation covariance per sample, through the log map.
    sig_e = np.diag(sr**2)
    if rotation_noise_frame == "body":  # per sample, then per window (the same products)
        sig_e = (rot @ sig_e @ np.swapaxes(rot, -1, -2))[idx]  # (T, W, 3, 3)
    jinv = left_jacobian_inverse(r)  # (T, W, 3, 3)
    sig_r = jinv @ sig_e @ np.swapaxes(jinv, -1, -2)
    for a_, ia in enumerate((3, 9)):
        for b_, ib in enumerate((3, 9)):
            wts = filt[:, 1 + a_] * filt[:, 1 + b_]  # (T, W)
            cov[:, ia:ia + 3, ib:ib + 3] = np.einsum("tw,twij->tij", wts, sig_r)
    cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))

    half = (w - 1) // 2
    ar = np.arange(n)
    return Kinematics(
        times=t.copy(),
        position=fitted[:, 0],
        rotation=so3_exp(rfit[:, 0]) @ ref,
        velocity=fitted[:, 1],
        omega=rfit[:, 1],
        acceleration=fitted[:, 2],
        alpha=rfit[:, 2],
        cov=cov,
        window=np.stack([idx[:, 0], idx[:, -1] + 1], axis=1).astype(np.int64),
        interior=(ar - half >= 0) & (ar + half <= n - 1),
        degree=int(degree),
    )
