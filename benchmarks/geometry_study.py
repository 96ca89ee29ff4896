"""Geometry study: inner and outer bounds of random simulated objects against their truth.

Usage::

    python -m benchmarks.geometry_study --objects 20 --behaviours 20 --json geometry.json \\
        [--seed 0] [--pixels 192] [--pad-pixels 1.5]

Per object (families cycled so that every family appears: box, cylinder, prism, composite):
a :class:`poke_gym.sim.PokeWorld` runs K behaviours drawn uniformly from the library (their
own seeded generator). A :class:`poke_gym.geometry.GeometryBounds` in the marker (body) frame
is fed

- inner: every true tip-object contact point (``contact_points_marker``) and the tracked
  point (the marker origin, on the object's surface by construction);
- outer: the table half-space z_world >= -``table_pad`` at the object's pose every
  ``table_every`` s of every behaviour, at quiet instants only (a tilted object puts other
  body-frame planes on the table; MuJoCo's soft contact sinks up to 9 mm into the table at
  topple impacts), the overhead perspective silhouette and ``side_views`` silhouettes of the
  tip-mounted camera after every behaviour (the camera placed at random azimuths around the
  object, as the manipulator could carry it; each cone dilated by ``pad_pixels`` pixel
  pitches; views whose silhouette touches the image border are skipped, they do not bound
  the object), and the tip's free space (tip centres while not touching, thinned to one per
  ``free_spacing`` m).

Poses (world <- marker) are the simulator's true ones: the study measures the bound code and
the information in the behaviours, not the tracker's noise. All outer planes are gathered
and intersected in one call, then the surface points and the free space are added.

The truth is the convex hull of the compiled model's geom samples
(:func:`poke_gym.sim.truth.body_points`, marker frame). Check points: the hull's samples plus
uniform interior points (rejection sampling in its box). A violation is a true check point
more than ``tol`` (1 mm) outside the outer bound, or an inner vertex more than ``tol`` outside
the true hull (scipy ``ConvexHull.equations``, independent of the bound code).

The JSON (written atomically) holds per object the family, true / inner / outer volumes (m^3),
their ratios, the violation counts and the inconsistency count, and a summary with medians,
worst cases and the design targets (zero violations, outer <= 1.5 x true, inner >= 0.6 x true).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull
from tqdm import tqdm

from poke_gym.geometry import GeometryBounds, view_silhouette_halfspaces
from poke_gym.geometry.polytope import halfspace_vertices, hull_volume
from poke_gym.sim import FAMILIES, BehaviourResult, DepthImage, PokeWorld, random_object
from poke_gym.sim.camera import cast, ray_directions
from poke_gym.sim.shapes import quat_to_mat
from poke_gym.sim.truth import body_points
from poke_gym.sim.world import OVERHEAD_FOV_DEG

TARGETS: dict[str, float] = {"violations": 0, "outer_ratio_max": 1.5, "inner_ratio_min": 0.6}
"""Design targets (issue #4) after 20 behaviours on at least 20 objects."""

WORKSPACE = ((-0.4, -0.4, -0.4), (0.4, 0.4, 0.4))
"""Prior box in the marker frame, m (objects are at most 0.2 m wide and 0.3 m tall)."""


@dataclass(frozen=True)
class StudySettings:
    """Sensing settings of the study.

    Attributes
    ----------
    pixels : overhead camera image size (square), pixels; the tip camera uses the same width
        and 3/4 of it as height.
    overhead_fov : vertical field of view of the overhead camera, degrees.
    tip_fov : vertical field of view of the tip camera, degrees.
    pad_pixels : angular dilation of every silhouette, in pixel pitches.
    free_spacing : free-space tip centres are thinned to one per cube of this side, m.
    table_every : interval between table half-spaces along a behaviour, s.
    table_pad : the table half-space is z_world >= -table_pad, m (MuJoCo's soft contact lets
        a resting object sink up to ~0.5 mm).
    side_views : tip-camera viewpoints per behaviour on a ring around the object.
    side_distance : their horizontal distance from the object's silhouette centre, m.
    depth_inner : also add the cameras' object hit points to the inner bound, not only the
        tip contacts and the tracked point (on by default, as in the environment, whose
        overhead views add their hit points to the inner bound too). Each hit depth gets
        Gaussian noise ``depth_noise`` along its ray (a depth camera's error); the hull of
        the noisy points is then eroded by ``depth_pad_sigmas * depth_noise`` (every facet
        moved inward), which keeps it inside the hull of the true hit points whenever no
        error exceeds that pad: support h_noisy(u) <= h_true(u) + pad for every direction u.
    depth_noise : standard deviation of the depth error, m.
    depth_pad_sigmas : inward pad of the depth hull, in standard deviations.
    free_space : apply the tip's free space (off by default: once its octree reached 2 mm
        cells it put true points of two composites outside the outer bound, an open soundness
        issue; see docs/studies.md).
    free_margin : the free tip balls are shrunk by this, m (soft-contact grazing).
    cell_size : octree cell of the free-space cut, m.
    tol : containment tolerance of the check, m.
    n_check : number of uniform interior check points.
    """

    pixels: int = 192
    overhead_fov: float = OVERHEAD_FOV_DEG
    tip_fov: float = 45.0
    pad_pixels: float = 2.0
    free_spacing: float = 3e-3
    table_every: float = 0.05
    table_pad: float = 1e-3
    side_views: int = 2
    side_distance: float = 0.35
    depth_inner: bool = True
    depth_noise: float = 1e-3
    depth_pad_sigmas: float = 5.0
    free_space: bool = False
    free_margin: float = 1e-3
    cell_size: float = 2e-3
    tol: float = 1e-3
    n_check: int = 4000


@dataclass
class ObjectReport:
    """Outcome for one object (volumes in m^3, counts of check points)."""

    index: int
    family: str
    behaviours: list[int]
    true_volume: float
    inner_volume: float
    outer_volume: float
    inner_ratio: float
    outer_ratio: float
    outer_violations: int
    inner_violations: int
    violations: int
    n_check: int
    n_inner_vertices: int
    contacts: int
    free_balls: int
    views_used: int
    views_skipped: int
    inconsistencies: int
    seconds: float


def marker_frame(pos: NDArray[np.float64], quat: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(R (3, 3), p (3,)) of the marker frame in the world from a (3,) position, m, and a
    (4,) (w, x, y, z) quaternion."""
    return quat_to_mat(np.asarray(quat, dtype=np.float64)), np.asarray(pos, dtype=np.float64)


def thin(points: NDArray[np.float64], spacing: float) -> NDArray[np.float64]:
    """One point per occupied cube of side ``spacing`` (the first met), (k, 3) of (n, 3), m."""
    if len(points) == 0:
        return points.reshape(0, 3)
    keys = np.floor(points / spacing).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    return points[np.sort(first)]


class PlaneSet:
    """Outer half-spaces ``n . x <= b`` collected in the marker frame, added in one call.

    Every intersection costs :class:`GeometryBounds` a Qhull half-space intersection, so the
    study gathers the planes and intersects once (adding them one at a time also used to
    multiply near-degenerate facets, fixed since: see docs/geometry.md).
    """

    def __init__(self) -> None:
        self.normals: list[NDArray[np.float64]] = []
        self.offsets: list[NDArray[np.float64]] = []

    def add(self, normals: NDArray[np.float64], offsets: NDArray[np.float64],
            pose: tuple[NDArray[np.float64], NDArray[np.float64]]) -> None:
        """World half-spaces (m, 3), (m,) taken when the marker frame was at ``pose``."""
        rot, pos = pose
        n = np.atleast_2d(np.asarray(normals, dtype=np.float64))
        scale = np.linalg.norm(n, axis=1)
        n = n / scale[:, None]
        b = np.asarray(offsets, dtype=np.float64).reshape(-1) / scale
        self.normals.append(n @ rot)  # n . (R x + p) <= b  <=>  (R^T n) . x <= b - n . p
        self.offsets.append(b - n @ pos)

    def apply(self, g: GeometryBounds) -> None:
        """Intersect ``g``'s outer bound with every collected half-space (marker frame)."""
        if self.normals:
            g.add_halfspaces(np.concatenate(self.normals), np.concatenate(self.offsets))


def view_planes(planes: PlaneSet, view: DepthImage, fov_deg: float, pad_pixels: float,
                pose: tuple[NDArray[np.float64], NDArray[np.float64]], max_planes: int = 32
                ) -> bool:
    """Collect the half-spaces of one camera silhouette, if it bounds the object.

    Parameters
    ----------
    planes : the collection (marker frame).
    view : ray-cast image (world frame).
    fov_deg : the camera's vertical field of view, degrees (its pixel pitch is
        ``fov / height``).
    pad_pixels : angular dilation, pixel pitches.
    pose : marker frame in the world when the image was taken.
    max_planes : at most this many of the cone's planes are kept (evenly along its outline;
        dropping valid half-spaces loosens the bound, never invalidates it, and keeps the
        outer polytope small).

    Returns
    -------
    bool
        Whether the view was used: a silhouette touching the image border (the object not
        wholly in view) or with fewer than 3 pixels bounds nothing and is skipped.
    """
    mask = view.mask
    if mask.sum() < 3 or view.truncated:
        return False
    pitch = np.deg2rad(fov_deg) / mask.shape[0]
    normals, offsets = view_silhouette_halfspaces(view.origin, view.directions[mask],
                                                  pad=pad_pixels * pitch)
    if len(offsets) > max_planes:  # a subset of valid half-spaces is a (looser) valid bound
        keep = np.unique(np.linspace(0, len(offsets) - 1, max_planes).round().astype(int))
        normals, offsets = normals[keep], offsets[keep]
    planes.add(normals, offsets, pose)
    return True


def check_points(hull: ConvexHull, samples: NDArray[np.float64], n: int,
                 rng: np.random.Generator) -> NDArray[np.float64]:
    """Surface samples (k, 3) plus ``n`` uniform points inside the hull, marker frame, m."""
    lo, hi = samples.min(axis=0), samples.max(axis=0)
    inside: list[NDArray[np.float64]] = []
    count = 0
    while count < n:
        cand = rng.uniform(lo, hi, size=(2 * n, 3))
        keep = cand[np.all(cand @ hull.equations[:, :3].T + hull.equations[:, 3] <= 0, axis=1)]
        inside.append(keep)
        count += len(keep)
    return np.concatenate([samples, np.concatenate(inside)[:n]])


def _observe(planes: PlaneSet, world: PokeWorld, s: StudySettings,
             azimuths: NDArray[np.float64], seen: list[NDArray[np.float64]],
             noise_rng: np.random.Generator) -> tuple[int, int]:
    """Overhead silhouette and tip-camera silhouettes from ``azimuths`` (rad) of the current
    state; the object points the rays hit, with depth noise ``s.depth_noise`` along each ray
    (drawn from ``noise_rng``), are appended to ``seen`` (marker frame). Returns (views used,
    views skipped)."""
    pose = marker_frame(*world.marker_pose())
    over = world.silhouette(s.pixels, s.pixels, s.overhead_fov)
    used = [view_planes(planes, over, s.overhead_fov, s.pad_pixels, pose)]
    views = [over]
    tip_body = int(world.model.geom_bodyid[world.index.tip_geom])
    centre = np.array([*over.centroid, 0.5 * over.top])
    for az in azimuths:
        origin = centre + np.array([s.side_distance * np.cos(az), s.side_distance * np.sin(az),
                                    0.5 * over.top])
        dirs = ray_directions(origin, centre, np.array([0.0, 0.0, 1.0]), s.tip_fov,
                              s.pixels, s.pixels)
        views.append(cast(world.model, world.data, origin, dirs, world.index.body, tip_body))
        used.append(view_planes(planes, views[-1], s.tip_fov, s.pad_pixels, pose))
    for v in views:
        rays = v.directions[v.mask]
        noisy = v.points + noise_rng.normal(0.0, s.depth_noise, len(rays))[:, None] * rays
        seen.append((noisy - pose[1]) @ pose[0])
    return sum(used), len(used) - sum(used)


def quiet_instants(res: BehaviourResult) -> NDArray[np.bool_]:
    """(T,) instants at which the object is nearly at rest (|v| < 2 cm/s, |omega| < 0.2
    rad/s, |a| < 0.5 m/s^2, true kinematics) and the tip does not touch it: only there is
    the table's soft-contact penetration small (measured <= 0.5 mm; up to 9 mm at topple
    impacts, and more than 1 mm under a saturated high push on a stuck object)."""
    return (~res.contact & (np.linalg.norm(res.true_velocity, axis=1) < 0.02)
            & (np.linalg.norm(res.true_omega, axis=1) < 0.2)
            & (np.linalg.norm(res.true_acceleration, axis=1) < 0.5))


def _tables(planes: PlaneSet, res: BehaviourResult, every: float, pad: float,
            added: list[NDArray[np.float64]], min_angle: float = np.deg2rad(1.0)) -> None:
    """Table half-spaces z_world >= -pad at quiet true poses along one behaviour.

    ``added`` holds the body-frame up vectors already used (updated here); a pose whose up
    vector is within ``min_angle`` rad of one of them adds (almost) the same plane and is
    skipped (yaw and sliding do not change the body-frame plane).
    """
    step = max(1, round(every / max(float(np.median(np.diff(res.times))), 1e-6)))
    cos_min = np.cos(min_angle)
    quiet = quiet_instants(res)
    for i in range(0, len(res.times), step):
        if not quiet[i]:
            continue
        rot, pos = marker_frame(res.true_marker_pos[i], res.true_marker_quat[i])
        up = rot[2]  # world z in the body frame
        if added and max(float(up @ a) for a in added) > cos_min:
            continue
        added.append(up)
        planes.add(np.array([[0.0, 0.0, -1.0]]), np.array([pad]), (rot, pos))


def study_object(index: int, seed: int, n_behaviours: int,
                 settings: StudySettings | None = None) -> ObjectReport:
    """Run one object of the study (deterministic given ``index`` and ``seed``).

    Parameters
    ----------
    index : object number; its family is ``FAMILIES[index % 4]``.
    seed : study seed.
    n_behaviours : behaviours to run (indices uniform over the library).
    settings : sensing settings; default ``StudySettings()``.

    Returns
    -------
    ObjectReport
    """
    s = settings or StudySettings()
    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, index])
    choose = np.random.default_rng([seed, index, 1])
    family = FAMILIES[index % len(FAMILIES)]
    world = PokeWorld(random_object(rng, family), rng)
    g = GeometryBounds(workspace=WORKSPACE, cell_size=s.cell_size)
    planes = PlaneSet()
    planes.add(np.array([[0.0, 0.0, -1.0]]), np.array([s.table_pad]),
               marker_frame(*world.marker_pose()))
    seen: list[NDArray[np.float64]] = []
    noise_rng = np.random.default_rng([seed, index, 2])
    used, skipped = _observe(planes, world, s, choose.uniform(-np.pi, np.pi, s.side_views),
                             seen, noise_rng)
    contacts = [np.zeros((1, 3))]  # the tracked point: the marker origin is on the surface
    free: list[NDArray[np.float64]] = []
    ups = [marker_frame(*world.marker_pose())[0][2]]
    picks = [int(k) for k in choose.integers(len(world.behaviours), size=n_behaviours)]
    for k in picks:
        res = world.run_behaviour(k)
        contacts.append(res.contact_points_marker)
        free.append(res.free_space_marker)
        _tables(planes, res, s.table_every, s.table_pad, ups)
        u, sk = _observe(planes, world, s, choose.uniform(-np.pi, np.pi, s.side_views), seen,
                         noise_rng)
        used, skipped = used + u, skipped + sk
    planes.apply(g)
    if s.depth_inner:
        contacts.append(eroded_hull(thin(np.concatenate(seen), s.free_spacing),
                                    s.depth_pad_sigmas * s.depth_noise))
    g.add_surface_points(np.concatenate(contacts))
    balls = thin(np.concatenate(free), s.free_spacing) if free else np.zeros((0, 3))
    if len(balls) and s.free_space:
        # MuJoCo's soft contacts let a "free" tip graze the object by up to ~0.5 mm (see
        # tests/test_sim_behaviours.py): shrink the balls by 1 mm so none overlaps the object
        g.add_free_space(balls, radius=world.config.tip_radius - s.free_margin)
    return _report(index, family, picks, world, g, s, rng, sum(len(c) for c in contacts),
                   len(balls), used, skipped, time.perf_counter() - t0)


