"""The error model checked at the truth: the chi-square check per kind of observation.

Usage::

    python -m benchmarks.error_model --episodes 40 --seed 0 --experiments 20 \\
        [--glue KEY=VALUE ...] [--json OUT]

Per episode: ``UnknownObjectPoke-v0`` on a random object with uniformly random behaviours (as
``benchmarks.env_coverage``); for every observation the env gives its filter
(``info["observations"]``), the squared distance ``d2`` of the observed table wrench from the
*true* parameters' support wrench cone, in the observation's own metric (noise and model error:
``poke_gym.belief.evidence.profile_log_lik`` at the truth). Grouped by motion case and
behaviour kind: the mean, median, 95th and 99th percentiles and the largest ``d2``, and the
fractions above chi2_6's 95th and 99th percentiles. The distance to a set that holds the
noise-free wrench is at most the distance to that wrench, a chi-square of 6 degrees of freedom
under the noise model: an honest error model has at most 5% (1%) of its instants above those
percentiles, and a model much wider than it needs to be has its tail far below them.
``--glue`` overrides :class:`poke_gym.envs.experiment.ExperimentConfig` fields (the floors,
``twist_sigmas``, ``friction_tolerance``) to compare error models on the same instants.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2
from tqdm import tqdm

from poke_gym.atomic import atomic_write

CHI2_6 = {"95": float(chi2.ppf(0.95, 6)), "99": float(chi2.ppf(0.99, 6))}


def episode_distances(seed: int, experiments: int, glue: dict[str, float]
                      ) -> list[dict[str, Any]]:
    """``d2`` at the truth of every observation of one episode, with its motion and kind."""
    import gymnasium

    import poke_gym  # noqa: F401  (registers the env)
    from poke_gym import PARAMETER_NAMES
    from poke_gym.belief.evidence import profile_log_lik
    from poke_gym.belief.hull_generators import hull_generators
    from poke_gym.belief.particles import from_physical
    from poke_gym.envs.experiment import ExperimentConfig

    env = gymnasium.make("UnknownObjectPoke-v0", n_particles=16, budget=experiments,
                         experiment=ExperimentConfig(**glue))
    _, info = env.reset(seed=seed)
    u = env.unwrapped
    z = from_physical(np.array([[info["truth"][k] for k in PARAMETER_NAMES]]))
    jitter, length = float(u.filter.options["jitter"]), u.filter._length
    res = int(u.filter.options["hull_resolution"])
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(experiments):
        action = int(rng.integers(env.action_space.n))
        _, _, terminated, truncated, info = env.step(action)
        kind = u.world.behaviours[action].kind
        for o in info["observations"]:
            d2 = profile_log_lik(o, z, jitter, length,
                                 generators=hull_generators(o, resolution=res))[1][0]
            out.append({"seed": seed, "motion": o.motion, "kind": kind, "d2": float(d2)})
        if terminated or truncated:
            break
    env.close()
    return out


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per ``motion/kind`` (and ``all``): count, mean, median, p95, p99, max of ``d2`` and the
    fractions above chi2_6's 95th and 99th percentiles."""
    groups: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        groups[f"{r['motion']}/{r['kind']}"].append(r["d2"])
        groups["all"].append(r["d2"])
    out = {}
    for key, vals in sorted(groups.items()):
        v = np.array(vals)
        out[key] = {"n": int(v.size), "mean": float(v.mean()), "median": float(np.median(v)),
                    "p95": float(np.percentile(v, 95)), "p99": float(np.percentile(v, 99)),
                    "max": float(v.max()), "above_95": float(np.mean(v > CHI2_6["95"])),
                    "above_99": float(np.mean(v > CHI2_6["99"]))}
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the check; prints the table and writes the JSON."""
    p = argparse.ArgumentParser(prog="python -m benchmarks.error_model",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--experiments", type=int, default=20)
    p.add_argument("--glue", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args(argv)
    try:
        glue = {k: float(v) for k, v in (x.split("=", 1) for x in a.glue)}
    except ValueError:
        p.error("--glue takes KEY=NUMBER pairs")
    seeds = list(range(a.seed, a.seed + a.episodes))
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max(a.workers, 1)) as pool:
        jobs = pool.map(episode_distances, seeds, [a.experiments] * len(seeds),
                        [glue] * len(seeds))
        for part in tqdm(jobs, total=len(seeds), desc="error model", unit="episode",
                         file=sys.stderr):
            rows.extend(part)
    table = summarise(rows)
    print(f"chi2_6 95th / 99th percentiles: {CHI2_6['95']:.2f} / {CHI2_6['99']:.2f}; "
          f"glue {glue}")
    print("| motion/kind | n | mean | median | p95 | p99 | max | > chi2_6(.95) | > chi2_6(.99) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for key, t in table.items():
        print(f"| {key} | {t['n']} | {t['mean']:.3f} | {t['median']:.3f} | {t['p95']:.2f} | "
              f"{t['p99']:.2f} | {t['max']:.1f} | {t['above_95']:.3f} | {t['above_99']:.3f} |")
    payload = {"command": "python -m benchmarks.error_model " + " ".join(
        sys.argv[1:] if argv is None else argv), "glue": glue, "table": table}
    if a.json is not None:
        atomic_write(a.json, json.dumps(payload, indent=1).encode())
    return payload


if __name__ == "__main__":
    main()
