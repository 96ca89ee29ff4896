"""Particle maintenance: resample-move SMC with likelihood tempering.

Resample-move (Gilks and Berzuini 2001): when the effective sample size of the weights falls,
resample and rejuvenate the copies with MCMC moves that leave the current target invariant.
Tempering (Del Moral, Doucet and Jasra 2006): a new observation's log-likelihood enters in
stages ``beta_0 = 0 < beta_1 < ... < 1``, each the largest step that keeps the ESS above a
threshold, found by bisection. The moves are random-walk Metropolis in the particle
coordinates (:mod:`poke_gym.belief.particles`) with the population's covariance as proposal
shape and an adaptive scale; a proposal outside the prior's support is rejected, and the
acceptance ratio is the likelihood ratio times the prior density ratio (the prior is uniform in
those coordinates except mu, uniform in mu: ``Prior.log_density``). Log space throughout.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "RandomWalkKernel",
    "de_partners",
    "effective_sample_size",
    "next_increment",
    "normalised_weights",
    "systematic_resample",
]


def normalised_weights(log_w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Normalised weights from log weights (max-shifted, no overflow).

    Parameters
    ----------
    log_w : (n,) finite log weights.

    Returns
    -------
    (n,) non-negative, summing to 1.
    """
    lw = np.asarray(log_w, dtype=np.float64)
    if lw.ndim != 1 or lw.size == 0 or not np.all(np.isfinite(lw)):
        raise ValueError("normalised_weights: need a non-empty finite (n,) array")
    w = np.exp(lw - lw.max())
    return w / w.sum()


def effective_sample_size(log_w: NDArray[np.float64]) -> float:
    """Kish's effective sample size ``1 / sum w_i^2`` of normalised weights."""
    w = normalised_weights(log_w)
    return float(1.0 / np.sum(w * w))


def next_increment(
    log_w: NDArray[np.float64],
    delta: NDArray[np.float64],
    remaining: float,
    target_ess: float,
    tol: float = 1e-10,
) -> float:
    """Largest tempering step ``d <= remaining`` with ``ESS(log_w + d delta) >= target_ess``.

    Parameters
    ----------
    log_w : (n,) current log weights.
    delta : (n,) the log-likelihood being tempered in.
    remaining : how much of ``delta`` is still to enter, in (0, 1].
    target_ess : ESS threshold (particles).
    tol : bisection tolerance on ``d``.

    Returns
    -------
    The step, in (0, remaining]; at least a tiny positive step even when one particle
    dominates, so the tempering always advances.
    """
    if effective_sample_size(log_w + remaining * delta) >= target_ess:
        return float(remaining)
    lo, hi = 0.0, float(remaining)
    while hi - lo > tol * max(1.0, remaining):
        mid = 0.5 * (lo + hi)
        if effective_sample_size(log_w + mid * delta) >= target_ess:
            lo = mid
        else:
            hi = mid
    return max(lo, min(remaining, 1e3 * tol))


def systematic_resample(log_w: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.intp]:
    """Systematic resampling indices.

    Parameters
    ----------
    log_w : (n,) log weights.
    rng : the random generator (one uniform draw).

    Returns
    -------
    (n,) sorted int indices.
    """
    w = normalised_weights(log_w)
    n = w.size
    edges = np.cumsum(w)
    edges[-1] = 1.0
    u = (rng.uniform() + np.arange(n)) / n
    return np.searchsorted(edges, u, side="right").astype(np.intp)


