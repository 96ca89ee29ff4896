"""Which parameters each behaviour kind narrows: widths after repeats of one kind alone.

Usage::

    python -m benchmarks.sensitivity [--library v0|v0.2] [--objects 4] [--repeats 5] \\
        [--particles 128] [--seed 0] [--kinds slide,topple] [--json OUT]

Per object (``UnknownObjectPoke-v0``, ``reset(seed=seed + k)``, the same random object for
every kind) and per behaviour kind of the library: ``--repeats`` experiments of that kind
only (its behaviours cycled in a seeded random order), then the final width ratio of each of
the 11 parameters (interval width over the prior's support, 1: nothing learned). Prints, per
kind, the median width ratio over the objects, and for the six inertia terms also the
*mass-only reference*: the width that the final mass interval alone explains, because the
inertia's support scales with the mass. It is the filter's own width before any data, times
the shrink of the prior conditioned on the final mass interval (the range of prior samples
with the mass inside it over the range of all prior samples): a term beats it only with
information about the inertia itself. (The inertia's width ratio starts below 1: the
support's inertia ranges are outer bounds.)

The env's library is ``"v0"``; with ``--library v0.2`` the harness puts that library into the
env's world after each reset (the env's action space follows it), and aims each
``slide_aimed`` at the belief's COM: the centre of the current COM intervals (marker frame),
placed with the env's latest resting pose (:func:`belief_target`). That is the feed the env
will make itself once it takes a ``library`` setting.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import numpy as np

INERTIA = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


def belief_target(env: Any) -> np.ndarray:
    """(3,) world point of the belief's COM estimate: the centre of the filter's COM
    intervals (marker frame) placed with the env's latest resting pose, m."""
    iv = env.filter.intervals()
    c = np.array([0.5 * (iv[k][0] + iv[k][1]) for k in ("com_x", "com_y", "com_z")])
    rot, pos = env._pose
    return rot @ c + pos


def _use_library(env: Any, library: str) -> None:
    """Put ``library`` into the env's world (after a reset) and aim its aimed slides."""
    from gymnasium import spaces

    from poke_gym.sim.behaviours import behaviour_library

    world = env.world
    world.behaviours = behaviour_library(library=library)
    world.library = library
    env.n_actions = len(world.behaviours)
    env.action_space = spaces.Discrete(env.n_actions)
    run = world.run_behaviour

    def aimed(index: int, target: Any = None) -> Any:
        if world.behaviours[int(index)].kind == "slide_aimed" and target is None:
            target = belief_target(env)
        return run(index, target)

    world.run_behaviour = aimed


def mass_only_reference(prior: Any, mass_interval: tuple[float, float],
                        rng: np.random.Generator, n: int = 20000) -> dict[str, float]:
    """Width ratio of each inertia term in the prior conditioned on the mass interval: the
    range of ``n`` prior samples (physical units) whose mass is inside it, over the prior's
    support width (the width ratio's denominator)."""
    from poke_gym import PARAMETER_NAMES
    from poke_gym.belief.particles import to_physical

    theta = to_physical(prior.sample(n, rng))
    support = prior.support()
    m = theta[:, PARAMETER_NAMES.index("mass")]
    keep = theta[(m >= mass_interval[0]) & (m <= mass_interval[1])]
    out = {}
    for k in INERTIA:
        i = PARAMETER_NAMES.index(k)
        width = support[i, 1] - support[i, 0]
        out[k] = float(np.ptp(keep[:, i]) / width) if len(keep) > 1 and width > 0 else 1.0
    return out


