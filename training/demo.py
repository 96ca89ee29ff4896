"""A short demonstration of poke-gym's core mathematics, with a plot.

``python -m training.demo --out runs/demo`` builds the support wrench hull of a box resting on
the table in each motion case, measures how far a noisy observed table wrench lies from it (the
nearest point, which the default filter uses, and the farthest vertex, which the source work's
lower likelihood uses), and writes ``DIR/wrench_hulls.png`` and ``DIR/demo.json``.
"""

from __future__ import annotations

import argparse
import io
import json
import pathlib

import numpy as np

from poke_gym.belief.likelihood import hull_mahalanobis
from poke_gym.mechanics.wrench import support_wrench_hull
from training.results_io import atomic_write

BOX = np.array([[-0.10, -0.05], [0.10, -0.05], [0.10, 0.05], [-0.10, 0.05]])
COM = np.array([0.01, 0.005, 0.04])
MU = 0.4

CASES: dict[str, dict[str, object]] = {
    "stationary": {"footprint": BOX},
    "translating": {"footprint": BOX, "velocity": [0.05, 0.02, 0.0], "omega": [0.0, 0.0, 0.0]},
    "rotating (centre inside)": {
        "footprint": BOX, "velocity": [0.0, 0.0, 0.0], "omega": [0.0, 0.0, 1.0]},
    "rotating (centre outside)": {
        "footprint": BOX, "velocity": [0.0, 0.12, 0.0], "omega": [0.0, 0.0, 0.5]},
    "pivoting on an edge": {"footprint": BOX[1:3]},
}


def hulls() -> dict[str, np.ndarray]:
    """Unit-normal-force support wrench hull vertices (m, 6) for every demo case."""
    out = {}
    for name, case in CASES.items():
        out[name] = support_wrench_hull(
            case["footprint"], COM, MU, case.get("velocity"), case.get("omega"))
    return out


def distances(vertices: np.ndarray, rng: np.random.Generator, normal_force: float = 9.81,
              force_std: float = 0.05) -> dict[str, float]:
    """Observe a wrench from inside ``normal_force * hull`` with sensor noise; return d^2."""
    weights = rng.dirichlet(np.ones(len(vertices)))
    truth = normal_force * weights @ vertices
    cov = np.diag([force_std**2] * 3 + [(force_std * 0.05) ** 2] * 3)
    observed = truth + rng.multivariate_normal(np.zeros(6), cov)
    d2_min, d2_max = hull_mahalanobis(normal_force * vertices, observed, cov)
    return {"d2_nearest": float(d2_min), "d2_farthest": float(d2_max)}


def plot(all_hulls: dict[str, np.ndarray], path: pathlib.Path) -> None:
    """Draw two projections of each hull: friction force plane and (f_x, tau_z)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.spatial import ConvexHull, QhullError

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    for (name, v), colour in zip(all_hulls.items(), plt.cm.tab10.colors, strict=False):
        for ax, (i, j) in zip(axes, [(0, 1), (0, 5)], strict=True):
            pts = v[:, [i, j]]
            try:
                ring = pts[ConvexHull(pts).vertices]
                ring = np.vstack([ring, ring[:1]])
            except QhullError:  # a degenerate (flat) projection: draw its extent
                ring = pts[np.argsort(pts[:, 0] + 1e-9 * pts[:, 1])]
            ax.plot(ring[:, 0], ring[:, 1], "-", color=colour, label=name, lw=1.6)
    axes[0].set(xlabel="f_x / N (unit normal force)", ylabel="f_y / N",
                title=f"Friction force, mu = {MU}")
    axes[1].set(xlabel="f_x / N", ylabel="tau_z about COM / (N m)",
                title="Friction force against yaw torque")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.set_aspect("auto")
    axes[0].set_aspect("equal")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=8)
    fig.suptitle("Support wrench hulls of a 20 x 10 cm box, by motion case")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/demo"),
                        help="output folder (created)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the noisy observations")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    all_hulls = hulls()
    report = {}
    print(f"{'motion case':28s} {'vertices':>8s} {'d2 nearest':>12s} {'d2 farthest':>12s}")
    for name, v in all_hulls.items():
        d = distances(v, rng)
        report[name] = {"vertices": int(len(v)), **d}
        print(f"{name:28s} {len(v):8d} {d['d2_nearest']:12.3g} {d['d2_farthest']:12.3g}")
    print("The nearest point explains the observation (d2 ~ chi2_6); the farthest vertex is")
    print("hundreds to millions of sigmas away, so a worst-case likelihood exp(-d2/2) is ~0.")
    plot(all_hulls, args.out / "wrench_hulls.png")
    atomic_write(args.out / "demo.json", json.dumps(report, indent=2).encode())
    print(f"wrote {args.out / 'wrench_hulls.png'} and {args.out / 'demo.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
