"""Compiled (numba) per-case kernels of the two active-set methods of ``active_set``.

The same algorithms as the vectorised numpy versions (Wolfe's minimum-norm point for the
simplex, Lawson-Hanson for the cone), one case at a time in compiled loops, with each small
subproblem (at most ``d + 1`` points) factorised afresh by Cholesky rather than updated, so
they are both faster and better conditioned. Results follow the same contract: an ``ok`` case is
certified by the optimality test on its final weights; the others go to piqp.

The cone solver keeps its active set sorted and factorises the Gram matrix of every new set
afresh, so its weights are a function of the final active set alone, and it can start from a
guessed set (``cone_batch``'s and ``cone_features_batch``'s ``start``: least squares on the
guess, minus the generators of non-positive weight, then the usual iterations and the usual
test): a warm and a cold solve that end on the same set give the same bits. The filter's fused
kernel (unit-normal hull wrenches from generator features, whitening, solve) is here too, in
the file of the solver it inlines, because numba's disk cache is keyed by the defining file
alone: a caller in another file keeps a stale copy of a changed solver.

Importing this module needs numba; :mod:`poke_gym.belief.active_set` does so only if it is
installed. Kernels are compiled on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from poke_gym.belief.whiten_jit import whiten_case


@njit(cache=True, error_model="numpy")
def _tri_solve(h: np.ndarray, k: int, rhs: np.ndarray, out: np.ndarray) -> None:
    """Solve ``L L^T out = rhs`` with the Cholesky factor L in the lower triangle of h."""
    for i in range(k):
        t = rhs[i]
        for q in range(i):
            t -= h[i, q] * out[q]
        out[i] = t / h[i, i]
    for i in range(k - 1, -1, -1):
        t = out[i]
        for q in range(i + 1, k):
            t -= h[q, i] * out[q]
        out[i] = t / h[i, i]


@njit(cache=True, error_model="numpy")
def _extend(h: np.ndarray, k: int, row: np.ndarray, c: float) -> bool:
    """Grow the Cholesky factor in h (leading k x k) by one point.

    row (k,) holds the new point's Gram entries with the k points, c its own; False (factor
    unchanged) when the point is numerically dependent on them."""
    s = c
    for i in range(k):
        t = row[i]
        for q in range(i):
            t -= h[i, q] * h[k, q]
        t /= h[i, i]
        h[k, i] = t
        s -= t * t
    if not s > 1e-13 * abs(c) or not np.isfinite(s):
        return False
    h[k, k] = np.sqrt(s)
    return True


@njit(cache=True, error_model="numpy")
def _ratio(w: np.ndarray, v: np.ndarray, k: int) -> tuple[float, int]:
    """Longest step in [0, 1] from w toward v keeping w >= 0, and the slot that blocks it."""
    theta = 1.0
    block = -1
    for q in range(k):
        if v[q] <= 0.0:
            den = w[q] - v[q]
            r = w[q] / den if den > 0.0 else 0.0
            if block < 0 or r < theta:
                theta = r
                block = q
    return min(max(theta, 0.0), 1.0), block


@njit(cache=True, error_model="numpy")
def _drop(idx: np.ndarray, w: np.ndarray, rhs: np.ndarray, k: int, slot: int) -> int:
    """Remove ``slot`` from the first k entries of idx, w and rhs; returns the new count."""
    for q in range(slot, k - 1):
        idx[q] = idx[q + 1]
        w[q] = w[q + 1]
        rhs[q] = rhs[q + 1]
    return k - 1


@njit(cache=True, error_model="numpy")
def _chol_lower(h: np.ndarray, k: int) -> bool:
    """Cholesky factor, in place, of the symmetric matrix in the lower triangle of h's
    leading k x k block; False when a pivot is numerically zero (a dependent point)."""
    for j in range(k):
        s = h[j, j]
        for q in range(j):
            s -= h[j, q] * h[j, q]
        if not s > 1e-13 * abs(h[j, j]) or not np.isfinite(s):
            return False
        dj = np.sqrt(s)
        h[j, j] = dj
        for i in range(j + 1, k):
            t = h[i, j]
            for q in range(j):
                t -= h[i, q] * h[j, q]
            h[i, j] = t / dj
    return True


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
    return _chol_lower(h, k)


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
        stalled = not _extend(h, k, gg, c)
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
            _tri_solve(h, k, ra, ga)
            _tri_solve(h, k, ones, gg)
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
            theta, block = _ratio(w, v, k)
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
            k = _drop(idx, w, ra, k, block)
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
def simplex_batch(edges, offset, rtol, atol, lrtol, latol, cap):
    """Batched driver: edges (n, m, d), offset (n, d) -> weights (n, m), d2, d2_lower, ok,
    far2 (n,) the farthest vertex's squared norm."""
    n, m, d = edges.shape
    lam = np.zeros((n, m))
    d2 = np.zeros(n)
    lo = np.zeros(n)
    far = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    idx = np.empty(d + 2, dtype=np.int64)
    work = np.zeros((6, d + 2))
    h = np.zeros((d + 2, d + 2))
    x = np.zeros(d)
    et = np.empty((d, m))
    sc = np.empty(m)
    for i in range(n):
        d2[i], lo[i], ok[i], far[i] = _simplex_one(edges[i], offset[i], rtol, atol, lrtol,
                                                   latol, cap, lam[i], idx, work, h, x, et, sc)
    return lam, d2, lo, ok, far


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
    return _chol_lower(h, k)


