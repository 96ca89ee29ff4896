"""Lift a recorded planar push to the filter's 6-D observation stream.

The recording is planar (x, y, yaw and a horizontal tip force); the filter balances a 6-D
wrench. The lift adds what is known about the set-up: the tip force is horizontal and acts at
a known tip height; the body (marker) frame is the ``object_pose`` frame at table level
(z = 0), so a uniform plate of thickness h has com_z = h / 2; the object moves in the plane.
The contact point is where the tip touches the outline: the outline point nearest the tip
centre (a round tip touches a surface where the surface's normal passes through its centre),
or, with ``contact_model="force"``, the tip centre moved by the tip radius along the force. A
few informative instants per push become ``Observation`` records.

Covariances err large (soundness): the force noise is the raw-minus-smoothed residual of the
contact window (which also holds the 12-14 Hz oscillation, so it bounds the white sensor
noise from above) carried through the smoother's exact noise gain, plus a relative term for
friction that varies along the push and, at instants labelled translating, the force a
small residual rotation could redirect.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.observation import Observation
from poke_gym.logs.align import align_push
from poke_gym.logs.kinematics import PushKinematics, push_kinematics
from poke_gym.logs.mit_push import read_push
from poke_gym.logs.planar import (
    convex_footprint,
    nearest_boundary_point,
    rot_z,
    to_body,
    to_world,
)
from poke_gym.logs.quality import QualityLimits
from poke_gym.logs.smoothing import Smoother

TIP_RADIUS: float = 4.76e-3
"""Radius of the MIT dataset's pusher tip, m."""

PLATE_THICKNESS: float = 13e-3
"""Thickness of the MIT dataset's steel plates, m."""


@dataclass(frozen=True)
class PlateSpec:
    """What is known about the pushed object and the tip.

    Attributes
    ----------
    outline : (K, 2) outline in the object_pose (body) frame, m, counter-clockwise (see
        ``load_outline``, which also applies the outline's rotation).
    thickness : plate thickness, m.
    tip_height : height of the tip's contact above the table, m (default mid-plate).
    tip_radius : radius of the tip, m.
    tip_height_std : standard deviation of the tip height, m.
    footprint_margin : outward growth of the footprint, m (covers the motion-capture origin's
        offset from the outline, about 1.5 mm).
    outline_offset_std : standard deviation of the outline's position relative to the
        motion-capture frame, m, per horizontal axis (the README's 1.5 mm agreement; the tip
        centre's measured distance outside the outline varies by that much between pushes).
        It enters the contact point's covariance.
    """

    outline: NDArray[np.float64]
    thickness: float = PLATE_THICKNESS
    tip_height: float = 6.5e-3
    tip_radius: float = TIP_RADIUS
    tip_height_std: float = 2e-3
    footprint_margin: float = 1.5e-3
    outline_offset_std: float = 1.5e-3
    footprint: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("thickness", "tip_height", "tip_radius", "tip_height_std",
                     "footprint_margin", "outline_offset_std"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"PlateSpec.{name}: must be finite and >= 0, got {v}")
        if not self.thickness > 0.0:
            raise ValueError("PlateSpec.thickness: must be positive")
        if self.tip_height > self.thickness:
            raise ValueError(
                f"PlateSpec.tip_height: {self.tip_height} m is above the plate "
                f"({self.thickness} m thick)"
            )
        object.__setattr__(self, "outline", np.array(self.outline, dtype=np.float64))
        fp = convex_footprint(self.outline, self.footprint_margin)
        object.__setattr__(self, "footprint", fp)

    @property
    def com_z(self) -> float:
        """Height of a uniform plate's centre of mass in the body frame, m."""
        return 0.5 * self.thickness

    @property
    def radius(self) -> float:
        """Largest distance of the footprint from the body origin, m."""
        return float(np.linalg.norm(self.footprint, axis=1).max())


