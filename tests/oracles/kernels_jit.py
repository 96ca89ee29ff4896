"""Test oracle: compiled reference kernels for the fused kernels of the library.

:func:`unit_wrenches_t` stores every generator's unit-normal wrench in an array (the
expressions of ``poke_gym.mechanics.wrench.wrenches_from_generators``, transposed), which the
fused ``poke_gym.belief.nearest.cone_jit._whiten_features`` forms and whitens in registers
without storing: whitening this array with ``linalg_jit.whiten_cone`` must give its bits.
"""

from __future__ import annotations

from numba import njit

__all__ = ["unit_wrenches_t"]


@njit(cache=True, error_model="numpy")
def unit_wrenches_t(pt, c1, c2, c3, u, vt):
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
