"""Compiled (numba) Wolfe minimum-norm-point solver: the nearest point of a convex hull.

One case at a time in compiled loops, each small subproblem (at most ``d + 1`` points)
factorised afresh by Cholesky; an ``ok`` case is certified by the optimality test on its
final weights (Wolfe's separating-hyperplane bound), the others go to piqp
(:mod:`poke_gym.belief.nearest.distance`). :func:`simplex_batch` solves whitened cases,
:func:`hull_batch` whitens raw ones first (``linalg_jit.whiten_case``).

Kernels are compiled on first use and cached on disk (``cache=True``); see
:mod:`~poke_gym.belief.nearest.linalg_jit` for how the cache follows the kernels it calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from poke_gym.belief.nearest.linalg_jit import (
    chol_lower,
    drop_slot,
    extend_cholesky,
    ratio_step,
    tri_solve,
    whiten_case,
)


@njit(cache=True, error_model="numpy")
def _gram_chol(pts, idx, k, shift, h) -> bool:
    """Cholesky factor (into h) of the Gram matrix of pts[idx[:k]] plus ``shift`` everywhere."""
    d = pts.shape[1]
    for q in range(k):
        for r in range(q + 1):
            g = shift
            for t in range(d):
                g += pts[idx[q], t] * pts[idx[r], t]
            h[q, r] = g
    return chol_lower(h, k)


@njit(cache=True, error_model="numpy")
def _simplex_one(e, c0, rtol, atol, lrtol, latol, cap, lam, idx, work, h, x, et, sc):  # noqa: C901
    """One case of Wolfe's method; returns (d2, d2_lower, ok, far2) and fills lam (m,).

    e (m, d) are the vertices relative to the reference point, c0 (d,) the reference point
    relative to the target (whitened units); the hull's points are ``c0 + e_j``. far2 is the
    largest squared norm of such a point (the farthest point of the hull). idx (d+2,) int,
    work (6, d+2), h (d+2, d+2), x (d,), et (d, m) and sc (m,) are scratch space."""
    m, d = e.shape
    kmax = d + 1
    p2min = np.inf
    j0 = 0
    s2 = 0.0
    sigma = 0.0
    for j in range(m):
        a = 0.0
        b = 0.0
        for t in range(d):
            pt = e[j, t] + c0[t]
            a += pt * pt
            b += e[j, t] * e[j, t]
            et[t, j] = e[j, t]  # transposed copy: the score loop runs along vertices
        sigma += b
        s2 = max(s2, a)
        if a < p2min:
            p2min = a
            j0 = j
    sigma /= m
    if not sigma > 0.0:
        sigma = max(s2, 1.0)
    w, v, ga, gg, ra, ones = work[0], work[1], work[2], work[3], work[4], work[5]
    ones[:] = 1.0
    idx[0] = j0
    w[0] = 1.0
    k = 1
    acc = 0.0
    c = sigma
    for t in range(d):
        acc += e[j0, t] * c0[t]
        c += e[j0, t] * e[j0, t]
    ra[0] = -acc
    h[0, 0] = np.sqrt(c)
    x2 = 0.0
    lb = 0.0
    converged = False
    for _ in range(cap):
        for t in range(d):
            acc = c0[t]
            for q in range(k):
                acc += w[q] * e[idx[q], t]
            x[t] = acc
        x2 = 0.0
        cx = 0.0
        for t in range(d):
            x2 += x[t] * x[t]
            cx += c0[t] * x[t]
        for j in range(m):
            sc[j] = cx
        for t in range(d):
            xt = x[t]
            for j in range(m):
                sc[j] += et[t, j] * xt
        smin = np.inf
        jmin = 0
        for j in range(m):
            if sc[j] < smin:
                smin = sc[j]
                jmin = j
        lb = 0.0
        if x2 > 0.0:
            lb = min(max(smin, 0.0) ** 2 / x2, x2)
        gap = x2 - lb
        loose = gap <= lrtol * x2 + latol * s2
        if gap <= 2.0 * rtol * x2 + atol * s2:
            converged = True
            break
        member = False
        for q in range(k):
            if idx[q] == jmin:
                member = True
        if member or k == kmax:
            if loose:
                converged = True
                break
            return x2, lb, False, s2
        for q in range(k):
            g = sigma
            for t in range(d):
                g += e[idx[q], t] * e[jmin, t]
            gg[q] = g
        c = sigma
        acc = 0.0
        for t in range(d):
            c += e[jmin, t] * e[jmin, t]
            acc += e[jmin, t] * c0[t]
        stalled = not extend_cholesky(h, k, gg, c)
        idx[k] = jmin
        w[k] = 0.0
        ra[k] = -acc
        new = k
        k += 1
        fresh = True
        for _minor in range(kmax + 2):
            if stalled:
                break
            if not fresh and not _gram_chol(e, idx, k, sigma, h):
                stalled = True
                break
            tri_solve(h, k, ra, ga)
            tri_solve(h, k, ones, gg)
            sa = 0.0
            sg = 0.0
            for q in range(k):
                sa += ga[q]
                sg += gg[q]
            if not sg > 0.0:
                stalled = True
                break
            kappa = (1.0 - sa) / sg
            allpos = True
            for q in range(k):
                v[q] = ga[q] + kappa * gg[q]
                if not v[q] > 0.0:
                    allpos = False
            if allpos:
                for q in range(k):
                    w[q] = v[q]
                break
            theta, block = ratio_step(w, v, k)
            if block == new and theta <= 0.0:
                stalled = True
                break
            tot = 0.0
            for q in range(k):
                w[q] = max(w[q] + theta * (v[q] - w[q]), 0.0)
            w[block] = 0.0
            for q in range(k):
                tot += w[q]
            for q in range(k):
                w[q] /= tot
            if block < new:
                new -= 1
            elif block == new:
                new = -1
            k = drop_slot(idx, w, ra, k, block)
            fresh = False
        if stalled:
            # w is still a convex combination, no worse than the tested iterate
            if loose:
                converged = True
                break
            return x2, lb, False, s2
    if not converged:
        return x2, lb, False, s2
    x2 = 0.0
    for t in range(d):
        acc = c0[t]
        for q in range(k):
            acc += w[q] * e[idx[q], t]
        x2 += acc * acc
    for q in range(k):
        lam[idx[q]] += w[q]
    return x2, min(lb, x2), True, s2


@njit(cache=True, error_model="numpy")
def _simplex_scratch(m, d):
    """Scratch space of :func:`_simplex_one` for m vertices in d dimensions: idx, work, h,
    x, et, sc."""
    return (np.empty(d + 2, dtype=np.int64), np.zeros((6, d + 2)), np.zeros((d + 2, d + 2)),
            np.zeros(d), np.empty((d, m)), np.empty(m))


@njit(cache=True, error_model="numpy")
def simplex_batch(edges, offset, rtol, atol, lrtol, latol, cap):
    """Batched driver: edges (n, m, d), offset (n, d) -> weights (n, m), d2, d2_lower, ok,
    far2 (n,) the farthest vertex's squared norm."""
    n, m, d = edges.shape
    lam = np.zeros((n, m))
    d2 = np.zeros(n)
    lo = np.zeros(n)
    far = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    idx, work, h, x, et, sc = _simplex_scratch(m, d)
    for i in range(n):
        d2[i], lo[i], ok[i], far[i] = _simplex_one(edges[i], offset[i], rtol, atol, lrtol,
                                                   latol, cap, lam[i], idx, work, h, x, et, sc)
    return lam, d2, lo, ok, far


@njit(cache=True, error_model="numpy")
def hull_batch(v, p, wt, rtol, atol, lrtol, latol, cap, limit):
    """Whitening fused with Wolfe's method, per case.

    v (n, m, d) vertices, p (n, d) points, wt (1 or n, d, d) upper-triangular whiteners.
    Returns weights (n, m), d2, d2_lower, ok, far2 (n,) and ``overflow`` (n,) bool: cases
    whose whitened coordinates exceed ``limit`` (not solved).
    """
    n, m, d = v.shape
    lam = np.zeros((n, m))
    d2 = np.zeros(n)
    lo = np.zeros(n)
    far = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    over = np.zeros(n, dtype=np.bool_)
    e = np.empty((m, d))
    c0 = np.empty(d)
    idx, work, h, x, et, sc = _simplex_scratch(m, d)
    for i in range(n):
        w = wt[i] if wt.shape[0] > 1 else wt[0]
        if not whiten_case(v[i], p[i], w, True, e, c0) <= limit:
            over[i] = True
            continue
        d2[i], lo[i], ok[i], far[i] = _simplex_one(e, c0, rtol, atol, lrtol, latol, cap,
                                                   lam[i], idx, work, h, x, et, sc)
    return lam, d2, lo, ok, far, over
