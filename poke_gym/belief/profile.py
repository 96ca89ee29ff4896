"""The edges of the marginal (profile) likelihood intervals, found by search.

A parameter's marginal interval at level ``L`` is the alpha-cut of its profile possibility
``pi_j(t) = max_{theta: theta_j = t} exp(l(theta) - l*)`` at ``alpha = exp(-chi2_1(L) / 2)``:
the projection onto ``theta_j`` of the region ``R = {theta : 2 (l* - l(theta)) <= chi2_1(L)}``.
The particles inside ``R`` reach its projection's ends only rarely (with 128 particles in 11
dimensions the particle maximum underestimates the profile near its edge, which makes the
interval too narrow: the unsound direction). :class:`ProfileSearch` therefore keeps, per
level, parameter and side, one *edge point*: a point of ``R`` found by a search for the
largest (smallest) ``theta_j`` inside ``R``. Every point it reports has been evaluated
against the whole stored history and lies in ``R``, so the interval spanned by the region's
particles and the edge points is an inner approximation of the profile interval that only
grows with the search; the remaining gap is bounded by the search's resolution
(:attr:`ProfileSearch.resolution`), which the likelihood rule adds as a margin.

The search, per edge and iteration, scores ``batch`` proposals of three kinds with the
filter's exact early rejection against the region's threshold (the metric is that of the
region's particle cloud):

- *line*: points on the ridge ``best + t u_j`` from the highest-likelihood point, ``u_j`` the
  metric's steepest direction for ``theta_j`` (for a Gaussian region the projection's end lies
  on it), at line parameters around the current edge's;
- *noise*: a Gaussian step from the edge point plus a one-sided step along the direction in
  which ``theta_j`` grows fastest there;
- *tangent*: steps from the edge point along the region's boundary (the growth direction made
  orthogonal to the log-likelihood's gradient, estimated by forward differences on a 4-D
  subspace, then moved back inside by the point's slack above the threshold).

The proposal inside ``R`` with the largest ``theta_j`` replaces the edge point if it improves
it (the step scale then grows by 1.5, else shrinks by 0.6). The search's resolution at each
edge (:meth:`ProfileSearch.resolution`, added by the likelihood rule as a margin) is the
largest of the last proposals' span when the edge stalled, :data:`_GAIN_FACTOR` times the
running mean of its recent gains while it still moves, and :data:`SHORTFALL` times its
distance from the best point. Edge points persist between updates: after a new observation
each is scored again and kept only while it still lies in ``R`` (else the region particle with
the extreme ``theta_j`` restarts it). One more chain climbs ``l`` itself, so that the
threshold uses the largest log-likelihood found (particles included).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.chi2 import chi2_quantile
from poke_gym.belief.particles import N_PARAMS, to_physical

__all__ = ["ProfileSearch", "ScoreFn"]

Array = NDArray[np.float64]

ScoreFn = Callable[[Array, Array], tuple[Array, NDArray[np.bool_]]]
"""``score(z (k, 11), threshold (k,)) -> (log_lik (k,), alive (k,))``: the cumulative
log-likelihood of proposals over the stored history, exact where ``alive`` (the rest fell
below their threshold and were dropped early; their value is an upper bound)."""

_GROW, _SHRINK = 1.5, 0.6
_MAX_SCALE, _START_SCALE = 3.0, 0.5

_GAIN_FACTOR = 3.0
"""The gap a still-moving edge has left, in running means of its recent gains (a gain that
halves per iteration leaves twice the last one; this allows for slower convergence)."""

SHORTFALL: float = 0.05
"""The least margin of a searched edge, as a fraction of its distance from the highest-
likelihood point: on Gaussian regions with correlated coordinates (``tests/test_belief_profile.py``)
the search stops 2-7% short of the projection's end after 10-40 iterations."""


@dataclass
class _Edges:
    """The search state at one level, for the q searched parameters: ``z`` (q, 2, 11) edge
    points (None before the first search), ``scale`` (q, 2) step scales, ``step`` (q, 2) the
    search's resolution at each edge (physical units; the module docstring gives its rule)."""

    z: Array | None
    scale: Array
    step: Array
    gain: Array | None = None  # (q, 2) running mean of the last iterations' gains