@njit(cache=True, error_model="numpy")
def _cone_norms(at, t, an) -> float:
    """Column norms an (m,) of the generators at (d, m), and the problem's squared scale
    (the largest squared norm of a generator or of the target t (d,))."""
    d, m = at.shape
    s2 = 0.0
    for q in range(d):
        s2 += t[q] * t[q]
    for j in range(m):
        an[j] = 0.0
    for q in range(d):  # along the generators: the inner loop vectorises
        for j in range(m):
            an[j] += at[q, j] * at[q, j]
    for j in range(m):
        s2 = max(s2, an[j])
        an[j] = np.sqrt(an[j])
    return s2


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
        _tri_solve(h, k, rb, v)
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
    and s2 from :func:`_cone_norms`. Warm start: idx[:k0] (k0 > 0) is a guess of the active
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
            _tri_solve(h, k, rb, v)
            allpos = True
            for p in range(k):
                if not v[p] > 0.0:
                    allpos = False
            if allpos:
                for p in range(k):
                    w[p] = v[p]
                break
            theta, block = _ratio(w, v, k)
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
            k = _drop(idx, w, rb, k, block)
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
def cone_batch(points, target, rtol, atol, lrtol, latol, cap, start):
    """Batched driver: points (n, m, d), target (n, d), warm sets start (n, d) int (-1
    padded; a (0, d) array for none) -> weights (n, m), d2, ok (n,), final active sets
    (n, d) int16 (-1 padded)."""
    n, m, d = points.shape
    mu = np.zeros((n, m))
    d2 = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    act = np.full((n, d), -1, dtype=np.int16)
    an = np.zeros(m)
    idx = np.empty(d + 2, dtype=np.int64)
    work = np.zeros((4, d + 2))
    h = np.zeros((d + 2, d + 2))
    r = np.zeros(d)
    at = np.empty((d, m))
    sc = np.empty(m)
    for i in range(n):
        for j in range(m):
            for q in range(d):
                at[q, j] = points[i, j, q]
        s2 = _cone_norms(at, target[i], an)
        d2[i], ok[i] = _cone_warm(at, an, s2, target[i], rtol, atol, lrtol, latol, cap,
                                  mu[i], idx, start, i, work, h, r, sc, act)
    return mu, d2, ok, act


