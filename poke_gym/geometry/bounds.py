"""Inner and outer bounds of an unknown convex object's geometry.

The **inner** bound is the convex hull of every point known to belong to the object (tip
contacts, the tracked point): inside the true object. The **outer** bound is an intersection
of half-spaces that each provably contain the object (a workspace box, the table, silhouettes,
free space swept by the tip): it contains the true object. Both are summarised by their
support offsets over a fixed set of ~200 directions (``support_directions``).

Everything is stored in one fixed frame, the *bounds frame* (typically the marker/body frame,
so that measurements taken while the object moves can be merged). Methods that take world
measurements accept ``pose=(R, p)``, the bounds frame's pose in the world at the time
(``x_world = R @ x + p``); without a pose the bounds frame is the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull

from poke_gym.geometry.directions import support_directions
from poke_gym.geometry.free_space import (
    could_lower,
    free_space_offsets,
    surviving_cells,
    touching_balls,
)
from poke_gym.geometry.polytope import (
    HalfspaceFailure,
    convex_polygon,
    dilate_polygon,
    halfspace_vertices,
    hull_facets,
    hull_volume,
    slab_points,
)
from poke_gym.geometry.silhouette import top_silhouette_halfspaces, view_silhouette_halfspaces

Pose = tuple[ArrayLike, ArrayLike]

_SLACK = 1e-9
"""Outward slack, m, of the footprint's band test."""

_ACTIVE_TOL = 1e-6
"""A constraint farther than this (m) from every vertex of the outer bound is redundant."""

_DUP_TOL = 1e-9
"""Normals and offsets closer than this are merged as one constraint (the looser offset)."""

_PARALLEL_COS = 1.0 - 5e-7
"""Fallback only: normals at less than about 1 mrad are thinned to one."""

_MAX_ANCHORS = 48
"""Largest number of inner points used as shadow anchors for free-space cuts."""


