"""The support-hull generators of an observation, shared by every particle.

An observation's footprint and the body's measured twist fix the generator pairs of the
friction wrenches (``poke_gym.mechanics.wrench.friction_generators``), the same for every
particle; per particle only the COM and ``mu`` change the wrenches
(``wrenches_from_generators``). Twist noise widens the friction directions so that the hull
stays a superset of the true one (:func:`velocity_error_bound`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.nearest import hull_mahalanobis
from poke_gym.belief.observation import Observation
from poke_gym.mechanics.rigid import table_velocity_field
from poke_gym.mechanics.wrench import DEFAULT_RESOLUTION, friction_generators

__all__ = ["TWIST_DIRECTION_TOLERANCE", "TWIST_SIGMAS", "HullGenerators", "hull_generators",
           "velocity_error_bound"]


@dataclass(frozen=True)
class HullGenerators:
    """An observation's support-hull generator pairs (independent of the particle).

    Attributes
    ----------
    features : (m, 5) generator features ``(d_1, d_2, x_1, x_2, q)`` of
        ``friction_generators`` (friction direction, dimensionless; table point, world m;
        torque coordinate, m).
    """

    features: NDArray[np.float64]


TWIST_SIGMAS: float = 5.0
"""Radius, in standard deviations, of the twist error that :func:`hull_generators` covers."""

TWIST_DIRECTION_TOLERANCE: float = 0.25
"""rad: the friction-direction widening :func:`hull_generators` uses under twist noise."""


def velocity_error_bound(obs: Observation, sigmas: float = TWIST_SIGMAS) -> float:
    """Bound on the error of the horizontal material velocity at every footprint point.

    The measured velocity of the table-plane point ``x`` is ``u(x) = (v + omega x (x - p))_xy``
    (``p`` the marker position), so its error is at most ``|dv| + |domega| |x - p|``. With
    ``|dv| <= sigmas sqrt(lambda_max(C_v))`` and ``|domega| <= sigmas sqrt(lambda_max(C_w))``
    (each holds whenever the error's Mahalanobis norm is at most ``sigmas``; for 5 sigma the
    chi-square tail of 3 degrees of freedom is 1.5e-5), the bound is
    ``e = sigmas (sqrt(lambda_max(C_v)) + max_x |x - p| sqrt(lambda_max(C_w)))``.

    Parameters
    ----------
    obs : the observation (``twist_cov`` (6, 6) of (velocity, omega); footprint world m).
    sigmas : the error radius in standard deviations (>= 0).

    Returns
    -------
    e, m/s (0 when ``twist_cov`` is zero).
    """
    cov = obs.twist_cov
    if not np.any(cov):
        return 0.0
    lam_v = max(float(np.linalg.eigvalsh(cov[:3, :3])[-1]), 0.0)
    lam_w = max(float(np.linalg.eigvalsh(cov[3:, 3:])[-1]), 0.0)
    fp3 = np.column_stack([obs.footprint, np.zeros(len(obs.footprint))])
    reach = float(np.max(np.linalg.norm(fp3 - obs.position, axis=1)))
    return float(sigmas) * (np.sqrt(lam_v) + reach * np.sqrt(lam_w))


def _min_speed(obs: Observation) -> float:
    """Smallest measured horizontal material speed over the footprint, m/s (a lower bound).

    ``u(x)`` is affine in the table point ``x``, so the footprint's image in velocity space is
    the convex hull of its vertices' velocities; its distance from the origin is certified
    from below by :func:`~poke_gym.belief.nearest.hull_mahalanobis`.
    """
    a, omega_z = table_velocity_field(obs.velocity, obs.omega, obs.position)
    fp = obs.footprint
    u = a + omega_z * np.column_stack([-fp[:, 1], fp[:, 0]])
    d2, _ = hull_mahalanobis(u, np.zeros(2), np.eye(2))
    return float(np.sqrt(max(d2, 0.0)))


def hull_generators(
    obs: Observation,
    *,
    twist_sigmas: float | None = None,
    direction_tolerance: float = TWIST_DIRECTION_TOLERANCE,
    resolution: int = DEFAULT_RESOLUTION,
) -> HullGenerators:
    """Build the observation's generator pairs once (``friction_generators``).

    The motion is the marker's rigid twist, the same for every particle, so the pairs are
    shared; per particle only the COM and ``mu`` change the wrenches.

    Twist noise (``obs.twist_cov`` non-zero) keeps the hull sound: with ``e`` from
    :func:`velocity_error_bound`, a footprint point of measured speed ``|u| > e`` has its true
    friction direction within ``asin(e / |u|)`` of the measured one. If the smallest measured
    speed over the footprint ``u_low`` (the distance from 0 to the footprint's image in
    velocity space) exceeds ``e / sin(direction_tolerance)``, every direction is widened by
    ``asin(e / u_low)``; otherwise every point slower than ``e / sin(direction_tolerance)``
    gets the whole friction disk (it may be at rest or move in any direction) and the faster
    ones are widened by ``direction_tolerance`` (``friction_generators`` with
    ``direction_tolerance`` and ``zero_speed_atol``). With a zero ``twist_cov`` the measured
    twist is taken as exact. Every sliding direction is widened by at least the
    observation's ``friction_tolerance`` (model error of the direction).

    Parameters
    ----------
    obs : the observation.
    twist_sigmas : error radius of the twist, standard deviations (>= 0; default the
        observation's ``twist_sigmas``).
    direction_tolerance : friction-direction widening under twist noise, rad, in (0, pi/2).
    resolution : sides of the circumscribed friction polygon (``friction_generators``): the
        hull is a superset of the exact one at any resolution, its excess factor is
        ``1 / cos(pi / resolution)`` (2.0% at 16, 3.5% at 12); fewer generators make the
        cone solves cheaper (measured in the env: ~12% at 12 sides against 16).

    Returns
    -------
    The generators (features (m, 5)).
    """
    if not 0.0 < float(direction_tolerance) < 0.5 * np.pi:
        raise ValueError("hull_generators: direction_tolerance must be in (0, pi/2) rad, got "
                         f"{direction_tolerance!r}")
    twist_sigmas = obs.twist_sigmas if twist_sigmas is None else float(twist_sigmas)
    if not (np.isfinite(twist_sigmas) and twist_sigmas >= 0.0):
        raise ValueError(f"hull_generators: twist_sigmas must be finite and >= 0, got "
                         f"{twist_sigmas!r}")
    if obs.motion == "stationary":
        phi = friction_generators(obs.footprint, resolution=resolution)
    else:
        err = velocity_error_bound(obs, twist_sigmas)
        extra = {}
        if err > 0.0:
            u_low = _min_speed(obs)
            if u_low * np.sin(direction_tolerance) > err:  # every point clearly slides
                extra = {"direction_tolerance": float(np.arcsin(err / u_low))}
            else:
                extra = {"direction_tolerance": float(direction_tolerance),
                         "zero_speed_atol": max(err / np.sin(direction_tolerance), 1e-6)}
        least = obs.friction_tolerance
        if least > extra.get("direction_tolerance", 0.0):
            extra["direction_tolerance"] = least
        phi = friction_generators(obs.footprint, obs.velocity, obs.omega,
                                  reference=obs.position, resolution=resolution, **extra)
    return HullGenerators(features=np.asarray(phi, dtype=np.float64))
