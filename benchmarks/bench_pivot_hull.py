"""Cost of the pivoting hull against the flat cases of the support wrench hull.

Times one generator build (``friction_generators`` / ``pivot_generators``) and its mapping
to 128 particles' wrenches (``wrenches_from_generators``) per case, best of interleaved
repeats, and prints each case's time and row count over the stationary box's (the same run).

Run: ``python -m benchmarks.bench_pivot_hull [--repeats 200 --resolution 12]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from poke_gym.mechanics.pivot import pivot_generators
from poke_gym.mechanics.wrench import friction_generators, wrenches_from_generators

BOX = np.array([[-0.04, -0.035], [0.04, -0.035], [0.04, 0.035], [-0.04, 0.035]])
EDGE = np.array([[0.04, -0.035, 0.0], [0.04, 0.035, 0.0]])
COM = np.array([0.0, 0.0, 0.05])


def cases(res: int) -> dict[str, object]:
    """name: a function building the generators."""
    spin = np.array([0.0, 0.0, 3.0])
    v_spin = np.cross(spin, COM - np.array([0.01, 0.01, 0.0]))  # ICR inside the box
    pivot_w = np.array([0.0, -2.0, 0.0])  # about the +x bottom edge (y axis)
    v_pivot = np.cross(pivot_w, COM - EDGE[0])
    vertex_w = np.array([0.5, -2.0, 1.0])
    v_vertex = np.cross(vertex_w, COM - EDGE[0])
    return {
        "box stationary": lambda: friction_generators(BOX, resolution=res),
        "box translating": lambda: friction_generators(BOX, [0.1, 0.0, 0.0], np.zeros(3),
                                                       reference=COM, resolution=res),
        "box rotating (ICR inside)": lambda: friction_generators(
            BOX, v_spin, spin, reference=COM, resolution=res),
        "edge held (3 mm)": lambda: pivot_generators(EDGE, position_error=0.003,
                                                     resolution=res),
        "edge pivoting (3 mm)": lambda: pivot_generators(
            EDGE, v_pivot, pivot_w, reference=COM, position_error=0.003, resolution=res),
        "edge pivoting, twist error 5 mm/s": lambda: pivot_generators(
            EDGE, v_pivot, pivot_w, reference=COM, position_error=0.003, resolution=res,
            direction_tolerance=0.25, zero_speed_atol=0.02),
        "vertex pivoting (3 mm)": lambda: pivot_generators(
            EDGE[:1], v_vertex, vertex_w, reference=COM, position_error=0.003,
            resolution=res),
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=200)
    p.add_argument("--resolution", type=int, default=12)
    p.add_argument("--particles", type=int, default=128)
    a = p.parse_args(argv)
    rng = np.random.default_rng(0)
    coms = COM + rng.normal(scale=0.01, size=(a.particles, 3))
    mus = rng.uniform(0.1, 1.0, a.particles)
    fns = cases(a.resolution)
    best = {k: np.inf for k in fns}
    rows = {k: 0 for k in fns}
    for _ in range(a.repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            phi = fn()
            wrenches_from_generators(phi, coms, mus)
            best[k] = min(best[k], time.perf_counter() - t0)
            rows[k] = len(phi)
    ref = "box stationary"
    print(f"resolution {a.resolution}, {a.particles} particles, best of {a.repeats}")
    print(f"{'case':40s} {'us/call':>9s} {'ratio':>6s} {'rows':>5s} {'rows ratio':>10s}")
    for k in fns:
        print(f"{k:40s} {1e6 * best[k]:9.1f} {best[k] / best[ref]:6.2f} {rows[k]:5d} "
              f"{rows[k] / rows[ref]:10.2f}")


if __name__ == "__main__":
    main()
