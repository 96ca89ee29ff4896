"""The general QP route (piqp) for nearest-point cases the batched active set gives up on.

Each case is the dense QP ``min 1/2 |A^T x - t|^2`` over ``x >= 0`` and ``lo <= sum x <= hi``
in whitened coordinates.
"""

from __future__ import annotations

import numpy as np
import piqp
from numpy.typing import NDArray
from scipy.optimize import nnls

from poke_gym.belief.nearest.active_set import LOOSE_ATOL, LOOSE_RTOL


def nnls_certified(points: NDArray[np.float64], target: NDArray[np.float64]
                   ) -> NDArray[np.float64] | None:
    """Weights of the nearest point of the cone ``{sum_j x_j a_j : x >= 0}`` by scipy's NNLS,
    or None unless its answer satisfies the optimality (KKT) conditions.

    About 100 times cheaper than :func:`piqp_nearest` for the small problems of the filter
    (6 rows, up to a few hundred generators), so it is tried first. The answer is accepted
    only under the same loose tolerances the batched active set certifies with: with the
    residual ``r = A^T x - t``, every ``a_j . r >= -(LOOSE_RTOL |r| |a_j| + LOOSE_ATOL s2)``
    (``s2`` the largest squared norm of ``t`` and the ``a_j``), and ``|a_j . r|`` within the
    same bound wherever ``x_j > 0``.

    Parameters
    ----------
    points : (m, d) array, the generators ``a_j`` (whitened units).
    target : (d,) array, the target point (whitened units).

    Returns
    -------
    x : (m,) weights, or None (NNLS did not converge or the conditions fail).
    """
    try:
        x, _ = nnls(points.T, target, maxiter=50 * max(points.shape[0], 1))
    except RuntimeError:
        return None
    r = x @ points - target
    g = points @ r
    norms = np.linalg.norm(points, axis=1)
    s2 = max(float(target @ target), float(np.max(norms ** 2, initial=0.0)))
    slack = LOOSE_RTOL * np.sqrt(float(r @ r)) * norms + LOOSE_ATOL * s2
    if np.any(g < -slack) or np.any((x > 0.0) & (np.abs(g) > slack)):
        return None
    return np.asarray(x, dtype=np.float64)


def piqp_nearest(
    points: NDArray[np.float64], target: NDArray[np.float64], lo: float, hi: float
) -> NDArray[np.float64]:
    """Weights of the nearest point of ``{sum_j x_j a_j : x >= 0, lo <= sum x <= hi}``.

    The QP is posed with the residual as a variable, ``min 1/2 |r|^2`` subject to
    ``A^T x - r = t``, which keeps it as well conditioned as the geometry allows (the
    Gram-matrix form ``1/2 x^T A A^T x`` squares the condition number).

    Parameters
    ----------
    points : (m, d) array, the vertices ``a_j`` (whitened units).
    target : (d,) array, the target point (whitened units).
    lo, hi : bounds on ``sum x``; ``lo == hi`` is an equality, ``hi = inf`` allowed.

    Returns
    -------
    x : (m,) array of weights, clipped to >= 0 (and renormalised to the sum when
        ``lo == hi``).

    Raises
    ------
    RuntimeError
        If piqp does not report the problem solved.
    """
    m, d = points.shape
    P = np.zeros((m + d, m + d))
    P[m:, m:] = np.eye(d)
    eq = np.hstack([points.T, -np.eye(d)])
    rhs = np.ascontiguousarray(target, dtype=np.float64)
    total = np.concatenate([np.ones(m), np.zeros(d)])[None, :]
    if lo == hi:
        eq = np.vstack([eq, total])
        rhs = np.concatenate([rhs, [float(lo)]])
    x_l = np.concatenate([np.zeros(m), np.full(d, -np.inf)])
    x_u = np.full(m + d, np.inf)
    solver = piqp.DenseSolver()
    solver.settings.eps_abs = 1e-12
    solver.settings.eps_rel = 1e-12
    solver.settings.max_iter = 1000
    if lo == hi or (lo == 0.0 and np.isinf(hi)):
        solver.setup(P=np.asfortranarray(P), c=np.zeros(m + d), A=np.asfortranarray(eq),
                     b=rhs, G=None, h_l=None, h_u=None, x_l=x_l, x_u=x_u)
    else:
        solver.setup(P=np.asfortranarray(P), c=np.zeros(m + d), A=np.asfortranarray(eq),
                     b=rhs, G=np.asfortranarray(total), h_l=np.array([float(lo)]),
                     h_u=np.array([float(hi)]), x_l=x_l, x_u=x_u)
    status = solver.solve()
    if status != piqp.PIQP_SOLVED:
        raise RuntimeError(f"piqp_nearest: piqp did not solve the nearest-point QP ({status})")
    x = np.clip(np.array(solver.result.x[:m], dtype=np.float64), 0.0, None)
    if lo == hi:
        s = x.sum()
        x = x * (lo / s) if s > 0.0 else np.full(m, lo / m)
    return x
