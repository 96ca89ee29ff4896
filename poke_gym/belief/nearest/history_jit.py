"""Compiled (numba) scoring of particles against a stored history, with early rejection.

:func:`cone_history` is the loop of ``Maintenance._score`` (the filter's Metropolis
proposals, each scored against every stored observation, the most discriminating first) in
one compiled call: per observation, the proposals still alive are whitened
(``linalg_jit.whitener_batch``) and solved (``cone_jit.cone_features_batch``) exactly as
``evidence.profile_log_lik_warm`` does for them, then their log-likelihood, bound and
warm-start sets are updated with the same operations. An observation at which that path
would leave the fused kernel (a case the kernel does not certify, a covariance the whitener
refuses, a non-finite input or likelihood) is handed back to Python, which finishes it the
general way and calls again from the next observation: the answers are those of the
observation-by-observation loop, bit for bit.

Kernels are compiled on first use and cached on disk (``cache=True``); see
:mod:`~poke_gym.belief.nearest` for how the cache follows the kernels this file calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from poke_gym.belief.nearest.cone_jit import cone_features_batch
from poke_gym.belief.nearest.linalg_jit import whitener_batch

DONE, UNCERTIFIED, GENERAL = 0, 1, 2
"""Return codes of :func:`cone_history`: every observation done; stopped at an observation
with uncertified cases (their ``ok`` False in the buffers); stopped before an observation the
general path must do whole."""


@njit(cache=True, error_model="numpy")
def _inputs_finite(rows, nr, com, mus, point) -> bool:
    """Whether the COMs (3), frictions and targets (6) of rows[:nr] are finite (and the
    frictions >= 0): the test of ``evidence._fused_cone_d2``."""
    for r in range(nr):
        i = rows[r]
        if not (np.isfinite(mus[i]) and mus[i] >= 0.0):
            return False
        for a in range(3):
            if not np.isfinite(com[i, a]):
                return False
        for a in range(6):
            if not np.isfinite(point[i, a]):
                return False
    return True


@njit(cache=True, error_model="numpy")
def cone_history(pt, offs, caps, dcap, com, mus, point, cov, log_norm, order, j0, per,
                 bound, alive, thr, w, sets, tol, limit, sym_rtol, sing_rtol, max_warm, rows, d2,
                 ok, act):
    """Score the alive proposals against observations ``order[j0:]``, in that order.

    pt (5, M) holds every observation's generator features transposed, observation t's in
    columns ``offs[t]:offs[t + 1]``, with its iteration cap ``caps[t]`` and its distance cap
    ``dcap[t]`` (``Observation.d2_cap``: d2 counts as ``min(d2, dcap[t])``); com (T, k, 3),
    point (T, k, 6) (the implied wrenches), cov (T, k, 6, 6) and log_norm (T, k) are the
    proposals' Gaussian parts per observation, mus (k,) their frictions. per (k, T), bound
    (k,), alive (k,) and sets (k, T, 6) are updated in place: for each observation t the
    alive rows get ``per[i, t] = log_norm[t, i] - min(d2, dcap[t]) / 2`` and ``sets[i, t]``
    their final active sets, then ``bound[i] -= (w[t] / 2) min(d2, dcap[t])`` and
    ``alive[i] = bound[i] > thr[i]``.
    tol = (rtol, atol, loose rtol, loose atol) of the solver, limit the overflow bound,
    sym_rtol and sing_rtol the whitener's, max_warm the largest index a warm set holds.

    Returns ``(j, code, nr)``: code DONE (j = len(order)) or the position j of the
    observation handed back (UNCERTIFIED: rows[:nr] are its alive rows with their d2, ok and
    act from the kernel, nothing of it applied yet; GENERAL: nothing of it computed).
    """
    k = mus.shape[0]
    nobs = order.shape[0]
    for j in range(j0, nobs):
        t = order[j]
        nr = 0
        for i in range(k):
            if alive[i]:
                rows[nr] = i
                nr += 1
        if nr == 0:
            return nobs, DONE, 0
        lo, hi = offs[t], offs[t + 1]
        if hi - lo - 1 > max_warm or not _inputs_finite(rows, nr, com[t], mus, point[t]):
            return j, GENERAL, nr
        cov_r = np.empty((nr, 6, 6))
        com_r, mus_r = np.empty((nr, 3)), np.empty(nr)
        point_r, start = np.empty((nr, 6)), np.empty((nr, 6), dtype=np.int16)
        for r in range(nr):
            i = rows[r]
            cov_r[r] = cov[t, i]
            com_r[r] = com[t, i]
            mus_r[r] = mus[i]
            point_r[r] = point[t, i]
            start[r] = sets[i, t]
        wt, status = whitener_batch(cov_r, sym_rtol, sing_rtol)
        for r in range(nr):
            if status[r] != 0:
                return j, GENERAL, nr
        feats = np.ascontiguousarray(pt[:, lo:hi])
        dist, _, good, final = cone_features_batch(
            feats, com_r, mus_r, point_r, wt, tol[0], tol[1], tol[2], tol[3], caps[t], limit,
            start, False)
        certified = True
        for r in range(nr):
            d2[r], ok[r] = dist[r], good[r]
            act[r] = final[r]
            certified &= good[r]
        if not certified:
            return j, UNCERTIFIED, nr
        half = 0.5 * w[t]
        for r in range(nr):  # np.maximum(d2, 0.0) (it keeps a NaN, and -0.0 becomes 0.0)
            if not (d2[r] > 0.0 or np.isnan(d2[r])):
                d2[r] = 0.0
            if not np.isfinite(log_norm[t, rows[r]] - 0.5 * d2[r]):
                return j, GENERAL, nr
        cap = dcap[t]
        for r in range(nr):
            i = rows[r]
            dc = d2[r] if d2[r] < cap else cap  # (np.minimum: d2 is not NaN here)
            per[i, t] = log_norm[t, i] - 0.5 * dc
            sets[i, t] = act[r]
            bound[i] -= half * dc
            alive[i] = bound[i] > thr[i]
    return nobs, DONE, 0
