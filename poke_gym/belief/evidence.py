"""Per-particle evidence of one observation: the filter's hot path.

For ``n`` particles and one :class:`~poke_gym.belief.observation.Observation`:

1. the table wrench each particle implies by Newton-Euler about its own COM, with its
   linearised covariance, plus a jitter floor (:mod:`poke_gym.belief.wrench_gaussian`);
2. its unit-normal support wrench hull at the particle's COM and friction, for the
   observation's footprint and the body's motion (the generator pairs of
   :mod:`poke_gym.belief.hull_generators`, built once per observation and mapped per particle
   by ``wrenches_from_generators``);
3. the profile likelihood: the nearest point of the cone ``{N h : N >= 0, h in hull}``
   (``cone_mahalanobis``, a non-negative least-squares problem), so both the pressure
   distribution and the normal force are profiled out;
   ``log L = -min(d2, d2_cap) / 2 - 0.5 log det(2 pi S)``, with ``d2`` in the covariance of
   the noise plus the observation's model error, ``S`` that of the noise alone (the model
   error is profiled out: ``Observation.force_model_cov``) and ``d2_cap`` the observation's
   outlier cap (``Observation.d2_cap``, inf by default).

Steps 2-3 run as one compiled pass over the particles (:func:`profile_log_lik`: vertices,
whitening and the Lawson-Hanson kernel ``cone_jit.cone_features_batch`` without
materialising the (n, m, 6) vertices; bit-identical to the general route through
``wrenches_from_generators`` and ``cone_mahalanobis``, which answers the cases the kernel does
not certify). :func:`compute_evidence` also returns the vertices, as an :class:`Evidence`
record (what the rules that keep per-observation state consume).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.evidence_jit import _vertices_batch
from poke_gym.belief.hull_generators import HullGenerators, hull_generators
from poke_gym.belief.nearest import active_set, cone_mahalanobis
from poke_gym.belief.nearest import distance as _dist
from poke_gym.belief.nearest.cone_jit import cone_features_batch
from poke_gym.belief.nearest.qp_fallback import nnls_certified
from poke_gym.belief.observation import Observation
from poke_gym.belief.wrench_gaussian import Gaussian, gaussian_part
from poke_gym.mechanics.wrench import wrenches_from_generators

__all__ = ["Evidence", "capped_log_lik", "compute_evidence", "profile_log_lik",
           "profile_log_lik_warm"]


@dataclass(frozen=True)
class Evidence:
    """What one observation says about each of ``n`` particles.

    All wrenches are on the object, in the world frame, torque about the particle's own centre
    of mass (the world point ``p + R c_k``); force in N, torque in N m.

    Attributes
    ----------
    wrench : (n, 6) table wrench implied by Newton-Euler for each particle (force, torque).
    cov : (n, 6, 6) covariance of ``wrench`` (force, contact-point and kinematic noise and
        the observation's model error, linearised per particle, plus the filter's jitter
        floor); N^2, N^2 m, N^2 m^2.
    vertices : (n, m, 6) vertices of each particle's support wrench hull for unit normal
        force (``support_wrench_hull_batch``); the table wrench must lie in ``N * conv(vertices)``
        for some normal force ``N >= 0`` (N).
    d2_min : (n,) squared Mahalanobis distance from ``wrench`` to the nearest point of the
        cone ``{N h : N >= 0, h in conv(vertices)}`` (the profile over the pressure
        distribution and the normal force; dimensionless).
    normal_force : (n,) the normal force N (N) at that nearest point.
    log_norm : (n,) ``-0.5 * log det(2 pi S)``, the Gaussian normaliser of the noise
        covariance ``S`` (``cov`` without the observation's model error).
    log_lik_max : (n,) profile log-likelihood ``log_norm - min(d2_min, d2_cap) / 2``.
    motion : the observation's motion case (``Observation.motion``).
    index : position of the observation in the filter's history (0 = first).
    d2_cap : the observation's ``Observation.d2_cap`` (inf: no cap).
    """

    wrench: NDArray[np.float64]
    cov: NDArray[np.float64]
    vertices: NDArray[np.float64]
    d2_min: NDArray[np.float64]
    normal_force: NDArray[np.float64]
    log_norm: NDArray[np.float64]
    log_lik_max: NDArray[np.float64]
    motion: str
    index: int
    d2_cap: float = float("inf")

    @property
    def n(self) -> int:
        """Number of particles the record describes."""
        return int(self.d2_min.shape[0])


def capped_log_lik(log_norm: NDArray[np.float64], d2: NDArray[np.float64],
                   d2_cap: float) -> NDArray[np.float64]:
    """The profile log-likelihood ``log_norm - min(d2, d2_cap) / 2`` (``Observation.d2_cap``;
    inf: no cap). The compiled history scoring computes the same inline.

    Raises
    ------
    ValueError
        If a distance or the result is not finite (a capped infinite distance too).
    """
    loglik = log_norm - 0.5 * np.minimum(d2, d2_cap)
    if not (np.all(np.isfinite(d2)) and np.all(np.isfinite(loglik))):
        raise ValueError("compute_evidence: non-finite likelihood (check the observation)")
    return loglik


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
    jitter, length : see :func:`~poke_gym.belief.wrench_gaussian.jitter_floor`.
    generators : the observation's
        :func:`~poke_gym.belief.hull_generators.hull_generators` if already built.
    gaussian : the :func:`~poke_gym.belief.wrench_gaussian.gaussian_part` for these
        particles if already computed.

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
    if not np.all(np.isfinite(verts)):
        raise ValueError("compute_evidence: non-finite likelihood (check the observation)")
    loglik = capped_log_lik(g.log_norm, d2, obs.d2_cap)
    return Evidence(
        wrench=g.wrench, cov=g.cov, vertices=verts, d2_min=d2, normal_force=normal,
        log_norm=g.log_norm, log_lik_max=loglik, motion=obs.motion, index=int(index),
        d2_cap=obs.d2_cap,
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
    jitter, length : see :func:`~poke_gym.belief.wrench_gaussian.jitter_floor`.
    generators : the observation's :func:`~poke_gym.belief.hull_generators.hull_generators`.
    gaussian : the :func:`~poke_gym.belief.wrench_gaussian.gaussian_part` for these
        particles if already computed.

    Returns
    -------
    log_lik_max : (n,) profile log-likelihood (``log_norm - min(d2_min, obs.d2_cap) / 2``).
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
    return capped_log_lik(g.log_norm, d2, obs.d2_cap), d2, active


def _vertices(features: NDArray[np.float64], com: NDArray[np.float64],
              mus: NDArray[np.float64]) -> NDArray[np.float64]:
    """``wrenches_from_generators(features, com, mus)`` (n, m, 6), bit for bit, written row
    by row by a compiled loop (the same expressions) after the same checks (for bad input
    ``wrenches_from_generators`` raises its errors)."""
    if features.ndim != 2 or features.shape[1] != 5 or com.ndim != 2 \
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
    :func:`profile_log_lik_warm`). None when ``_cone_d2`` must do the whole batch (a
    non-finite input, a covariance the whitener refuses, or a fallback solver failing,
    after which ``_cone_d2`` redoes every case on its own)."""
    n = com.shape[0]
    if cov.shape != (n, 6, 6) or point.shape != (n, 6) or features.shape[1] != 5:
        return None
    if not (np.all(np.isfinite(com)) and np.all(np.isfinite(mus)) and np.all(mus >= 0.0)
            and np.all(np.isfinite(point))):
        return None
    # a NaN or inf anywhere in a covariance reaches a Cholesky pivot, so the whitener
    # refuses it (status 2): no separate finiteness pass over the (n, 6, 6) array
    wt, status = active_set.whitener_batch(cov, _dist._SYMMETRY_RTOL, _dist._SINGULAR_RTOL)
    if np.any(status != 0):
        return None
    m = features.shape[0]
    cap = 3 * m + 20 if _dist._MAX_MAJOR is None else _dist._MAX_MAJOR
    warm = _NO_START if start is None or m - 1 > _MAX_WARM_INDEX else np.ascontiguousarray(
        start, dtype=np.int16)
    d2, weights, ok, active = cone_features_batch(
        np.ascontiguousarray(np.asarray(features, dtype=np.float64).T),
        np.ascontiguousarray(com, dtype=np.float64), np.ascontiguousarray(mus),
        np.ascontiguousarray(point, dtype=np.float64), wt, active_set.RTOL, active_set.ATOL,
        active_set.LOOSE_RTOL, active_set.LOOSE_ATOL, cap, float(_dist._MAX_WHITENED), warm,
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