@njit(cache=True, inline="always")
def _upper6(w):
    """The 21 upper-triangular entries of the 6 x 6 whitener w, row by row (held in
    registers by the loops that use them)."""
    return (w[0, 0], w[0, 1], w[0, 2], w[0, 3], w[0, 4], w[0, 5],
            w[1, 1], w[1, 2], w[1, 3], w[1, 4], w[1, 5],
            w[2, 2], w[2, 3], w[2, 4], w[2, 5],
            w[3, 3], w[3, 4], w[3, 5],
            w[4, 4], w[4, 5],
            w[5, 5])


@njit(cache=True, inline="always")
def _store_whitened6(v0, v1, v2, v3, v4, v5, u, at, an2, j) -> None:
    """``at[c, j] = sum_{q <= c} v_q w[q, c]`` (``u = _upper6(w)``), summed from 0.0 in q
    order (the bits of the general loop), and ``an2[j]`` the squared norm of the column
    (summed from 0.0 in coordinate order, as :func:`_cone_norms` does)."""
    a0 = 0.0 + v0 * u[0]
    a1 = (0.0 + v0 * u[1]) + v1 * u[6]
    a2 = ((0.0 + v0 * u[2]) + v1 * u[7]) + v2 * u[11]
    a3 = (((0.0 + v0 * u[3]) + v1 * u[8]) + v2 * u[12]) + v3 * u[15]
    a4 = ((((0.0 + v0 * u[4]) + v1 * u[9]) + v2 * u[13]) + v3 * u[16]) + v4 * u[18]
    a5 = (((((0.0 + v0 * u[5]) + v1 * u[10]) + v2 * u[14]) + v3 * u[17]) + v4 * u[19]) \
        + v5 * u[20]
    at[0, j], at[1, j], at[2, j], at[3, j], at[4, j], at[5, j] = a0, a1, a2, a3, a4, a5
    an2[j] = (((((0.0 + a0 * a0) + a1 * a1) + a2 * a2) + a3 * a3) + a4 * a4) + a5 * a5


@njit(cache=True, error_model="numpy")
def _whiten6(vt, w, at, an2) -> None:
    """:func:`_store_whitened6` of every generator column of vt (d = 6): one pass along the
    generators with the whitener's entries in registers, the bits of the general loop."""
    u = _upper6(w)
    for j in range(vt.shape[1]):
        _store_whitened6(vt[0, j], vt[1, j], vt[2, j], vt[3, j], vt[4, j], vt[5, j], u, at,
                         an2, j)


@njit(cache=True, inline="always")
def _whiten_target(p, w, t, d) -> None:
    """``t = p @ w`` (w upper triangular), summed as ``whiten_case`` does (target negated)."""
    for c in range(d):
        acc = 0.0
        for q in range(c + 1):
            acc += (0.0 - p[q]) * w[q, c]
        t[c] = -acc


@njit(cache=True, inline="always")
def _scale6(t, an, d, m) -> float:
    """The squared scale of :func:`_cone_norms` from the squared column norms an (turned
    into norms in place) and the target t."""
    s2 = 0.0
    for q in range(d):
        s2 += t[q] * t[q]
    for j in range(m):
        s2 = max(s2, an[j])
        an[j] = np.sqrt(an[j])
    return s2


@njit(cache=True, inline="always")
def _overflows(at, t, s2, limit, d, m) -> bool:
    """Whether a whitened coordinate exceeds ``limit`` in absolute value (or is not
    finite); none can when the scale is within it (each is at most its column's norm)."""
    if s2 <= limit * limit:
        return False
    for c in range(d):
        if not abs(t[c]) <= limit:
            return True
        for j in range(m):
            if not abs(at[c, j]) <= limit:
                return True
    return False