@dataclass(frozen=True)
class LiftConfig:
    """How instants are chosen and labelled.

    Attributes
    ----------
    smoother : the low-pass applied to force, pose and tip alike.
    n_instants : largest number of observations per push.
    min_force : smallest smoothed force magnitude of an instant, N.
    tip_moving : the tip counts as moving above this fraction of its peak speed.
    object_moving : the object counts as sliding above this fraction of the tip's peak speed.
    settle : time skipped after the tip starts moving, s.
    edge : time skipped at both ends of the record (filter transients), s; None = 1/cutoff.
    translate_ratio : an instant is translating when |omega| * R < ratio * |v| (R the
        footprint radius: friction directions then differ by at most ~ratio rad).
    rotate_ratio : an instant is rotating when |omega| * R > ratio * |v|; in between the
        label is ambiguous and the instant is refused.
    force_rel_std : relative standard deviation added to the force for friction varying
        along a push and between pushes (default 0.2: the filter fits one mu per object,
        while near-translational pushes of one object imply mu differing by 15 to 40
        percent, i.e. about +-20 percent around a common value; the table's friction wrench
        scales with it, which a relative error of the tip force, whose moment follows it,
        covers). It acts along the force (a friction level scales the force, not its
        direction).
    force_perp_rel_std : relative standard deviation across the force's direction (and on
        the vertical force); None (default) = ``force_rel_std``, an isotropic term. At a rim
        contact it is also the yaw moment's error about the COM (about this times |f| R);
        the translating hex pushes need a per-push moment error of 3 mm |f| or more, which
        0.1 does not cover once five instants average it down (docs/real_data.md).
    contact_angle : largest angle between the force and the contact normal, rad (the MIT
        pushes stay within 20 degrees): bounds the error of the contact point.
    fz_rel_std : standard deviation of the unmeasured vertical tip force, relative to |f|.
    contact_model : ``"normal"`` (default): the contact is the outline point nearest the tip
        centre; ``"force"``: the tip centre moved by the tip radius along the force (wrong by
        up to r sin(angle to the normal) when the tip's friction tilts the force).
    """

    smoother: Smoother = field(default_factory=Smoother)
    n_instants: int = 5
    min_force: float = 0.5
    tip_moving: float = 0.5
    object_moving: float = 0.25
    settle: float = 0.1
    edge: float | None = None
    translate_ratio: float = 0.05
    rotate_ratio: float = 0.15
    force_rel_std: float = 0.2
    force_perp_rel_std: float | None = None
    contact_angle: float = np.deg2rad(20.0)
    fz_rel_std: float = 0.1
    contact_model: str = "normal"

    def __post_init__(self) -> None:
        if self.contact_model not in ("normal", "force"):
            raise ValueError(
                f"LiftConfig.contact_model: must be 'normal' or 'force', got {self.contact_model!r}"
            )
        if self.n_instants < 1:
            raise ValueError("LiftConfig.n_instants: must be at least 1")
        if not 0.0 <= self.translate_ratio <= self.rotate_ratio:
            raise ValueError("LiftConfig: need 0 <= translate_ratio <= rotate_ratio")
        for name in ("min_force", "tip_moving", "object_moving", "settle", "force_rel_std",
                     "contact_angle", "fz_rel_std"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"LiftConfig.{name}: must be finite and >= 0, got {v}")
        v = self.force_perp_rel_std
        if v is not None and not (np.isfinite(v) and v >= 0.0):
            raise ValueError(f"LiftConfig.force_perp_rel_std: must be None or finite and >= 0, "
                             f"got {v}")

    @property
    def perp_rel_std(self) -> float:
        """Relative force error across the force's direction (``force_perp_rel_std``, or
        ``force_rel_std`` when that is None)."""
        return self.force_rel_std if self.force_perp_rel_std is None else self.force_perp_rel_std

    @property
    def edge_time(self) -> float:
        """Time skipped at both ends, s."""
        return 1.0 / self.smoother.cutoff if self.edge is None else float(self.edge)


