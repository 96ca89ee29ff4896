"""The cheap part of the evidence: each particle's implied table wrench and its Gaussian.

Newton-Euler about each particle's own COM (the formulas of
``poke_gym.mechanics.newton_euler.implied_table_wrench``) gives the table wrench a particle
implies and its linearised covariance; a diagonal floor (:func:`jitter_floor`) keeps it proper.
One compiled pass over the particles (``evidence_jit._gaussian_batch``) computes wrench,
covariance and the noise's log-determinant (by Cholesky), equal to ``implied_table_wrench``
plus ``slogdet`` to round-off (tests/test_belief_filter.py compares them).
:func:`gaussian_stack` does the same for a whole stored history in one compiled call, its
observations' inputs stacked once (:class:`StackedInputs`, what the filter's Metropolis moves
score against).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.evidence_jit import _gaussian_batch, _gaussian_stack
from poke_gym.belief.observation import GRAVITY, Observation, has_model_error
from poke_gym.belief.particles import N_PARAMS, inertia_matrix

__all__ = ["Gaussian", "StackedInputs", "gaussian_part", "gaussian_parts", "gaussian_stack",
           "jitter_floor"]

_LOG_2PI = float(np.log(2.0 * np.pi))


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

    Raises
    ------
    ValueError
        For malformed or non-finite particles, or a covariance that is not positive definite.
    """
    return gaussian_parts([obs], z, jitter, length, inertia=inertia)[0]


def gaussian_parts(observations: Sequence[Observation], z: NDArray[np.float64], jitter: float,
                   length: float, inertia: NDArray[np.float64] | None = None) -> list[Gaussian]:
    """:func:`gaussian_part` of several observations for the same particles, bit for bit.

    What depends on the particles alone (the masses, the body-frame COMs, the inertia
    matrices and their checks) is prepared once for all the observations; each observation
    is then one pass of the compiled kernel.

    Parameters
    ----------
    observations : the observations.
    z : (n, 11) particle coordinates.
    jitter, length : see :func:`jitter_floor`.
    inertia : (n, 3, 3) ``inertia_matrix(z)`` if already computed (kg m^2, body frame).

    Returns
    -------
    One :class:`Gaussian` per observation, in order.

    Raises
    ------
    ValueError
        As :func:`gaussian_part`.
    """
    mass, com_b, ib = _particle_inputs(z, inertia)
    out = []
    for obs in observations:
        wrench, cov, com, logdet, ok = _gaussian_batch(
            mass, com_b, ib,
            *(np.ascontiguousarray(getattr(obs, name), dtype=np.float64) for name in _FIELDS),
            float(GRAVITY), jitter_floor(obs, jitter, length),
            np.ascontiguousarray(obs.force_model_cov, dtype=np.float64),
            np.ascontiguousarray(obs.kinematics_model_cov, dtype=np.float64),
            has_model_error(obs))
        if not np.all(ok):
            raise ValueError("compute_evidence: a wrench covariance is not positive definite")
        out.append(Gaussian(wrench=wrench, cov=cov, com=com,
                            log_norm=-0.5 * (6 * _LOG_2PI + logdet)))
    return out


_FIELDS = ("rotation", "position", "omega", "alpha", "acceleration", "force", "contact_point",
           "force_cov", "kinematics_cov", "contact_cov")
"""The observation arrays the compiled kernel reads, in its argument order."""