def eroded_hull(points: NDArray[np.float64], pad: float) -> NDArray[np.float64]:
    """Vertices (k, 3) of the hull of (n, 3) noisy points with every facet moved ``pad``
    (m) inward: inside the hull of the true points whenever each point is within ``pad`` of
    its true position (then h_noisy(u) - pad <= h_true(u) in every direction u, and the
    eroded hull is {x : u . x <= h_noisy(u) - pad for all u}). Empty when nothing is left."""
    if len(points) < 4 or hull_volume(points) <= 0:
        return np.zeros((0, 3))
    hull = ConvexHull(points)
    a, b = hull.equations[:, :3], -hull.equations[:, 3] - pad
    try:
        return halfspace_vertices(a, b)
    except ValueError:  # eroded to nothing (a hull thinner than 2 pad)
        return np.zeros((0, 3))


def _report(index: int, family: str, picks: list[int], world: PokeWorld, g: GeometryBounds,
            s: StudySettings, rng: np.random.Generator, n_contacts: int, n_balls: int,
            used: int, skipped: int, seconds: float) -> ObjectReport:
    samples = body_points(world.model, world.index.body)
    hull = ConvexHull(samples)
    pts = check_points(hull, samples, s.n_check, rng)
    outer_bad = int(np.sum(~g.contains_outer(pts, tol=s.tol)))
    inner = g.inner_vertices()
    excess = inner @ hull.equations[:, :3].T + hull.equations[:, 3]
    inner_bad = int(np.sum(excess.max(axis=1) > s.tol))
    true_v = float(hull.volume)
    inner_v, outer_v = g.inner_volume(), g.outer_volume()
    return ObjectReport(
        index=index, family=family, behaviours=picks, true_volume=true_v,
        inner_volume=inner_v, outer_volume=outer_v, inner_ratio=inner_v / true_v,
        outer_ratio=outer_v / true_v, outer_violations=outer_bad, inner_violations=inner_bad,
        violations=outer_bad + inner_bad, n_check=len(pts), n_inner_vertices=len(inner),
        contacts=n_contacts, free_balls=n_balls, views_used=used, views_skipped=skipped,
        inconsistencies=g.inconsistencies, seconds=seconds)