class ProfileSearch:
    """Edge points of the marginal likelihood intervals at fixed levels.

    Parameters
    ----------
    levels : the credibility levels whose edges are kept (each in (0, 1)).
    iterations : search iterations per :meth:`advance`.
    batch : proposals per edge and iteration.
    parameters : (p,) bool, the parameters whose edges are searched (default all).
    seed : seed of the search's own generators, one per level (the search never draws from
        the filter's generator, so the particles do not depend on which levels are searched
        and the edges at one level not on the others).
    """

    def __init__(self, levels: tuple[float, ...], iterations: int, batch: int,
                 parameters: NDArray[np.bool_] | None = None, seed: int = 0) -> None:
        lv = tuple(float(x) for x in levels)
        if any(not 0.0 < x < 1.0 for x in lv):
            raise ValueError(f"ProfileSearch: levels must lie in (0, 1), got {levels!r}")
        if int(iterations) < 0 or int(batch) < 1:
            raise ValueError("ProfileSearch: iterations must be >= 0 and batch >= 1")
        self.levels = lv
        self.iterations = int(iterations)
        self.batch = int(batch)
        sel = np.ones(N_PARAMS, dtype=bool) if parameters is None else np.asarray(parameters,
                                                                                  dtype=bool)
        if sel.shape != (N_PARAMS,) or not np.any(sel):
            raise ValueError("ProfileSearch: parameters must be a (11,) bool mask, one True")
        self.parameters = sel
        self._rngs = {x: np.random.default_rng([int(seed), int(round(x * 1e9))]) for x in lv}
        self._climb_rng = np.random.default_rng([int(seed), 0])
        self._edges: dict[float, _Edges] = {}
        self._best: Array | None = None  # (11,) the highest-likelihood point found
        self._best_l = float("-inf")  # its cumulative log-likelihood (the thresholds' l*)

    # ------------------------------------------------------------------ reading
    def edges(self, level: float) -> Array | None:
        """(p, 2) physical values of the edge points at ``level`` (below, above; NaN for a
        parameter not searched), or None."""
        e = self._edges.get(float(level))
        if e is None or e.z is None:
            return None
        out = np.full((N_PARAMS, 2), np.nan)
        sel = np.flatnonzero(self.parameters)
        phys = to_physical(e.z.reshape(-1, N_PARAMS)).reshape(sel.size, 2, N_PARAMS)
        out[sel] = np.stack([phys[i, :, j] for i, j in enumerate(sel)])
        return out

    @property
    def best_log_lik(self) -> float:
        """The largest cumulative log-likelihood found (particles included) at the last
        search: the ``l*`` of the searched regions (-inf before the first search)."""
        return self._best_l

    def resolution(self, level: float) -> Array | None:
        """(p, 2) the search's resolution at each edge (physical units; NaN for a parameter
        not searched; see the module docstring), or None before the first search."""
        e = self._edges.get(float(level))
        if e is None or e.z is None:
            return None
        out = np.full((N_PARAMS, 2), np.nan)
        out[self.parameters] = e.step
        return out

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Array]:
        """The search state as named arrays (for saving and snapshots)."""
        out: dict[str, Array] = {}
        if self._best is not None:
            out["best"] = self._best.copy()
            out["best_l"] = np.array(self._best_l)
        out["rng_climb"] = np.array(json.dumps(self._climb_rng.bit_generator.state))
        for i, lv in enumerate(self.levels):
            out[f"rng{i}"] = np.array(json.dumps(self._rngs[lv].bit_generator.state))
        for i, lv in enumerate(self.levels):
            e = self._edges.get(lv)
            if e is not None and e.z is not None:
                out[f"z{i}"], out[f"scale{i}"], out[f"step{i}"] = e.z.copy(), e.scale.copy(), \
                    e.step.copy()
                if e.gain is not None:
                    out[f"gain{i}"] = e.gain.copy()
        return out

    def load_state_dict(self, state: dict[str, Array]) -> None:
        """Restore what :meth:`state_dict` returned."""
        self._best = np.array(state["best"], dtype=np.float64) if "best" in state else None
        self._best_l = float(state["best_l"]) if "best" in state else float("-inf")
        self._edges = {}
        self._climb_rng.bit_generator.state = json.loads(str(state["rng_climb"]))
        for i, lv in enumerate(self.levels):
            self._rngs[lv].bit_generator.state = json.loads(str(state[f"rng{i}"]))
            if f"z{i}" in state:
                gain = state.get(f"gain{i}")
                self._edges[lv] = _Edges(z=np.array(state[f"z{i}"], dtype=np.float64),
                                         scale=np.array(state[f"scale{i}"], dtype=np.float64),
                                         step=np.array(state[f"step{i}"], dtype=np.float64),
                                         gain=None if gain is None else np.array(gain))

    def reset(self) -> None:
        """Forget every edge point (a new particle population)."""
        self._edges, self._best, self._best_l = {}, None, float("-inf")

    # ------------------------------------------------------------------ search
    def advance(self, score: ScoreFn, z: Array, log_lik: Array, metric_floor: Array,
                iterations: int | None = None) -> None:
        """Re-score the edge points against the current history and search on.

        Parameters
        ----------
        score : the filter's scoring function (:data:`ScoreFn`).
        z : (n, 11) the particles' coordinates.
        log_lik : (n,) their cumulative log-likelihoods.
        metric_floor : (11,) smallest standard deviation of the proposal metric per
            coordinate.
        iterations : overrides :attr:`iterations` for this call.
        """
        its = self.iterations if iterations is None else int(iterations)
        best_z, best_l = self._climb(score, z, log_lik, metric_floor, self._climb_rng, its)
        for lv in self.levels:
            thr = best_l - 0.5 * chi2_quantile(lv, 1)
            self._search_level(lv, thr, score, z, log_lik, best_z, metric_floor, self._rngs[lv],
                               its)

    def _climb(self, score: ScoreFn, z: Array, log_lik: Array, floor: Array,
               rng: np.random.Generator, its: int) -> tuple[Array, float]:
        """The highest-likelihood point: the best particle or the kept best point, climbed."""
        i = int(np.argmax(log_lik))
        x, fx = z[i].copy(), float(log_lik[i])
        if self._best is not None:
            lb, ok = score(self._best[None], np.array([fx]))
            if ok[0] and lb[0] > fx:
                x, fx = self._best.copy(), float(lb[0])
        a = _metric(z, log_lik, floor)
        s = _START_SCALE
        for _ in range(its):
            prop = x + s * (rng.standard_normal((self.batch, N_PARAMS)) @ a.T)
            lp, ok = score(prop, np.full(self.batch, fx))
            lp = np.where(ok, lp, -np.inf)
            k = int(np.argmax(lp))
            if lp[k] > fx:
                x, fx, s = prop[k], float(lp[k]), min(s * _GROW, _MAX_SCALE)
            else:
                s *= _SHRINK
        self._best, self._best_l = x, fx
        return x, fx

    def _search_level(self, lv: float, thr: float, score: ScoreFn, z: Array, log_lik: Array,
                      best_z: Array, floor: Array, rng: np.random.Generator, its: int) -> None:
        p, sel = N_PARAMS, np.flatnonzero(self.parameters)
        q = sel.size
        inside = log_lik >= thr
        region = z[inside] if np.count_nonzero(inside) else best_z[None]
        a = _metric(z, log_lik, floor, inside)
        theta_r = to_physical(region)[:, sel]
        start = np.stack([region[np.argmin(theta_r, axis=0)],
                          region[np.argmax(theta_r, axis=0)]], axis=1)  # (q, 2, 11)
        e = self._edges.get(lv)
        if e is None or e.z is None:
            e = _Edges(z=start, scale=np.full((q, 2), _START_SCALE), step=np.zeros((q, 2)))
        else:
            lz, ok = score(e.z.reshape(-1, p), np.full(2 * q, thr))
            kept = (ok & (lz >= thr)).reshape(q, 2)
            e.z = np.where(kept[:, :, None], e.z, start)
            e.scale = np.where(kept, e.scale, _START_SCALE)
            if e.gain is not None:
                e.gain = np.where(kept, e.gain, 0.0)
            # a region particle may reach further than a kept edge point
            e.z = _further(e.z, start, sel)
        sides = np.array([-1.0, 1.0])
        # the ridge from the best point: for a Gaussian region the projection's end lies on
        # the line best + t u_j (u_j the metric's steepest direction for theta_j)
        line = _ridges(np.broadcast_to(best_z, (q, 2, p)), a, sel) * sides[None, :, None]
        theta_best = to_physical(best_z[None])[0, sel]
        n_line = max(self.batch // 2, 1)
        n_noise = self.batch - n_line
        frac = np.linspace(-0.25, 1.0, n_line)[None, None, :, None]
        for _ in range(its):
            cur = _values(e.z, sel)  # (q, 2)
            rate = np.stack([(line[i, :, :] @ _grad_at(best_z, j)) for i, j in enumerate(sel)])
            reach = (cur - theta_best[:, None]) / np.where(np.abs(rate) > 1e-300, rate, 1.0)
            reach = np.maximum(reach, 0.0)[:, :, None, None]  # (q, 2, 1, 1) line parameter
            sc = e.scale[:, :, None, None]
            t = reach * (1.0 + sc * frac) + sc * np.abs(frac) * 0.1
            on_line = best_z + t * line[:, :, None, :]
            ridge = _ridges(e.z, a, sel)  # (q, 2, 11) unit steps along growing theta_j
            noise = rng.standard_normal((q, 2, n_noise, p)) @ a.T
            push = np.abs(rng.standard_normal((q, 2, n_noise, 1)))
            around = e.z[:, :, None, :] + sc * (0.3 * noise + push * sides[None, :, None, None]
                                                * ridge[:, :, None, :])
            tangent = _tangent_steps(score, e.z, a, ridge * sides[None, :, None], thr,
                                     sc[..., 0, 0], rng)
            prop = np.concatenate([on_line, around, tangent], axis=2)
            flat = prop.reshape(-1, p)
            lz, ok = score(flat, np.full(flat.shape[0], thr))
            nb = prop.shape[2]
            good = (ok & (lz >= thr)).reshape(q, 2, nb)
            with np.errstate(over="ignore", invalid="ignore"):  # (far proposals: refused)
                tp = to_physical(flat).reshape(q, 2, nb, p)
            val = np.stack([tp[i, :, :, j] for i, j in enumerate(sel)])  # (q, 2, nb)
            gain = np.where(good, (val - cur[:, :, None]) * sides[None, :, None], -np.inf)
            k = np.argmax(gain, axis=2)
            g = np.take_along_axis(gain, k[:, :, None], axis=2)[:, :, 0]
            moved = g > 0
            newz = np.take_along_axis(prop, k[:, :, None, None], axis=2)[:, :, 0, :]
            e.z = np.where(moved[:, :, None], newz, e.z)
            # the span of the proposals with a value (a far one can overflow to_physical: it
            # tells nothing of the gap left); none with a value: the last resolution stands
            dist = np.where(np.isfinite(val), np.abs(val - cur[:, :, None]), -np.inf)
            span = np.max(dist, axis=2)
            span = np.where(np.isfinite(span), span, e.step)
            gain = np.where(moved, g, 0.0)
            e.gain = gain if e.gain is None else 0.5 * (e.gain + gain)
            # still moving: the gap left is of the order of a few recent gains
            e.step = np.maximum(np.where(moved, 0.0, span), _GAIN_FACTOR * e.gain)
            e.scale = np.where(moved, np.minimum(e.scale * _GROW, _MAX_SCALE), e.scale * _SHRINK)
        e.step = np.maximum(e.step, SHORTFALL * np.abs(_values(e.z, sel) - theta_best[:, None]))
        self._edges[lv] = e


_FD_STEP = 0.05
"""Forward-difference step of :func:`_tangent_steps`, in units of the metric."""


def _tangent_steps(score: ScoreFn, z: Array, a: Array, up: Array, thr: float,
                   scale: Array, rng: np.random.Generator, dims: int = 4) -> Array:
    """(q, 2, 3, 11) steps from the edge points ``z`` (q, 2, 11) that follow the region's
    boundary. In the metric ``a a^T`` (whitened coordinates) and within a ``dims``-dimensional
    subspace spanned by the direction ``up`` (q, 2, 11; along which the parameter grows) and
    random directions: ``up`` made orthogonal to the log-likelihood's gradient there (forward
    differences along the subspace's axes, exact scores), at three lengths (``scale`` (q, 2)
    times 0.5, 1, 2), moved back along the gradient by the point's slack above ``thr`` (the
    first-order step onto the boundary). The subspace keeps the cost at ``dims`` scores per
    edge point (the full gradient would need 11)."""
    q, p = z.shape[0], N_PARAMS
    w_up = np.linalg.solve(a, up.reshape(-1, p).T).T  # (2q, 11) whitened
    basis = np.empty((2 * q, dims, p))
    basis[:, 0] = w_up / np.maximum(np.linalg.norm(w_up, axis=1, keepdims=True), 1e-300)
    extra = rng.standard_normal((2 * q, dims - 1, p))
    for k in range(1, dims):  # Gram-Schmidt against the earlier axes
        v = extra[:, k - 1] - np.einsum("nd,ndi->ni", np.einsum("ndi,ni->nd", basis[:, :k],
                                                                extra[:, k - 1]), basis[:, :k])
        basis[:, k] = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-300)
    pts = z.reshape(-1, p)
    probe = pts[:, None, :] + _FD_STEP * basis @ a.T  # (2q, dims, 11)
    both = np.concatenate([pts, probe.reshape(-1, p)])
    ll, _ = score(both, np.full(both.shape[0], -np.inf))
    l0 = ll[:pts.shape[0]]
    g = (ll[pts.shape[0]:].reshape(-1, dims) - l0[:, None]) / _FD_STEP  # along the axes
    g = np.where(np.isfinite(g), g, 0.0)  # (outside the support: no information)
    grad = np.einsum("nd,ndi->ni", g, basis)  # the gradient's part in the subspace
    up_s = basis[:, 0] * np.einsum("ni,ni->n", w_up, basis[:, 0])[:, None]
    gg = np.einsum("ni,ni->n", grad, grad)
    tiny = gg <= 1e-24
    u = up_s - np.where(tiny, 0.0, np.einsum("ni,ni->n", up_s, grad)
                        / np.where(tiny, 1.0, gg))[:, None] * grad
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    slack = np.maximum(l0 - thr, 0.0)
    back = np.where(tiny, 0.0, -slack / np.where(tiny, 1.0, gg))[:, None] * grad
    lengths = np.array([0.5, 1.0, 2.0])[None, :, None] * scale.reshape(-1)[:, None, None]
    w = lengths * u[:, None, :] + back[:, None, :]
    return (pts[:, None, :] + w @ a.T).reshape(q, 2, 3, p)


