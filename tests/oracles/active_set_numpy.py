"""Test oracle: the two active-set methods of :mod:`poke_gym.belief.nearest.active_set`
(Wolfe's minimum-norm point, Lawson-Hanson NNLS) written again in numpy, vectorised across the
batch, independently of the compiled kernels (which compute the same problems case by case).

Every case of the batch advances in lock step; the small linear systems are solved through
rank-one updates of a Gram inverse (:class:`~tests.oracles.corral.Corral`), and cases leave
the batch as soon as their optimality test passes. A case that stalls (a numerically dependent
point, or a newly added point the subproblem will not take) is accepted only if its test passes
at the loose tolerances, else it is reported as not ``ok``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tests.oracles.corral import Corral, ratio_step

Tolerances = tuple[float, float, float, float]


def simplex_numpy(
    edges: NDArray[np.float64], offset: NDArray[np.float64], cap: int, tol: Tolerances
) -> tuple[NDArray[np.float64], ...]:
    """Wolfe's method vectorised across the batch.

    Parameters
    ----------
    edges : (n, m, d) array, vertices relative to each case's reference point (whitened).
    offset : (n, d) array, the reference point relative to the target (whitened).
    cap : maximum number of major iterations.
    tol : (rtol, atol, loose_rtol, loose_atol), see ``poke_gym.belief.nearest.active_set``.

    Returns
    -------
    weights (n, m), d2 (n,), d2_lower (n,), ok (n,) bool, far2 (n,): as
    ``active_set.NearestResult``.
    """
    rtol, atol, lrtol, latol = tol
    n, m, d = edges.shape
    k = d + 1
    pts = edges + offset[:, None, :]
    p2 = np.einsum("nmd,nmd->nm", pts, pts)
    e2 = np.einsum("nmd,nmd->nm", edges, edges)
    scale2 = p2.max(axis=1)
    sigma = e2.mean(axis=1)
    sigma = np.where(sigma > 0.0, sigma, np.maximum(scale2, 1.0))

    weights = np.zeros((n, m))
    d2 = np.zeros(n)
    lower = np.zeros(n)
    ok = np.zeros(n, dtype=bool)

    corral = Corral(n, k, d)
    rows = np.arange(n)
    j0 = np.argmin(p2, axis=1)
    corral.idx[:, 0] = j0
    corral.act[:, 0] = True
    corral.w[:, 0] = 1.0
    corral.pts[:, 0] = edges[rows, j0]
    corral.inv[:, 0, 0] = 1.0 / (e2[rows, j0] + sigma)
    live = rows.copy()
    E, c0, sg, s2 = edges, offset, sigma, scale2

    for _ in range(cap):
        x = c0 + np.einsum("nk,nkd->nd", corral.w, corral.pts)
        s = np.matmul(E, x[:, :, None])[:, :, 0] + np.einsum("nd,nd->n", c0, x)[:, None]
        x2 = np.einsum("nd,nd->n", x, x)
        lb = _wolfe_bound(x2, s.min(axis=1))
        gap = x2 - lb
        done = gap <= 2.0 * rtol * x2 + atol * s2
        loose = gap <= lrtol * x2 + latol * s2
        for r in (np.flatnonzero(done),):
            weights[live[r]] = corral.scatter(r, m)
            d2[live[r]], lower[live[r]], ok[live[r]] = x2[r], lb[r], True
        going = np.flatnonzero(~done)
        if going.size == 0:
            break
        if going.size < live.size:
            live, E, c0, sg, s2 = live[going], E[going], c0[going], sg[going], s2[going]
            s, x2, lb, loose = s[going], x2[going], lb[going], loose[going]
            corral.keep(going)
        sub = np.arange(live.size)
        j = np.argmin(np.where(corral.members(m), np.inf, s), axis=1)
        e_new = E[sub, j]
        cross = np.einsum("nkd,nd->nk", corral.pts, e_new) + sg[:, None]
        added, slot = corral.add(j, e_new, cross, np.einsum("nd,nd->n", e_new, e_new) + sg)
        stalled = ~added
        stalled |= _simplex_minor(corral, c0, sub[added], slot[added])
        if stalled.any():
            # A stalled case keeps the weights it had at the top of this iteration: accept them
            # when their certificate is within the loose tolerance, else report failure.
            r = np.flatnonzero(stalled & loose)
            weights[live[r]] = corral.scatter(r, m)
            d2[live[r]], lower[live[r]], ok[live[r]] = x2[r], lb[r], True
            keep = np.flatnonzero(~stalled)
            live, E, c0, sg, s2 = live[keep], E[keep], c0[keep], sg[keep], s2[keep]
            corral.keep(keep)
            if live.size == 0:
                break
    return weights, d2, lower, ok, scale2


def _wolfe_bound(x2: NDArray[np.float64], smin: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wolfe's lower bound on the squared distance from the origin to the hull.

    With ``x`` any point of the hull and ``smin = min_j p_j . x``, the hull lies in the
    half-space ``{y : y . x >= smin}``, so its squared distance from the origin is at least
    ``max(0, smin)^2 / |x|^2``; never above ``|x|^2`` (``x2``).
    """
    safe = np.where(x2 > 0.0, x2, 1.0)
    return np.where(x2 > 0.0, np.minimum(np.maximum(smin, 0.0) ** 2 / safe, x2), 0.0)


