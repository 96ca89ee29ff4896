"""Batched exact active-set solvers for nearest-point problems, in whitened coordinates.

Two problems, each solved for a whole batch at once by compiled per-case loops
(:mod:`~poke_gym.belief.nearest.simplex_jit`, :mod:`~poke_gym.belief.nearest.cone_jit`):

* :func:`simplex_nearest`: the point of ``conv{p_j}`` nearest the origin, i.e.
  ``min |sum_j lam_j p_j|^2`` over ``lam >= 0, sum lam = 1`` (Wolfe's minimum-norm-point
  algorithm, 1976).
* :func:`cone_nearest`: ``min |sum_j mu_j a_j - t|^2`` over ``mu >= 0`` (the Lawson-Hanson
  active-set method for non-negative least squares, 1974).

Both grow an active set ("corral") one vertex at a time and repair infeasibility by ratio
steps; the active set of a case never holds more than ``d + 1`` points. Every case
finishes only when an optimality test computed from its current weights passes; a case that
does not pass within the iteration budget (or meets a numerically dependent point) is reported
as not ``ok`` so that the caller can hand it to a general QP solver. The answer returned for an
``ok`` case is therefore certified, not trusted. :func:`hull_fused` and :func:`cone_fused`
whiten raw cases in the same compiled pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.nearest import cone_jit, linalg_jit, simplex_jit

__all__ = ["NearestResult", "cone_fused", "cone_nearest", "hull_fused", "simplex_nearest",
           "whiten", "whitener_batch"]

RTOL = 1e-10
"""Relative optimality tolerance on the squared distance."""

ATOL = 1e-13
"""Absolute optimality tolerance, relative to the problem's squared scale (largest squared
norm of a vertex or of the target)."""

LOOSE_RTOL = 1e-8
LOOSE_ATOL = 1e-12
"""Tolerances accepted for a case whose active set can make no further numerical progress
(an ill-conditioned corral); ``d2_lower`` is still a certified lower bound."""

_TOL = (RTOL, ATOL, LOOSE_RTOL, LOOSE_ATOL)


@dataclass(frozen=True)
class NearestResult:
    """Result of a batched nearest-point solve.

    Attributes
    ----------
    weights : (n, m) array, the minimiser's weights per vertex (>= 0).
    d2 : (n,) array, squared distance attained by ``weights`` (whitened units, i.e. a squared
        Mahalanobis distance).
    d2_lower : (n,) array, a lower bound on the exact minimum from the optimality certificate
        (``d2_lower <= d2``; equal to ``d2`` where no separate bound is available).
    ok : (n,) bool array, False where the active-set method gave up (the other fields are then
        meaningless and the caller must solve that case another way).
    far2 : (n,) array or None, the largest squared norm of a vertex relative to the target (the
        farthest point of the hull), where the solver computed it on the way.
    active : (n, d) int16 array or None, the final active set of each case (sorted generator
        indices, -1 padded; all -1 where not ``ok``), where the cone solver reports it.
    """

    weights: NDArray[np.float64]
    d2: NDArray[np.float64]
    d2_lower: NDArray[np.float64]
    ok: NDArray[np.bool_]
    far2: NDArray[np.float64] | None = None
    active: NDArray[np.int16] | None = None


def whiten(x: NDArray[np.float64], wt: NDArray[np.float64]) -> NDArray[np.float64]:
    """Whiten row vectors x (n, d) or (n, m, d) by wt (d, d) or (n, d, d): ``x @ wt``.

    wt must be upper triangular (the transposed inverse of a lower Cholesky factor of the
    covariance); the (n, m, d) case runs compiled and uses only that triangle."""
    if x.ndim == 3:
        w3 = np.ascontiguousarray(wt.reshape(-1, *wt.shape[-2:]), dtype=np.float64)
        return linalg_jit.whiten(np.ascontiguousarray(x, dtype=np.float64), w3)
    if wt.ndim == 2:
        return x @ wt
    return np.matmul(x[:, None, :], wt)[:, 0, :]


def whitener_batch(
    cov: NDArray[np.float64], sym_rtol: float, sing_rtol: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Compiled per-case whiteners: see ``linalg_jit.whitener_batch``."""
    return linalg_jit.whitener_batch(np.ascontiguousarray(cov, dtype=np.float64), sym_rtol,
                                     sing_rtol)


def _cap(m: int, max_major: int | None) -> int:
    """The major-iteration budget: ``max_major``, default ``3 m + 20`` for m vertices."""
    return 3 * m + 20 if max_major is None else max_major


