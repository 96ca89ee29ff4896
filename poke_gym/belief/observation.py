"""One instant of sensor data, as the bounded particle filter consumes it.

Whatever produced the data (a simulated behaviour, a recorded real push, passive watching)
is reduced to this record. Everything is in the world frame (z up, table at z = 0), SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import NDArray

MOTION_CASES: tuple[str, ...] = ("stationary", "translating", "rotating", "pivoting")

ARRAY_FIELDS: tuple[str, ...] = (
    "position", "rotation", "velocity", "omega", "acceleration", "alpha", "kinematics_cov",
    "contact_point", "force", "force_cov", "footprint", "contact_cov", "twist_cov",
    "force_model_cov", "kinematics_model_cov")
"""The array fields of :class:`Observation`, in declaration order."""

GRAVITY: float = 9.81
"""Gravitational acceleration, m/s^2, along -z."""


def _vec(name: str, x: object, shape: tuple[int, ...]) -> NDArray[np.float64]:
    a = np.array(x, dtype=np.float64)  # a copy: the record never aliases caller memory
    if a.shape != shape:
        raise ValueError(f"Observation.{name}: expected shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"Observation.{name}: contains NaN or inf")
    return a


def _cov(name: str, x: object, n: int) -> NDArray[np.float64]:
    c = _vec(name, x, (n, n))
    mag = np.abs(c)
    # np.allclose(c, c.T, rtol=1e-9, atol=1e-12) for finite c, without its wrappers
    if not (np.abs(c - c.T) <= 1e-12 + 1e-9 * mag.T).all():
        raise ValueError(f"Observation.{name}: covariance is not symmetric")
    diag = np.diagonal(c)
    # a diagonal matrix's eigenvalues are its diagonal (zero, a floor, per-axis noise)
    low = diag.min() if not (c - np.diag(diag)).any() else np.linalg.eigvalsh(c).min()
    if low < -1e-12 * max(1.0, float(mag.max())):
        raise ValueError(f"Observation.{name}: covariance is not positive semi-definite")
    return c


@dataclass(frozen=True)
class Observation:
    """One instant's measurements of the object and the tip.

    Attributes
    ----------
    position : (3,) world position of the marker (body-frame origin), m.
    rotation : (3, 3) rotation matrix, world-from-body.
    velocity : (3,) world linear velocity of the marker origin, m/s.
    omega : (3,) world angular velocity, rad/s.
    acceleration : (3,) world linear acceleration of the marker origin, m/s^2.
    alpha : (3,) world angular acceleration, rad/s^2.
    kinematics_cov : (6, 6) covariance of (acceleration, alpha).
    contact_point : (3,) world position of the tip contact, m.
    force : (3,) world force applied by the tip ON the object, N.
    force_cov : (3, 3) covariance of ``force``, N^2.
    footprint : (k, 2) convex contact region on the table, world x, y, m (k = 1 point,
        2 segment, >= 3 polygon, counter-clockwise). A superset of the true contact region.
    motion : one of ``MOTION_CASES``.
    contact_cov : (3, 3) covariance of ``contact_point``, m^2.
    time : time stamp, s (informational).
    twist_cov : (6, 6) covariance of (velocity, omega), (m/s)^2, (rad/s)^2 (default 0: the
        twist is taken as exact). The support wrench hull widens the friction directions of
        the moving footprint points by it (``poke_gym.belief.hull_generators.hull_generators``):
        with a zero ``twist_cov`` the friction directions are those of the measured twist
        exactly, which can exclude the truth when the twist is noisy (points near the
        instantaneous centre of rotation).
    force_model_cov : (3, 3) model-error covariance of ``force``, N^2 (default 0).
    twist_sigmas : the radius, in standard deviations of ``twist_cov``, of the twist error
        the hull's friction directions are widened for (default 5;
        ``poke_gym.belief.hull_generators.hull_generators``).
    friction_tolerance : rad, the least widening of the sliding friction directions (default
        0): model error of the direction itself, e.g. the motion's direction varying within
        the fit window the force is averaged over.
    d2_cap : the most this observation's squared distance counts in the likelihood (default
        inf: no cap). The profile log-likelihood is ``log_norm - min(d2, d2_cap) / 2``: the
        likelihood of an outlier model (an instant the contact model cannot explain, with a
        density floor ``exp(-d2_cap / 2)`` of the Gaussian's peak), so one misfit instant
        costs any particle at most ``d2_cap / 2`` (below ``chi2_1(L)`` it cannot alone exclude
        the truth at level ``L``). The floor is relative to each particle's own normaliser:
        where the noise depends on the particle (a non-zero ``kinematics_cov`` maps through
        the mass), capped misfits leave the normaliser to rank the particles.
    kinematics_model_cov : (6, 6) model-error covariance of (acceleration, alpha) (default 0).
        Model errors (a conservative floor for a biased estimate, friction that varies between
        pushes) are not random noise of known size: the likelihood profiles them out as a
        penalised error ``e`` (``max_e N(r - e; 0, S) exp(-e^T M^{-1} e / 2)``), so they widen
        the distance (covariance ``S + M``) but leave the normaliser to the noise ``S``
        alone. Put into ``force_cov`` / ``kinematics_cov`` instead, a particle-dependent
        floor would rank the particles through the normaliser by how much of it they pick up
        (an alpha floor as noise favours light particles, docs/env.md).
    """

    position: NDArray[np.float64]
    rotation: NDArray[np.float64]
    velocity: NDArray[np.float64]
    omega: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    alpha: NDArray[np.float64]
    kinematics_cov: NDArray[np.float64]
    contact_point: NDArray[np.float64]
    force: NDArray[np.float64]
    force_cov: NDArray[np.float64]
    footprint: NDArray[np.float64]
    motion: str
    contact_cov: NDArray[np.float64] = field(default_factory=lambda: np.zeros((3, 3)))
    time: float = 0.0
    twist_cov: NDArray[np.float64] = field(default_factory=lambda: np.zeros((6, 6)))
    force_model_cov: NDArray[np.float64] = field(default_factory=lambda: np.zeros((3, 3)))
    kinematics_model_cov: NDArray[np.float64] = field(default_factory=lambda: np.zeros((6, 6)))
    twist_sigmas: float = 5.0
    friction_tolerance: float = 0.0
    d2_cap: float = float("inf")

    def __eq__(self, other: object) -> bool:
        """Equal when every field is equal (arrays element-wise, bit for bit)."""
        if not isinstance(other, Observation):
            return NotImplemented
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name))
                   for f in fields(self))

    __hash__ = None  # type: ignore[assignment]  # mutable array fields

    def __post_init__(self) -> None:
        put = object.__setattr__
        for name in ("position", "velocity", "omega", "acceleration", "alpha",
                     "contact_point", "force"):
            put(self, name, _vec(name, getattr(self, name), (3,)))
        rot = _vec("rotation", self.rotation, (3, 3))
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise ValueError("Observation.rotation: not a proper rotation matrix")
        put(self, "rotation", rot)
        put(self, "kinematics_cov", _cov("kinematics_cov", self.kinematics_cov, 6))
        put(self, "force_cov", _cov("force_cov", self.force_cov, 3))
        put(self, "contact_cov", _cov("contact_cov", self.contact_cov, 3))
        put(self, "twist_cov", _cov("twist_cov", self.twist_cov, 6))
        put(self, "force_model_cov", _cov("force_model_cov", self.force_model_cov, 3))
        put(self, "kinematics_model_cov",
            _cov("kinematics_model_cov", self.kinematics_model_cov, 6))
        fp = np.array(self.footprint, dtype=np.float64)
        if fp.ndim != 2 or fp.shape[1] != 2 or fp.shape[0] < 1:
            raise ValueError(f"Observation.footprint: expected shape (k, 2), got {fp.shape}")
        if not np.all(np.isfinite(fp)):
            raise ValueError("Observation.footprint: contains NaN or inf")
        put(self, "footprint", fp)
        if self.motion not in MOTION_CASES:
            raise ValueError(f"Observation.motion: {self.motion!r} is not one of {MOTION_CASES}")
        if not np.isfinite(self.time):
            raise ValueError("Observation.time: not finite")
        if not (np.isfinite(self.twist_sigmas) and self.twist_sigmas >= 0.0):
            raise ValueError(f"Observation.twist_sigmas: must be finite and >= 0, got "
                             f"{self.twist_sigmas!r}")
        if not 0.0 <= float(self.friction_tolerance) < 0.5 * np.pi:
            raise ValueError(f"Observation.friction_tolerance: must be in [0, pi/2) rad, got "
                             f"{self.friction_tolerance!r}")
        if not float(self.d2_cap) > 0.0:  # (inf allowed; NaN and <= 0 refused)
            raise ValueError(f"Observation.d2_cap: must be > 0 (inf: no cap), got "
                             f"{self.d2_cap!r}")
        put(self, "twist_sigmas", float(self.twist_sigmas))
        put(self, "d2_cap", float(self.d2_cap))
        put(self, "friction_tolerance", float(self.friction_tolerance))


def has_model_error(obs: Observation) -> bool:
    """Whether ``obs`` carries a non-zero model-error covariance."""
    return bool(np.any(obs.force_model_cov) or np.any(obs.kinematics_model_cov))


def check_observation(obs: object) -> Observation:
    """Validate an observation again (its arrays could have been edited in place).

    Raises
    ------
    ValueError
        If ``obs`` is not an :class:`Observation` or any of its arrays is not finite.
    """
    if not isinstance(obs, Observation):
        raise ValueError(f"expected an Observation, got {type(obs).__name__}")
    for name in ARRAY_FIELDS:
        if not np.all(np.isfinite(getattr(obs, name))):
            raise ValueError(f"Observation.{name}: contains NaN or inf")
    return obs