def _simplex_minor(
    corral: Corral, c0: NDArray[np.float64], rows: NDArray[np.intp], new: NDArray[np.intp]
) -> NDArray[np.bool_]:
    """Wolfe's minor cycles for cases ``rows`` after a vertex was added; returns stall flags.

    The affine minimiser on the corral is ``v = a + kappa g`` with ``g = H^-1 1``,
    ``a = -H^-1 E_k c0`` and ``kappa`` making ``sum v = 1`` (``H`` the lifted Gram matrix).
    """
    n, k = corral.act.shape
    stalled = np.zeros(n, dtype=bool)
    while rows.size:
        act = corral.act[rows]
        rhs = -np.einsum("nkd,nd->nk", corral.pts[rows], c0[rows])
        a = corral.solve(rows, rhs)
        g = corral.solve(rows, np.ones_like(rhs))
        gs = g.sum(axis=1)
        good = np.isfinite(gs) & (gs > 0.0)
        kappa = (1.0 - a.sum(axis=1)) / np.where(good, gs, 1.0)
        v = np.where(act, a + kappa[:, None] * g, 0.0)
        good &= np.isfinite(v).all(axis=1)
        rows, new = _minor_step(corral, rows, new, act, v, good, stalled, normalise=True)
    return stalled


def cone_numpy(
    points: NDArray[np.float64], target: NDArray[np.float64], cap: int, tol: Tolerances
) -> tuple[NDArray[np.float64], ...]:
    """Lawson-Hanson NNLS vectorised across the batch.

    Parameters
    ----------
    points : (n, m, d) array, the generators (whitened).
    target : (n, d) array, the target (whitened).
    cap : maximum number of major iterations.
    tol : (rtol, atol, loose_rtol, loose_atol), see ``poke_gym.belief.nearest.active_set``.

    Returns
    -------
    weights (n, m), d2 (n,), ok (n,) bool.
    """
    rtol, atol, _, _ = tol  # a stalled case goes to the caller's QP solver
    n, m, d = points.shape
    k = d
    a2 = np.einsum("nmd,nmd->nm", points, points)
    anorm = np.sqrt(a2)
    scale2 = np.maximum(a2.max(axis=1), np.einsum("nd,nd->n", target, target))
    inv_norm = np.where(anorm > 0.0, 1.0 / np.where(anorm > 0.0, anorm, 1.0), 0.0)

    weights = np.zeros((n, m))
    d2 = np.zeros(n)
    ok = np.zeros(n, dtype=bool)
    corral = Corral(n, k, d)
    live = np.arange(n)
    A, t, an, inn, s2 = points, target, anorm, inv_norm, scale2

    for _ in range(cap):
        r = np.einsum("nk,nkd->nd", corral.w, corral.pts) - t
        s = np.matmul(A, r[:, :, None])[:, :, 0]
        rn = np.sqrt(np.einsum("nd,nd->n", r, r))
        slack = s + rtol * rn[:, None] * an + atol * s2[:, None]
        done = slack.min(axis=1) >= 0.0
        if done.any():
            i = np.flatnonzero(done)
            orig = live[i]
            weights[orig] = corral.scatter(i, m)
            d2[orig] = rn[i] ** 2
            ok[orig] = True
        going = np.flatnonzero(~done)
        if going.size == 0:
            break
        if going.size < live.size:
            live, A, t, an, inn, s2 = (live[going], A[going], t[going], an[going], inn[going],
                                       s2[going])
            s = s[going]
            corral.keep(going)
        q = live.size
        sub = np.arange(q)
        j = np.argmin(np.where(corral.members(m), np.inf, s * inn), axis=1)
        a_new = A[sub, j]
        cross = np.einsum("nkd,nd->nk", corral.pts, a_new)
        added, slot = corral.add(j, a_new, cross, np.einsum("nd,nd->n", a_new, a_new))
        stalled = ~added
        stalled |= _cone_minor(corral, t, sub[added], slot[added])
        if stalled.any():
            keep = np.flatnonzero(~stalled)
            live, A, t, an, inn, s2 = (live[keep], A[keep], t[keep], an[keep], inn[keep],
                                       s2[keep])
            corral.keep(keep)
            if live.size == 0:
                break
    return weights, d2, ok


