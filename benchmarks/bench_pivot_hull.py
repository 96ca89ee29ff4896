"""Cost of the pivoting hull against the flat cases of the support wrench hull.

Times one generator build (``friction_generators`` / ``pivot_generators``) and its mapping
to 128 particles' wrenches (``wrenches_from_generators``) per case, best of interleaved
repeats, and prints each case's time and row count over the stationary box's (the same run).

With ``--tightness``, instead: the excess of the pivot hull's support function over the exact
set's (an edge's or vertex's ``position_error`` neighbourhood x the friction disk, sampled
densely: 1200 points of the stadium's rim and spine x 360 rim directions, mapped by
``wrenches_from_generators``, whose map is tested against ``np.cross``), over 400 random
directions, as a fraction of the exact set's diameter; 8 random scenes per row.

Run: ``python -m benchmarks.bench_pivot_hull [--repeats 200 --resolution 12] [--tightness]``.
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


def _scene(rng: np.random.Generator, vertex: bool) -> tuple[np.ndarray, np.ndarray, float]:
    a = rng.uniform(-0.2, 0.2, 2)
    d = rng.normal(size=2)
    b = a + rng.uniform(0.03, 0.15) * d / np.linalg.norm(d)
    contact = np.array([a, b])[:1 if vertex else 2]
    com = np.append(contact.mean(axis=0) + rng.normal(scale=0.04, size=2),
                    rng.uniform(0.02, 0.2))
    return contact, com, float(rng.uniform(0.1, 1.0))


def tightness(resolution: int = 16, scenes: int = 8) -> None:
    """Print the largest excess and row count per contact, error and footprint resolution."""
    rng = np.random.default_rng(0)
    rim = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    dirs = np.column_stack([np.cos(rim), np.sin(rim)])
    print(f"K = {resolution}, {scenes} scenes per row")
    for shape in ("edge", "vertex"):
        for err in (0.0, 0.002, 0.005):
            for fres in ((4,) if err == 0.0 else (4, 8, 16)):
                worst, n_rows = 0.0, 0
                for _ in range(scenes):
                    contact, com, mu = _scene(rng, shape == "vertex")
                    phi = pivot_generators(contact, position_error=err,
                                           footprint_resolution=fres, resolution=resolution)
                    rows = wrenches_from_generators(phi, com[None], np.array([mu]))[0]
                    n_rows = max(n_rows, len(rows))
                    s = rng.random(600)[:, None]
                    spine = contact[0] + s * (contact[-1] - contact[0])
                    ang = rng.uniform(0, 2 * np.pi, 600)
                    x = np.vstack([spine + err * np.column_stack([np.cos(ang), np.sin(ang)]),
                                   spine])
                    xs, d = np.repeat(x, len(dirs), axis=0), np.tile(dirs, (len(x), 1))
                    exact_phi = np.column_stack([d, xs, xs[:, 0] * d[:, 1] - xs[:, 1] * d[:, 0]])
                    exact = wrenches_from_generators(exact_phi, com[None], np.array([mu]))[0]
                    g = rng.normal(size=(400, 6))
                    g /= np.linalg.norm(g, axis=1, keepdims=True)
                    proj = exact @ g.T
                    diameter = (proj.max(axis=0) - proj.min(axis=0)).max()
                    excess = ((rows @ g.T).max(axis=0) - proj.max(axis=0)).max()
                    worst = max(worst, excess / diameter)
                print(f"{shape:6s} position_error {1000 * err:.0f} mm, footprint_resolution "
                      f"{fres:2d}: excess {100 * worst:.2f}%, rows {n_rows}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=200)
    p.add_argument("--resolution", type=int, default=12)
    p.add_argument("--particles", type=int, default=128)
    p.add_argument("--tightness", action="store_true", help="print the tightness scan instead")
    a = p.parse_args(argv)
    if a.tightness:
        tightness()
        return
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
