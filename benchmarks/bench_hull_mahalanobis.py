"""Benchmark: batched nearest-point likelihood bounds against a per-particle piqp loop.

Run ``python -m benchmarks.bench_hull_mahalanobis``. For a batch of particles (default 1024)
with 32-vertex support wrench hulls in R^6 it times

* ``hull_mahalanobis`` (nearest and farthest point of the hull) and
* ``cone_mahalanobis`` (nearest point of the hull scaled by a free normal force in a range),

against a loop that builds and solves one dense piqp QP per particle (``piqp.DenseSolver``)
in the same run, checks that the answers agree to 1e-6 relative (with an absolute floor of
1e-9 times the problem's squared scale for near-zero distances) and prints the ratios.

The cases imitate the filter's: stationary-object hulls (footprint corners x friction
directions; docs/wrench_hull.md) for particles scattered around a true object, and an
observation drawn near the true object's hull, so that many particles' hulls miss it and some
contain it.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np
import piqp
from numpy.typing import NDArray

from poke_gym.belief.likelihood import cone_mahalanobis, hull_mahalanobis

Z_HAT = np.array([0.0, 0.0, 1.0])


def stationary_hull(
    half: NDArray[np.float64], com: NDArray[np.float64], mu: float, n_dir: int
) -> NDArray[np.float64]:
    """Unit-normal-force support wrenches (4 n_dir, 6) of a box footprint at rest.

    Parameters
    ----------
    half : (2,) footprint half-sizes, m (footprint centred at the origin).
    com : (3,) centre of mass, m.
    mu : friction coefficient.
    n_dir : friction directions sampled on the rim of the friction disk.
    """
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float) * half
    ang = 2.0 * np.pi * np.arange(n_dir) / n_dir
    t = mu * np.stack([np.cos(ang), np.sin(ang), np.zeros(n_dir)], axis=1)
    force = Z_HAT + t  # (n_dir, 3)
    x = np.concatenate([corners, np.zeros((4, 1))], axis=1) - com  # (4, 3)
    torque = np.cross(x[:, None, :], force[None, :, :])  # (4, n_dir, 3)
    f = np.broadcast_to(force, (4, n_dir, 3))
    return np.concatenate([f, torque], axis=2).reshape(-1, 6)


@dataclass(frozen=True)
class Cases:
    """A batch of likelihood problems.

    Attributes
    ----------
    unit : (n, m, 6) unit-normal-force support wrench hull per particle (N, N m per N).
    normal : (n,) each particle's normal force, N; its hull is ``unit * normal``.
    points : (n, 6) the observed table wrench (the same for every particle), N and N m.
    cov : (6, 6) its covariance, or (n, 6, 6) one per particle.
    n_lo, n_hi : the normal-force range for the cone problem, N.
    """

    unit: NDArray[np.float64]
    normal: NDArray[np.float64]
    points: NDArray[np.float64]
    cov: NDArray[np.float64]
    n_lo: float
    n_hi: float

    @property
    def vertices(self) -> NDArray[np.float64]:
        """(n, m, 6) hull vertices at each particle's own normal force."""
        return self.unit * self.normal[:, None, None]


def realistic_cases(
    rng: np.random.Generator, n: int, n_dir: int = 8, inside: float = 0.1
) -> Cases:
    """Particles around a true box; the observation is a noisy wrench of the true hull.

    A fraction ``inside`` of the particles is instead given a point inside its own hull (a
    particle that explains the observation exactly).
    """
    half = np.array([0.10, 0.06])
    com_true = np.array([0.01, -0.005, 0.05])
    mu_true, normal_true = 0.4, 1.2 * 9.81
    lam = rng.dirichlet(np.ones(4 * n_dir) * 0.3)
    truth = normal_true * lam @ stationary_hull(half, com_true, mu_true, n_dir)
    sd = np.array([0.05, 0.05, 0.05, 0.005, 0.005, 0.005])
    point = truth + rng.normal(size=6) * sd
    unit = np.empty((n, 4 * n_dir, 6))
    for i in range(n):
        com = com_true + rng.normal(size=3) * np.array([0.03, 0.02, 0.02])
        mu = float(np.clip(mu_true + 0.15 * rng.normal(), 0.05, 1.5))
        unit[i] = stationary_hull(half, com, mu, n_dir)
    normal = normal_true * np.exp(0.02 * rng.normal(size=n))
    points = np.broadcast_to(point, (n, 6)).copy()
    own = np.flatnonzero(rng.random(n) < inside)
    for i in own:
        points[i] = normal[i] * rng.dirichlet(np.ones(4 * n_dir)) @ unit[i]
    return Cases(unit, normal, points, np.diag(sd**2), 0.9 * normal_true, 1.1 * normal_true)


def per_particle_cov(cases: Cases, rng: np.random.Generator) -> Cases:
    """The same cases with a different full covariance per particle (as when each particle's
    own COM maps the force noise onto the torques)."""
    n = cases.points.shape[0]
    base = cases.cov
    mix = rng.normal(size=(n, 6, 6)) * 0.3 * np.sqrt(np.diag(base))[None, :, None]
    covs = base[None] + np.einsum("nij,nkj->nik", mix, mix)
    return Cases(cases.unit, cases.normal, cases.points, covs, cases.n_lo, cases.n_hi)


