"""The env's outer geometry bound against the true object, and how often its views are cut off.

Usage::

    python -m benchmarks.env_geometry [--episodes 40] [--experiments 12] [--seed 10000]
        [--resets 200] [--json OUT]

- *Views cut off at reset:* for ``--resets`` random objects (``reset(seed=seed + i)``), whether
  the 40-degree overhead view (``PokeWorld.silhouette()``) is truncated, per family.
- *The bound against the truth:* ``--episodes`` env episodes (``reset(seed=seed + i)``, 16
  particles: the filter does not touch the bounds) of ``--experiments`` uniformly random
  behaviours (a generator seeded the same way); after the reset and after every experiment,
  the largest distance by which a true surface sample of the object
  (:func:`poke_gym.sim.scene.object_points`, marker frame) lies outside the outer bound's
  half-spaces. A sound bound gives at most the tolerance of the pose error.

Prints both; ``--json`` writes them (atomically).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
from tqdm import tqdm

from poke_gym.atomic import atomic_write


def truncated_at_reset(seed: int) -> tuple[str, bool]:
    """(family, whether the 40-degree overhead view is truncated) of the random object of
    ``reset(seed=seed)``."""
    from poke_gym.envs.poke_v0 import UnknownObjectPokeEnv

    env = UnknownObjectPokeEnv(n_particles=16, budget=1)
    env.reset(seed=seed)
    return env.world.obj.family, env.world.silhouette().truncated


def worst_excess(seed: int, experiments: int) -> tuple[str, float]:
    """(family, largest excess in m of a true surface sample over the outer bound) over one
    episode of random behaviours, checked after the reset and every experiment."""
    from poke_gym.envs.poke_v0 import UnknownObjectPokeEnv
    from poke_gym.sim.scene import object_points

    env = UnknownObjectPokeEnv(n_particles=16, budget=max(experiments, 1))
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    pts = object_points(env.world.obj)

    def excess() -> float:
        a, b = env.geometry.outer_halfspaces()
        return float(np.max(pts @ a.T - b))

    worst = excess()
    for _ in range(experiments):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        worst = max(worst, excess())
        if terminated or truncated:
            break
    return env.world.obj.family, worst


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command-line entry point; prints the figures and returns them."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--experiments", type=int, default=12)
    p.add_argument("--resets", type=int, default=200)
    p.add_argument("--seed", type=int, default=10_000)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    cut: dict[str, list[int]] = {}
    for i in tqdm(range(a.resets), desc="resets", disable=a.resets == 0):
        family, hit = truncated_at_reset(a.seed + i)
        cut.setdefault(family, [0, 0])
        cut[family][0] += int(hit)
        cut[family][1] += 1
    episodes = [worst_excess(a.seed + i, a.experiments)
                for i in tqdm(range(a.episodes), desc="episodes", disable=a.episodes == 0)]
    for family, (hit, n) in sorted(cut.items()):
        print(f"{family}: 40-degree view truncated at reset in {hit} of {n}")
    excess = [e for _, e in episodes]
    if excess:
        over = [(a.seed + i, f, e) for i, (f, e) in enumerate(episodes) if e > 1e-4]
        print(f"{len(excess)} episodes: outer bound beyond the object by more than 0.1 mm in "
              f"{len(over)}; largest excess {1e3 * max(excess):.2f} mm")
        for seed, family, e in over:
            print(f"   seed {seed} ({family}): {1e3 * e:.2f} mm")
    out = {"truncated_at_reset": cut, "worst_excess_m": {str(a.seed + i): e
                                                          for i, (_, e) in enumerate(episodes)}}
    if a.json:
        atomic_write(a.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