def motion_labels(kin: PushKinematics, radius: float, config: LiftConfig) -> list[str | None]:
    """Label each instant translating, rotating, or None (ambiguous or not sliding).

    Parameters
    ----------
    kin : smoothed push.
    radius : footprint radius about the body origin, m.
    config : thresholds.

    Returns
    -------
    (n,) list of ``"translating"``, ``"rotating"`` or None.
    """
    v = kin.speed
    w = np.abs(kin.velocity[:, 2]) * radius
    peak = float(kin.tip_speed.max())
    sliding = v > config.object_moving * peak
    out: list[str | None] = []
    for s, vi, wi in zip(sliding, v, w, strict=True):
        if not s:
            out.append(None)
        elif wi < config.translate_ratio * vi:
            out.append("translating")
        elif wi > config.rotate_ratio * vi:
            out.append("rotating")
        else:
            out.append(None)
    return out


def eligible_instants(kin: PushKinematics, labels: list[str | None],
                      config: LiftConfig) -> NDArray[np.int64]:
    """Indices of instants fit to become observations.

    An instant is eligible when it has a motion label, the smoothed force exceeds
    ``min_force``, the tip moves, at least ``settle`` s have passed since the tip started
    moving, and it is ``edge_time`` away from both ends of the record.

    Parameters
    ----------
    kin : smoothed push.
    labels : (n,) motion labels from ``motion_labels``.
    config : thresholds.

    Returns
    -------
    (k,) increasing indices into the time base.
    """
    ts = kin.tip_speed
    moving = ts > config.tip_moving * float(ts.max())
    if not moving.any():
        return np.zeros(0, dtype=np.int64)
    t_start = kin.t[int(np.argmax(moving))] + config.settle
    edge = config.edge_time
    ok = (
        np.array([lab is not None for lab in labels])
        & (kin.force_norm > config.min_force)
        & moving
        & (kin.t >= t_start)
        & (kin.t >= kin.t[0] + edge)
        & (kin.t <= kin.t[-1] - edge)
    )
    return np.nonzero(ok)[0]


def spread(indices: NDArray[np.int64], k: int) -> NDArray[np.int64]:
    """At most ``k`` of ``indices``, spread evenly over their range (increasing, distinct)."""
    if indices.size <= k:
        return indices.copy()
    pos = np.round(np.linspace(0, indices.size - 1, k)).astype(np.int64)
    return indices[np.unique(pos)]


def lift_push(
    kin: PushKinematics, plate: PlateSpec, config: LiftConfig | None = None
) -> list[Observation]:
    """Observations at a few informative instants of one smoothed push.

    Parameters
    ----------
    kin : smoothed push (``push_kinematics``).
    plate : object outline and set-up geometry.
    config : instant selection and noise settings.

    Returns
    -------
    Up to ``config.n_instants`` observations in time order; empty if the object never slid.
    """
    cfg = config or LiftConfig()
    labels = motion_labels(kin, plate.radius, cfg)
    window = eligible_instants(kin, labels, cfg)
    if window.size == 0:
        return []
    chosen = spread(window, cfg.n_instants)
    # noise levels over the contact window (the whole record if the window is too short)
    rows = window if window.size > 10 else np.arange(kin.t.size)
    force_res = np.cov(kin.force_residual[rows].T)
    sig_pose = kin.pose_residual[rows].std(axis=0)
    sig_tip = kin.tip_residual[rows].std(axis=0)
    return [
        _observation(kin, int(i), labels[int(i)], plate, cfg, force_res, sig_pose, sig_tip)
        for i in chosen
    ]


