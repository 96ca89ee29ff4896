"""Surface sample points of MuJoCo primitive geoms (pure numpy).

Used for the convex-hull volume of the ground truth, for placing an object on the table and
for the workspace check. Curved surfaces are sampled finely (the hull of the samples is inside
the true shape; with the default resolution its volume is low by under 0.1%).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

N_AROUND: int = 96
"""Samples around a circle."""


def quat_to_mat(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix of a unit quaternion.

    Parameters
    ----------
    q : (4,) quaternion (w, x, y, z); normalised here.

    Returns
    -------
    (3, 3) rotation matrix (maps the rotated frame's coordinates to the parent's).
    """
    return quat_to_mats(np.asarray(q, dtype=np.float64).reshape(1, 4))[0]


def quat_to_mats(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrices of many quaternions at once (:func:`quat_to_mat` is the one-row case).

    Parameters
    ----------
    q : (n, 4) quaternions (w, x, y, z); each normalised here.

    Returns
    -------
    (n, 3, 3) rotation matrices.
    """
    q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
    norm = np.sqrt(np.matmul(q[:, None, :], q[:, :, None])[:, 0, 0])
    w, x, y, z = (q / norm[:, None]).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)


def to_marker_frame(points: NDArray[np.float64], pos: NDArray[np.float64],
                    quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """World points (k, 3) into the marker frames of the same instants: ``R_i^T (x_i -
    p_i)`` with ``R_i`` from the (k, 4) quaternions ``quat`` and (k, 3) positions ``pos``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return np.empty_like(points)
    return rotate_rows(quat_to_mats(quat), points - pos, transpose=True)


def rotate_rows(rot: NDArray[np.float64], v: NDArray[np.float64],
                transpose: bool = False) -> NDArray[np.float64]:
    """``rot[i] @ v[i]`` (or ``rot[i].T @ v[i]``) for every row, as one stacked matmul.

    Parameters
    ----------
    rot : (n, 3, 3) matrices.
    v : (n, 3) vectors.
    transpose : use the transposed matrices.

    Returns
    -------
    (n, 3) a new array (the same bits as the row-by-row products).
    """
    r = np.swapaxes(rot, 1, 2) if transpose else rot
    return np.matmul(r, np.asarray(v, dtype=np.float64)[:, :, None])[:, :, 0]


def _circle(radius: float, z: float, n: int) -> NDArray[np.float64]:
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(t), radius * np.sin(t), np.full(n, z)])


def _sphere_dirs(n: int) -> NDArray[np.float64]:
    # Fibonacci lattice plus the six axis directions (so extremes along the axes are exact).
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    d = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])
    return np.vstack([d, np.eye(3), -np.eye(3)])


def local_points(
    kind: str, size: NDArray[np.float64], vertices: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Surface sample points of a primitive in its own frame.

    Parameters
    ----------
    kind : "box", "cylinder", "sphere", "capsule", "ellipsoid" or "mesh".
    size : (3,) MuJoCo geom size, m.
    vertices : (n, 3) mesh vertices, m (mesh only).

    Returns
    -------
    (k, 3) points on the surface, part frame, m.

    Raises
    ------
    ValueError
        For an unknown kind or a mesh without vertices.
    """
    s = np.asarray(size, dtype=np.float64)
    if kind == "box":
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        return signs * s[:3]
    if kind == "cylinder":
        return np.vstack([_circle(s[0], -s[1], N_AROUND), _circle(s[0], s[1], N_AROUND)])
    if kind == "sphere":
        return s[0] * _sphere_dirs(4 * N_AROUND)
    if kind == "ellipsoid":
        return s[:3] * _sphere_dirs(4 * N_AROUND)
    if kind == "capsule":
        d = s[0] * _sphere_dirs(4 * N_AROUND)
        d[:, 2] += np.where(d[:, 2] >= 0, s[1], -s[1])
        return d
    if kind == "mesh":
        if vertices is None:
            raise ValueError("local_points: a mesh needs vertices")
        return np.asarray(vertices, dtype=np.float64).copy()
    raise ValueError(f"local_points: unknown primitive kind {kind!r}")


def placed_points(
    kind: str,
    size: NDArray[np.float64],
    pos: NDArray[np.float64],
    quat: NDArray[np.float64],
    vertices: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Surface sample points of a primitive placed at ``pos``, ``quat`` in a parent frame.

    Parameters
    ----------
    kind, size, vertices : as :func:`local_points`.
    pos : (3,) part centre in the parent frame, m.
    quat : (4,) part orientation in the parent frame (w, x, y, z).

    Returns
    -------
    (k, 3) points in the parent frame, m.
    """
    p = local_points(kind, size, vertices)
    return p @ quat_to_mat(quat).T + np.asarray(pos, dtype=np.float64)


def quat_mul(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hamilton product ``a * b`` of two quaternions (w, x, y, z), shape (4,)."""
    return quat_mul_rows(a, b)[0]


def quat_mul_rows(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise Hamilton products ``a[i] * b[i]`` of (n, 4) quaternions: (n, 4).

    :func:`quat_mul` is its one-row case.
    """
    w1, x1, y1, z1 = np.asarray(a, dtype=np.float64).reshape(-1, 4).T
    w2, x2, y2, z2 = np.asarray(b, dtype=np.float64).reshape(-1, 4).T
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=1,
    )


def quat_conj(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Conjugate (inverse of a unit quaternion), shape (4,)."""
    return np.array([q[0], -q[1], -q[2], -q[3]], dtype=np.float64)


def yaw_quat(yaw: float) -> NDArray[np.float64]:
    """Quaternion of a rotation by ``yaw`` rad about +z, shape (4,)."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def mat_to_quat(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z) with w >= 0 of a (3, 3) rotation matrix."""
    r = np.asarray(r, dtype=np.float64)
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                      (r[1, 0] - r[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = np.empty(4)
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q