def run_kind(seed: int, kind: str, library: str, repeats: int, particles: int
             ) -> dict[str, Any]:
    """``repeats`` experiments of one kind on the object of ``seed``; final width ratios."""
    import gymnasium

    import poke_gym  # noqa: F401  (registers the env)

    env = gymnasium.make("UnknownObjectPoke-v0", n_particles=particles, budget=repeats)
    _, info = env.reset(seed=seed)
    u = env.unwrapped
    if library != u.world.library:
        _use_library(u, library)
    w0 = u.filter.width_ratios()  # before any data (the inertia's are below 1)
    picks = [b.index for b in u.world.behaviours if b.kind == kind]
    order = np.random.default_rng(seed).permutation(picks)
    t0 = time.perf_counter()
    n_obs = 0
    for k in range(repeats):
        _, _, terminated, truncated, info = env.step(int(order[k % len(order)]))
        n_obs += int(info["n_observations"])
        if terminated or (truncated and k < repeats - 1):
            break
    ref = mass_only_reference(u.prior, tuple(info["intervals"]["mass"]),
                              np.random.default_rng(seed + 1))
    full = mass_only_reference(u.prior, (-np.inf, np.inf), np.random.default_rng(seed + 1))
    ref = {k: w0[k] * ref[k] / full[k] for k in INERTIA}
    env.close()
    return {"seed": seed, "kind": kind, "library": library, "width_ratio":
            dict(info["width_ratios"]), "mass_only": ref, "observations": n_obs,
            "unstable": bool(info["simulation_unstable"]),
            "seconds": time.perf_counter() - t0}


def table(rows: list[dict[str, Any]]) -> str:
    """Median width ratio per kind and parameter (and the mass-only reference in brackets)."""
    from poke_gym import PARAMETER_NAMES

    kinds = list(dict.fromkeys(r["kind"] for r in rows))
    head = "| kind | obs | " + " | ".join(PARAMETER_NAMES) + " |"
    lines = [head, "|" + "---|" * (len(PARAMETER_NAMES) + 2)]
    for kind in kinds:
        rs = [r for r in rows if r["kind"] == kind]
        cells = []
        for p in PARAMETER_NAMES:
            w = np.median([r["width_ratio"][p] for r in rs])
            if p in INERTIA:
                ref = np.median([r["mass_only"][p] for r in rs])
                cells.append(f"{w:.2f} ({ref:.2f})")
            else:
                cells.append(f"{w:.2f}")
        obs = np.median([r["observations"] for r in rs])
        lines.append(f"| {kind} | {obs:.0f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    from poke_gym.sim.behaviours import LIBRARIES, behaviour_library

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--library", default="v0", choices=LIBRARIES)
    p.add_argument("--objects", type=int, default=4)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--particles", type=int, default=128)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--kinds", default=None, help="comma-separated kinds (default: all)")
    p.add_argument("--json", default=None, help="write the rows here (atomically)")
    a = p.parse_args(argv)
    lib_kinds = list(dict.fromkeys(b.kind for b in behaviour_library(library=a.library)))
    kinds = lib_kinds if a.kinds is None else a.kinds.split(",")
    unknown = set(kinds) - set(lib_kinds)
    if unknown:
        raise SystemExit(f"sensitivity: kinds {sorted(unknown)} not in library {a.library}")
    rows = []
    for kind in kinds:
        for k in range(a.objects):
            rows.append(run_kind(a.seed + k, kind, a.library, a.repeats, a.particles))
            r = rows[-1]
            print(f"{kind:12s} seed {r['seed']}: {r['observations']} observations, "
                  f"{r['seconds']:.1f} s" + (" (unstable)" if r["unstable"] else ""),
                  flush=True)
    print(f"\nlibrary {a.library}, {a.objects} objects (seeds {a.seed}-{a.seed + a.objects - 1}),"
          f" {a.repeats} repeats, {a.particles} particles: median width ratio after the "
          "repeats (inertia: in brackets the mass-only reference)\n")
    print(table(rows))
    if a.json:
        tmp = a.json + ".tmp"
        with open(tmp, "w") as f:
            json.dump(rows, f, indent=1)
        os.replace(tmp, a.json)


if __name__ == "__main__":
    main()
