"""Metropolis proposals scored against the whole stored history, with exact early rejection.

``log L_t <= log_norm_t`` (the squared distance is >= 0), so ``sum_t w_t log_norm_t - sum_{t
done} w_t min(d2_t, cap_t) / 2`` (``cap_t`` the observation's ``d2_cap``) bounds a proposal's
target from above; a proposal is dropped as soon as
that bound falls to its threshold (it would be rejected anyway), the observations taken in a
given order (the filter's: the most discriminating first).

:func:`score_history` is that loop in one compiled call per sweep
(:func:`~poke_gym.belief.nearest.history_jit.cone_history`) over the observations' inputs
stacked once (:class:`HistoryStack`), with the answers, bit for bit, of the loop that calls
:func:`~poke_gym.belief.evidence.profile_log_lik_warm` observation by observation: the
observations the compiled loop hands back (uncertified cases, refused covariances,
non-finite values) are finished here through the same general path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.evidence import capped_log_lik, profile_log_lik_warm
from poke_gym.belief.hull_generators import HullGenerators
from poke_gym.belief.nearest import active_set, cone_mahalanobis
from poke_gym.belief.nearest import distance as _dist
from poke_gym.belief.nearest.history_jit import DONE, UNCERTIFIED, cone_history
from poke_gym.belief.observation import Observation
from poke_gym.belief.particles import inertia_matrix
from poke_gym.belief.wrench_gaussian import Gaussian, StackedInputs, gaussian_stack
from poke_gym.mechanics.wrench import wrenches_from_generators

__all__ = ["HistoryStack", "score_history"]

_MAX_WARM_INDEX = int(np.iinfo(np.int16).max)
"""Largest generator index the int16 warm-start sets hold (``evidence._MAX_WARM_INDEX``)."""


@dataclass(frozen=True)
class HistoryStack:
    """A stored history's inputs to the compiled scoring, stacked once.

    Attributes
    ----------
    observations : the T observations, in order (the stack is valid for a history that
        starts with these very objects).
    key : ``(jitter, length)`` the Gaussian floors were computed with.
    inputs : the observations' Gaussian inputs (:class:`StackedInputs`).
    features : (5, M) every observation's generator features transposed, observation t's
        in columns ``offsets[t]:offsets[t + 1]``.
    offsets : (T + 1,) int64.
    caps : (T,) the observations' ``d2_cap``.
    """

    observations: tuple[Observation, ...]
    key: tuple[float, float]
    inputs: StackedInputs
    features: NDArray[np.float64]
    offsets: NDArray[np.int64]
    caps: NDArray[np.float64]

    @classmethod
    def of(cls, observations: Sequence[Observation], generators: Sequence[HullGenerators],
           jitter: float, length: float) -> HistoryStack:
        """The stack of ``observations`` (at least one) and their ``generators``."""
        feats = [np.asarray(g.features, dtype=np.float64).T for g in generators]
        sizes = [f.shape[1] for f in feats]
        return cls(observations=tuple(observations), key=(float(jitter), float(length)),
                   inputs=StackedInputs.of(observations, jitter, length),
                   features=np.ascontiguousarray(np.concatenate(feats, axis=1)),
                   offsets=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
                   caps=np.array([o.d2_cap for o in observations], dtype=np.float64))

    def covers(self, history: Sequence[Observation], key: tuple[float, float]) -> int:
        """How many of ``history``'s first observations this stack holds (-1 if it holds
        others or was built with another ``key``)."""
        n = len(self.observations)
        if key != self.key or n > len(history):
            return -1
        same = zip(self.observations, history[:n], strict=True)
        return n if all(a is b for a, b in same) else -1

    def updated(self, history: Sequence[Observation], generators: Sequence[HullGenerators],
                jitter: float, length: float) -> HistoryStack:
        """The stack of ``history`` (non-empty): this one, extended by the observations it
        lacks, or rebuilt."""
        key = (float(jitter), float(length))
        n = self.covers(history, key)
        if n == len(history):
            return self
        if n <= 0:
            return HistoryStack.of(history, generators, jitter, length)
        more = HistoryStack.of(history[n:], generators[n:], jitter, length)
        return HistoryStack(
            observations=tuple(history), key=key,
            inputs=self.inputs.extended(more.inputs),
            features=np.ascontiguousarray(np.concatenate([self.features, more.features],
                                                         axis=1)),
            offsets=np.concatenate([self.offsets, self.offsets[-1] + more.offsets[1:]]),
            caps=np.concatenate([self.caps, more.caps]))


def score_history(
    stack: HistoryStack, history: Sequence[Observation], generators: Sequence[HullGenerators],
    zv: NDArray[np.float64], thr: NDArray[np.float64], w: NDArray[np.float64],
    order: NDArray[np.intp], sets: NDArray[np.int16], jitter: float, length: float,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Per-observation log-likelihoods of proposals, with exact early rejection.

    Parameters
    ----------
    stack : the history's stack (:meth:`HistoryStack.updated`).
    history, generators : the T stored observations and their hull generators.
    zv : (k, 11) proposals (particle coordinates).
    thr : (k,) their acceptance thresholds on ``per @ w``.
    w : (T,) the observations' weights in the target.
    order : (T,) the order the observations are evaluated in.
    sets : (k, T, 6) int16 warm-start active sets; receives, in place, the final sets of
        every solve done here (the others are left as they were).
    jitter, length : the Gaussian floor's (see ``wrench_gaussian.jitter_floor``).

    Returns
    -------
    per : (k, T) log-likelihoods (``log_norm`` where not evaluated).
    alive : (k,) the proposals whose rows are complete (the others are rejected).

    Raises
    ------
    ValueError
        For a non-finite likelihood or a covariance that is not positive definite.
    """
    k = zv.shape[0]
    wrench, cov, com, log_norm = gaussian_stack(stack.inputs, zv, inertia_matrix(zv))
    per = np.ascontiguousarray(log_norm.T)
    bound = per @ w
    alive = bound > thr
    mus = np.exp(zv[:, 4])
    sizes = np.diff(stack.offsets)
    caps = 3 * sizes + 20 if _dist._MAX_MAJOR is None else np.full_like(sizes, _dist._MAX_MAJOR)
    dcap = stack.caps
    tol = np.array([active_set.RTOL, active_set.ATOL, active_set.LOOSE_RTOL,
                    active_set.LOOSE_ATOL])
    rows, d2 = np.empty(k, dtype=np.int64), np.empty(k)
    ok, act = np.empty(k, dtype=np.bool_), np.empty((k, 6), dtype=np.int16)
    thr = np.ascontiguousarray(thr, dtype=np.float64)
    w = np.ascontiguousarray(w, dtype=np.float64)
    order = np.ascontiguousarray(order, dtype=np.int64)
    j = 0
    while True:
        j, code, nr = cone_history(
            stack.features, stack.offsets, caps, dcap, com, mus, wrench, cov, log_norm, order, j,
            per, bound, alive, thr, w, sets, tol, float(_dist._MAX_WHITENED),
            _dist._SYMMETRY_RTOL, _dist._SINGULAR_RTOL, _MAX_WARM_INDEX, rows, d2, ok, act)
        if code == DONE:
            return per, alive
        t, r = int(order[j]), rows[:nr].copy()
        done = None
        if code == UNCERTIFIED:
            done = _finish_uncertified(generators[t], com[t, r], mus[r], wrench[t, r],
                                       cov[t, r], log_norm[t, r], d2[:nr].copy(),
                                       ok[:nr].copy(), act[:nr].copy(), dcap[t])
        if done is None:  # the general path, as profile_log_lik_warm takes it
            g = Gaussian(wrench=wrench[t, r], cov=cov[t, r], com=com[t, r],
                         log_norm=log_norm[t, r])
            done = profile_log_lik_warm(history[t], zv[r], jitter, length,
                                        generators=generators[t], gaussian=g,
                                        start=sets[r, t])
        loglik, dist, final = done
        sets[r, t] = final
        per[r, t] = loglik
        bound[r] -= 0.5 * w[t] * np.minimum(dist, dcap[t])  # what per[r, t] counts
        alive[r] = bound[r] > thr[r]
        j += 1


def _finish_uncertified(
    gen: HullGenerators, com: NDArray[np.float64], mus: NDArray[np.float64],
    point: NDArray[np.float64], cov: NDArray[np.float64], log_norm: NDArray[np.float64],
    d2: NDArray[np.float64], ok: NDArray[np.bool_], act: NDArray[np.int16],
    d2_cap: float = float("inf"),
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int16]] | None:
    """One observation's rows after the compiled solves: the cases the kernel did not
    certify by the general path (``cone_mahalanobis``), as ``evidence._fused_cone_d2`` does;
    None if that path gives up on them (the whole observation is then redone the general
    way). Returns ``(loglik, d2, active sets)``, the log-likelihood counting
    ``min(d2, d2_cap)`` (``Observation.d2_cap``)."""
    bad = np.flatnonzero(~ok)
    verts = wrenches_from_generators(gen.features, com[bad], mus[bad])
    try:
        d2_bad, _ = cone_mahalanobis(verts, point[bad], cov[bad], return_weights=True)
    except RuntimeError:
        return None
    d2[bad] = d2_bad
    d2 = np.maximum(d2, 0.0)
    return capped_log_lik(log_norm, d2, d2_cap), d2, act
