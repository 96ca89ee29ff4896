"""Compiled (numba) dense kernels shared by the nearest-point solvers.

Small dense linear algebra on the active sets (Cholesky factors grown or computed afresh,
triangular solves, the ratio step and the removal of a slot) and the whitening: a covariance
``Sigma = L L^T`` (lower Cholesky factor L) whitens row vectors by ``y = x @ W`` with
``W = L^-T``, upper triangular; the kernels use that structure (the 6-D ones with the
whitener's 21 entries in registers).

The solvers of :mod:`~poke_gym.belief.nearest.simplex_jit` and
:mod:`~poke_gym.belief.nearest.cone_jit` call these kernels. numba's disk cache of a function
is invalidated only by a change of its own file, so :mod:`poke_gym.belief.nearest` gives
those files the modification time of this one whenever it is newer (see
``poke_gym.belief.nearest._KERNEL_CALLS``). Kernels are compiled on first use and cached on
disk (``cache=True``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def whiten(x, wt):
    """``x @ wt`` for x (n, m, d) with wt (1 or n, d, d) upper triangular."""
    n, m, d = x.shape
    out = np.empty((n, m, d))
    for i in range(n):
        w = wt[i] if wt.shape[0] > 1 else wt[0]
        for j in range(m):
            for c in range(d):
                acc = 0.0
                for t in range(c + 1):
                    acc += x[i, j, t] * w[t, c]
                out[i, j, c] = acc
    return out


@njit(cache=True, error_model="numpy")
def _symmetric(c, rtol):
    d = c.shape[0]
    mag = 0.0
    for a in range(d):
        for b in range(d):
            mag = max(mag, abs(c[a, b]))
    for a in range(d):
        for b in range(a):
            if abs(c[a, b] - c[b, a]) > rtol * mag:
                return False
    return True


@njit(cache=True, error_model="numpy")
def _cholesky(c, sing_rtol, low):
    """Lower Cholesky factor of the symmetric part of c into low; False if not (numerically)
    positive definite."""
    d = c.shape[0]
    dmax = 0.0
    for a in range(d):
        dmax = max(dmax, c[a, a])
    for j in range(d):
        s = c[j, j]
        for q in range(j):
            s -= low[j, q] * low[j, q]
        if not s > sing_rtol * dmax:
            return False
        low[j, j] = np.sqrt(s)
        for r in range(j + 1, d):
            t = 0.5 * (c[r, j] + c[j, r])
            for q in range(j):
                t -= low[r, q] * low[j, q]
            low[r, j] = t / low[j, j]
    return True


@njit(cache=True, error_model="numpy")
def whitener_batch(c, sym_rtol, sing_rtol):
    """Transposed inverse Cholesky factors of covariances c (n, d, d).

    Returns wt (n, d, d) with ``x @ wt[i]`` whitening x under ``c[i]``, and a status per case:
    0 fine, 1 not symmetric, 2 not positive definite (or numerically singular).
    """
    n, d, _ = c.shape
    wt = np.zeros((n, d, d))
    status = np.zeros(n, dtype=np.int64)
    low = np.zeros((d, d))
    for i in range(n):
        if not _symmetric(c[i], sym_rtol):
            status[i] = 1
            continue
        if not _cholesky(c[i], sing_rtol, low):
            status[i] = 2
            continue
        # column `col` of the inverse factor X = L^-1 (lower); wt[i] = X^T
        for col in range(d):
            for r in range(col, d):
                t = 1.0 if r == col else 0.0
                for q in range(col, r):
                    t -= low[r, q] * wt[i, col, q]
                wt[i, col, r] = t / low[r, r]
    return wt, status


@njit(cache=True, error_model="numpy")
def whiten_case(v, p, w, centre, out, off):
    """Whiten one case: out (m, d) = (v - c) @ w and off (d,) = (c - p) @ w, with c the vertex
    centroid when ``centre`` else 0. w is upper triangular. Returns the largest absolute
    whitened coordinate (for the overflow check)."""
    m, d = v.shape
    big = 0.0
    for t in range(d):
        acc = 0.0
        if centre:
            for j in range(m):
                acc += v[j, t]
            acc /= m
        off[t] = acc  # the centroid, for now
    for j in range(m):
        for c in range(d):
            acc = 0.0
            for t in range(c + 1):
                acc += (v[j, t] - off[t]) * w[t, c]
            out[j, c] = acc
            big = max(big, abs(acc))
    for c in range(d - 1, -1, -1):  # in place: off[c] only needs off[t] for t <= c
        acc = 0.0
        for t in range(c + 1):
            acc += (off[t] - p[t]) * w[t, c]
        off[c] = acc
        big = max(big, abs(acc))
    return big


@njit(cache=True, error_model="numpy")
def tri_solve(h: np.ndarray, k: int, rhs: np.ndarray, out: np.ndarray) -> None:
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
def extend_cholesky(h: np.ndarray, k: int, row: np.ndarray, c: float) -> bool:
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
def ratio_step(w: np.ndarray, v: np.ndarray, k: int) -> tuple[float, int]:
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
def drop_slot(idx: np.ndarray, w: np.ndarray, rhs: np.ndarray, k: int, slot: int) -> int:
    """Remove ``slot`` from the first k entries of idx, w and rhs; returns the new count."""
    for q in range(slot, k - 1):
        idx[q] = idx[q + 1]
        w[q] = w[q + 1]
        rhs[q] = rhs[q + 1]
    return k - 1


@njit(cache=True, error_model="numpy")
def chol_lower(h: np.ndarray, k: int) -> bool:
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
def cone_norms(at, t, an) -> float:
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


@njit(cache=True, inline="always")
def upper6(w):
    """The 21 upper-triangular entries of the 6 x 6 whitener w, row by row (held in
    registers by the loops that use them)."""
    return (w[0, 0], w[0, 1], w[0, 2], w[0, 3], w[0, 4], w[0, 5],
            w[1, 1], w[1, 2], w[1, 3], w[1, 4], w[1, 5],
            w[2, 2], w[2, 3], w[2, 4], w[2, 5],
            w[3, 3], w[3, 4], w[3, 5],
            w[4, 4], w[4, 5],
            w[5, 5])


@njit(cache=True, inline="always")
def store_whitened6(v0, v1, v2, v3, v4, v5, u, at, an2, j) -> None:
    """``at[c, j] = sum_{q <= c} v_q w[q, c]`` (``u = upper6(w)``), summed from 0.0 in q
    order (the bits of the general loop), and ``an2[j]`` the squared norm of the column
    (summed from 0.0 in coordinate order, as :func:`cone_norms` does)."""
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
    """:func:`store_whitened6` of every generator column of vt (d = 6): one pass along the
    generators with the whitener's entries in registers, the bits of the general loop."""
    u = upper6(w)
    for j in range(vt.shape[1]):
        store_whitened6(vt[0, j], vt[1, j], vt[2, j], vt[3, j], vt[4, j], vt[5, j], u, at,
                         an2, j)


