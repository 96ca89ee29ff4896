"""Per-particle evidence of one observation: the filter's hot path.

For ``n`` particles and one :class:`~poke_gym.belief.observation.Observation`:

1. the table wrench each particle implies by Newton-Euler about its own COM, with its
   linearised covariance (:mod:`poke_gym.mechanics.newton_euler`), plus a jitter floor;
2. its unit-normal support wrench hull at the particle's COM and friction, for the
   observation's footprint and the body's motion (the generator pairs of
   ``friction_generators`` are built once per observation, as ``support_wrench_hull_batch``
   does with a shared ``reference``, and mapped per particle by ``wrenches_from_generators``);
3. the profile likelihood: the nearest point of the cone ``{N h : N >= 0, h in hull}``
   (``cone_mahalanobis``, a non-negative least-squares problem), so both the pressure
   distribution and the normal force are profiled out;
   ``log L = -d2 / 2 - 0.5 log det(2 pi S)``, with ``d2`` in the covariance of the noise
   plus the observation's model error and ``S`` that of the noise alone (the model error is
   profiled out: ``Observation.force_model_cov``).

With numba (a dependency; the numpy paths remain the fallback) steps 1 and 2-3 each run as
one compiled pass over the particles: :func:`gaussian_part` (the formulas of
``implied_table_wrench``, log-determinant by Cholesky; equal to round-off, see
``FUSED_GAUSSIAN``) and :func:`profile_log_lik` (vertices, whitening and the Lawson-Hanson
kernel without materialising the (n, m, 6) vertices; bit-identical to the numpy route).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief import active_set
from poke_gym.belief import likelihood as _lik
from poke_gym.belief.likelihood import cone_mahalanobis, hull_mahalanobis
from poke_gym.belief.observation import GRAVITY, Observation, has_model_error
from poke_gym.belief.particles import inertia_matrix
from poke_gym.belief.qp_fallback import nnls_certified
from poke_gym.belief.rules_base import Evidence
from poke_gym.mechanics.newton_euler import implied_table_wrench
from poke_gym.mechanics.rigid import table_velocity_field
from poke_gym.mechanics.wrench import (
    DEFAULT_RESOLUTION,
    friction_generators,
    wrenches_from_generators,
)

try:  # the fused kernels need numba (as the compiled solvers of active_set do)
    from poke_gym.belief.evidence_jit import _gaussian_batch, _vertices_batch
    from poke_gym.belief.nearest_jit import cone_features_batch

    _HAVE_JIT = True
except ImportError:  # pragma: no cover - depends on the environment
    _HAVE_JIT = False

__all__ = [
    "Gaussian",
    "HullGenerators",
    "check_observation",
    "compute_evidence",
    "gaussian_part",
    "gaussian_parts",
    "hull_generators",
    "jitter_floor",
    "profile_log_lik",
    "profile_log_lik_warm",
    "velocity_error_bound",
]

_LOG_2PI = float(np.log(2.0 * np.pi))


def check_observation(obs: object) -> Observation:
    """Validate an observation again (its arrays could have been edited in place).

    Raises
    ------
    ValueError
        If ``obs`` is not an :class:`Observation` or any of its arrays is not finite.
    """
    if not isinstance(obs, Observation):
        raise ValueError(f"expected an Observation, got {type(obs).__name__}")
    for name in ("position", "rotation", "velocity", "omega", "acceleration", "alpha",
                 "kinematics_cov", "contact_point", "force", "force_cov", "footprint",
                 "contact_cov", "twist_cov", "force_model_cov", "kinematics_model_cov"):
        if not np.all(np.isfinite(getattr(obs, name))):
            raise ValueError(f"Observation.{name}: contains NaN or inf")
    return obs


def jitter_floor(obs: Observation, jitter: float, length: float) -> NDArray[np.float64]:
    """Diagonal covariance floor added to every particle's wrench covariance.

    The force-noise covariance maps onto the 6-D wrench with rank 3 (the torque noise is the
    lever arm times the force noise), so a floor is needed for a proper Gaussian. It also
    absorbs small unmodelled noise (e.g. of the measured angular velocity). Adding covariance
    only widens the likelihood: it errs toward keeping hypotheses.

    Parameters
    ----------
    obs : the observation.
    jitter : relative size of the floor (>= 0).
    length : length scale of the object, m (torque floor = force floor * length^2).

    Returns
    -------
    (6,) variances: N^2 (force), N^2 m^2 (torque).
    """
    f_var = max(float(np.trace(obs.force_cov + obs.force_model_cov)) / 3.0, 1e-8)
    base = jitter * f_var + 1e-12
    return np.array([base] * 3 + [base * length**2] * 3)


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
    from below by :func:`~poke_gym.belief.likelihood.hull_mahalanobis`.
    """
    a, omega_z = table_velocity_field(obs.velocity, obs.omega, obs.position)
    fp = obs.footprint
    u = a + omega_z * np.column_stack([-fp[:, 1], fp[:, 0]])
    d2, _ = hull_mahalanobis(u, np.zeros(2), np.eye(2))
    return float(np.sqrt(max(d2, 0.0)))