def _particle_inputs(z: NDArray[np.float64], inertia: NDArray[np.float64] | None
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Masses (n,), body-frame COMs (n, 3) and inertia matrices (n, 3, 3) of particles ``z``
    (n, 11), checked (the errors of :func:`gaussian_part`)."""
    z = np.asarray(z, dtype=np.float64)
    if z.ndim != 2 or z.shape[1] != N_PARAMS:
        raise ValueError(f"gaussian_part: z must be (n, {N_PARAMS}) particle coordinates, got "
                         f"{z.shape}")
    inertia = inertia_matrix(z) if inertia is None else inertia
    mass = np.exp(z[:, 0])
    if np.shape(inertia) != (z.shape[0], 3, 3):
        raise ValueError(f"gaussian_part: inertia must be ({z.shape[0]}, 3, 3), got "
                         f"{np.shape(inertia)}")
    if not (np.all(np.isfinite(mass)) and np.all(mass > 0) and np.all(np.isfinite(z[:, 1:4]))
            and np.all(np.isfinite(inertia))):
        raise ValueError("gaussian_part: the particles' mass, COM or inertia is not finite "
                         "(or a mass is not > 0)")
    return mass, np.ascontiguousarray(z[:, 1:4]), np.ascontiguousarray(inertia,
                                                                         dtype=np.float64)


@dataclass(frozen=True)
class StackedInputs:
    """The kernel's inputs of T observations, stacked along a first axis (world frame, SI).

    Attributes
    ----------
    arrays : the observations' arrays in ``_FIELDS`` order, each (T, ...) (rotation
        (T, 3, 3), position (T, 3), ..., contact_cov (T, 3, 3)).
    floor : (T, 6) the :func:`jitter_floor` of each observation.
    force_model_cov : (T, 3, 3), kinematics_model_cov : (T, 6, 6) the model errors.
    model : (T,) bool, whether each observation has a model error.
    """

    arrays: tuple[NDArray[np.float64], ...]
    floor: NDArray[np.float64]
    force_model_cov: NDArray[np.float64]
    kinematics_model_cov: NDArray[np.float64]
    model: NDArray[np.bool_]

    @classmethod
    def of(cls, observations: Sequence[Observation], jitter: float,
           length: float) -> StackedInputs:
        """The stacked inputs of ``observations`` (at least one) with the filter's
        ``jitter`` and ``length`` (:func:`jitter_floor`)."""
        obs = list(observations)
        return cls(
            arrays=tuple(np.stack([np.asarray(getattr(o, f), dtype=np.float64) for o in obs])
                         for f in _FIELDS),
            floor=np.stack([jitter_floor(o, jitter, length) for o in obs]),
            force_model_cov=np.stack([np.asarray(o.force_model_cov, dtype=np.float64)
                                      for o in obs]),
            kinematics_model_cov=np.stack([np.asarray(o.kinematics_model_cov, dtype=np.float64)
                                           for o in obs]),
            model=np.array([has_model_error(o) for o in obs], dtype=np.bool_))

    def __len__(self) -> int:
        return int(self.model.shape[0])

    def extended(self, other: StackedInputs) -> StackedInputs:
        """These observations followed by ``other``'s."""
        return StackedInputs(
            arrays=tuple(np.concatenate([a, b]) for a, b in zip(self.arrays, other.arrays,
                                                                strict=True)),
            floor=np.concatenate([self.floor, other.floor]),
            force_model_cov=np.concatenate([self.force_model_cov, other.force_model_cov]),
            kinematics_model_cov=np.concatenate([self.kinematics_model_cov,
                                                 other.kinematics_model_cov]),
            model=np.concatenate([self.model, other.model]))


def gaussian_stack(inputs: StackedInputs, z: NDArray[np.float64],
                   inertia: NDArray[np.float64] | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                              NDArray[np.float64]]:
    """:func:`gaussian_parts` of T stacked observations in one compiled call, bit for bit.

    Parameters
    ----------
    inputs : the observations' stacked inputs (:meth:`StackedInputs.of`).
    z : (n, 11) particle coordinates.
    inertia : (n, 3, 3) ``inertia_matrix(z)`` if already computed (kg m^2, body frame).

    Returns
    -------
    wrench (T, n, 6), cov (T, n, 6, 6), com (T, n, 3), log_norm (T, n): observation t's
    :class:`Gaussian` fields in row t.

    Raises
    ------
    ValueError
        As :func:`gaussian_part`.
    """
    mass, com_b, ib = _particle_inputs(z, inertia)
    wrench, cov, com, logdet, ok = _gaussian_stack(
        mass, com_b, ib, *inputs.arrays, float(GRAVITY), inputs.floor, inputs.force_model_cov,
        inputs.kinematics_model_cov, inputs.model)
    if not np.all(ok):
        raise ValueError("compute_evidence: a wrench covariance is not positive definite")
    return wrench, cov, com, -0.5 * (6 * _LOG_2PI + logdet)