def hull_fused(
    vertices: NDArray[np.float64], point: NDArray[np.float64], wt: NDArray[np.float64],
    limit: float, max_major: int | None = None,
) -> tuple[NearestResult, NDArray[np.bool_]]:
    """Whitening and :func:`simplex_nearest` in one compiled pass.

    Parameters
    ----------
    vertices : (n, m, d) array, raw (unwhitened) vertices.
    point : (n, d) array, raw points.
    wt : (d, d) or (n, d, d) upper-triangular whitener (``x @ wt`` whitens x).
    limit : largest whitened coordinate accepted.
    max_major : as :func:`simplex_nearest`.

    Returns
    -------
    result : NearestResult of the whitened problems (the hull's points relative to the point).
    overflow : (n,) bool array, cases over ``limit`` (not solved, ``ok`` False).
    """
    w3 = np.ascontiguousarray(wt.reshape(-1, *wt.shape[-2:]), dtype=np.float64)
    lam, d2, lower, ok, far2, over = simplex_jit.hull_batch(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(point, dtype=np.float64), w3, *_TOL,
        _cap(vertices.shape[1], max_major), float(limit))
    return NearestResult(lam, d2, lower, ok, far2), over


def cone_fused(
    vertices: NDArray[np.float64], point: NDArray[np.float64], wt: NDArray[np.float64],
    limit: float, max_major: int | None = None,
) -> tuple[NearestResult, NDArray[np.bool_]]:
    """Whitening and :func:`cone_nearest` in one compiled pass.

    Parameters and returns as :func:`hull_fused`, for the cone generated by ``vertices``.
    """
    w3 = np.ascontiguousarray(wt.reshape(-1, *wt.shape[-2:]), dtype=np.float64)
    mu, d2, ok, over = cone_jit.cone_batch_raw(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(point, dtype=np.float64), w3, *_TOL,
        _cap(vertices.shape[1], max_major), float(limit))
    return NearestResult(mu, d2, d2.copy(), ok), over


def simplex_nearest(
    edges: NDArray[np.float64], offset: NDArray[np.float64], max_major: int | None = None,
) -> NearestResult:
    """Nearest point of the convex hull of ``p_j = offset + edges_j`` to the origin.

    Parameters
    ----------
    edges : (n, m, d) array, the vertices relative to a reference point of each case (best the
        vertex centroid, so that their scale is the hull's, not the distance), whitened units.
    offset : (n, d) array, the reference point relative to the target, whitened units.
    max_major : cap on major iterations (default ``3 m + 20``).

    Returns
    -------
    NearestResult
        ``weights`` sum to 1; ``d2_lower`` is Wolfe's separating-hyperplane bound.
    """
    lam, d2, lower, ok, far2 = simplex_jit.simplex_batch(
        np.ascontiguousarray(edges, dtype=np.float64),
        np.ascontiguousarray(offset, dtype=np.float64), *_TOL, _cap(edges.shape[1], max_major))
    return NearestResult(lam, d2, lower, ok, far2)


def cone_nearest(
    points: NDArray[np.float64],
    target: NDArray[np.float64],
    max_major: int | None = None,
    start: NDArray[np.integer] | None = None,
) -> NearestResult:
    """Nearest point of the cone ``{sum_j mu_j a_j : mu >= 0}`` to ``target``.

    Parameters
    ----------
    points : (n, m, d) array, the generators ``a_j``, whitened units.
    target : (n, d) array, the target point, whitened units.
    max_major : cap on major iterations (default ``3 m + 20``).
    start : (n, d) int array or None: per case a guess of the active set (generator
        indices, -1 padded) to warm-start the solver from (least squares on it, minus the
        generators of non-positive weight, starts the solve; the optimality test that ends
        the solve is the same, so a wrong guess only costs time).

    Returns
    -------
    NearestResult
        ``weights`` are ``mu`` (>= 0, any sum); ``d2_lower`` equals ``d2``; ``active`` holds
        the final active sets (n, d) (sorted, -1 padded; None for more than 32768
        generators).

    Raises
    ------
    ValueError
        If ``start`` is not (n, d).
    """
    n, m, d = points.shape
    if start is not None and np.shape(start) != (n, d):
        raise ValueError(f"cone_nearest: start must be ({n}, {d}), got {np.shape(start)}")
    warm = (np.empty((0, d), dtype=np.int64) if start is None
            else np.ascontiguousarray(start, dtype=np.int64))
    mu, d2, ok, act = cone_jit.cone_batch(
        np.ascontiguousarray(points, dtype=np.float64),
        np.ascontiguousarray(target, dtype=np.float64), *_TOL, _cap(m, max_major), warm)
    fits = m - 1 <= np.iinfo(np.int16).max  # indices an int16 can hold
    return NearestResult(mu, d2, d2.copy(), ok, active=act if fits else None)
