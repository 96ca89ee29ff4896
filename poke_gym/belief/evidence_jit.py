"""Compiled (numba) kernels of the evidence: the per-particle Newton-Euler wrench with its
covariance and log-determinant (:mod:`poke_gym.belief.wrench_gaussian`), and the hull vertices
(:mod:`poke_gym.belief.evidence`). ``poke_gym.mechanics.newton_euler.implied_table_wrench``
and ``poke_gym.mechanics.wrench.wrenches_from_generators`` compute the same quantities in numpy
(tests/test_belief_filter.py compares them).

The fused hull-vertex / whitening / Lawson-Hanson pass lives with the solver it inlines
(``poke_gym.belief.nearest.cone_jit.cone_features_batch``); the kernels here call no kernel of
another file (numba's disk cache would not follow a change there)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _rigid_one(m, cb, ib, rot, pos, om, al, acc, force, contact, gravity, wrench, com, r,
               d, iw, tmp):
    """One particle's table wrench (6,) and COM (3,), with r = R c_b, the tip's lever arm
    d = x - c and I_w = R I_b R^T left in r, d, iw (``implied_table_wrench``'s formulas)."""
    for a in range(3):
        r[a] = rot[a, 0] * cb[0] + rot[a, 1] * cb[1] + rot[a, 2] * cb[2]
        com[a] = pos[a] + r[a]
        d[a] = contact[a] - com[a]
    w0 = om[1] * r[2] - om[2] * r[1]  # om x r
    w1 = om[2] * r[0] - om[0] * r[2]
    w2 = om[0] * r[1] - om[1] * r[0]
    # a_c = acc + al x r + om x (om x r); f = m (a_c - g) - f_tip
    wrench[0] = m * (acc[0] + (al[1] * r[2] - al[2] * r[1]) + (om[1] * w2 - om[2] * w1))
    wrench[1] = m * (acc[1] + (al[2] * r[0] - al[0] * r[2]) + (om[2] * w0 - om[0] * w2))
    wrench[2] = m * (acc[2] + (al[0] * r[1] - al[1] * r[0]) + (om[0] * w1 - om[1] * w0))
    wrench[2] += m * gravity
    for a in range(3):
        wrench[a] -= force[a]
        for b in range(3):
            tmp[a, b] = ib[a, 0] * rot[b, 0] + ib[a, 1] * rot[b, 1] + ib[a, 2] * rot[b, 2]
    for a in range(3):
        for b in range(3):
            iw[a, b] = rot[a, 0] * tmp[0, b] + rot[a, 1] * tmp[1, b] + rot[a, 2] * tmp[2, b]
    o0 = iw[0, 0] * om[0] + iw[0, 1] * om[1] + iw[0, 2] * om[2]  # I_w om
    o1 = iw[1, 0] * om[0] + iw[1, 1] * om[1] + iw[1, 2] * om[2]
    o2 = iw[2, 0] * om[0] + iw[2, 1] * om[1] + iw[2, 2] * om[2]
    for a in range(3):  # tau = I_w al + om x (I_w om) - d x f_tip
        wrench[3 + a] = iw[a, 0] * al[0] + iw[a, 1] * al[1] + iw[a, 2] * al[2]
    wrench[3] += (om[1] * o2 - om[2] * o1) - (d[1] * force[2] - d[2] * force[1])
    wrench[4] += (om[2] * o0 - om[0] * o2) - (d[2] * force[0] - d[0] * force[2])
    wrench[5] += (om[0] * o1 - om[1] * o0) - (d[0] * force[1] - d[1] * force[0])

@njit(cache=True, error_model="numpy")
def _cov_one(m, r, d, iw, fcov, kcov, cx, floor, out, pf, pk, extras):
    """One particle's wrench covariance into out (6, 6): J_f F J_f^T + J_k K J_k^T with
    J_f = [-I; -skew(d)], J_k = [[m I, -m skew(r)], [0, I_w]], plus cx on the torque
    block and the diagonal floor (when ``extras``), symmetrised.

    Each product is summed over the entries of J_f and J_k that are not structurally zero,
    in increasing index order, written out: the terms left out of the dense sums are
    products with an exact zero, so every entry equals the dense sum's up to the sign of an
    entry that is exactly zero (no later step depends on that sign: the Cholesky pivots,
    hence the log-determinant, and the whitened coordinates are the same numbers).
    pf (6, 3) and pk (6, 6) are scratch."""
    d0, d1, d2 = d[0], d[1], d[2]
    j04, j05 = m * r[2], -m * r[1]  # the entries of J_k's top-right block, -m skew(r)
    j13, j15 = -m * r[2], m * r[0]
    j23, j24 = m * r[1], -m * r[0]
    for b in range(3):  # pf = J_f F
        pf[0, b] = -1.0 * fcov[0, b]
        pf[1, b] = -1.0 * fcov[1, b]
        pf[2, b] = -1.0 * fcov[2, b]
        pf[3, b] = d2 * fcov[1, b] + -d1 * fcov[2, b]
        pf[4, b] = -d2 * fcov[0, b] + d0 * fcov[2, b]
        pf[5, b] = d1 * fcov[0, b] + -d0 * fcov[1, b]
    for b in range(6):  # pk = J_k K
        k3, k4, k5 = kcov[3, b], kcov[4, b], kcov[5, b]
        pk[0, b] = ((0.0 + m * kcov[0, b]) + j04 * k4) + j05 * k5
        pk[1, b] = ((0.0 + m * kcov[1, b]) + j13 * k3) + j15 * k5
        pk[2, b] = ((0.0 + m * kcov[2, b]) + j23 * k3) + j24 * k4
        for a in range(3):
            pk[3 + a, b] = ((0.0 + iw[a, 0] * k3) + iw[a, 1] * k4) + iw[a, 2] * k5
    for a in range(6):  # out = pf J_f^T + pk J_k^T
        f0, f1, f2 = pf[a, 0], pf[a, 1], pf[a, 2]
        p0, p1, p2, p3, p4, p5 = pk[a, 0], pk[a, 1], pk[a, 2], pk[a, 3], pk[a, 4], pk[a, 5]
        out[a, 0] = ((f0 * -1.0 + p0 * m) + p4 * j04) + p5 * j05
        out[a, 1] = ((f1 * -1.0 + p1 * m) + p3 * j13) + p5 * j15
        out[a, 2] = ((f2 * -1.0 + p2 * m) + p3 * j23) + p4 * j24
        out[a, 3] = (((f1 * d2 + f2 * -d1) + p3 * iw[0, 0]) + p4 * iw[0, 1]) + p5 * iw[0, 2]
        out[a, 4] = (((f0 * -d2 + f2 * d0) + p3 * iw[1, 0]) + p4 * iw[1, 1]) + p5 * iw[1, 2]
        out[a, 5] = (((f0 * d1 + f1 * -d0) + p3 * iw[2, 0]) + p4 * iw[2, 1]) + p5 * iw[2, 2]
    if extras:
        for a in range(3):
            for b in range(3):
                out[3 + a, 3 + b] += cx[a, b]
    for a in range(6):
        for b in range(a):
            sym = 0.5 * (out[a, b] + out[b, a])
            out[a, b] = sym
            out[b, a] = sym
        if extras:
            out[a, a] += floor[a]

@njit(cache=True, error_model="numpy")
def _chol_logdet(c, low):
    """log det of a symmetric (6, 6) c by Cholesky; NaN if not positive definite."""
    total = 0.0
    for j in range(6):
        v = c[j, j]
        for q in range(j):
            v -= low[j, q] * low[j, q]
        if not v > 0.0:
            return np.nan
        low[j, j] = np.sqrt(v)
        total += np.log(v)
        for i in range(j + 1, 6):
            t = c[i, j]
            for q in range(j):
                t -= low[i, q] * low[j, q]
            low[i, j] = t / low[j, j]
    return total

@njit(cache=True, error_model="numpy")
def _gaussian_into(mass, cb, ib, rot, pos, om, al, acc, force, contact, fcov, kcov, ccov,
                   gravity, floor, mfcov, mkcov, model, wrench, cov, com, logdet, ok):
    """The loop of :func:`_gaussian_batch` for one observation, into wrench (n, 6), cov
    (n, 6, 6), com (n, 3), logdet (n,) and ok (n,)."""
    n = mass.shape[0]
    sf = np.zeros((3, 3))  # skew(f): the contact point's noise, the same for all
    sf[0, 1], sf[0, 2], sf[1, 0] = -force[2], force[1], force[2]
    sf[1, 2], sf[2, 0], sf[2, 1] = -force[0], -force[1], force[0]
    cx = sf @ ccov @ sf.T
    pf, pk, low = np.empty((6, 3)), np.empty((6, 6)), np.zeros((6, 6))
    r, d, iw, tmp = np.empty(3), np.empty(3), np.empty((3, 3)), np.empty((3, 3))
    extra = np.empty((6, 6))
    for k in range(n):
        _rigid_one(mass[k], cb[k], ib[k], rot, pos, om, al, acc, force, contact, gravity,
                   wrench[k], com[k], r, d, iw, tmp)
        _cov_one(mass[k], r, d, iw, fcov, kcov, cx, floor, cov[k], pf, pk, True)
        logdet[k] = _chol_logdet(cov[k], low)
        ok[k] = np.isfinite(logdet[k])
        if model:
            _cov_one(mass[k], r, d, iw, mfcov, mkcov, cx, floor, extra, pf, pk, False)
            for a in range(6):
                for b in range(6):
                    cov[k, a, b] += extra[a, b]


@njit(cache=True, error_model="numpy")
def _gaussian_batch(mass, cb, ib, rot, pos, om, al, acc, force, contact, fcov, kcov, ccov,
                    gravity, floor, mfcov, mkcov, model):
    """Per particle: the Newton-Euler table wrench about its COM and its linearised
    covariance (the formulas of ``implied_table_wrench``), plus the diagonal ``floor``,
    and ``log det`` of that covariance by Cholesky. With ``model``, the model-error
    covariances ``mfcov`` (3, 3) and ``mkcov`` (6, 6) are mapped the same way and added to
    the returned covariance after the log-determinant (which stays the noise's). Returns
    wrench (n, 6), cov (n, 6, 6), com (n, 3), logdet (n,), ok (n,) (False: not positive
    definite)."""
    n = mass.shape[0]
    wrench = np.empty((n, 6))
    cov = np.empty((n, 6, 6))
    com = np.empty((n, 3))
    logdet = np.zeros(n)
    ok = np.ones(n, dtype=np.bool_)
    _gaussian_into(mass, cb, ib, rot, pos, om, al, acc, force, contact, fcov, kcov, ccov,
                   gravity, floor, mfcov, mkcov, model, wrench, cov, com, logdet, ok)
    return wrench, cov, com, logdet, ok


@njit(cache=True, error_model="numpy")
def _gaussian_stack(mass, cb, ib, rot, pos, om, al, acc, force, contact, fcov, kcov, ccov,
                    gravity, floor, mfcov, mkcov, model):
    """:func:`_gaussian_batch` of T observations at once, their inputs stacked along a first
    axis (rot (T, 3, 3), ..., floor (T, 6), model (T,)); the same loop per observation, so
    the same bits. Returns wrench (T, n, 6), cov (T, n, 6, 6), com (T, n, 3), logdet (T, n),
    ok (T, n)."""
    nt, n = rot.shape[0], mass.shape[0]
    wrench = np.empty((nt, n, 6))
    cov = np.empty((nt, n, 6, 6))
    com = np.empty((nt, n, 3))
    logdet = np.zeros((nt, n))
    ok = np.ones((nt, n), dtype=np.bool_)
    for t in range(nt):
        _gaussian_into(mass, cb, ib, rot[t], pos[t], om[t], al[t], acc[t], force[t],
                       contact[t], fcov[t], kcov[t], ccov[t], gravity, floor[t], mfcov[t],
                       mkcov[t], model[t], wrench[t], cov[t], com[t], logdet[t], ok[t])
    return wrench, cov, com, logdet, ok


@njit(cache=True, error_model="numpy")
def _unit_wrenches(phi, c1, c2, c3, u, v):
    """Fill v (m, 6) with the unit-normal wrenches of features phi (m, 5) about the COM
    (c1, c2, c3) at friction u: the expressions of ``wrenches_from_generators``."""
    cu = c3 * u
    for j in range(phi.shape[0]):
        d1, e2, x1, x2, q = phi[j, 0], phi[j, 1], phi[j, 2], phi[j, 3], phi[j, 4]
        v[j, 0] = u * d1
        v[j, 1] = u * e2
        v[j, 2] = 1.0
        v[j, 3] = (x2 - c2) + cu * e2
        v[j, 4] = (c1 - x1) - cu * d1
        v[j, 5] = u * ((q - c1 * e2) + c2 * d1)

@njit(cache=True, error_model="numpy")
def _vertices_batch(phi, com, mus):
    """(n, m, 6) unit-normal wrenches of every particle (see ``_unit_wrenches``)."""
    n = com.shape[0]
    out = np.empty((n, phi.shape[0], 6))
    for i in range(n):
        _unit_wrenches(phi, com[i, 0], com[i, 1], com[i, 2], mus[i], out[i])
    return out