def _pose(pose: Pose | None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if pose is None:
        return np.eye(3), np.zeros(3)
    rot = np.asarray(pose[0], dtype=np.float64)
    pos = np.asarray(pose[1], dtype=np.float64)
    if rot.shape != (3, 3) or pos.shape != (3,) or not (
            np.all(np.isfinite(rot)) and np.all(np.isfinite(pos))):
        raise ValueError("pose must be a finite (R (3, 3), p (3,)) pair")
    if np.abs(rot @ rot.T - np.eye(3)).max() > 1e-6 or np.linalg.det(rot) < 0:
        raise ValueError("pose: R is not a proper rotation matrix")
    return rot, pos


def _points(name: str, x: ArrayLike) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite (n, 3) points, got shape {np.shape(x)}")
    return a


@dataclass(frozen=True)
class GeometrySummary:
    """The numbers of a :class:`GeometryBounds` at one time (bounds frame, SI units).

    Attributes
    ----------
    inner_volume : volume of the inner hull, m^3 (0 while it is flat).
    outer_volume : volume of the outer bound, m^3.
    inner_offsets : (n_dirs,) support of the inner hull along ``directions``, m (-inf with no
        points).
    outer_offsets : (n_dirs,) support of the outer bound along ``directions``, m.
    com_box : (lo (3,), hi (3,)) axis-aligned box of the outer bound, m.
    inconsistencies : measurements that contradicted the bounds so far.
    """

    inner_volume: float
    outer_volume: float
    inner_offsets: NDArray[np.float64]
    outer_offsets: NDArray[np.float64]
    com_box: tuple[NDArray[np.float64], NDArray[np.float64]]
    inconsistencies: int


class GeometryBounds:
    """Inner and outer bounds of a convex object as support-offset polytopes.

    Parameters
    ----------
    workspace : (lo (3,), hi (3,)) box in the bounds frame, m, assumed to contain the object
        (a prior: the region the robot can reach); keeps the outer bound bounded.
    n_pairs : number of +/- direction pairs for the offsets (2 n_pairs directions).
    cell_size : smallest octree cell of the free-space cut, m (its resolution: free space
        never tightens the bound closer than about this to the object).

    Attributes
    ----------
    directions : (2 n_pairs, 3) unit directions, bounds frame.
    inconsistencies : number of measurements that contradicted the bounds (a surface point
        outside the outer bound, a free ball overlapping the inner hull); they are kept as
        given (points) or ignored (balls), and the count reports the conflict.
    """

    def __init__(
        self,
        workspace: tuple[ArrayLike, ArrayLike] = ((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)),
        n_pairs: int = 100,
        cell_size: float = 2e-3,
    ) -> None:
        lo = np.asarray(workspace[0], dtype=np.float64)
        hi = np.asarray(workspace[1], dtype=np.float64)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo) & np.isfinite(hi)):
            raise ValueError("GeometryBounds: workspace must be two finite (3,) corners")
        if np.any(hi - lo <= 0):
            raise ValueError("GeometryBounds: workspace corners must satisfy lo < hi")
        if not np.isfinite(cell_size) or cell_size <= 0:
            raise ValueError(f"GeometryBounds: cell_size must be finite and > 0, got {cell_size}")
        self.cell_size = float(cell_size)
        self.directions = support_directions(n_pairs)
        eye = np.eye(3)
        self._normals = np.concatenate([eye, -eye])
        self._offsets = np.concatenate([hi, -lo])
        self._box = (self._normals.copy(), self._offsets.copy())
        self._points = np.zeros((0, 3))
        self._balls: list[tuple[NDArray[np.float64], float]] = []
        self.inconsistencies = 0
        self._cache: tuple[NDArray[np.float64], NDArray[np.int64]] | None = None

    # ------------------------------------------------------------------ outer polytope

    def _outer(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Vertices (v, 3) and edges (e, 2) of the outer polytope (cached).

        The constraints kept are always a subset of those given (never planes re-derived from
        computed vertices, whose rounding would multiply near-duplicate facets): exact
        duplicates are merged to the looser offset and constraints that no vertex touches are
        dropped as redundant. Dropping a constraint can only enlarge the set, so the outer
        bound stays a superset whatever the rounding.
        """
        if self._cache is None:
            normals, offsets = _merge_duplicates(self._normals, self._offsets)
            try:
                verts = halfspace_vertices(normals, offsets)
            except HalfspaceFailure:
                # Qhull trouble with nearly parallel planes: drop the later of each close
                # pair (a subset of the constraints: a looser, still sound bound), keep the
                # workspace box (so the set stays bounded) and retry
                normals, offsets = _drop_near_parallel(
                    np.concatenate([self._box[0], normals]),
                    np.concatenate([self._box[1], offsets]))
                verts = halfspace_vertices(normals, offsets)
            slack = offsets[:, None] - normals @ verts.T
            active = slack.min(axis=1) <= _ACTIVE_TOL
            self._normals, self._offsets = normals[active], offsets[active]
            edges = hull_facets(verts)[2]
            self._cache = (verts, edges)
        return self._cache

    def add_halfspaces(self, normals: ArrayLike, offsets: ArrayLike,
                       pose: Pose | None = None) -> None:
        """Intersect the outer bound with half-spaces ``normals @ x <= offsets``.

        Parameters
        ----------
        normals : (m, 3) normals (normalised here), world frame if ``pose`` is given.
        offsets : (m,) offsets, m.
        pose : bounds frame in the world at the time, or None (bounds frame = world).

        Raises
        ------
        ValueError
            On non-finite input or if the outer bound would become empty.
        """
        n = _points("add_halfspaces: normals", normals)
        b = np.asarray(offsets, dtype=np.float64).reshape(-1)
        if b.shape != (n.shape[0],) or not np.all(np.isfinite(b)):
            raise ValueError("add_halfspaces: offsets must be finite, one per normal")
        scale = np.linalg.norm(n, axis=1)
        if np.any(scale < 1e-12):
            raise ValueError("add_halfspaces: zero normal")
        n, b = n / scale[:, None], b / scale
        rot, pos = _pose(pose)
        # n . (R x + p) <= b  <=>  (R^T n) . x <= b - n . p
        new_n, new_b = n @ rot, b - n @ pos
        old = (self._normals, self._offsets, self._cache)
        self._normals = np.concatenate([self._normals, new_n])
        self._offsets = np.concatenate([self._offsets, new_b])
        self._cache = None
        try:
            self._outer()
        except ValueError:
            self._normals, self._offsets, self._cache = old
            raise
        if self._points.shape[0] and not np.all(self.contains_outer(self._points, tol=1e-6)):
            self.inconsistencies += 1

    def add_table(self, pose: Pose | None = None) -> None:
        """The table half-space z_world >= 0."""
        self.add_halfspaces([[0.0, 0.0, -1.0]], [0.0], pose)

    def add_silhouette(
        self,
        outline: ArrayLike | None = None,
        viewpoint: ArrayLike | None = None,
        rays: ArrayLike | None = None,
        pad: float = 0.0,
        pose: Pose | None = None,
    ) -> None:
        """Intersect the outer bound with a silhouette's half-spaces.

        Either a top-down orthographic silhouette (``outline`` (k, 2) world x, y, m; ``pad``
        an outward distance, m) or a perspective one (``viewpoint`` (3,) world camera centre,
        m, and ``rays`` (k, 3) world directions through the silhouette; ``pad`` an angle,
        rad). See ``poke_gym.geometry.silhouette``.

        Raises
        ------
        ValueError
            If neither or both kinds are given, or the silhouette is invalid or inconsistent
            with the bounds.
        """
        if (outline is None) == (viewpoint is None or rays is None):
            raise ValueError("add_silhouette: give either outline, or viewpoint and rays")
        if outline is not None:
            n, b = top_silhouette_halfspaces(outline, pad)
        else:
            n, b = view_silhouette_halfspaces(viewpoint, rays, pad)
        self.add_halfspaces(n, b, pose)

    def add_surface_points(self, points: ArrayLike, pose: Pose | None = None) -> None:
        """Add points known to belong to the object (tip contacts, the tracked point).

        Parameters
        ----------
        points : (n, 3) or (3,) points, world frame if ``pose`` is given, m.
        pose : bounds frame in the world at the time, or None.
        """
        pts = _points("add_surface_points", points)
        rot, pos = _pose(pose)
        pts = (pts - pos) @ rot  # R^T (x - p)
        if not np.all(self.contains_outer(pts, tol=1e-6)):
            self.inconsistencies += 1
        allpts = np.concatenate([self._points, pts])
        self._points = _hull_points(allpts)
        if self._balls:
            self._apply_balls(self._balls)

    def add_free_space(self, points: ArrayLike, radius: float,
                       pose: Pose | None = None) -> None:
        """Tip positions at which the tip ball (``radius``) did not touch the object.

        Each ball cuts the outer bound where the object, being convex and containing the
        known points, provably cannot reach (``poke_gym.geometry.free_space``). Balls are kept
        and re-applied when new surface points arrive; without known points they cut nothing.

        Parameters
        ----------
        points : (n, 3) or (3,) tip centres, world frame if ``pose`` is given, m.
        radius : tip radius, m (> 0); the object does not meet the open ball.
        pose : bounds frame in the world at the time, or None.
        """
        pts = _points("add_free_space", points)
        if not np.isfinite(radius) or radius <= 0:
            raise ValueError(f"add_free_space: radius must be finite and > 0, got {radius}")
        rot, pos = _pose(pose)
        balls = [(c, float(radius)) for c in (pts - pos) @ rot]
        self._balls.extend(balls)
        self._apply_balls(balls)

    def _apply_balls(self, balls: list[tuple[NDArray[np.float64], float]]) -> None:
        if self._points.shape[0] == 0 or not balls:
            return
        centres = np.array([c for c, _ in balls])
        radii = np.array([r for _, r in balls])
        dist = np.linalg.norm(centres[:, None, :] - self._points[None], axis=2).min(axis=1)
        clash = dist < radii - 1e-9  # a known point inside a free ball: contradictory data
        if np.any(clash):
            self.inconsistencies += int(clash.sum())
            centres, radii = centres[~clash], radii[~clash]
            if centres.shape[0] == 0:
                return
        verts, _ = self._outer()
        near = touching_balls(self._normals, self._offsets, centres, radii)
        if not np.any(near):
            return  # every ball misses the outer bound: nothing to cut
        centres, radii = centres[near], radii[near]
        anchors = _anchors(self._points)
        if not could_lower(self._normals, self._offsets, verts, self.directions, centres,
                           radii, anchors, self.cell_size):
            return  # the octree would lower no offset: skip it (skipping is always sound)
        inner = None
        if self.inner_volume() > 0:
            n_i, b_i, _ = hull_facets(self._points)
            inner = (n_i, b_i - 1e-12)  # ray anchors strictly inside the inner hull
        cells = surviving_cells(self._normals, self._offsets, verts, anchors,
                                centres, radii, self.cell_size, inner=inner)
        outer = self.outer_offsets()
        cut = free_space_offsets(cells, self.directions, outer, self.inner_offsets())
        tighter = cut < outer - 1e-9
        if np.any(tighter):
            self.add_halfspaces(self.directions[tighter], cut[tighter])

    # ------------------------------------------------------------------ queries

    def inner_offsets(self) -> NDArray[np.float64]:
        """(n_dirs,) support of the inner hull per direction, m (-inf with no points)."""
        if self._points.shape[0] == 0:
            return np.full(self.directions.shape[0], -np.inf)
        return (self._points @ self.directions.T).max(axis=0)

    def outer_offsets(self) -> NDArray[np.float64]:
        """(n_dirs,) support of the outer bound per direction, m."""
        verts, _ = self._outer()
        return (verts @ self.directions.T).max(axis=0)

    def inner_vertices(self) -> NDArray[np.float64]:
        """(k, 3) points spanning the inner hull (its vertices once it has volume), m."""
        return self._points.copy()

    def outer_vertices(self) -> NDArray[np.float64]:
        """(v, 3) vertices of the outer bound, m."""
        return self._outer()[0].copy()

    def outer_halfspaces(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(normals (m, 3), offsets (m,)) of the outer bound's non-redundant constraints.

        Each row is one of the half-spaces given (table, silhouettes, free space, workspace),
        so the count never exceeds what was added.
        """
        self._outer()
        return self._normals.copy(), self._offsets.copy()

    def inner_volume(self) -> float:
        """Volume of the inner hull, m^3 (0 while it is flat)."""
        return hull_volume(self._points)

    def outer_volume(self) -> float:
        """Volume of the outer bound, m^3."""
        return hull_volume(self._outer()[0])

    def contains_outer(self, points: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_] | bool:
        """Whether points satisfy every outer constraint (e.g. the COM prior's test).

        Parameters
        ----------
        points : (n, 3) points or one (3,) point, bounds frame, m.
        tol : allowed violation, m.

        Returns
        -------
        (n,) bool, or a bool for a single point.
        """
        single = np.ndim(points) == 1
        pts = _points("contains_outer", points)
        self._outer()
        ok = np.all(pts @ self._normals.T <= self._offsets + tol, axis=1)
        return bool(ok[0]) if single else ok

    def satisfies_outer(self, point: ArrayLike, tol: float = 1e-9) -> bool:
        """Whether one (3,) point (bounds frame, m) satisfies every outer constraint."""
        p = np.asarray(point, dtype=np.float64)
        if p.shape != (3,):
            raise ValueError(f"satisfies_outer: expected a (3,) point, got {p.shape}")
        return bool(self.contains_outer(p, tol))

    def com_box(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Axis-aligned box (lo (3,), hi (3,)) of the outer bound, bounds frame, m."""
        verts = self._outer()[0]
        return verts.min(axis=0), verts.max(axis=0)

    def footprint(self, z_tol: float = 0.0, pose: Pose | None = None,
                  pad: float = 0.0) -> NDArray[np.float64]:
        """Superset of the object's contact region with the table.

        The outer bound (placed in the world by ``pose``) intersected with the band
        z_world <= z_tol, projected on the table.

        Parameters
        ----------
        z_tol : height of the band, m (>= 0; a small value admits near-contact points).
        pose : bounds frame in the world, or None.
        pad : outward dilation of the polygon, m (>= 0; e.g. to cover the pose's error).

        Returns
        -------
        (k, 2) counter-clockwise convex polygon, world x, y, m (k = 2 segment, 1 point, 0 if
        the outer bound does not reach the band).
        """
        if not np.isfinite(z_tol) or z_tol < 0:
            raise ValueError(f"footprint: z_tol must be finite and >= 0, got {z_tol}")
        if not np.isfinite(pad) or pad < 0:
            raise ValueError(f"footprint: pad must be finite and >= 0, got {pad}")
        rot, pos = _pose(pose)
        verts, edges = self._outer()
        world = verts @ rot.T + pos
        band = slab_points(world, edges, np.array([0.0, 0.0, -1.0]), -z_tol - _SLACK)
        return dilate_polygon(convex_polygon(band[:, :2]), pad)

    def summary(self) -> GeometrySummary:
        """The bounds' current numbers (see :class:`GeometrySummary`)."""
        lo, hi = self.com_box()
        return GeometrySummary(inner_volume=self.inner_volume(), outer_volume=self.outer_volume(),
                               inner_offsets=self.inner_offsets(),
                               outer_offsets=self.outer_offsets(), com_box=(lo, hi),
                               inconsistencies=int(self.inconsistencies))


def _merge_duplicates(normals: NDArray[np.float64], offsets: NDArray[np.float64]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Merge constraints whose (m, 3) normals and (m,) offsets both agree within
    ``_DUP_TOL``, keeping the larger (looser) offset of each group: a superset of the set
    they define together."""
    key = np.round(np.column_stack([normals, offsets]) / _DUP_TOL).astype(np.int64)
    _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
    group = group.reshape(-1)
    loose = np.full(first.shape[0], -np.inf)
    np.maximum.at(loose, group, offsets)
    order = np.argsort(first)
    return normals[first[order]], loose[order]


def _drop_near_parallel(normals: NDArray[np.float64], offsets: NDArray[np.float64]
                        ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Keep, of every group of (m, 3) normals within ~1 mrad, the first one given and drop
    the rest (a subset of the constraints: a superset of the polytope)."""
    keep = np.ones(normals.shape[0], dtype=bool)
    cos = normals @ normals.T
    for i in range(normals.shape[0]):
        if keep[i]:
            close = cos[i] > _PARALLEL_COS
            close[: i + 1] = False
            keep &= ~close
    return normals[keep], offsets[keep]


def _anchors(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points of the inner hull used as shadow anchors: vertices, centroid, midpoints."""
    c = points.mean(axis=0)
    pts = np.concatenate([points, c[None], 0.5 * (points + c)])
    if pts.shape[0] > _MAX_ANCHORS:
        pts = pts[np.linspace(0, pts.shape[0] - 1, _MAX_ANCHORS).astype(int)]
    return pts


def _hull_points(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """The hull vertices of (n, 3) points once they span a volume, else the unique points."""
    pts = np.unique(np.round(points, 12), axis=0)
    if pts.shape[0] >= 4 and hull_volume(pts) > 0:
        return pts[ConvexHull(pts).vertices]
    return pts