def _cone_minor(
    corral: Corral, t: NDArray[np.float64], rows: NDArray[np.intp], new: NDArray[np.intp]
) -> NDArray[np.bool_]:
    """Lawson-Hanson inner loop for cases ``rows`` after a generator was added."""
    n, k = corral.act.shape
    stalled = np.zeros(n, dtype=bool)
    while rows.size:
        act = corral.act[rows]
        v = corral.solve(rows, np.einsum("nkd,nd->nk", corral.pts[rows], t[rows]))
        good = np.isfinite(v).all(axis=1)
        rows, new = _minor_step(corral, rows, new, act, v, good, stalled, normalise=False)
    return stalled


def _minor_step(
    corral: Corral, rows: NDArray[np.intp], new: NDArray[np.intp], act: NDArray[np.bool_],
    v: NDArray[np.float64], good: NDArray[np.bool_], stalled: NDArray[np.bool_], *,
    normalise: bool,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """One minor cycle shared by Wolfe (simplex) and Lawson-Hanson (cone).

    Cases whose corral minimiser ``v`` is strictly positive take it; the others step from their
    weights toward ``v`` until a weight hits zero and drop that point (``normalise`` keeps the
    simplex weights summing to 1). ``stalled`` is updated in place for failed solves and for a
    new point dropped at once. Returns the cases (and their new slots) still cycling.
    """
    stalled[rows[~good]] = True
    inner = good & np.all(~act | (v > 0.0), axis=1)
    corral.w[rows[inner]] = v[inner]
    step = good & ~inner
    rows, v, act, new = rows[step], v[step], act[step], new[step]
    if rows.size == 0:
        return rows, new
    w = corral.w[rows]
    theta, block = ratio_step(w, v, act)
    new_slot_dropped = (theta <= 0.0) & (block == new)
    stalled[rows[new_slot_dropped]] = True
    w = np.clip(w + theta[:, None] * (v - w), 0.0, None)
    w[np.arange(rows.size), block] = 0.0
    w = np.where(act, w, 0.0)
    if normalise:
        w /= w.sum(axis=1, keepdims=True)
    corral.w[rows] = w
    corral.remove(rows, block)
    return rows[~new_slot_dropped], new[~new_slot_dropped]
