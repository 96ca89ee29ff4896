"""Compiled (numba) Lawson-Hanson solver: the nearest point of the cone a hull generates.

One case at a time in compiled loops. The solver keeps its active set sorted and factorises
the Gram matrix of every new set afresh, so its weights are a function of the final active
set alone, and it can start from a guessed set (``cone_batch``'s and
``cone_features_batch``'s ``start``: least squares on the guess, minus the generators of
non-positive weight, then the usual iterations and the usual test): a warm and a cold solve
that end on the same set give the same bits. An ``ok`` case is certified by the optimality
test on its final weights; the others go to the general path
(:mod:`poke_gym.belief.nearest.distance`).

Drivers: :func:`cone_batch` (whitened cases, warm starts), :func:`cone_batch_raw` (raw cases,
whitened first) and :func:`cone_features_batch`, the filter's fused kernel: the unit-normal
hull wrenches of each particle formed from the observation's generator features, whitened in
registers and solved, never stored.

Kernels are compiled on first use and cached on disk (``cache=True``); see
:mod:`~poke_gym.belief.nearest.linalg_jit` for how the cache follows the kernels it calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from poke_gym.belief.nearest.linalg_jit import (
    chol_lower,
    cone_norms,
    drop_slot,
    overflows,
    ratio_step,
    scale6,
    store_whitened6,
    tri_solve,
    upper6,
    whiten_cone,
    whiten_target,
)


@njit(cache=True, error_model="numpy")
def _gram_chol_t(at, idx, k, h) -> bool:
    """Cholesky factor (into h) of the Gram matrix of the columns at[:, idx[:k]]."""
    d = at.shape[0]
    for q in range(k):
        for r in range(q + 1):
            g = 0.0
            for t in range(d):
                g += at[t, idx[q]] * at[t, idx[r]]
            h[q, r] = g
    return chol_lower(h, k)


@njit(cache=True, error_model="numpy")
def _warm_start(at, t, idx, k0, h, rb, v) -> int:
    """A feasible start from the warm set idx[:k0]: sorted here (in place), least squares on
    it, then on what remains after dropping every non-positive weight, until all weights
    are positive. Returns the size k of that set (left sorted in idx[:k], its weights in v,
    its right-hand side ``a_p . t`` in rb, its Cholesky factor in h), or 0 when the guess is
    invalid (an index out of range or repeated), empty or dependent."""
    d, m = at.shape
    if k0 <= 0 or k0 > d:
        return 0
    for p in range(1, k0):  # insertion sort (k0 <= d)
        x = idx[p]
        q = p - 1
        while q >= 0 and idx[q] > x:
            idx[q + 1] = idx[q]
            q -= 1
        idx[q + 1] = x
    for p in range(k0):
        if idx[p] < 0 or idx[p] >= m or (p > 0 and idx[p] == idx[p - 1]):
            return 0
    for p in range(k0):
        acc = 0.0
        for q in range(d):
            acc += at[q, idx[p]] * t[q]
        rb[p] = acc
    k = k0
    while k > 0:  # drop the non-positive weights until least squares is positive
        if not _gram_chol_t(at, idx, k, h):
            return 0
        tri_solve(h, k, rb, v)
        kept = 0
        for p in range(k):
            if v[p] > 0.0:
                idx[kept] = idx[p]
                rb[kept] = rb[p]
                kept += 1
        if kept == k:
            return k
        k = kept
    return 0


@njit(cache=True, error_model="numpy", inline="always")
def _scores(at, r, sc) -> None:
    """sc (m,) = at^T r: each generator's score against the residual r (d,), summed in
    coordinate order; the inner loop runs along the generators."""
    d, m = at.shape
    for j in range(m):
        sc[j] = 0.0
    for q in range(d):
        rq = r[q]
        for j in range(m):
            sc[j] += at[q, j] * rq


@njit(cache=True, error_model="numpy", inline="always")
def _kkt_holds(sc, an, rel, tol) -> bool:
    """The optimality test: ``sc[j] + rel an[j] + tol >= 0`` for every generator j (scores
    sc = A^T r of the residual r, an the generators' norms); one pass without branches."""
    bad = False
    for j in range(sc.shape[0]):
        bad |= sc[j] + rel * an[j] + tol < 0.0
    return not bad


@njit(cache=True, error_model="numpy", inline="always")
def _entering(sc, an, idx, k) -> int:
    """The generator outside idx[:k] of most negative normalised score ``sc / an`` (the
    steepest descent direction; the first of equals), or -1 if no score is negative. sc is
    overwritten with the normalised scores (+inf for a zero generator and the members): a
    division pass that vectorises, then one comparison per generator."""
    m = sc.shape[0]
    for j in range(m):
        sc[j] = sc[j] / an[j] if an[j] > 0.0 else np.inf
    for p in range(k):
        sc[idx[p]] = np.inf
    best = 0.0
    jbest = -1
    for j in range(m):
        if sc[j] < best:
            best = sc[j]
            jbest = j
    return jbest


@njit(cache=True, error_model="numpy")
def _cone_solve(at, an, s2, t, rtol, atol, lrtol, latol, cap, mu, idx, k0, work, h, r,  # noqa: C901
                sc):
    """Lawson-Hanson NNLS for one case; returns (d2, ok, k) and adds the weights to mu (m,).

    at (d, m) are the generators (transposed) and t (d,) the target (whitened units), an (m,)
    and s2 from :func:`cone_norms`. Warm start: idx[:k0] (k0 > 0) is a guess of the active
    set; the main loop starts from least squares on it, or on the part of it left after
    dropping the generators of non-positive weight (:func:`_warm_start`), else from the empty
    set. The optimality test that ends the loop does not depend on the start (when the
    residual is below ``atol sqrt(s2) / 2`` it holds by Cauchy-Schwarz and the scores are not
    computed). The active set is kept sorted and every least-squares solve factorises its Gram
    matrix afresh, so the weights at the test are a function of the set alone: a warm and a
    cold solve ending on the same set give the same bits. On return idx[:k] is the final
    active set (sorted). work (4, d+2), h (d+2, d+2), r (d,) and sc (m,) are scratch space.
    """
    d, m = at.shape
    kmax = d
    w, v, rb = work[0], work[1], work[2]
    k = _warm_start(at, t, idx, k0, h, rb, v) if k0 > 0 else 0
    for p in range(k):
        w[p] = v[p]
    r2 = 0.0
    converged = False
    for _ in range(cap):
        for q in range(d):
            acc = -t[q]
            for p in range(k):
                acc += w[p] * at[q, idx[p]]
            r[q] = acc
        r2 = 0.0
        for q in range(d):
            r2 += r[q] * r[q]
        rn = np.sqrt(r2)
        if 2.0 * rn <= atol * np.sqrt(s2):
            # the test below holds without the scores: each is >= -|a_j| |r| >= -sqrt(s2) |r|
            # (Cauchy-Schwarz) >= -atol s2 / 2; the factor 2 covers their rounding
            converged = True
            break
        _scores(at, r, sc)
        if _kkt_holds(sc, an, rtol * rn, atol * s2):
            converged = True
            break
        loose = _kkt_holds(sc, an, lrtol * rn, latol * s2)
        jbest = _entering(sc, an, idx, k) if k < kmax else -1
        if jbest < 0 or k == kmax:
            if loose:
                converged = True
                break
            return r2, False, k
        acc = 0.0
        for q in range(d):
            acc += at[q, jbest] * t[q]
        new = k  # insert jbest at its sorted slot
        while new > 0 and idx[new - 1] > jbest:
            idx[new] = idx[new - 1]
            w[new] = w[new - 1]
            rb[new] = rb[new - 1]
            new -= 1
        idx[new] = jbest
        w[new] = 0.0
        rb[new] = acc
        k += 1
        stalled = False
        for _minor in range(kmax + 2):
            if not _gram_chol_t(at, idx, k, h):
                stalled = True
                break
            tri_solve(h, k, rb, v)
            allpos = True
            for p in range(k):
                if not v[p] > 0.0:
                    allpos = False
            if allpos:
                for p in range(k):
                    w[p] = v[p]
                break
            theta, block = ratio_step(w, v, k)
            if block == new and theta <= 0.0:
                stalled = True
                break
            for p in range(k):
                w[p] = max(w[p] + theta * (v[p] - w[p]), 0.0)
            w[block] = 0.0
            if block < new:
                new -= 1
            elif block == new:
                new = -1
            k = drop_slot(idx, w, rb, k, block)
        if stalled:
            if loose:
                converged = True
                break
            return r2, False, k
    if not converged:
        return r2, False, k
    r2 = 0.0
    for q in range(d):
        acc = -t[q]
        for p in range(k):
            acc += w[p] * at[q, idx[p]]
        r2 += acc * acc
    for p in range(k):
        mu[idx[p]] += w[p]
    return r2, True, k


@njit(cache=True, error_model="numpy")
def _cone_warm(at, an, s2, t, rtol, atol, lrtol, latol, cap, mu, idx, start, i, work, h, r,
               sc, act):
    """One case from the warm set ``start[i]`` (-1 padded; no row when start has none),
    again from the empty set if that fails; writes the final set to ``act[i]`` (-1 padded,
    all -1 when not ok). Returns (d2, ok)."""
    d = at.shape[0]
    k0 = 0
    if start.shape[0] > i:
        while k0 < min(d, start.shape[1]) and start[i, k0] >= 0:
            idx[k0] = start[i, k0]
            k0 += 1
    r2, ok, k = 0.0, False, 0
    for _attempt in range(2):  # one call site: the solver is inlined here
        r2, ok, k = _cone_solve(at, an, s2, t, rtol, atol, lrtol, latol, cap, mu, idx, k0,
                                work, h, r, sc)
        if ok or k0 == 0:
            break
        k0 = 0
    for p in range(act.shape[1]):
        act[i, p] = idx[p] if ok and p < k else -1
    return r2, ok


@njit(cache=True, error_model="numpy")
def _cone_scratch(m, d):
    """Scratch space of :func:`_cone_warm` for m generators in d dimensions: at, an, sc,
    idx, work, h, r."""
    return (np.empty((d, m)), np.zeros(m), np.empty(m), np.empty(d + 2, dtype=np.int64),
            np.zeros((4, d + 2)), np.zeros((d + 2, d + 2)), np.zeros(d))


@njit(cache=True, error_model="numpy")
def cone_batch(points, target, rtol, atol, lrtol, latol, cap, start):
    """Batched driver: points (n, m, d), target (n, d), warm sets start (n, d) int (-1
    padded; a (0, d) array for none) -> weights (n, m), d2, ok (n,), final active sets
    (n, d) int16 (-1 padded)."""
    n, m, d = points.shape
    mu = np.zeros((n, m))
    d2 = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    act = np.full((n, d), -1, dtype=np.int16)
    at, an, sc, idx, work, h, r = _cone_scratch(m, d)
    for i in range(n):
        for j in range(m):
            for q in range(d):
                at[q, j] = points[i, j, q]
        s2 = cone_norms(at, target[i], an)
        d2[i], ok[i] = _cone_warm(at, an, s2, target[i], rtol, atol, lrtol, latol, cap,
                                  mu[i], idx, start, i, work, h, r, sc, act)
    return mu, d2, ok, act


@njit(cache=True, error_model="numpy")
def cone_batch_raw(v, p, wt, rtol, atol, lrtol, latol, cap, limit):
    """Whitening fused with Lawson-Hanson NNLS, per case (cold starts).

    v (n, m, d) generators, p (n, d) targets, wt (1 or n, d, d) upper-triangular whiteners.
    Returns weights (n, m), d2 (n,), ok (n,), overflow (n,) as :func:`hull_batch`.
    """
    n, m, d = v.shape
    mu = np.zeros((n, m))
    d2 = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    over = np.zeros(n, dtype=np.bool_)
    vt = np.empty((d, m))
    t = np.empty(d)
    at, an, sc, idx, work, h, r = _cone_scratch(m, d)
    act = np.empty((1, d), dtype=np.int16)
    none = np.empty((0, d), dtype=np.int16)
    for i in range(n):
        w = wt[i] if wt.shape[0] > 1 else wt[0]
        for j in range(m):
            for c in range(d):
                vt[c, j] = v[i, j, c]
        s2, over[i] = whiten_cone(vt, p[i], w, at, t, an, limit)
        if over[i]:
            continue
        d2[i], ok[i] = _cone_warm(at, an, s2, t, rtol, atol, lrtol, latol, cap, mu[i], idx,
                                  none, 0, work, h, r, sc, act)
    return mu, d2, ok, over


@njit(cache=True, error_model="numpy")
def _features_whitened6(pt, c1, c2, c3, u, w, at, an2) -> None:
    """:func:`_unit_wrenches_t` then :func:`_whiten6` in one pass along the features: each
    feature's unit-normal wrench (the same expressions) is whitened in registers, never
    stored (the same bits as the two passes)."""
    wu = upper6(w)
    cu = c3 * u
    for j in range(pt.shape[1]):
        store_whitened6(u * pt[0, j], u * pt[1, j], 1.0,
                         (pt[3, j] - c2) + cu * pt[1, j],
                         (c1 - pt[2, j]) - cu * pt[0, j],
                         u * ((pt[4, j] - c1 * pt[1, j]) + c2 * pt[0, j]), wu, at, an2, j)


@njit(cache=True, error_model="numpy")
def _whiten_features(pt, c1, c2, c3, u, p, w, at, t, an, limit) -> tuple[float, bool]:
    """``whiten_cone(vt, p, w, at, t, an, limit)`` of the unit-normal wrenches ``vt`` of the
    features pt (5, m) at COM (c1, c2, c3) and friction u, without forming vt (d = 6):
    :func:`_features_whitened6`, then whiten_cone's target, scale and overflow test (the same
    operations, the same bits)."""
    d, m = 6, pt.shape[1]
    whiten_target(p, w, t, d)
    _features_whitened6(pt, c1, c2, c3, u, w, at, an)
    s2 = scale6(t, an, d, m)
    return s2, overflows(at, t, s2, limit, d, m)


@njit(cache=True, error_model="numpy")
def cone_features_batch(pt, com, mus, p, wt, rtol, atol, lrtol, latol, cap, limit, start,
                        weights):
    """Per case: the unit-normal wrenches of ``wrenches_from_generators`` (same
    expressions), whitened as ``whiten_cone`` does (``_whiten_features``: formed and whitened
    in one pass, the same bits as ``_unit_wrenches_t`` then ``whiten_cone``) and solved by
    Lawson-Hanson (``_cone_warm``), as ``cone_batch_raw`` does with materialised vertices.

    pt (5, m) are the generator features transposed (``HullGenerators.features.T``), com
    (n, 3) the particles' COMs, mus (n,) their friction, p (n, 6) the targets and wt (1 or n,
    6, 6) the whiteners. start (n, 6) int holds each case's warm-start active set (-1
    padded; a (0, 6) array for cold starts everywhere). Returns d2 (n,), the weights (n, m)
    (a (0, m) array unless ``weights``), ok (n,) (False also for an overflowing case) and the
    final active sets (n, 6) int16 (-1 padded; all -1 where not ok)."""
    n, m, d = com.shape[0], pt.shape[1], 6
    d2 = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    mu = np.zeros((n if weights else 0, m))
    scratch = np.zeros(m)  # the weights of one case when they are not kept
    act = np.full((n, d), -1, dtype=np.int16)
    t = np.empty(d)
    at, an, sc, idx, work, h, r = _cone_scratch(m, d)
    for i in range(n):
        w = wt[i] if wt.shape[0] > 1 else wt[0]
        s2, over = _whiten_features(pt, com[i, 0], com[i, 1], com[i, 2], mus[i], p[i], w, at,
                                    t, an, limit)
        if over:
            continue
        row = mu[i] if weights else scratch
        d2[i], ok[i] = _cone_warm(at, an, s2, t, rtol, atol, lrtol, latol, cap, row, idx,
                                  start, i, work, h, r, sc, act)
        if not weights:
            for q in range(d):
                if act[i, q] >= 0:
                    scratch[act[i, q]] = 0.0
    return d2, mu, ok, act