@njit(cache=True, error_model="numpy")
def whiten_cone(vt, p, w, at, t, an, limit) -> tuple[float, bool]:
    """Whiten one cone case, transposed: at (d, m) with ``at[:, j] = v_j @ w`` for the
    generators vt (d, m) (columns), t (d,) = ``p @ w``, an (m,) the column norms.

    w is upper triangular. Returns (s2, overflow): the squared scale of
    :func:`_cone_norms`, and whether any whitened coordinate exceeds ``limit`` in absolute
    value (or is not finite). The same bits as ``whiten_case(v, p, w, False, ...)``
    (the target negated), summed in the same order; the inner loops run along generators.
    """
    d, m = vt.shape
    _whiten_target(p, w, t, d)
    if d == 6:
        _whiten6(vt, w, at, an)
        s2 = _scale6(t, an, d, m)
    else:
        for c in range(d):
            for j in range(m):
                at[c, j] = 0.0
            for q in range(c + 1):
                wq = w[q, c]
                for j in range(m):
                    at[c, j] += vt[q, j] * wq
        s2 = _cone_norms(at, t, an)
    return s2, _overflows(at, t, s2, limit, d, m)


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
    idx = np.empty(d + 2, dtype=np.int64)
    work = np.zeros((6, d + 2))
    h = np.zeros((d + 2, d + 2))
    x = np.zeros(d)
    et = np.empty((d, m))
    sc = np.empty(m)
    for i in range(n):
        w = wt[i] if wt.shape[0] > 1 else wt[0]
        if not whiten_case(v[i], p[i], w, True, e, c0) <= limit:
            over[i] = True
            continue
        d2[i], lo[i], ok[i], far[i] = _simplex_one(e, c0, rtol, atol, lrtol, latol, cap,
                                                   lam[i], idx, work, h, x, et, sc)
    return lam, d2, lo, ok, far, over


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
    at = np.empty((d, m))
    t = np.empty(d)
    an = np.zeros(m)
    sc = np.empty(m)
    idx = np.empty(d + 2, dtype=np.int64)
    work = np.zeros((4, d + 2))
    h = np.zeros((d + 2, d + 2))
    r = np.zeros(d)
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
def _unit_wrenches_t(pt, c1, c2, c3, u, vt):
    """``evidence_jit._unit_wrenches`` written transposed: from the features pt (5, m)
    (rows d_1, d_2, x_1, x_2, q) into vt (6, m), column j the wrench of feature j, one row at
    a time (the same expressions, hence the same bits; the loops run along features)."""
    m = pt.shape[1]
    cu = c3 * u
    for j in range(m):
        vt[0, j] = u * pt[0, j]
    for j in range(m):
        vt[1, j] = u * pt[1, j]
    for j in range(m):
        vt[2, j] = 1.0
    for j in range(m):
        vt[3, j] = (pt[3, j] - c2) + cu * pt[1, j]
    for j in range(m):
        vt[4, j] = (c1 - pt[2, j]) - cu * pt[0, j]
    for j in range(m):
        vt[5, j] = u * ((pt[4, j] - c1 * pt[1, j]) + c2 * pt[0, j])


@njit(cache=True, error_model="numpy")
def _features_whitened6(pt, c1, c2, c3, u, w, at, an2) -> None:
    """:func:`_unit_wrenches_t` then :func:`_whiten6` in one pass along the features: each
    feature's unit-normal wrench (the same expressions) is whitened in registers, never
    stored (the same bits as the two passes)."""
    wu = _upper6(w)
    cu = c3 * u
    for j in range(pt.shape[1]):
        _store_whitened6(u * pt[0, j], u * pt[1, j], 1.0,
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
    _whiten_target(p, w, t, d)
    _features_whitened6(pt, c1, c2, c3, u, w, at, an)
    s2 = _scale6(t, an, d, m)
    return s2, _overflows(at, t, s2, limit, d, m)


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
    at = np.empty((d, m))
    t = np.empty(d)
    an = np.zeros(m)
    sc = np.empty(m)
    idx = np.empty(d + 2, dtype=np.int64)
    work = np.zeros((4, d + 2))
    h = np.zeros((d + 2, d + 2))
    r = np.zeros(d)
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