def _grad_at(z: Array, j: int) -> Array:
    """(11,) gradient of ``theta_j`` at the coordinates ``z`` (11,) (central differences)."""
    h = 1e-7 * np.maximum(np.abs(z), 1e-3)
    pts = np.concatenate([z + np.diag(h), z - np.diag(h)])
    t = to_physical(pts)[:, j]
    return (t[:N_PARAMS] - t[N_PARAMS:]) / (2.0 * h)


def _values(z: Array, sel: NDArray[np.intp]) -> Array:
    """(q, 2) ``theta_j`` of the edge points ``z`` (q, 2, 11) of the parameters ``sel``."""
    t = to_physical(z.reshape(-1, N_PARAMS)).reshape(sel.size, 2, N_PARAMS)
    return np.stack([t[i, :, j] for i, j in enumerate(sel)])


def _metric(z: Array, log_lik: Array, floor: Array,
            inside: NDArray[np.bool_] | None = None) -> Array:
    """(11, 11) Cholesky factor of the proposal metric: the covariance of the whole particle
    population (a sample of the posterior: its shape is the likelihood region's where the
    prior is flat; the region's own few particles, a truncated sample, point the ridge
    astray), plus the floor's variances."""
    cov = np.cov(z.T) if z.shape[0] > 1 else np.zeros((N_PARAMS, N_PARAMS))
    cov = 0.5 * (cov + cov.T) + np.diag(np.asarray(floor, dtype=np.float64) ** 2)
    return np.linalg.cholesky(cov)


