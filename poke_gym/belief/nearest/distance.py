"""Likelihood bounds of an observed wrench against a particle's support wrench hull.

The table's wrench on the object is known only to lie in a convex hull ``conv{w_j}``
(docs/wrench_hull.md), so a Gaussian observation ``o ~ N(w, Sigma)`` of it has a best-case
(profile) likelihood, set by the squared Mahalanobis distance from ``o`` to the *nearest* point of
the hull, and a worst-case one, set by the *farthest* point (a vertex). When the normal force
``N`` is itself unknown the set is the scaled hull ``{s w : w in conv{w_j}, lo <= s <= hi}``
(:func:`cone_mahalanobis`).

Both are exact: the nearest point is the solution of a QP over convex (or non-negative) weights,
solved for a whole batch of particles at once by the compiled active-set methods of
:mod:`~poke_gym.belief.nearest.active_set` in whitened coordinates (``Sigma = L L^T``,
``y = L^-1 x``). Every answer is checked by an optimality test on its own weights; the rare
case that fails it is re-solved by piqp (:mod:`~poke_gym.belief.nearest.qp_fallback`). Units:
the squared Mahalanobis distance is dimensionless (``vertices`` and ``point`` share units,
``cov`` is in their square).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poke_gym.belief.nearest import active_set
from poke_gym.belief.nearest.active_set import simplex_nearest, whiten
from poke_gym.belief.nearest.qp_fallback import nnls_certified, piqp_nearest

__all__ = ["cone_mahalanobis", "hull_mahalanobis"]

_SYMMETRY_RTOL = 1e-9
_MAX_WHITENED = 1e75
"""Whitened coordinates above this could overflow in the certificates (fourth powers)."""
_SINGULAR_RTOL = 1e-15
_MAX_MAJOR: int | None = None
"""Cap on the active-set iterations (None: the solvers' default); tests lower it to force the
piqp route."""


def _finite(name: str, where: str, x: NDArray[np.float64]) -> None:
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{where}: {name} contains NaN or inf")


def _whitener(cov: ArrayLike, n: int, d: int, batched: bool, where: str) -> NDArray:
    """Transposed inverse Cholesky factor, (d, d) or (n, d, d), so that ``x @ W`` whitens x.

    W is upper triangular (the whitening kernels rely on it)."""
    c = np.asarray(cov, dtype=np.float64)
    shapes = [(d, d)] + ([(n, d, d)] if batched else [])
    if c.shape not in shapes:
        raise ValueError(f"{where}: cov must have shape {' or '.join(map(str, shapes))}, "
                         f"got {c.shape}")
    _finite("cov", where, c)
    if c.ndim == 3:
        wt, status = active_set.whitener_batch(c, _SYMMETRY_RTOL, _SINGULAR_RTOL)
        if np.any(status == 1):
            raise ValueError(f"{where}: cov is not symmetric")
        if np.any(status == 2):
            raise ValueError(f"{where}: cov is not positive definite")
        return wt
    ct = np.swapaxes(c, -1, -2)
    mag = np.abs(c).max(axis=(-2, -1), keepdims=True)
    if np.any(np.abs(c - ct) > _SYMMETRY_RTOL * mag):
        raise ValueError(f"{where}: cov is not symmetric")
    try:
        low = np.linalg.cholesky(0.5 * (c + ct))
    except np.linalg.LinAlgError:
        raise ValueError(f"{where}: cov is not positive definite") from None
    piv = np.diagonal(low, axis1=-2, axis2=-1) ** 2
    diag = np.diagonal(c, axis1=-2, axis2=-1)
    if np.any(~(piv > _SINGULAR_RTOL * diag.max(axis=-1, keepdims=True))):
        raise ValueError(f"{where}: cov is not positive definite (numerically singular)")
    eye = np.broadcast_to(np.eye(d), low.shape)
    # L^-1 is lower triangular; drop the round-off a pivoted solve may leave above it
    return np.triu(np.swapaxes(np.linalg.solve(low, eye), -1, -2))


def _prepare(
    vertices: ArrayLike, point: ArrayLike, cov: ArrayLike, where: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], bool]:
    """Validate; return vertices (n, m, d), point (n, d), whitener, batched flag."""
    v = np.asarray(vertices, dtype=np.float64)
    p = np.asarray(point, dtype=np.float64)
    if v.ndim not in (2, 3):
        raise ValueError(f"{where}: vertices must have shape (m, d) or (n, m, d), got {v.shape}")
    batched = v.ndim == 3
    if v.shape[-2] < 1 or v.shape[-1] < 1 or (batched and v.shape[0] < 1):
        raise ValueError(f"{where}: vertices is empty (shape {v.shape})")
    want = (v.shape[0], v.shape[2]) if batched else (v.shape[1],)
    if p.shape != want:
        raise ValueError(f"{where}: point must have shape {want} to match vertices "
                         f"{v.shape}, got {p.shape}")
    _finite("vertices", where, v)
    _finite("point", where, p)
    if not batched:
        v, p = v[None], p[None]
    n, _, d = v.shape
    return v, p, _whitener(cov, n, d, batched, where), batched


def hull_mahalanobis(
    vertices: ArrayLike, point: ArrayLike, cov: ArrayLike, *, return_weights: bool = False
) -> tuple:
    """Squared Mahalanobis distances from a point to the nearest and farthest points of a hull.

    Parameters
    ----------
    vertices : (m, d) or batched (n, m, d) array, the points whose convex hull is the set
        (any hull dimension, duplicates allowed), in the units of ``point``.
    point : (d,) or batched (n, d) array, the observed point.
    cov : (d, d) array (or (n, d, d), one per case, in the batched form), the symmetric positive
        definite covariance of the observation, in squared units.
    return_weights : also return the convex weights of the nearest point.

    Returns
    -------
    d2_min : float, or (n,) array: ``min over x in conv(vertices)`` of
        ``(x - point)^T cov^-1 (x - point)``, as a certified lower bound (Wolfe's
        separating-hyperplane bound, so the likelihood errs high, never low) that is within a
        relative ``2e-10`` (``2e-8`` for a numerically degenerate active set) plus an absolute
        ``1e-13`` (``1e-12``) of the problem's squared scale of the value the returned
        ``weights`` attain; 0 for points inside. (A case solved by the piqp fallback gets the
        same kind of bound from its weights.)
    d2_max : float, or (n,) array: the same at the farthest point of the hull (a vertex).
    weights : (m,) or (n, m) array, only with ``return_weights``: ``lam >= 0``, ``sum lam = 1``,
        with ``lam @ vertices`` the nearest point.

    Raises
    ------
    ValueError
        On NaN or inf, mismatched shapes, an empty vertex set, or a covariance that is not
        symmetric positive definite.
    """
    where = "hull_mahalanobis"
    v, p, wt, batched = _prepare(vertices, point, cov, where)
    res, over = active_set.hull_fused(v, p, wt, _MAX_WHITENED, _MAX_MAJOR)
    if over.any():
        _check_scale(where, np.array([np.inf]))
    d2, weights = res.d2_lower.copy(), res.weights.copy()
    for i in np.flatnonzero(~res.ok):
        e_i, o_i = _whitened_case(v, p, wt, i, centre=True)
        pts = e_i + o_i
        lam = piqp_nearest(pts, np.zeros(pts.shape[1]), 1.0, 1.0)
        weights[i] = lam
        d2[i] = _wolfe_lower(pts, lam @ pts)
    d2_max = res.far2
    _no_nan(where, d2, d2_max, weights)
    if not batched:
        out = (float(d2[0]), float(d2_max[0]))
        return (*out, weights[0]) if return_weights else out
    return (d2, d2_max, weights) if return_weights else (d2, d2_max)


def _wolfe_lower(pts: NDArray[np.float64], x: NDArray[np.float64]) -> float:
    """Certified lower bound of the squared distance from the origin to ``conv(pts)``.

    Wolfe's separating-hyperplane bound: every hull point ``y`` has
    ``|y| >= x . y / |x| >= min_j x . p_j / |x|`` for any ``x``; with ``x`` the (approximate)
    nearest point it is tight. ``pts`` (m, d), ``x`` (d,), whitened units; never above
    ``|x|^2`` (the value ``x`` attains).
    """
    norm2 = float(x @ x)
    if norm2 == 0.0:
        return 0.0
    gap = float(np.min(pts @ x))
    return min(norm2, max(gap, 0.0) ** 2 / norm2)


def _whitened_case(
    v: NDArray[np.float64], p: NDArray[np.float64], wt: NDArray[np.float64], i: int,
    centre: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Case i whitened by numpy: (m, d) vertices (about their centroid if ``centre``) and
    (d,) the centroid (or the origin) relative to the point."""
    w = wt if wt.ndim == 2 else wt[i]
    ref = v[i].mean(axis=0) if centre else np.zeros(v.shape[2])
    return (v[i] - ref) @ w, (ref - p[i]) @ w


def _check_scale(where: str, *arrays: NDArray[np.float64]) -> None:
    for a in arrays:
        if not (-_MAX_WHITENED <= a.min() and a.max() <= _MAX_WHITENED):
            raise ValueError(f"{where}: inputs too large for the covariance's scale (whitened "
                             f"coordinates overflow)")


def _no_nan(where: str, *arrays: NDArray[np.float64]) -> None:
    for a in arrays:
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{where}: the result overflows (inputs too large for the "
                             "covariance's scale)")


def _scale_bounds(
    scale_bounds: tuple[ArrayLike, ArrayLike], n: int, where: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    try:
        lo_in, hi_in = scale_bounds
    except (TypeError, ValueError):
        raise ValueError(f"{where}: scale_bounds must be a pair (lo, hi)") from None
    try:
        lo = np.broadcast_to(np.asarray(lo_in, dtype=np.float64), (n,)).copy()
        hi = np.broadcast_to(np.asarray(hi_in, dtype=np.float64), (n,)).copy()
    except ValueError:
        raise ValueError(f"{where}: scale_bounds entries must be scalars or shape ({n},)") from None
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
        raise ValueError(f"{where}: scale_bounds contains NaN")
    if np.any(~np.isfinite(lo)) or np.any(lo < 0.0):
        raise ValueError(f"{where}: scale_bounds lower bound must be finite and >= 0")
    if np.any(hi < lo):
        raise ValueError(f"{where}: scale_bounds upper bound is below the lower bound")
    return lo, hi


def cone_mahalanobis(
    vertices: ArrayLike,
    point: ArrayLike,
    cov: ArrayLike,
    scale_bounds: tuple[ArrayLike, ArrayLike] = (0.0, np.inf),
    *,
    return_weights: bool = False,
) -> float | NDArray[np.float64] | tuple:
    """Squared Mahalanobis distance from a point to a scaled hull ``{s x : x in conv, lo<=s<=hi}``.

    This is the profile likelihood's exponent when the normal force ``N`` is a free variable:
    the table wrench set for unknown ``N`` in ``[lo, hi]`` is the unit-normal hull scaled by
    ``N``. With the default ``(0, inf)`` it is the cone generated by the vertices (a
    non-negative least-squares problem in whitened coordinates).

    Parameters
    ----------
    vertices : (m, d) or batched (n, m, d) array, the unit-scale hull's points, in the units
        of ``point`` per unit scale.
    point : (d,) or batched (n, d) array, the observed point.
    cov : (d, d) array (or (n, d, d) in the batched form), symmetric positive definite
        covariance of the observation, squared units.
    scale_bounds : ``(lo, hi)`` with ``0 <= lo <= hi <= inf``; each a scalar or, batched, an
        (n,) array (one range per case).
    return_weights : also return the weights ``mu`` of the nearest point.

    Returns
    -------
    d2 : float, or (n,) array: ``min (y - point)^T cov^-1 (y - point)`` over
        ``y = mu @ vertices`` with ``mu >= 0`` and ``lo <= sum mu <= hi``, attained by
        ``weights``; the Karush-Kuhn-Tucker conditions hold to a relative ``1e-10`` (``1e-8``
        for a numerically degenerate active set, and for the unbounded cases the batched
        active set hands to the certified scipy NNLS stage, ``qp_fallback.nnls_certified``).
    weights : (m,) or (n, m) array, only with ``return_weights``: the minimiser ``mu``.

    Raises
    ------
    ValueError
        As :func:`hull_mahalanobis`, and for scale bounds that are NaN, negative, inverted, or
        an infinite lower bound.
    """
    where = "cone_mahalanobis"
    v, p, wt, batched = _prepare(vertices, point, cov, where)
    n, m, _ = v.shape
    lo, hi = _scale_bounds(scale_bounds, n, where)
    d2 = np.zeros(n)
    mu = np.zeros((n, m))
    ok = np.ones(n, dtype=bool)
    free = np.flatnonzero(lo < hi)
    if free.size:
        res = _cone_free(v, p, wt, free, where)
        d2[free], mu[free], ok[free] = res.d2, res.weights, res.ok
    total = mu.sum(axis=1)
    boundary = np.where(lo == hi, lo, np.where(total > hi, hi, np.where(total < lo, lo, np.nan)))
    redo = np.flatnonzero(ok & ~np.isnan(boundary))
    if redo.size:
        s = boundary[redo]
        gens = whiten(v[redo], wt if wt.ndim == 2 else wt[redo])
        target = whiten(p[redo], wt if wt.ndim == 2 else wt[redo])
        _check_scale(where, gens * s.max(), target)
        centre = gens.mean(axis=1)
        edges = s[:, None, None] * (gens - centre[:, None, :])
        res = simplex_nearest(edges, s[:, None] * centre - target, _MAX_MAJOR)
        d2[redo], mu[redo], ok[redo] = res.d2, s[:, None] * res.weights, res.ok
    for i in np.flatnonzero(~ok):
        gens_i, neg_target = _whitened_case(v, p, wt, i, centre=False)
        x = nnls_certified(gens_i, -neg_target) if lo[i] == 0.0 and np.isinf(hi[i]) else None
        mu[i] = piqp_nearest(gens_i, -neg_target, float(lo[i]), float(hi[i])) if x is None \
            else x
        d2[i] = float(np.sum((mu[i] @ gens_i + neg_target) ** 2))
    _no_nan(where, d2, mu)
    if not batched:
        return (float(d2[0]), mu[0]) if return_weights else float(d2[0])
    return (d2, mu) if return_weights else d2


def _cone_free(
    v: NDArray[np.float64], p: NDArray[np.float64], wt: NDArray[np.float64],
    rows: NDArray[np.intp], where: str,
) -> active_set.NearestResult:
    """The cone problem (no bound on the scale) for cases ``rows``."""
    all_rows = rows.size == v.shape[0]
    vr = v if all_rows else v[rows]
    pr = p if all_rows else p[rows]
    wr = wt if (wt.ndim == 2 or all_rows) else wt[rows]
    res, over = active_set.cone_fused(vr, pr, wr, _MAX_WHITENED, _MAX_MAJOR)
    if over.any():
        _check_scale(where, np.array([np.inf]))
    return res
