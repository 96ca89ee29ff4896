"""A ray-cast depth / silhouette camera (``mujoco.mj_multiRay``; no OpenGL).

A pinhole camera at ``origin`` looking at ``target`` casts one ray per pixel. The depth image
holds the distance along each ray to the first surface (the object or the table), ``inf``
where nothing is hit; the silhouette is the set of pixels whose ray hits the object. Rays that
reach the table prove the segment from the camera to the table free of the object (outer
geometry bound).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class DepthImage:
    """One ray-cast image.

    Attributes
    ----------
    origin : (3,) camera position, world, m.
    directions : (h, w, 3) unit ray directions, world.
    depth : (h, w) distance along each ray to the first hit, m (``inf`` for no hit).
    geom : (h, w) id of the geom hit, -1 for none.
    mask : (h, w) True where the ray hits the object (the silhouette).
    points : (n, 3) world points where rays hit the object, m (n = mask.sum()).
    """

    origin: NDArray[np.float64]
    directions: NDArray[np.float64]
    depth: NDArray[np.float64]
    geom: NDArray[np.int32]
    mask: NDArray[np.bool_]
    points: NDArray[np.float64]

    @property
    def truncated(self) -> bool:
        """Whether the silhouette touches the image's border: the object may then reach
        beyond the frame, and the silhouette's cone (or its highest seen point) is no bound
        of it. A pixel-level test: it assumes the object is one connected piece whose parts
        crossing the border are at least a pixel wide where they cross (the built-in objects'
        parts are 3 cm or more; a pixel is under 9 mm on the table at 80 degrees)."""
        m = self.mask
        return bool(m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any())

    @property
    def centroid(self) -> NDArray[np.float64]:
        """(2,) world x, y mean of the object hit points, m (NaN-free: raises if empty)."""
        if len(self.points) == 0:
            raise ValueError("DepthImage.centroid: the object is not in view")
        return self.points[:, :2].mean(axis=0)

    @property
    def top(self) -> float:
        """Highest object point seen, world z, m."""
        if len(self.points) == 0:
            raise ValueError("DepthImage.top: the object is not in view")
        return float(self.points[:, 2].max())


def ray_directions(origin: NDArray[np.float64], target: NDArray[np.float64],
                   up: NDArray[np.float64], fov_deg: float, width: int, height: int
                   ) -> NDArray[np.float64]:
    """Unit ray directions of a pinhole camera.

    Parameters
    ----------
    origin : (3,) camera position, world, m.
    target : (3,) point the optical axis passes through, world, m.
    up : (3,) approximate image-up direction, world.
    fov_deg : vertical field of view, degrees.
    width, height : image size, pixels.

    Returns
    -------
    (height, width, 3) unit directions, world; row 0 is the top of the image.

    Raises
    ------
    ValueError
        For a degenerate view (target at origin, up parallel to the axis) or bad sizes.
    """
    if width < 1 or height < 1 or not 0 < fov_deg < 180:
        raise ValueError("ray_directions: need width, height >= 1 and 0 < fov_deg < 180")
    fwd = np.asarray(target, float) - np.asarray(origin, float)
    if np.linalg.norm(fwd) < 1e-9:
        raise ValueError("ray_directions: target coincides with origin")
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(up, float))
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("ray_directions: up is parallel to the optical axis")
    right /= np.linalg.norm(right)
    upv = np.cross(right, fwd)
    f = 0.5 * height / np.tan(np.deg2rad(fov_deg) / 2)
    u = (np.arange(width) + 0.5 - width / 2) / f
    v = (height / 2 - np.arange(height) - 0.5) / f
    d = fwd + u[None, :, None] * right + v[:, None, None] * upv
    return d / np.linalg.norm(d, axis=2, keepdims=True)


def cast(model: mujoco.MjModel, data: mujoco.MjData, origin: NDArray[np.float64],
         directions: NDArray[np.float64], object_body: int, exclude_body: int = -1,
         cutoff: float = 10.0) -> DepthImage:
    """Cast the rays of a camera into the current scene.

    Parameters
    ----------
    model, data : the simulation (positions up to date, e.g. after ``mj_forward``).
    origin : (3,) camera position, world, m.
    directions : (h, w, 3) unit ray directions, world.
    object_body : body id whose hits form the silhouette.
    exclude_body : body whose geoms the rays pass through (the tip carrying the camera).
    cutoff : largest distance, m.

    Returns
    -------
    DepthImage
    """
    h, w, _ = directions.shape
    n = h * w
    geomid = np.full(n, -1, dtype=np.int32)
    dist = np.full(n, -1.0)
    mujoco.mj_multiRay(model, data, np.asarray(origin, float),
                       np.ascontiguousarray(directions.reshape(-1), dtype=np.float64), None, 1,
                       exclude_body, geomid, dist, None, n, cutoff)
    hit = (geomid >= 0) & (dist >= 0)
    depth = np.where(hit, dist, np.inf)
    on_obj = hit & (model.geom_bodyid[np.maximum(geomid, 0)] == object_body)
    d = directions.reshape(-1, 3)
    pts = np.asarray(origin, float) + d[on_obj] * dist[on_obj, None]
    return DepthImage(np.asarray(origin, float).copy(), directions.copy(), depth.reshape(h, w),
                      np.where(hit, geomid, -1).reshape(h, w), on_obj.reshape(h, w), pts)
