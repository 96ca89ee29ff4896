"""The particles a decision simulates: a few representatives of the belief.

The most plausible particle, then the extremes of the likelihood region in mass and friction,
then the next most plausible ones (:func:`representatives`); with the rest check, chosen among
the candidates of :func:`rest_pool` with which the object stays at rest where it now rests
(:meth:`poke_gym.sim.preview.PushPreview.resting`): a particle whose centre of mass makes the
resting object fall over contradicts what the env already shows. Their possibility among
themselves (:func:`contour`) weighs the predictions.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES
from poke_gym.belief.chi2 import chi2_quantile
from poke_gym.sim.preview import PushPreview

__all__ = ["choose_representatives", "contour", "representatives", "rest_pool"]

_MASS, _MU = PARAMETER_NAMES.index("mass"), PARAMETER_NAMES.index("mu")


def representatives(log_lik: NDArray[np.float64], theta: NDArray[np.float64], k: int,
                    level: float = 0.95, ll_max: float | None = None) -> NDArray[np.intp]:
    """Indices of ``k`` representative particles.

    The most plausible particle first, then the particles of the likelihood region
    (``-2 (l - l_max) <= chi2_11(level)``) with the lowest and highest mass and friction,
    then the next most plausible ones; no index twice.

    Parameters
    ----------
    log_lik : (n,) cumulative profile log-likelihoods.
    theta : (n, 11) particle parameters (kg, m, -, kg m^2).
    k : how many (>= 1).
    level : credibility level of the region.
    ll_max : the region's reference log-likelihood (default ``max(log_lik)``); pass the whole
        belief's maximum when ``log_lik`` is a subset of it, so that the extremes come from the
        belief's region (if no particle of the subset lies in it, only the plausibility order
        is used).

    Returns
    -------
    (min(k, n),) int indices.
    """
    ll = np.asarray(log_lik, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    if ll.ndim != 1 or th.shape != (ll.size, 11) or not np.all(np.isfinite(ll)):
        raise ValueError("representatives: need finite log_lik (n,) and theta (n, 11)")
    if int(k) < 1:
        raise ValueError("representatives: k must be >= 1")
    order = np.argsort(-ll, kind="stable")
    top = float(ll.max()) if ll_max is None else float(ll_max)
    region = np.flatnonzero(ll >= top - 0.5 * chi2_quantile(level, 11))
    picks = [int(order[0])]
    for col in (_MASS, _MU) if region.size else ():
        vals = th[region, col]
        picks += [int(region[np.argmin(vals)]), int(region[np.argmax(vals)])]
    picks += [int(i) for i in order]
    out: list[int] = []
    for i in picks:
        if i not in out:
            out.append(i)
        if len(out) == int(k):
            break
    return np.asarray(out, dtype=np.intp)


def rest_pool(log_lik: NDArray[np.float64], theta: NDArray[np.float64], size: int = 8,
              level: float = 0.95) -> NDArray[np.intp]:
    """Candidates for the representatives: the ``size`` most plausible particles, then the
    ``size`` lowest and highest in mass and in friction of the likelihood region; no index
    twice, in that order.

    Parameters
    ----------
    log_lik, theta, level : as in :func:`representatives`.
    size : particles per group (>= 1).

    Returns
    -------
    (m,) int indices, ``1 <= m <= 5 size``.
    """
    if int(size) < 1:
        raise ValueError(f"rest_pool: size must be >= 1, got {size}")
    ll = np.asarray(log_lik, dtype=np.float64)
    th = np.asarray(theta, dtype=np.float64)
    order = np.argsort(-ll, kind="stable")
    region = np.flatnonzero(ll >= ll.max() - 0.5 * chi2_quantile(level, 11))
    groups = [order[:size]]
    for col in (_MASS, _MU):
        by = region[np.argsort(th[region, col], kind="stable")]
        groups += [by[:size], by[::-1][:size]]
    out: list[int] = []
    for i in np.concatenate(groups):
        if int(i) not in out:
            out.append(int(i))
    return np.asarray(out, dtype=np.intp)


def choose_representatives(log_lik: NDArray[np.float64], theta: NDArray[np.float64], k: int,
                           level: float, preview: PushPreview | None = None,
                           rest_steps: int = 50) -> tuple[NDArray[np.intp], int, float]:
    """:func:`representatives`, among the resting particles of :func:`rest_pool` (8 per group)
    when a ``preview`` is given for the rest check (all particles if none of the pool rests).

    Parameters
    ----------
    log_lik, theta, k, level : as in :func:`representatives`.
    preview : the decision's preview (its start is the resting pose), or None: no rest check.
    rest_steps : steps of the rest check (tip held, no push).

    Returns
    -------
    The (k,) indices, and the rest check's MuJoCo steps and wall time, s.
    """
    ll = np.asarray(log_lik, dtype=np.float64)
    if preview is None:
        return representatives(ll, theta, k, level), 0, 0.0
    pool = rest_pool(ll, theta, 8, level)
    t0 = time.perf_counter()
    calm = pool[preview.resting(theta[pool], rest_steps)]
    cost = (int(pool.size * rest_steps), time.perf_counter() - t0)
    if calm.size == 0:
        return representatives(ll, theta, k, level), *cost
    picked = representatives(ll[calm], theta[calm], k, level, ll_max=float(ll.max()))
    return calm[picked], *cost


def contour(log_lik: NDArray[np.float64]) -> NDArray[np.float64]:
    """(k,) possibility of particles among themselves: their relative likelihood, max 1."""
    pi = np.exp(log_lik - log_lik.max())
    return pi / pi.max()