def summarise(reports: list[ObjectReport]) -> dict[str, Any]:
    """Medians, worst cases and the targets' verdicts over the objects."""
    outer = np.array([r.outer_ratio for r in reports])
    inner = np.array([r.inner_ratio for r in reports])
    viol = int(sum(r.violations for r in reports))
    return {
        "objects": len(reports),
        "violations": viol,
        "objects_with_violations": int(sum(r.violations > 0 for r in reports)),
        "outer_ratio_median": float(np.median(outer)), "outer_ratio_worst": float(outer.max()),
        "inner_ratio_median": float(np.median(inner)), "inner_ratio_worst": float(inner.min()),
        "outer_target_met": int(np.sum(outer <= TARGETS["outer_ratio_max"])),
        "inner_target_met": int(np.sum(inner >= TARGETS["inner_ratio_min"])),
        "targets": TARGETS,
        "all_targets_met": bool(viol == 0 and outer.max() <= TARGETS["outer_ratio_max"]
                                and inner.min() >= TARGETS["inner_ratio_min"]),
    }


def write_json(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` as JSON atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(payload, f, indent=2)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns 0 when every target is met, 1 otherwise."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--objects", type=int, default=20, help="number of random objects")
    p.add_argument("--behaviours", type=int, default=20, help="behaviours per object")
    p.add_argument("--json", required=True, help="output file")
    p.add_argument("--seed", type=int, default=0, help="study seed")
    p.add_argument("--pixels", type=int, default=StudySettings.pixels, help="image size")
    p.add_argument("--pad-pixels", type=float, default=StudySettings.pad_pixels,
                   help="silhouette dilation, pixel pitches")
    depth = p.add_mutually_exclusive_group()
    depth.add_argument("--depth-inner", action="store_true",
                       help="add the cameras' object hit points to the inner bound (the default)")
    depth.add_argument("--no-depth-inner", action="store_true",
                       help="inner bound from tip contacts and the tracked point only")
    p.add_argument("--depth-noise", type=float, default=StudySettings.depth_noise,
                   help="depth error standard deviation for --depth-inner, m")
    p.add_argument("--free-space", action="store_true",
                   help="apply the free-space cut (open soundness issue: see docs/studies.md)")
    p.add_argument("--no-free-space", action="store_true",
                   help="skip the free-space cut (the default; kept for old commands)")
    a = p.parse_args(argv)
    if a.objects < 1 or a.behaviours < 0 or a.pixels < 8 or a.pad_pixels < 0:
        p.error("need --objects >= 1, --behaviours >= 0, --pixels >= 8, --pad-pixels >= 0")
    if not a.depth_noise >= 0:
        p.error("need --depth-noise >= 0")
    s = StudySettings(pixels=a.pixels, pad_pixels=a.pad_pixels,
                      depth_inner=not a.no_depth_inner,
                      depth_noise=a.depth_noise, free_space=a.free_space and not a.no_free_space)
    t0 = time.perf_counter()
    reports: list[ObjectReport] = []
    for i in tqdm(range(a.objects), desc="objects", file=sys.stderr):
        reports.append(study_object(i, a.seed, a.behaviours, s))
        summary = summarise(reports)  # rewritten after every object: a partial run is usable
        payload = {"command": " ".join(["python -m benchmarks.geometry_study", *sys.argv[1:]]),
                   "seed": a.seed, "settings": asdict(s), "behaviours": a.behaviours,
                   "complete": len(reports) == a.objects, "summary": summary,
                   "objects": [asdict(r) for r in reports],
                   "seconds": time.perf_counter() - t0}
        write_json(a.json, payload)
    print(json.dumps(summary, indent=2))
    return 0 if summary["all_targets_met"] else 1


if __name__ == "__main__":
    sys.exit(main())
