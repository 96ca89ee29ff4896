"""Rotation helpers: quaternions, the SO(3) exponential and logarithm, batched.

Conventions: quaternions are (w, x, y, z), unit norm; rotation matrices map body to world
(``x_world = R @ x_body``); a rotation vector r has axis r / |r| and angle |r| in radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poke_gym.mechanics.rigid import skew  # re-exported: the same cross-product matrices

_SMALL = 1e-8


def quat_to_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices from unit quaternions.

    Parameters
    ----------
    q : (..., 4) quaternions (w, x, y, z); normalised here, must be non-zero and finite.

    Returns
    -------
    (..., 3, 3) rotation matrices, world-from-body.

    Raises
    ------
    ValueError
        If a quaternion is zero, NaN or inf, or the last axis is not of length 4.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quat_to_matrix: expected shape (..., 4), got {q.shape}")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(q)) or np.any(n < 1e-12):
        raise ValueError("quat_to_matrix: quaternions must be finite and non-zero")
    w, x, y, z = np.moveaxis(q / n, -1, 0)
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def so3_exp(r: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices from rotation vectors (Rodrigues).

    Parameters
    ----------
    r : (..., 3) rotation vectors, rad.

    Returns
    -------
    (..., 3, 3) rotation matrices.
    """
    r = np.asarray(r, dtype=np.float64)
    th = np.linalg.norm(r, axis=-1)[..., None, None]
    k = skew(r)
    small = th < _SMALL
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th**2 / 6.0, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th**2 / 24.0, (1.0 - np.cos(ths)) / ths**2)
    return np.eye(3) + a * k + b * (k @ k)


def so3_log(rot: ArrayLike) -> NDArray[np.float64]:
    """Rotation vectors from rotation matrices (principal branch, angle in [0, pi]).

    Parameters
    ----------
    rot : (..., 3, 3) rotation matrices.

    Returns
    -------
    (..., 3) rotation vectors, rad.
    """
    rot = np.asarray(rot, dtype=np.float64)
    tr = np.clip((np.trace(rot, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(tr)
    vee = 0.5 * np.stack(
        [rot[..., 2, 1] - rot[..., 1, 2], rot[..., 0, 2] - rot[..., 2, 0],
         rot[..., 1, 0] - rot[..., 0, 1]], axis=-1)
    sin_th = np.sin(th)
    small = th < 1e-6
    scale = np.where(small, 1.0 + th**2 / 6.0, th / np.where(small, 1.0, sin_th))
    out = scale[..., None] * vee
    near_pi = th > np.pi - 1e-3
    if np.any(near_pi):
        # Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
        rp = rot[near_pi]
        m = (rp + np.swapaxes(rp, -1, -2)) / 2.0 - np.eye(3) * tr[near_pi][:, None, None]
        col = np.argmax(np.linalg.norm(m, axis=-2), axis=-1)
        axis = m[np.arange(len(rp)), :, col]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        sign = np.sign(np.sum(axis * vee[near_pi], axis=-1))
        sign = np.where(sign == 0, 1.0, sign)
        out[near_pi] = (sign * th[near_pi])[:, None] * axis
    return out


def left_jacobian_inverse(r: ArrayLike) -> NDArray[np.float64]:
    """Inverse left Jacobian of SO(3).

    A small world-frame perturbation e of ``so3_exp(r)`` (``exp(e) exp(r)``) changes the
    rotation vector by ``J_l^{-1}(r) @ e`` to first order.

    Parameters
    ----------
    r : (..., 3) rotation vectors, rad (angle below pi).

    Returns
    -------
    (..., 3, 3) matrices.
    """
    r = np.asarray(r, dtype=np.float64)
    th = np.linalg.norm(r, axis=-1)[..., None, None]
    k = skew(r)
    small = th < 1e-4
    ths = np.where(small, 1.0, th)
    c = np.where(small, 1.0 / 12.0 + th**2 / 720.0,
                 (1.0 / ths**2) - (1.0 + np.cos(ths)) / (2.0 * ths * np.sin(ths)))
    return np.eye(3) - 0.5 * k + c * (k @ k)