def hull_generators(
    obs: Observation,
    *,
    twist_sigmas: float = TWIST_SIGMAS,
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
    twist is taken as exact.

    Parameters
    ----------
    obs : the observation.
    twist_sigmas : error radius of the twist, standard deviations (>= 0).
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
        phi = friction_generators(obs.footprint, obs.velocity, obs.omega,
                                  reference=obs.position, resolution=resolution, **extra)
    return HullGenerators(features=np.asarray(phi, dtype=np.float64))


@dataclass(frozen=True)
class Gaussian:
    """The cheap part of the evidence: implied wrench, covariance and normaliser.

    Attributes
    ----------
    wrench : (n, 6) implied table wrench (N, N m about each particle's COM), world frame.
    cov : (n, 6, 6) covariance of noise and model error, with the jitter floor (the
        distance's metric).
    com : (n, 3) world COM of each particle, m.
    log_norm : (n,) ``-0.5 log det(2 pi S)``, ``S`` the noise covariance (without the
        observation's model error); an upper bound of the log-likelihood.
    """

    wrench: NDArray[np.float64]
    cov: NDArray[np.float64]
    com: NDArray[np.float64]
    log_norm: NDArray[np.float64]


def gaussian_part(obs: Observation, z: NDArray[np.float64], jitter: float,
                  length: float, inertia: NDArray[np.float64] | None = None) -> Gaussian:
    """Newton-Euler wrench, covariance (plus :func:`jitter_floor`) and normaliser.

    ``cov`` maps the noise and the model-error covariances of ``obs`` (plus the floor); the
    normaliser is ``-0.5 log det(2 pi S)`` with ``S`` the noise alone plus the floor (the
    model error is profiled out, see ``Observation.force_model_cov``). Without model error
    the two are the same matrix.

    Parameters
    ----------
    obs : the observation.
    z : (n, 11) particle coordinates.
    jitter, length : see :func:`jitter_floor`.
    inertia : (n, 3, 3) ``inertia_matrix(z)`` if already computed (kg m^2, body frame).
    """
    z = np.asarray(z, dtype=np.float64)
    inertia = inertia_matrix(z) if inertia is None else inertia
    mass = np.exp(z[:, 0])
    floor = jitter_floor(obs, jitter, length)
    model = has_model_error(obs)
    if FUSED_GAUSSIAN and _HAVE_JIT and _gaussian_inputs_ok(mass, z, inertia):
        wrench, cov, com, logdet, ok = _gaussian_batch(
            mass, np.ascontiguousarray(z[:, 1:4]), np.ascontiguousarray(inertia, dtype=np.float64),
            *(np.ascontiguousarray(getattr(obs, name), dtype=np.float64) for name in (
                "rotation", "position", "omega", "alpha", "acceleration", "force",
                "contact_point", "force_cov", "kinematics_cov", "contact_cov")),
            float(GRAVITY), floor, np.ascontiguousarray(obs.force_model_cov, dtype=np.float64),
            np.ascontiguousarray(obs.kinematics_model_cov, dtype=np.float64), model)
        if not np.all(ok):
            raise ValueError("compute_evidence: a wrench covariance is not positive definite")
        return Gaussian(wrench=wrench, cov=cov, com=com, log_norm=-0.5 * (6 * _LOG_2PI + logdet))
    tw = implied_table_wrench(obs, mass, z[:, 1:4], inertia, gravity=GRAVITY)
    cov = tw.cov + np.diag(floor)
    norm_cov = cov
    if model:
        norm_cov = implied_table_wrench(obs, mass, z[:, 1:4], inertia, gravity=GRAVITY,
                                        model=False).cov + np.diag(floor)
    sign, logdet = np.linalg.slogdet(norm_cov)
    sign_all = np.linalg.slogdet(cov)[0] if model else sign
    if np.any(sign <= 0) or np.any(sign_all <= 0) or not np.all(np.isfinite(logdet)):
        raise ValueError("compute_evidence: a wrench covariance is not positive definite")
    return Gaussian(wrench=tw.wrench, cov=cov, com=tw.com,
                    log_norm=-0.5 * (6 * _LOG_2PI + logdet))


def gaussian_parts(observations: list[Observation] | tuple[Observation, ...],
                   z: NDArray[np.float64], jitter: float, length: float,
                   inertia: NDArray[np.float64] | None = None) -> list[Gaussian]:
    """:func:`gaussian_part` of several observations for the same particles, bit for bit.

    What depends on the particles alone (the masses, the body-frame COMs, the inertia
    matrices and their checks) is prepared once for all the observations; each observation
    is then one pass of the compiled kernel (the numpy path of :func:`gaussian_part` where
    the kernel cannot run).

    Parameters
    ----------
    observations : the observations.
    z : (n, 11) particle coordinates.
    jitter, length : see :func:`jitter_floor`.
    inertia : (n, 3, 3) ``inertia_matrix(z)`` if already computed (kg m^2, body frame).

    Returns
    -------
    One :class:`Gaussian` per observation, in order.
    """
    z = np.asarray(z, dtype=np.float64)
    inertia = inertia_matrix(z) if inertia is None else inertia
    mass = np.exp(z[:, 0])
    if not (FUSED_GAUSSIAN and _HAVE_JIT and _gaussian_inputs_ok(mass, z, inertia)):
        return [gaussian_part(o, z, jitter, length, inertia=inertia) for o in observations]
    com_b = np.ascontiguousarray(z[:, 1:4])
    ib = np.ascontiguousarray(inertia, dtype=np.float64)
    out = []
    for obs in observations:
        wrench, cov, com, logdet, ok = _gaussian_batch(
            mass, com_b, ib,
            *(np.ascontiguousarray(getattr(obs, name), dtype=np.float64) for name in (
                "rotation", "position", "omega", "alpha", "acceleration", "force",
                "contact_point", "force_cov", "kinematics_cov", "contact_cov")),
            float(GRAVITY), jitter_floor(obs, jitter, length),
            np.ascontiguousarray(obs.force_model_cov, dtype=np.float64),
            np.ascontiguousarray(obs.kinematics_model_cov, dtype=np.float64),
            has_model_error(obs))
        if not np.all(ok):
            raise ValueError("compute_evidence: a wrench covariance is not positive definite")
        out.append(Gaussian(wrench=wrench, cov=cov, com=com,
                            log_norm=-0.5 * (6 * _LOG_2PI + logdet)))
    return out


FUSED_GAUSSIAN: bool = True
"""Whether :func:`gaussian_part` uses the compiled per-particle kernel (with numba) rather
than ``implied_table_wrench`` plus ``slogdet``: the same formulas (tested to agree to
round-off), computed per particle in one pass, with the log-determinant from a Cholesky
factor; about 5x cheaper on the filter's batches. Set False to use the numpy path."""


def _gaussian_inputs_ok(mass: NDArray[np.float64], z: NDArray[np.float64],
                        inertia: NDArray[np.float64]) -> bool:
    """Whether the compiled kernel may run (else the numpy path raises the usual errors)."""
    n = z.shape[0]
    return bool(z.ndim == 2 and z.shape[1] >= 4 and inertia.shape == (n, 3, 3)
                and np.all(np.isfinite(mass)) and np.all(mass > 0)
                and np.all(np.isfinite(z[:, 1:4])) and np.all(np.isfinite(inertia)))


def compute_evidence(
    obs: Observation,
    z: NDArray[np.float64],
    index: int,
    jitter: float,
    length: float,
    generators: HullGenerators | None = None,
    gaussian: Gaussian | None = None,
) -> Evidence:
    """Evidence of ``obs`` for particles ``z``.

    Parameters
    ----------
    obs : the observation (world frame).
    z : (n, 11) particle coordinates (:mod:`poke_gym.belief.particles`).
    index : the observation's position in the history.
    jitter, length : see :func:`jitter_floor`.
    generators : the observation's :func:`hull_generators` if already built.
    gaussian : the :func:`gaussian_part` for these particles if already computed.

    Returns
    -------
    Evidence with (n, ...) arrays.

    Raises
    ------
    ValueError
        If any resulting quantity is not finite (never passed on silently).
    """
    z = np.asarray(z, dtype=np.float64)
    gen = hull_generators(obs) if generators is None else generators
    g = gaussian_part(obs, z, jitter, length) if gaussian is None else gaussian
    mus = np.exp(z[:, 4])
    verts = _vertices(gen.features, g.com, mus)
    fused = _fused_cone_d2(gen.features, g.com, mus, g.wrench, g.cov)
    d2, normal = _cone_d2(verts, g.wrench, g.cov) if fused is None else fused[:2]
    loglik = g.log_norm - 0.5 * d2
    if not (np.all(np.isfinite(loglik)) and np.all(np.isfinite(verts))):
        raise ValueError("compute_evidence: non-finite likelihood (check the observation)")
    return Evidence(
        wrench=g.wrench, cov=g.cov, vertices=verts, d2_min=d2, normal_force=normal,
        log_norm=g.log_norm, log_lik_max=loglik, motion=obs.motion, index=int(index),
    )


def profile_log_lik(
    obs: Observation,
    z: NDArray[np.float64],
    jitter: float,
    length: float,
    generators: HullGenerators,
    gaussian: Gaussian | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The profile log-likelihood and squared distance of :func:`compute_evidence` alone.

    The same numbers, bit for bit, as ``compute_evidence(...).log_lik_max`` and ``.d2_min``,
    without the (n, m, 6) hull vertices: with numba, the vertices of each particle are
    formed from the generator features, whitened and handed to the Lawson-Hanson kernel in
    one compiled pass (the same expressions and kernels as ``wrenches_from_generators``,
    ``cone_mahalanobis`` and its whitener); the cases the kernel does not certify (or that
    overflow) go to the general path, alone. :func:`profile_log_lik_warm` is the same with
    warm-started solves (what the filter's Metropolis moves call for every proposal and
    stored observation).

    Parameters
    ----------
    obs : the observation (world frame).
    z : (n, 11) particle coordinates.
    jitter, length : see :func:`jitter_floor`.
    generators : the observation's :func:`hull_generators`.
    gaussian : the :func:`gaussian_part` for these particles if already computed.

    Returns
    -------
    log_lik_max : (n,) profile log-likelihood.
    d2_min : (n,) squared Mahalanobis distance to the cone (dimensionless).

    Raises
    ------
    ValueError
        As :func:`compute_evidence`.
    """
    return profile_log_lik_warm(obs, z, jitter, length, generators, gaussian)[:2]


def profile_log_lik_warm(
    obs: Observation,
    z: NDArray[np.float64],
    jitter: float,
    length: float,
    generators: HullGenerators,
    gaussian: Gaussian | None = None,
    start: NDArray[np.integer] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int16]]:
    """:func:`profile_log_lik` with warm-started Lawson-Hanson solves.

    ``start[k]`` is a guess of particle k's active set (generator indices of
    ``generators.features``, -1 padded), typically the final set of a nearby particle (a
    Metropolis proposal's parent) for the same observation. The solve starts from least
    squares on the guess, or on what is left of it after dropping the generators of
    non-positive weight (cold if nothing is left or the guess is invalid); the optimality
    test that ends it is the same as without a guess, and the kernel's weights
    depend only on the final active set, so the answer equals a cold solve's whenever both
    end on the same set (the generic case: a unique optimum) and is certified to the same
    tolerance otherwise. A wrong, stale or invalid guess only costs time.

    Parameters
    ----------
    obs, z, jitter, length, generators, gaussian : as :func:`profile_log_lik`.
    start : (n, 6) int array of warm-start sets, or None (cold starts).

    Returns
    -------
    log_lik_max, d2_min : as :func:`profile_log_lik`.
    active : (n, 6) int16, the final active sets (sorted, -1 padded; all -1 for a case the
        general path answered).

    Raises
    ------
    ValueError
        As :func:`compute_evidence`, or if ``start`` is not (n, 6).
    """
    z = np.asarray(z, dtype=np.float64)
    if start is not None and np.shape(start) != (z.shape[0], 6):
        raise ValueError(f"profile_log_lik_warm: start must be ({z.shape[0]}, 6), got "
                         f"{np.shape(start)}")
    g = gaussian_part(obs, z, jitter, length) if gaussian is None else gaussian
    mus = np.exp(z[:, 4])
    fused = _fused_cone_d2(generators.features, g.com, mus, g.wrench, g.cov, start,
                           normal=False)
    if fused is None:  # the general path (vertices materialised; piqp for uncertified cases)
        verts = wrenches_from_generators(generators.features, g.com, mus)
        d2, _ = _cone_d2(verts, g.wrench, g.cov)
        active = np.full((z.shape[0], 6), -1, dtype=np.int16)
    else:
        d2, _, active = fused
    loglik = g.log_norm - 0.5 * d2
    if not np.all(np.isfinite(loglik)):
        raise ValueError("compute_evidence: non-finite likelihood (check the observation)")
    return loglik, d2, active


def _vertices(features: NDArray[np.float64], com: NDArray[np.float64],
              mus: NDArray[np.float64]) -> NDArray[np.float64]:
    """``wrenches_from_generators(features, com, mus)`` (n, m, 6), bit for bit; with numba
    written row by row by a compiled loop (the same expressions) after the same checks."""
    if not _HAVE_JIT or features.ndim != 2 or features.shape[1] != 5 or com.ndim != 2 \
            or com.shape[1] != 3 or mus.shape != (len(com),) \
            or not (np.all(np.isfinite(features)) and np.all(np.isfinite(com))
                    and np.all(np.isfinite(mus)) and np.all(mus >= 0.0)):
        return wrenches_from_generators(features, com, mus)  # (its errors for bad input)
    return _vertices_batch(np.ascontiguousarray(features, dtype=np.float64),
                           np.ascontiguousarray(com, dtype=np.float64),
                           np.ascontiguousarray(mus, dtype=np.float64))


def _fused_cone_d2(
    features: NDArray[np.float64], com: NDArray[np.float64], mus: NDArray[np.float64],
    point: NDArray[np.float64], cov: NDArray[np.float64],
    start: NDArray[np.integer] | None = None, normal: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.int16]] | None:
    """``_cone_d2(wrenches_from_generators(features, com, mus), point, cov)`` (squared
    distances (n,) and normal forces (n,)), bit for bit: one compiled pass, and the general
    path (``cone_mahalanobis``: certified NNLS or piqp) for the cases the kernel does not
    certify, as that path treats them case by case (the normal forces are None unless
    ``normal``: the weights are then not kept); third, the final active sets (n, 6)
    (-1 padded, all -1 for the general path's cases). ``start`` (n, 6): warm-start sets (see
    :func:`profile_log_lik_warm`). None when ``_cone_d2`` must do the whole batch (no numba,
    a non-finite input, a covariance the whitener refuses, or a fallback solver failing,
    after which ``_cone_d2`` redoes every case on its own)."""
    if not _HAVE_JIT or not active_set.fused_available():
        return None
    n = com.shape[0]
    if cov.shape != (n, 6, 6) or point.shape != (n, 6) or features.shape[1] != 5:
        return None
    if not (np.all(np.isfinite(com)) and np.all(np.isfinite(mus)) and np.all(mus >= 0.0)
            and np.all(np.isfinite(point))):
        return None
    # a NaN or inf anywhere in a covariance reaches a Cholesky pivot, so the whitener
    # refuses it (status 2): no separate finiteness pass over the (n, 6, 6) array
    wt, status = active_set.whitener_batch(cov, _lik._SYMMETRY_RTOL, _lik._SINGULAR_RTOL)
    if np.any(status != 0):
        return None
    m = features.shape[0]
    cap = 3 * m + 20 if _lik._MAX_MAJOR is None else _lik._MAX_MAJOR
    warm = _NO_START if start is None or m - 1 > _MAX_WARM_INDEX else np.ascontiguousarray(
        start, dtype=np.int16)
    d2, weights, ok, active = cone_features_batch(
        np.ascontiguousarray(np.asarray(features, dtype=np.float64).T),
        np.ascontiguousarray(com, dtype=np.float64), np.ascontiguousarray(mus),
        np.ascontiguousarray(point, dtype=np.float64), wt, active_set.RTOL, active_set.ATOL,
        active_set.LOOSE_RTOL, active_set.LOOSE_ATOL, cap, float(_lik._MAX_WHITENED), warm,
        bool(normal))
    if m - 1 > _MAX_WARM_INDEX:  # indices beyond int16: no sets kept
        active[:] = -1
    bad = np.flatnonzero(~ok)
    if bad.size:  # uncertified (or overflowing) cases: the general path, for them alone
        verts = wrenches_from_generators(features, com[bad], mus[bad])
        try:
            d2_bad, w_bad = cone_mahalanobis(verts, point[bad], cov[bad], return_weights=True)
        except RuntimeError:  # _cone_d2 then redoes the whole batch case by case, as before
            return None
        d2[bad] = d2_bad
        if normal:
            weights[bad] = w_bad
    return np.maximum(d2, 0.0), weights.sum(axis=1) if normal else None, active


_NO_START = np.empty((0, 6), dtype=np.int16)
_MAX_WARM_INDEX = int(np.iinfo(np.int16).max)
"""Largest generator index the int16 warm-start sets can hold."""


def _cone_d2(
    verts: NDArray[np.float64], point: NDArray[np.float64], cov: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Squared Mahalanobis distance to the cone over the hull, and the normal force there.

    Batched ``cone_mahalanobis`` (compiled active set, then a certified scipy NNLS stage, then
    piqp); if it gives up on the batch (piqp can report an unsolved case), the cases are redone
    one at a time and the ones it still cannot solve go to :func:`_nnls_d2`.
    """
    try:
        d2, weights = cone_mahalanobis(verts, point, cov, return_weights=True)
    except RuntimeError:
        d2, weights = np.empty(point.shape[0]), np.empty(verts.shape[:2])
        for k in range(point.shape[0]):
            try:
                d2[k], weights[k] = cone_mahalanobis(verts[k], point[k], cov[k],
                                                     return_weights=True)
            except RuntimeError:
                d2[k], weights[k] = _nnls_d2(verts[k], point[k], cov[k])
    return np.maximum(np.asarray(d2, dtype=np.float64), 0.0), weights.sum(axis=1)


def _nnls_d2(
    verts: NDArray[np.float64], point: NDArray[np.float64], cov: NDArray[np.float64]
) -> tuple[float, NDArray[np.float64]]:
    """One case of the cone distance by the certified scipy NNLS (whitened), the last resort.

    If NNLS does not converge or its answer fails the optimality check, the case gets
    ``d2 = 0`` (the likelihood's upper bound ``log_norm``: sound, the particle is kept) and a
    ``RuntimeWarning``.
    """
    low = np.linalg.cholesky(cov)
    a = np.linalg.solve(low, verts.T)  # (6, m) whitened generators
    b = np.linalg.solve(low, point)
    weights = nnls_certified(a.T, b)
    if weights is None:
        warnings.warn("compute_evidence: no solver converged on a nearest-point problem; "
                      "its likelihood is taken at its upper bound (d2 = 0)", RuntimeWarning,
                      stacklevel=3)
        return 0.0, np.zeros(verts.shape[0])
    r = a @ weights - b
    return float(r @ r), weights
