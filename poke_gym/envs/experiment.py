"""Glue from a behaviour's sensor streams to the filter's observations and the geometry.

Everything here uses what a real robot would have: the noisy tracker poses, the noisy tip
position and force, and the ray-cast camera's images. The ground truth in a
:class:`~poke_gym.sim.BehaviourResult` is never read.

Soundness (docs/architecture.md, "Layers"): every constraint moved from the world into the
marker frame with a measured pose is padded by the pose's error (``sigma_margin`` standard
deviations), and the table footprint handed to the filter is taken from the *outer* geometry
bound, dilated by the same margin, so errors widen the sets of possibilities rather than
cutting the truth out.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.observation import Observation
from poke_gym.belief.particles import Prior
from poke_gym.envs.instant_guards import clear_of, command_changes, steady, unrocked, untilted
from poke_gym.estimation import (
    EstimationSettings,
    ExperimentEstimate,
    TooFastError,
    experiment_observations,
)
from poke_gym.geometry import GeometryBounds
from poke_gym.mechanics.wrench import validate_footprint
from poke_gym.sim import BehaviourResult, DepthImage, PokeWorld, SensorNoise
from poke_gym.sim.shapes import quat_to_mat, quat_to_mats, to_marker_frame
from poke_gym.sim.world import OVERHEAD_FOV_DEG

Pose = tuple[NDArray[np.float64], NDArray[np.float64]]


@dataclass(frozen=True)
class ExperimentConfig:
    """Settings of the sensor-to-belief glue (why each default is what it is: docs/env.md).

    Attributes
    ----------
    estimation : the estimation chain, run on the block-averaged streams (default: +-10
        sample quadratic fits, body-frame rotation noise, 3 instants, ``matched_force``).
    block : 5; simulation samples averaged into one (5 x 2 ms: a 100 Hz stream).
    accel_floor, alpha_floor, force_floor : 0.1 m/s^2, 1.0 rad/s^2, 0.1 N; model-error sd of
        the linear acceleration, the angular acceleration (moving instants only) and the tip
        force (:func:`model_error_split`: they widen each particle's distance, not its
        normaliser).
    twist_sigmas : 5.0; radius, in sd of the twist fit, of the twist error the hull's
        friction directions are widened for (``Observation.twist_sigmas``).
    friction_tolerance : 0.0 rad (off); least widening of the sliding friction directions at
        moving instants (``Observation.friction_tolerance``).
    d2_cap : inf (off); the most one instant's squared distance counts in the likelihood
        (``Observation.d2_cap``: an outlier model, so one instant the contact model cannot
        explain costs a particle at most ``d2_cap / 2``).
    sigma_margin : 4.0; sd of the pose error each marker-frame constraint is padded by.
    extent : 0.3 m; lever arm that turns the tracker's rotation noise into a displacement.
    pixel_pad : 1.5; pixels the silhouette's cone is padded by (plus the pose error's angle).
    top_pad : 0.01 m; cap of the outer bound above the highest seen point.
    contact_force : 0.3 N; tip force above which the tip is in contact.
    rest_samples : 50; tracker samples averaged for a resting pose.
    tilt_max : pi rad (off); an instant whose body z axis has turned further (plus
        ``sigma_margin`` times the rotation noise) since the behaviour's start is dropped.
    guard : 0 samples; instants this near a tilted or pivoting instant are dropped too.
    transition_guard : 10 samples (at least ``estimation.half_window``; 0 keeps them); a
        moving instant this near a start or stop of the motion, a sample out of tip contact
        or a command jump is dropped.
    rock_max : 0.01 rad (plus noise); a moving instant whose fit window holds a larger tilt
        change is dropped.
    command_jump : 100.0 m/s^2; a change of the tip's commanded acceleration between two
        simulation steps above this is a command jump.
    free_space : False; also cut the outer bound with the tip's free space (sound, ~1-2 s a
        call).
    motions : ("stationary", "translating", "rotating"); the motion cases turned into
        observations (``"pivoting"`` is left out: leaving data out is sound).
    workspace : ((-0.35, -0.35, -0.4), (0.35, 0.35, 0.1)) m; (lo, hi) box around the marker
        known to hold the object, marker frame.

    The floors, ``friction_tolerance`` and ``d2_cap`` are the error model; docs/calibration.md
    ("Sharper error models") measures others on the tuning and the report blocks.

    The guards are :mod:`poke_gym.envs.instant_guards` (``untilted`` for ``tilt_max`` and
    ``guard``, ``steady`` and ``clear_of`` with ``command_changes`` for ``transition_guard``
    and ``command_jump``, ``unrocked`` for ``rock_max``).
    """

    estimation: EstimationSettings = field(default_factory=lambda: EstimationSettings(
        half_window=10, degree=2, rotation_noise_frame="body", max_instants=3,
        matched_force=True))
    block: int = 5
    accel_floor: float = 0.1
    alpha_floor: float = 1.0
    force_floor: float = 0.1
    twist_sigmas: float = 5.0
    friction_tolerance: float = 0.0
    d2_cap: float = float("inf")
    sigma_margin: float = 4.0
    extent: float = 0.3
    pixel_pad: float = 1.5
    top_pad: float = 0.01
    contact_force: float = 0.3
    rest_samples: int = 50
    tilt_max: float = float(np.pi)
    guard: int = 0
    transition_guard: int = 10
    rock_max: float = 0.01
    command_jump: float = 100.0
    free_space: bool = False
    motions: tuple[str, ...] = ("stationary", "translating", "rotating")
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (-0.35, -0.35, -0.4), (0.35, 0.35, 0.1))

    def __post_init__(self) -> None:
        if not (np.isfinite(self.tilt_max) and self.tilt_max > 0):
            raise ValueError(f"ExperimentConfig.tilt_max must be finite and > 0, got "
                             f"{self.tilt_max}")
        if not (np.isfinite(self.command_jump) and self.command_jump > 0):
            raise ValueError(f"ExperimentConfig.command_jump must be finite and > 0, got "
                             f"{self.command_jump}")
        if not (np.isfinite(self.rock_max) and self.rock_max > 0):
            raise ValueError(f"ExperimentConfig.rock_max must be finite and > 0, got "
                             f"{self.rock_max}")
        if not float(self.d2_cap) > 0.0:
            raise ValueError(f"ExperimentConfig.d2_cap must be > 0 (inf: no cap), got "
                             f"{self.d2_cap}")
        for key in ("guard", "transition_guard"):
            val = getattr(self, key)
            if int(val) != val or val < 0:
                raise ValueError(f"ExperimentConfig.{key} must be an integer >= 0, got {val}")


def _mean_quat(quats: NDArray[np.float64]) -> NDArray[np.float64]:
    """Sign-aligned normalised mean of (k, 4) quaternions (w, x, y, z): (4,)."""
    q = np.asarray(quats, dtype=np.float64)
    q = q * np.where(q @ q[0] < 0, -1.0, 1.0)[:, None]
    m = q.mean(axis=0)
    return m / np.linalg.norm(m)


def resting_pose(result: BehaviourResult, k: int) -> Pose | None:
    """The marker pose averaged over the last ``k`` samples, or None if it still moved.

    The object is taken to be at rest if the spread of the last ``k`` measured positions is
    within 8 standard deviations of the tracker noise per axis (estimated from the samples).

    Returns
    -------
    ``(R (3, 3) world-from-marker, p (3,) world m)`` or None.
    """
    k = min(int(k), len(result.times))
    pos = result.marker_pos[-k:]
    first, last = pos[: k // 2].mean(axis=0), pos[k // 2:].mean(axis=0)
    spread = np.abs(last - first)
    std = pos.std(axis=0) + 1e-9
    if np.any(spread > 8.0 * std / np.sqrt(max(k // 2, 1))):
        return None
    return quat_to_mat(_mean_quat(result.marker_quat[-k:])), pos.mean(axis=0)


def pose_error(noise: SensorNoise, cfg: ExperimentConfig, n_samples: int) -> float:
    """Bound on the displacement of an object point from a pose averaged over n samples, m."""
    pos = float(np.max(noise.marker_pos)) + cfg.extent * float(np.max(noise.marker_rot))
    return cfg.sigma_margin * pos / np.sqrt(max(n_samples, 1))


VIEW_FOVS: tuple[float, ...] = (OVERHEAD_FOV_DEG, 60.0, 80.0)
"""Vertical fields of view, degrees, of the overhead view (:func:`take_view`): the first
whose silhouette is clear of the image's border is used (a large or toppled object can reach
beyond the 40-degree frame: 24% of the random composites at reset)."""


def take_view(world: PokeWorld) -> DepthImage:
    """The overhead view the bounds learn from: ``world.silhouette()`` at the first field of
    view of :data:`VIEW_FOVS` whose silhouette is not truncated (else the widest; each try
    is a new tracker reading of the camera's position)."""
    view = world.silhouette(fov_deg=VIEW_FOVS[0])
    for fov in VIEW_FOVS[1:]:
        if not view.truncated:
            break
        view = world.silhouette(fov_deg=fov)
    return view


def add_view(geom: GeometryBounds, view: DepthImage, pose: Pose, err: float,
             cfg: ExperimentConfig) -> bool:
    """Fold one overhead ray-cast image into the geometry bounds.

    Outer: the silhouette's cone (perspective, padded by ``pixel_pad`` pixels plus the pose
    error's angle at the camera distance), the table and a cap above the highest seen point;
    inner: the seen surface points. A truncated silhouette (``view.truncated``: it touches the
    image's border) gives the table and the seen points only: the object may reach beyond the
    frame, so its cone and its highest seen point bound nothing (such a cone can cut a large
    object by centimetres: CHANGELOG.md, "Geometry soundness").

    Parameters
    ----------
    geom : the bounds (marker frame), updated in place.
    view : the image; ``view.directions`` (h, w, 3) world, ``view.points`` (n, 3) world, m.
    pose : ``(R, p)`` measured marker pose at the time of the image (world-from-marker).
    err : displacement bound of the pose, m (:func:`pose_error`).
    cfg : settings.

    Returns
    -------
    True if the view held the object (and was used).
    """
    if len(view.points) < 3:
        return False
    bounded = not view.truncated  # (the cone and the cap; the table holds either way)
    if bounded:
        h = view.directions.shape[0]
        dist = float(np.min(np.linalg.norm(view.points - view.origin, axis=1)))
        fov = float(np.arccos(np.clip(view.directions[0, 0] @ view.directions[-1, 0], -1, 1)))
        pad = cfg.pixel_pad * fov / max(h - 1, 1) + err / max(dist, 1e-3)
        geom.add_silhouette(viewpoint=view.origin, rays=view.directions[view.mask], pad=pad,
                            pose=pose)
    geom.add_halfspaces([[0.0, 0.0, -1.0]], [err], pose)
    if bounded:
        geom.add_halfspaces([[0.0, 0.0, 1.0]], [view.top + cfg.top_pad + err], pose)
    geom.add_surface_points(np.vstack([view.points, pose[1][None]]), pose=pose)
    return True


def make_prior(geom: GeometryBounds, mass: tuple[float, float],
               mu: tuple[float, float]) -> Prior:
    """The filter's prior: COM inside the outer geometry bound, given mass and mu ranges.

    Parameters
    ----------
    geom : geometry bounds, marker frame.
    mass : (lo, hi) kg.
    mu : (lo, hi) friction coefficient.

    Returns
    -------
    Prior
    """
    lo, hi = geom.com_box()
    normals, offsets = geom.outer_halfspaces()
    return Prior(com_box=(lo, hi), mass=mass, mu=mu,
                 com_inside=HalfspaceTest(normals, offsets + 1e-9))


@dataclass(frozen=True)
class HalfspaceTest:
    """Membership in ``{x : normals @ x <= offsets}`` (a picklable ``Prior.com_inside``).

    Attributes
    ----------
    normals : (m, 3) unit normals, marker frame.
    offsets : (m,) offsets, m.
    """

    normals: NDArray[np.float64]
    offsets: NDArray[np.float64]

    def __call__(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(k,) bool for (k, 3) points, marker frame, m."""
        return np.all(np.asarray(points) @ self.normals.T <= self.offsets, axis=1)


def enclosing_polygon(points: NDArray[np.float64], pad: float,
                      n_sides: int = 8) -> NDArray[np.float64]:
    """A convex ``n_sides``-gon containing the points dilated by ``pad`` (a sound superset).

    Each side supports the points in one of ``n_sides`` evenly spaced outward normals,
    pushed out by ``pad``; the polygon is the intersection of these half-planes, so it
    contains the Minkowski sum of the points' hull and the disk of radius ``pad``.

    Parameters
    ----------
    points : (k, 2) points, world x, y, m (k >= 1).
    pad : outward distance, m (>= 0).
    n_sides : number of sides (>= 3).

    Returns
    -------
    (n_sides, 2) counter-clockwise vertices, m.
    """
    ang = 2.0 * np.pi * np.arange(n_sides) / n_sides
    normals = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    h = (np.asarray(points, dtype=np.float64) @ normals.T).max(axis=0) + pad
    nxt = np.roll(np.arange(n_sides), -1)
    a = np.stack([normals, normals[nxt]], axis=1)  # (n, 2, 2): consecutive sides meet
    return np.linalg.solve(a, np.stack([h, h[nxt]], axis=1)[..., None])[..., 0]


def _footprints(geom: GeometryBounds, est_pos: NDArray[np.float64],
                est_rot: NDArray[np.float64], z_tol: float, pad: float):
    """Callable index -> (8, 2) world footprint polygon enclosing the outer bound's."""
    def footprint(i: int) -> NDArray[np.float64]:
        poly = geom.footprint(z_tol, pose=(est_rot[i], est_pos[i]))
        if len(poly) == 0:  # the outer bound does not reach the table there: its lowest point
            verts = geom.outer_vertices() @ est_rot[i].T + est_pos[i]
            poly = verts[np.argmin(verts[:, 2]), None, :2]
        return validate_footprint(enclosing_polygon(poly, pad + 1e-6), convexify=True)
    return footprint


@dataclass(frozen=True)
class Streams:
    """Block-averaged noisy streams of one behaviour (T' = T // block samples).

    Attributes
    ----------
    times : (T',) s.
    marker_pos : (T', 3) world, m.
    marker_quat : (T', 4) world-from-marker (w, x, y, z).
    tip_pos : (T', 3) world, m.
    tip_force : (T', 3) force of the tip on the object, world, N.
    contact_point : (T', 3) estimated contact point, world, m.
    block : samples averaged per row.
    """

    times: NDArray[np.float64]
    marker_pos: NDArray[np.float64]
    marker_quat: NDArray[np.float64]
    tip_pos: NDArray[np.float64]
    tip_force: NDArray[np.float64]
    contact_point: NDArray[np.float64]
    block: int


def block_average(result: BehaviourResult, block: int, min_force: float) -> Streams:
    """Average the noisy streams over consecutive blocks of ``block`` samples.

    Averaging ``b`` samples of white noise divides its variance by ``b``; the trailing
    incomplete block is dropped. Quaternions are averaged sign-aligned and normalised
    (exact to second order in the rotation within a block).
    """
    b = max(int(block), 1)
    n = (len(result.times) // b) * b

    def avg(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return x[:n].reshape(n // b, b, *x.shape[1:]).mean(axis=1)

    quats = result.marker_quat[:n].reshape(n // b, b, 4)
    quats = quats * np.where(np.einsum("tbi,ti->tb", quats, quats[:, 0]) < 0, -1.0, 1.0)[..., None]
    q = quats.mean(axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return Streams(times=avg(result.times), marker_pos=avg(result.marker_pos), marker_quat=q,
                   tip_pos=avg(result.tip_pos), tip_force=avg(result.tip_force),
                   contact_point=avg(result.contact_point_estimate(min_force)), block=b)


def result_observations(result: BehaviourResult, geom: GeometryBounds, noise: SensorNoise,
                        cfg: ExperimentConfig) -> ExperimentEstimate | None:
    """Observations of one behaviour from its noisy streams.

    The streams are block-averaged over ``cfg.block`` samples (noise variances divided by
    the block size) and go through the steps of
    :func:`poke_gym.estimation.experiment_observations` (kinematics, labels, then the env's
    refusals as its ``label_filter``: the tilt drop of :func:`untilted`, and for moving
    instants the start/stop drop of :func:`steady`, the tip-contact and commanded-phase
    drops of :func:`clear_of` with :func:`command_changes`, the rocking drop of
    :func:`unrocked`; instant selection, records); the table footprint at each
    instant is the outer geometry bound placed with the measured pose, enclosed in an octagon
    dilated by the pose error.

    Parameters
    ----------
    result : the behaviour's streams (only the noisy ones are read).
    geom : geometry bounds, marker frame (for the table footprint).
    noise : the sensors' noise levels.
    cfg : settings.

    Returns
    -------
    ExperimentEstimate, or None if the record is too short to fit or the object turns too
    far within a fit window (a tumble: :class:`~poke_gym.estimation.TooFastError`).
    """
    s = cfg.estimation
    st = block_average(result, cfg.block, cfg.contact_force)
    if len(st.times) < 2 * s.half_window + 2:
        return None
    scale = 1.0 / np.sqrt(st.block)
    touching = np.linalg.norm(st.tip_force, axis=1) > cfg.contact_force
    force_cov = np.diag((np.asarray(noise.tip_force, dtype=np.float64) * scale) ** 2)
    # The contact point's error is dominated by the force's lean inside the tip's friction
    # cone (up to the tip radius), which averaging does not remove.
    contact_cov = np.diag((np.asarray(noise.tip_pos, dtype=np.float64) * scale) ** 2
                          + result.tip_radius ** 2 / 3.0)
    err = pose_error(noise, cfg, st.block)
    rot = quat_to_mats(st.marker_quat)  # (the same bits as row by row)
    foot = _footprints(geom, st.marker_pos, rot, z_tol=err + 1e-3, pad=err)
    tilt = cfg.tilt_max + cfg.sigma_margin * float(np.max(noise.marker_rot)) * scale
    # two noisy directions differ by sqrt(2) x the per-axis noise; sigma_margin of it
    rock = cfg.rock_max + cfg.sigma_margin * np.sqrt(2.0) * float(np.max(noise.marker_rot)) * scale

    changes = command_changes(result.controls, len(st.times), st.block,
                              float(result.times[1] - result.times[0]), cfg.command_jump)

    def refuse(raw: list[str | None]) -> list[str | None]:
        keep = (untilted(rot, raw, tilt, cfg.guard) & steady(raw, cfg.transition_guard)
                & clear_of(raw, ~touching | changes, cfg.transition_guard)
                & unrocked(rot, raw, s.half_window, rock))
        return [lab if lab in cfg.motions and ok else None
                for lab, ok in zip(raw, keep, strict=True)]

    try:
        est = experiment_observations(
            st.times, st.marker_pos, st.marker_quat, np.asarray(noise.marker_pos) * scale,
            np.asarray(noise.marker_rot) * scale, st.contact_point, st.tip_force, force_cov,
            foot, in_contact=touching, contact_cov=contact_cov, settings=s, label_filter=refuse)
    except TooFastError:  # a tumble: too fast for the fit window, no observation (sound)
        return None
    return replace(est, observations=[model_error_split(o, cfg) for o in est.observations])


def model_error_split(obs: Observation, cfg: ExperimentConfig) -> Observation:
    """The observation with the kinematics' error and the floors as model error.

    The force's covariance stays the sensor's noise (known). The kinematics fit's covariance
    is not trusted as noise (the fit's bias is not in it: single-instant errors ~0.1 m/s^2
    measured), so it goes, with the floors, into ``Observation.kinematics_model_cov`` and
    ``force_model_cov``: mapped through each particle's own Jacobian (``m^2 A`` for its own
    mass), it widens the distance but not the normaliser, which would otherwise rank the
    particles by how much of it they pick up (measured on 30 episodes: with the floors as
    noise the likelihood region left out the true mass in 5, and a com_z 4 cm nearer the
    marker gained 0.7 in 2 delta-l per instant through ``m r x alpha``; docs/env.md).

    Stationary instants: the accelerations are set to zero (what the label asserts); their
    error (the estimate's linear ``A`` and ``accel_floor``: window-averaged true accelerations
    of selected stationary instants reach 0.2 m/s^2 in the simulator) is model error on the
    linear acceleration. ``I alpha`` at rest (<= 0.7 rad/s^2 measured, ~0.005 N m) is left to
    the jitter floor. Moving instants: the whole kinematics covariance plus ``accel_floor``
    and ``alpha_floor``. Every instant gets the cap ``d2_cap``.
    """
    cov = obs.kinematics_cov
    force_model = np.eye(3) * cfg.force_floor ** 2
    kin_model = np.zeros((6, 6))
    kin_model[:3, :3] = cov[:3, :3] + np.eye(3) * cfg.accel_floor ** 2
    if obs.motion == "stationary":
        zero = np.zeros(3)
        return replace(obs, velocity=zero, omega=zero, acceleration=zero, alpha=zero,
                       kinematics_cov=np.zeros((6, 6)), force_model_cov=force_model,
                       kinematics_model_cov=kin_model, d2_cap=cfg.d2_cap)
    kin_model = cov + np.diag([cfg.accel_floor ** 2] * 3 + [cfg.alpha_floor ** 2] * 3)
    kin_model = 0.5 * (kin_model + kin_model.T)
    return replace(obs, kinematics_cov=np.zeros((6, 6)), force_model_cov=force_model,
                   kinematics_model_cov=kin_model, twist_sigmas=cfg.twist_sigmas,
                   friction_tolerance=cfg.friction_tolerance, d2_cap=cfg.d2_cap)


def update_geometry(geom: GeometryBounds, result: BehaviourResult, noise: SensorNoise,
                    cfg: ExperimentConfig) -> None:
    """Fold a behaviour's free space into the outer bound (only with ``cfg.free_space``).

    The tip balls are shrunk by the tip-position and pose errors before use (a smaller free
    ball cuts less: sound; it also covers a graze of less than that depth). Tip centres are
    used where the measured force stayed below ``contact_force`` (6 sd of the default force
    noise) for 50 samples on either side, in the marker frame of each instant.
    """
    if not cfg.free_space:
        return
    err = pose_error(noise, cfg, 1) + cfg.sigma_margin * float(np.max(noise.tip_pos))
    radius = result.tip_radius - err
    quiet = np.linalg.norm(result.tip_force, axis=1) < cfg.contact_force
    window = np.ones(101)
    free = np.convolve(~quiet, window, mode="same") == 0
    if radius <= 0 or not np.any(free):
        return
    idx = np.flatnonzero(free)[::10]
    local = to_marker_frame(result.tip_pos[idx], result.marker_pos[idx], result.marker_quat[idx])
    geom.add_free_space(local, radius)