@njit(cache=True, inline="always")
def whiten_target(p, w, t, d) -> None:
    """``t = p @ w`` (w upper triangular), summed as ``whiten_case`` does (target negated)."""
    for c in range(d):
        acc = 0.0
        for q in range(c + 1):
            acc += (0.0 - p[q]) * w[q, c]
        t[c] = -acc


@njit(cache=True, inline="always")
def scale6(t, an, d, m) -> float:
    """The squared scale of :func:`cone_norms` from the squared column norms an (turned
    into norms in place) and the target t."""
    s2 = 0.0
    for q in range(d):
        s2 += t[q] * t[q]
    for j in range(m):
        s2 = max(s2, an[j])
        an[j] = np.sqrt(an[j])
    return s2


@njit(cache=True, inline="always")
def overflows(at, t, s2, limit, d, m) -> bool:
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
    :func:`cone_norms`, and whether any whitened coordinate exceeds ``limit`` in absolute
    value (or is not finite). The same bits as ``whiten_case(v, p, w, False, ...)``
    (the target negated), summed in the same order; the inner loops run along generators.
    """
    d, m = vt.shape
    whiten_target(p, w, t, d)
    if d == 6:
        _whiten6(vt, w, at, an)
        s2 = scale6(t, an, d, m)
    else:
        for c in range(d):
            for j in range(m):
                at[c, j] = 0.0
            for q in range(c + 1):
                wq = w[q, c]
                for j in range(m):
                    at[c, j] += vt[q, j] * wq
        s2 = cone_norms(at, t, an)
    return s2, overflows(at, t, s2, limit, d, m)