def _observation(
    kin: PushKinematics,
    i: int,
    motion: str | None,
    plate: PlateSpec,
    cfg: LiftConfig,
    force_res: NDArray[np.float64],
    sig_pose: NDArray[np.float64],
    sig_tip: NDArray[np.float64],
) -> Observation:
    """One observation at index ``i`` (see ``lift_push``)."""
    if motion is None:
        raise ValueError(f"instant {i} has no motion label")
    x, y, yaw = kin.pose[i]
    vx, vy, wz = kin.velocity[i]
    ax, ay, aw = kin.acceleration[i]
    f = kin.force[i]
    fn = float(np.hypot(*f))
    u = f / fn if fn > 0.0 else np.zeros(2)
    if cfg.contact_model == "normal":
        tip_body = to_body(kin.tip[i][None, :], kin.pose[i])
        contact_xy = to_world(nearest_boundary_point(tip_body, plate.outline), kin.pose[i])[0]
    else:
        contact_xy = kin.tip[i] + plate.tip_radius * u
    contact = np.array([*contact_xy, plate.tip_height])

    # friction's level scales the force along itself (var_along); var_perp is across it
    var_along = (cfg.force_rel_std * fn) ** 2
    var_perp = (cfg.perp_rel_std * fn) ** 2
    var_rot = 0.0
    if motion == "translating":
        ratio = abs(wz) * plate.radius / max(float(np.hypot(vx, vy)), 1e-12)
        var_rot = (ratio * fn) ** 2
    # the smoothed force's noise: the residual (an upper bound of the white sensor noise, as
    # it also holds the oscillation the smoother removes) through the smoother's gain
    noise = kin.gain[0, i] ** 2 * force_res
    w = np.array([-u[1], u[0]])
    # Every term is an upper bound, not a noise model (the residual also holds the
    # oscillation; friction varying between pushes, the rotation a translating label ignores,
    # the unmeasured vertical force), so all of it is model error: it widens the distance
    # but not the likelihood's normaliser (``Observation.force_model_cov``), which an
    # inflated covariance would otherwise make rank the particles (here by the lever arm of
    # the force about each COM). The kinematics' residual bound likewise.
    force_model = np.zeros((3, 3))
    force_model[:2, :2] = (noise + var_along * np.outer(u, u) + var_perp * np.outer(w, w)
                           + var_rot * np.eye(2))
    force_model[2, 2] = (float(np.trace(noise)) / 2 + var_perp + var_rot
                         + (cfg.fz_rel_std * fn) ** 2)

    g2 = kin.gain[2, i]
    floor = 1e-8
    kin_var = np.array([
        (g2 * sig_pose[0]) ** 2, (g2 * sig_pose[1]) ** 2, 0.0,
        0.0, 0.0, (g2 * sig_pose[2]) ** 2,
    ]) + floor
    contact_var_xy = (
        (kin.gain[0, i] * sig_tip) ** 2 + (plate.tip_radius * np.sin(cfg.contact_angle)) ** 2
        + plate.outline_offset_std**2
    )
    contact_cov = np.diag([*contact_var_xy, plate.tip_height_std**2])
    return Observation(
        position=np.array([x, y, 0.0]),
        rotation=rot_z(yaw),
        velocity=np.array([vx, vy, 0.0]),
        omega=np.array([0.0, 0.0, wz]),
        acceleration=np.array([ax, ay, 0.0]),
        alpha=np.array([0.0, 0.0, aw]),
        kinematics_cov=np.zeros((6, 6)),
        kinematics_model_cov=np.diag(kin_var),
        contact_point=contact,
        force=np.array([f[0], f[1], 0.0]),
        force_cov=np.zeros((3, 3)),
        force_model_cov=force_model,
        footprint=to_world(plate.footprint, kin.pose[i]),
        motion=motion,
        contact_cov=contact_cov,
        time=float(kin.t[i]),
    )


def observations_from_file(
    path: str | Path,
    plate: PlateSpec,
    config: LiftConfig | None = None,
    limits: QualityLimits | None = None,
) -> list[Observation]:
    """Read, check, align, smooth and lift one push file.

    Parameters
    ----------
    path : a push ``.h5`` file.
    plate : the object's outline (body frame) and the set-up geometry.
    config : instant selection and noise settings.
    limits : stream-quality thresholds.

    Returns
    -------
    The push's observations (possibly empty, if the object never slid).

    Raises
    ------
    ValueError
        If the file fails a quality check (see ``read_push``).
    """
    cfg = config or LiftConfig()
    kin = push_kinematics(align_push(read_push(path, limits)), cfg.smoother)
    return lift_push(kin, plate, cfg)