def _ridges(z: Array, a: Array, sel: NDArray[np.intp]) -> Array:
    """(q, 2, 11) for every edge point the unit step (in the metric ``a a^T``) along which
    its ``theta_j`` grows fastest: ``C g / sqrt(g^T C g)``, ``g`` the gradient of
    ``theta_j`` in the coordinates (central differences)."""
    p = N_PARAMS
    cov = a @ a.T
    h = 1e-6 * np.maximum(np.sqrt(np.diag(cov)), 1e-9)
    pts = z.reshape(-1, p)
    plus = pts[:, None, :] + np.diag(h)[None]
    minus = pts[:, None, :] - np.diag(h)[None]
    tp = to_physical(plus.reshape(-1, p)).reshape(-1, p, p)
    tm = to_physical(minus.reshape(-1, p)).reshape(-1, p, p)
    grad = ((tp - tm) / (2.0 * h[None, :, None])).reshape(sel.size, 2, p, p)
    g = np.stack([grad[i, :, :, j] for i, j in enumerate(sel)])  # (q, 2, 11)
    cg = g @ cov.T
    norm = np.sqrt(np.maximum(np.einsum("jsi,jsi->js", g, cg), 1e-300))
    return cg / norm[:, :, None]


def _further(kept: Array, start: Array, sel: NDArray[np.intp]) -> Array:
    """Per edge the point of ``kept`` or ``start`` (q, 2, 11) with the more extreme
    ``theta_j``."""
    vk, vs = _values(kept, sel), _values(start, sel)
    take = np.stack([vs[:, 0] < vk[:, 0], vs[:, 1] > vk[:, 1]], axis=1)
    return np.where(take[:, :, None], start, kept)
