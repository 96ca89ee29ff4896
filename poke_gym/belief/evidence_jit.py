"""Compiled (numba) kernels of :mod:`poke_gym.belief.evidence`: the per-particle Newton-Euler
wrench with its covariance and log-determinant, and the hull vertices. Imported only when numba
is available; the numpy paths in ``evidence`` compute the same quantities (tested to agree).

The fused hull-vertex / whitening / Lawson-Hanson pass lives in
:mod:`poke_gym.belief.nearest_jit` (``cone_features_batch``), in the file of the solver it
inlines: numba's on-disk cache is keyed by the defining file's contents only, so a kernel here
calling a solver there would be served stale after a change of the solver."""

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
def _cov_one(m, r, d, iw, fcov, kcov, cx, floor, out, jf, jk, pf, pk):
    """One particle's wrench covariance into out (6, 6): J_f F J_f^T + J_k K J_k^T with
    J_f = [-I; -skew(d)], J_k = [[m I, -m skew(r)], [0, I_w]], plus cx on the torque
    block, symmetrised, plus the diagonal floor."""
    for a in range(3):
        for b in range(3):
            jf[a, b] = -1.0 if a == b else 0.0
            jk[a, b] = m if a == b else 0.0
            jk[3 + a, b] = 0.0
            jk[3 + a, 3 + b] = iw[a, b]
    jf[3, 0], jf[3, 1], jf[3, 2] = 0.0, d[2], -d[1]
    jf[4, 0], jf[4, 1], jf[4, 2] = -d[2], 0.0, d[0]
    jf[5, 0], jf[5, 1], jf[5, 2] = d[1], -d[0], 0.0
    jk[0, 3], jk[0, 4], jk[0, 5] = 0.0, m * r[2], -m * r[1]
    jk[1, 3], jk[1, 4], jk[1, 5] = -m * r[2], 0.0, m * r[0]
    jk[2, 3], jk[2, 4], jk[2, 5] = m * r[1], -m * r[0], 0.0
    for a in range(6):
        for b in range(3):
            pf[a, b] = jf[a, 0] * fcov[0, b] + jf[a, 1] * fcov[1, b] + jf[a, 2] * fcov[2, b]
        for b in range(6):
            acc6 = 0.0
            for q in range(6):
                acc6 += jk[a, q] * kcov[q, b]
            pk[a, b] = acc6
    for a in range(6):
        for b in range(6):
            acc6 = pf[a, 0] * jf[b, 0] + pf[a, 1] * jf[b, 1] + pf[a, 2] * jf[b, 2]
            for q in range(6):
                acc6 += pk[a, q] * jk[b, q]
            out[a, b] = acc6
    for a in range(3):
        for b in range(3):
            out[3 + a, 3 + b] += cx[a, b]
    for a in range(6):
        for b in range(a):
            sym = 0.5 * (out[a, b] + out[b, a])
            out[a, b] = sym
            out[b, a] = sym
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
    sf = np.zeros((3, 3))  # skew(f): the contact point's noise, the same for all
    sf[0, 1], sf[0, 2], sf[1, 0] = -force[2], force[1], force[2]
    sf[1, 2], sf[2, 0], sf[2, 1] = -force[0], -force[1], force[0]
    cx = sf @ ccov @ sf.T
    jf, jk = np.zeros((6, 3)), np.zeros((6, 6))
    pf, pk, low = np.empty((6, 3)), np.empty((6, 6)), np.zeros((6, 6))
    r, d, iw, tmp = np.empty(3), np.empty(3), np.empty((3, 3)), np.empty((3, 3))
    extra, zero3, zero6 = np.empty((6, 6)), np.zeros((3, 3)), np.zeros(6)
    for k in range(n):
        _rigid_one(mass[k], cb[k], ib[k], rot, pos, om, al, acc, force, contact, gravity,
                   wrench[k], com[k], r, d, iw, tmp)
        _cov_one(mass[k], r, d, iw, fcov, kcov, cx, floor, cov[k], jf, jk, pf, pk)
        logdet[k] = _chol_logdet(cov[k], low)
        ok[k] = np.isfinite(logdet[k])
        if model:
            _cov_one(mass[k], r, d, iw, mfcov, mkcov, zero3, zero6, extra, jf, jk, pf, pk)
            for a in range(6):
                for b in range(6):
                    cov[k, a, b] += extra[a, b]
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