def _piqp_d2(
    verts: NDArray[np.float64], point: NDArray[np.float64], icov: NDArray[np.float64],
    lo: float, hi: float, equality: bool,
) -> float:
    """One particle by piqp: min (V^T x - p)^T icov (V^T x - p) over the weights x."""
    m = verts.shape[0]
    P = np.asfortranarray(2.0 * verts @ icov @ verts.T)
    c = np.ascontiguousarray(-2.0 * verts @ icov @ point)
    ones = np.asfortranarray(np.ones((1, m)))
    solver = piqp.DenseSolver()
    solver.settings.eps_abs = 1e-12
    solver.settings.eps_rel = 1e-12
    solver.settings.max_iter = 500
    x_l = np.zeros(m)
    x_u = np.full(m, np.inf)
    if equality:
        solver.setup(P=P, c=c, A=ones, b=np.array([lo]), G=None, h_l=None, h_u=None,
                     x_l=x_l, x_u=x_u)
    else:
        solver.setup(P=P, c=c, A=None, b=None, G=ones, h_l=np.array([lo]), h_u=np.array([hi]),
                     x_l=x_l, x_u=x_u)
    if solver.solve() != piqp.PIQP_SOLVED:
        raise RuntimeError("piqp reference failed")
    x = np.clip(np.asarray(solver.result.x), 0.0, None)
    if equality:
        x *= lo / x.sum()
    r = x @ verts - point
    return float(r @ icov @ r)


def piqp_loop(cases: Cases, cone: bool) -> NDArray[np.float64]:
    """The reference: one piqp solve per particle, building its QP from the raw data."""
    verts = cases.unit if cone else cases.vertices
    n = verts.shape[0]
    icov = np.linalg.inv(cases.cov)
    icov = np.broadcast_to(icov, (n, *icov.shape[-2:]))
    out = np.empty(n)
    for i in range(n):
        if cone:
            out[i] = _piqp_d2(verts[i], cases.points[i], icov[i], cases.n_lo, cases.n_hi, False)
        else:
            out[i] = _piqp_d2(verts[i], cases.points[i], icov[i], 1.0, 1.0, True)
    return out


RTOL = 1e-6
FLOOR = 1e-9


def squared_scale(cases: Cases) -> NDArray[np.float64]:
    """(n,) the problem's squared scale: squared Mahalanobis distance of the farthest vertex."""
    n = cases.points.shape[0]
    icov = np.broadcast_to(np.linalg.inv(cases.cov), (n, 6, 6))
    rel = cases.vertices - cases.points[:, None]
    return np.einsum("nmd,nde,nme->nm", rel, icov, rel).max(axis=1)


def agreement(
    fast: NDArray[np.float64], ref: NDArray[np.float64], scale2: NDArray[np.float64]
) -> float:
    """Worst ``|fast - ref| / (RTOL |ref| + FLOOR scale2)``: at most 1 when they agree."""
    return float(np.max(np.abs(fast - ref) / (RTOL * np.abs(ref) + FLOOR * scale2)))


def best_of(fn, repeats: int) -> float:
    """Best CPU time of this process over ``repeats`` calls, s.

    CPU rather than wall time, so that other processes on a shared machine skew neither side of
    a ratio (both sides run single-threaded code; any BLAS threads are counted too).
    """
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=1024)
    ap.add_argument("--directions", type=int, default=8, help="friction directions (m = 4x)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds of interleaved timing")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    cases = realistic_cases(rng, args.particles, args.directions)
    own_cov = per_particle_cov(cases, rng)

    def make(which: str, c: Cases):
        def run() -> NDArray[np.float64]:
            if which == "hull":
                return hull_mahalanobis(c.vertices, c.points, c.cov)[0]
            return cone_mahalanobis(c.unit, c.points, c.cov, scale_bounds=(c.n_lo, c.n_hi))
        return run

    problems = {
        "hull_mahalanobis": (make("hull", cases), cases, False),
        "cone_mahalanobis": (make("cone", cases), cases, True),
        "cone, per-particle cov": (make("cone", own_cov), own_cov, True),
    }
    refs = {k: piqp_loop(c, cone=cone) for k, (_, c, cone) in problems.items()}
    scale2 = {k: squared_scale(c) for k, (_, c, _) in problems.items()}
    answers = {k: run() for k, (run, _, _) in problems.items()}
    # interleave the timed runs so that load from other processes hits both sides alike
    t_ref = dict.fromkeys(problems, np.inf)
    t_fast = dict.fromkeys(problems, np.inf)
    for _ in range(args.repeats):
        for k, (run, c, cone) in problems.items():
            t_ref[k] = min(t_ref[k], best_of(lambda c=c, cone=cone: piqp_loop(c, cone), 1))
            t_fast[k] = min(t_fast[k], best_of(run, 3))

    ref = refs["hull_mahalanobis"]
    inside = int(np.sum(ref <= 1e-9 * scale2["hull_mahalanobis"]))
    print(f"cases: {args.particles} particles x {4 * args.directions} vertices in R^6; "
          f"{inside} with the point inside the hull; median d2 {np.median(ref):.3g}; "
          f"CPU times")
    ok = True
    for k in problems:
        err = agreement(answers[k], refs[k], scale2[k])
        ok &= err <= 1.0
        print(f"{k}: piqp loop (reference) {t_ref[k] * 1e3:.1f} ms, batched "
              f"{t_fast[k] * 1e3:.2f} ms, ratio {t_ref[k] / t_fast[k]:.1f}x, "
              f"worst |diff| / tol {err:.2e}")
    print(f"answers agree (|diff| <= {RTOL:g} |ref| + {FLOOR:g} scale^2)" if ok
          else "DISAGREEMENT")
    if not ok:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
