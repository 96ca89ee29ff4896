"""Test oracle support: a batch of small active sets ("corrals") with their Gram inverses.

The vectorised active-set solvers of :mod:`tests.oracles.active_set_numpy` keep, for every case of a
batch, at most ``K`` chosen points (slots) and the inverse of their Gram matrix. Adding or
removing one point is a rank-one bordered update of that inverse, ``O(K^2)`` per case and
vectorised across the batch, so no small linear system is ever factorised from scratch inside
the iterations. Inactive slots hold the identity, so every array keeps a fixed shape.

The inverse is only a search device: the solvers certify every answer they return with an
optimality test computed from the weights themselves, never from this inverse.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

_DEPENDENT = 1e-10
"""An added point whose squared distance to the span of the corral, relative to its own squared
norm, is below this is treated as linearly dependent: the case is flagged, never solved
with a near-singular inverse."""


class Corral:
    """Slots, weights and Gram inverse for ``n`` cases with up to ``k`` points each.

    Parameters
    ----------
    n : number of cases.
    k : number of slots per case.
    d : dimension of the (whitened, possibly lifted) points.

    Attributes
    ----------
    idx : (n, k) int array, the vertex index held by each slot (meaningless where inactive).
    act : (n, k) bool array, which slots are in use.
    w : (n, k) array, the weight of each slot (0 where inactive).
    pts : (n, k, d) array, the point held by each slot (0 where inactive), whitened units.
    inv : (n, k, k) array, the inverse of the slots' Gram matrix, identity on inactive slots.
    """

    def __init__(self, n: int, k: int, d: int) -> None:
        self.idx = np.zeros((n, k), dtype=np.intp)
        self.act = np.zeros((n, k), dtype=bool)
        self.w = np.zeros((n, k))
        self.pts = np.zeros((n, k, d))
        self.inv = np.broadcast_to(np.eye(k), (n, k, k)).copy()

    def keep(self, rows: NDArray[np.intp]) -> None:
        """Keep only the cases ``rows`` (an index array), in that order."""
        self.idx = self.idx[rows]
        self.act = self.act[rows]
        self.w = self.w[rows]
        self.pts = self.pts[rows]
        self.inv = self.inv[rows]

    def add(
        self,
        j: NDArray[np.intp],
        point: NDArray[np.float64],
        cross: NDArray[np.float64],
        self_gram: NDArray[np.float64],
    ) -> tuple[NDArray[np.bool_], NDArray[np.intp]]:
        """Put vertex ``j`` (weight 0) into the first free slot of every case.

        Parameters
        ----------
        j : (n,) int array, vertex index to add per case.
        point : (n, d) array, the point of that vertex (whitened units).
        cross : (n, k) array, Gram entries between the new point and every slot (ignored on
            inactive slots).
        self_gram : (n,) array, Gram entry of the new point with itself.

        Returns
        -------
        ok : (n,) bool array; False where there was no free slot or the new point is
            numerically dependent on the corral (that case's state is then left unchanged).
        slot : (n,) int array, the slot that received the new point.
        """
        n, k = self.act.shape
        rows = np.arange(n)
        slot = np.argmin(self.act, axis=1)
        free = ~self.act[rows, slot]
        h = np.where(self.act, cross, 0.0)
        u = np.einsum("nkl,nl->nk", self.inv, h)
        gamma = self_gram - np.einsum("nk,nk->n", h, u)
        ok = free & (gamma > _DEPENDENT * np.abs(self_gram)) & np.isfinite(gamma)
        g = np.where(ok, gamma, 1.0)
        u = np.where(ok[:, None], u, 0.0)
        upd = self.inv + u[:, :, None] * (u / g[:, None])[:, None, :]
        upd[rows, slot, :] = -u / g[:, None]
        upd[rows, :, slot] = -u / g[:, None]
        upd[rows, slot, slot] = 1.0 / g
        self.inv = np.where(ok[:, None, None], upd, self.inv)
        r = rows[ok]
        s = slot[ok]
        self.idx[r, s] = j[ok]
        self.act[r, s] = True
        self.w[r, s] = 0.0
        self.pts[r, s] = point[ok]
        return ok, slot

    def members(self, m: int) -> NDArray[np.bool_]:
        """(n, m) bool array: which vertices are in each case's corral."""
        n, k = self.act.shape
        out = np.zeros((n, m), dtype=bool)
        out[np.repeat(np.arange(n), k)[self.act.ravel()], self.idx[self.act]] = True
        return out

    def scatter(self, rows: NDArray[np.intp], m: int) -> NDArray[np.float64]:
        """(q, m) array: the weight of every vertex for the cases ``rows``."""
        k = self.act.shape[1]
        act = self.act[rows]
        out = np.zeros((rows.size, m))
        sub = np.repeat(np.arange(rows.size), k)[act.ravel()]
        np.add.at(out, (sub, self.idx[rows][act]), self.w[rows][act])
        return out

    def remove(self, rows: NDArray[np.intp], slot: NDArray[np.intp]) -> None:
        """Take slot ``slot[i]`` out of case ``rows[i]`` (a downdate of the inverse).

        Parameters
        ----------
        rows : (q,) int array of distinct case indices.
        slot : (q,) int array, the active slot to free in each of those cases.
        """
        if rows.size == 0:
            return
        inv = self.inv[rows]
        q, k, _ = inv.shape
        sub = np.arange(q)
        col = inv[sub, :, slot]
        piv = col[sub, slot]
        inv = inv - col[:, :, None] * (col / piv[:, None])[:, None, :]
        inv[sub, slot, :] = 0.0
        inv[sub, :, slot] = 0.0
        inv[sub, slot, slot] = 1.0
        self.inv[rows] = inv
        self.act[rows, slot] = False
        self.w[rows, slot] = 0.0
        self.pts[rows, slot] = 0.0

    def solve(self, rows: NDArray[np.intp], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
        """Apply the Gram inverse of cases ``rows`` to ``rhs`` (q, k); 0 on inactive slots."""
        a = self.act[rows]
        out = np.einsum("nkl,nl->nk", self.inv[rows], np.where(a, rhs, 0.0))
        return np.where(a, out, 0.0)


def ratio_step(
    w: NDArray[np.float64], v: NDArray[np.float64], act: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Longest step from feasible ``w`` toward ``v`` keeping every active weight >= 0.

    Parameters
    ----------
    w : (q, k) array, current weights (>= 0 on active slots).
    v : (q, k) array, the subproblem's unconstrained minimiser (some active entry <= 0).
    act : (q, k) bool array, active slots.

    Returns
    -------
    theta : (q,) array in [0, 1], the step length.
    block : (q,) int array, the slot that reaches 0 first (to be removed).
    """
    neg = act & (v <= 0.0)
    denom = np.where(neg, w - v, 1.0)
    ratio = np.where(neg, w / np.where(denom > 0.0, denom, 1.0), np.inf)
    block = np.argmin(ratio, axis=1)
    theta = np.clip(ratio[np.arange(w.shape[0]), block], 0.0, 1.0)
    return theta, block