def de_partners(n: int, rng: np.random.Generator) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Two distinct partners for every particle, both different from it (ter Braak 2006).

    A differential-evolution step ``gamma (z_a - z_b)`` is symmetric given the rest of the
    population only if neither ``a`` nor ``b`` is the moving particle itself.

    Parameters
    ----------
    n : population size (>= 3).
    rng : the random generator (two integer draws of size n).

    Returns
    -------
    a, b : (n,) int indices with ``a[i] != i``, ``b[i] != i`` and ``a[i] != b[i]``.
    """
    if n < 3:
        raise ValueError(f"de_partners: need at least 3 particles, got {n}")
    i = np.arange(n)
    ra = rng.integers(1, n, size=n)  # offsets in 1..n-1: a != i
    rb = rng.integers(1, n - 1, size=n)  # 1..n-2, then skip ra: b != i and b != a
    rb = rb + (rb >= ra)
    return ((i + ra) % n).astype(np.intp), ((i + rb) % n).astype(np.intp)


ScoreFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
"""``score(z (k, 11), threshold (k,)) -> (k,) log target`` of proposals inside the prior's
support. A proposal is accepted iff its value exceeds its threshold, so ``score`` may return
any value ``<= threshold`` (e.g. ``-inf``) for a proposal it has proved to fall below it
(early rejection) without finishing its evaluation."""


@dataclass
class RandomWalkKernel:
    """Adaptive random-walk Metropolis on the particle coordinates.

    Each sweep proposes, per particle, either a Gaussian step with the population's covariance
    times ``scale`` times a random factor from ``(1/3, 1, 3)`` (several scales at once:
    a ridge needs small steps across and large ones along), or, for a ``de_fraction`` share,
    a differential-evolution step ``gamma (z_a - z_b)`` between two other random particles
    plus a little noise (ter Braak 2006), which follows the local shape of a curved or
    elongated population. Both proposals are symmetric given the rest of the population.

    Attributes
    ----------
    scale : multiplier of the population covariance's square root (starts at
        ``2.38 / sqrt(d)``), adapted towards ``target_acceptance``.
    target_acceptance : the acceptance rate the scale adapts to.
    floor : (d,) minimum proposal standard deviation per coordinate (particle coordinates),
        so a collapsed population can still move.
    last_acceptance : acceptance rate of the last sweep.
    """

    scale: float
    floor: NDArray[np.float64]
    target_acceptance: float = 0.25
    last_acceptance: float = float("nan")
    de_fraction: float = 0.5
    """Share of proposals that are differential-evolution moves (the rest random walk)."""

    def proposal_chol(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Cholesky factor (d, d) of the proposal covariance from population ``z`` (n, d)."""
        d = z.shape[1]
        cov = np.cov(z, rowvar=False) if z.shape[0] > 1 else np.zeros((d, d))
        cov = np.atleast_2d(cov) + np.diag(self.floor**2)
        try:
            return self.scale * np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            return self.scale * np.diag(np.sqrt(np.diag(cov)))

    def sweep(
        self,
        z: NDArray[np.float64],
        log_target: NDArray[np.float64],
        score: ScoreFn,
        inside: Callable[[NDArray[np.float64]], NDArray[np.bool_]],
        rng: np.random.Generator,
        active: NDArray[np.bool_] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
        """One Metropolis sweep over all particles (or the ``active`` ones).

        Parameters
        ----------
        z : (n, d) current particles.
        log_target : (n,) their log target values.
        score : evaluates the log target of proposals (see ``ScoreFn``).
        inside : prior support test, (n, d) -> (n,) bool (False also for a particle that is
            not to move this sweep).
        rng : the random generator (normals then uniforms, fixed order, for every particle
            whether it moves or not).
        active : (n,) bool, the particles that move this sweep (``inside`` refuses the
            others' proposals); the acceptance rate and the scale's adaptation are theirs.
            None: all.

        Returns
        -------
        new_z (n, d), new_log_target (n,), accepted (n,) bool, valid (n,) bool (proposal inside
        the support, hence scored: ``score`` saw ``proposals[valid]`` in order). New arrays;
        inputs untouched.
        """
        n, d = z.shape
        chol = self.proposal_chol(z)
        factor = np.array([1.0 / 3.0, 1.0, 3.0])[rng.integers(0, 3, size=n)]
        step = factor[:, None] * (rng.standard_normal((n, d)) @ chol.T)
        a_idx, b_idx = de_partners(n, rng)
        gamma = (2.38 / np.sqrt(2.0 * d)) * np.where(rng.uniform(size=n) < 0.1, 1.0 / 0.84,
                                                     self.scale / 0.72)
        de_step = gamma[:, None] * (z[a_idx] - z[b_idx]) + 1e-2 * (
            rng.standard_normal((n, d)) @ chol.T)
        use_de = rng.uniform(size=n) < self.de_fraction
        prop = z + np.where(use_de[:, None], de_step, step)
        log_u = np.log(rng.uniform(size=n))
        threshold = log_target + log_u  # accept iff new target > current + log u
        valid = inside(prop)
        new_t = np.full(n, -np.inf)
        if np.any(valid):
            new_t[valid] = score(prop[valid], threshold[valid])
        accept = valid & np.isfinite(new_t) & (new_t > threshold)
        z_new = np.where(accept[:, None], prop, z)
        t_new = np.where(accept, new_t, log_target)
        rate = float(np.mean(accept if active is None else accept[active]))
        self.last_acceptance = rate
        # Robbins-Monro style adaptation of the scale (bounded steps).
        self.scale = float(np.clip(self.scale * np.exp(rate - self.target_acceptance), 1e-3, 10.0))
        return z_new, t_new, accept, valid
