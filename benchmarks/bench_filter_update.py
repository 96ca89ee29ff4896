"""Benchmark: one bounded-particle-filter update against a per-particle piqp path.

Usage::

    python -m benchmarks.bench_filter_update [--particles 1024] [--seed 0] [--repeat 3]

For each motion case of a synthetic push (``benchmarks.synthetic``) it times the filter's hot
path, :func:`poke_gym.belief.evidence.compute_evidence` for all particles at once (batched
Newton-Euler, shared hull generators, batched active-set NNLS), and the reference: the same
wrenches and hulls with the profile QP ``min_{lam >= 0} |w - lam V|^2_{Sigma^-1}`` solved
particle by particle with piqp's dense solver. It checks that both give the same squared
distances (to 1e-6 relative) and prints the ratio. It then times one full update (evidence plus
tempering, resampling and moves scored against the whole history) of a belief that has seen
one observation, twice from the same seed: as shipped, and with the batched cone solver
swapped for the per-particle piqp loop (everything else identical). Where piqp stops short of
the optimum (its answer is larger than scipy's NNLS on the same whitened problem), the batched
answer is compared with NNLS instead.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import piqp
from scipy.optimize import nnls

from benchmarks.synthetic import exact_instant, generate, sample_object
from poke_gym.belief import evidence
from poke_gym.belief.evidence import compute_evidence
from poke_gym.belief.filter import BoundedParticleFilter
from poke_gym.belief.hull_generators import hull_generators
from poke_gym.belief.observation import MOTION_CASES, Observation
from poke_gym.belief.particles import Prior


def _prior_for(obj) -> Prior:  # noqa: ANN001 (benchmarks.synthetic.TrueObject)
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5)
                        for z in (-0.5, 0.5)]) * obj.size
    body = obj.box_to_body(corners)
    return Prior(com_box=(body.min(axis=0), body.max(axis=0)))


def _piqp_d2(verts: np.ndarray, point: np.ndarray, cov: np.ndarray) -> float:
    """Reference: the profile QP for one particle with piqp (dense); NaN if unsolved."""
    inv = np.linalg.inv(cov)
    m = verts.shape[0]
    p = verts @ inv @ verts.T
    scale = max(float(np.abs(p).max()), 1e-300)
    solver = piqp.DenseSolver()
    solver.settings.eps_abs = 1e-12
    solver.settings.eps_rel = 1e-12
    solver.settings.max_iter = 500
    solver.setup(P=np.asfortranarray(p / scale), c=-(verts @ inv @ point) / scale, A=None,
                 b=None, G=None, h_l=None, h_u=None, x_l=np.zeros(m), x_u=np.full(m, np.inf))
    if solver.solve() != piqp.PIQP_SOLVED:
        return float("nan")
    r = point - np.clip(np.asarray(solver.result.x), 0.0, None) @ verts
    return float(r @ inv @ r)


def _time(fn, repeat: int) -> float:  # noqa: ANN001
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_evidence(obs: Observation, prior: Prior, n: int, repeat: int,
                   rng: np.random.Generator) -> tuple[float, float, float, int]:
    """(batched s, piqp s, max relative d2 difference, piqp failures) for one observation."""
    z = prior.sample(n, rng)
    gen = hull_generators(obs)
    fast = _time(lambda: compute_evidence(obs, z, 0, 1e-2, 0.1, generators=gen), repeat)
    ev = compute_evidence(obs, z, 0, 1e-2, 0.1, generators=gen)
    t0 = time.perf_counter()
    ref = np.array([_piqp_d2(ev.vertices[k], ev.wrench[k], ev.cov[k]) for k in range(n)])
    slow = time.perf_counter() - t0
    ok = np.isfinite(ref)
    rel = np.abs(ev.d2_min - ref) / np.maximum(1.0, np.abs(ref))
    for k in np.flatnonzero(ok & (rel > 1e-6)):  # arbitrate with a third solver (scipy NNLS)
        low = np.linalg.cholesky(ev.cov[k])
        w, _ = nnls(np.linalg.solve(low, ev.vertices[k].T), np.linalg.solve(low, ev.wrench[k]),
                    maxiter=50 * ev.vertices.shape[1])
        r = np.linalg.solve(low, w @ ev.vertices[k] - ev.wrench[k])
        if r @ r < ref[k] - 1e-6 * max(1.0, ref[k]):  # piqp stopped short; judge by NNLS
            rel[k] = abs(ev.d2_min[k] - r @ r) / max(1.0, r @ r)
    err = float(np.max(rel[ok]))
    return fast, slow, err, int(np.count_nonzero(~ok))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=1024)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    obj = sample_object(rng)
    prior = _prior_for(obj)
    print(f"evidence for {args.particles} particles, one observation (best of {args.repeat}):")
    ratios = []
    for motion in MOTION_CASES:
        obs = exact_instant(obj, motion, rng).observation
        fast, slow, err, bad = bench_evidence(obs, prior, args.particles, args.repeat, rng)
        ratios.append(slow / fast)
        print(f"  {motion:12s} batched {fast * 1e3:8.1f} ms   per-particle piqp "
              f"{slow * 1e3:8.1f} ms   ratio {slow / fast:6.1f}x   max rel d2 diff {err:.1e}"
              f"   (piqp unsolved: {bad})")
    print(f"  geometric-mean ratio {np.exp(np.mean(np.log(ratios))):.1f}x (target >= 10x)")

    obj, observations, _ = generate(np.random.default_rng(args.seed + 1), 2)
    full, ref = bench_update(observations, _prior_for(obj), args.particles, args.seed)
    print(f"one full update (1024 particles: evidence, tempering, resampling, moves scored "
          f"against the history) {full:.2f} s; the same update with per-particle piqp "
          f"{ref:.2f} s; ratio {ref / full:.1f}x (target >= 10x)")


def _piqp_cone(verts: np.ndarray, point: np.ndarray, cov: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Drop-in for the evidence module's batched cone solver: piqp, one particle at a time."""
    d2 = np.array([_piqp_d2(verts[k], point[k], cov[k]) for k in range(point.shape[0])])
    bad = ~np.isfinite(d2)
    if bad.any():  # piqp gave up: use the batched solver for those few (not timed apart)
        d2[bad] = _BATCHED(verts[bad], point[bad], cov[bad])[0]
    return d2, np.maximum(point[:, 2], 0.0)


_BATCHED = evidence._cone_d2


def bench_update(observations: list[Observation], prior: Prior, n: int,
                 seed: int) -> tuple[float, float]:
    """Seconds of one update of a belief that has seen ``observations[:-1]``: batched, piqp."""
    times = []
    for cone in (_BATCHED, _piqp_cone):
        evidence._cone_d2 = cone
        try:
            f = BoundedParticleFilter(prior, n, rng=np.random.default_rng(seed + 2))
            for o in observations[:-1]:
                f.update(o)
            t0 = time.perf_counter()
            f.update(observations[-1])
            times.append(time.perf_counter() - t0)
        finally:
            evidence._cone_d2 = _BATCHED
    return times[0], times[1]

if __name__ == "__main__":
    main()
