"""How well the planners' predicted gains rank the realised ones: benchmarks.prediction_quality.

For each belief (a built-in object, an env seed, and ``--warm`` experiments already run with
the fixed pushes ``--warm-actions``), the predicted width decrease of every push of a fixed
subset (the midpoint of the expected-utility bounds of the planners' default utility,
:meth:`agents.planner.PredictivePlanner.utilities`, over the representatives' possibility
distribution) is compared with the decrease the push really produces: the env is deep-copied
and stepped once per push (same random streams), ``info["reward_terms"]["width"]``. Prints the
Spearman rank correlation per belief and their mean; ``--json OUT`` writes them with both
gains of every push (a correlation that is undefined, constant gains, is ``null``).

``--shape`` sets ``PredictionConfig.shape`` (the object hypothesis the previews simulate).
Another tree's prediction is measured by running this file with that tree on the path, e.g.
``PYTHONPATH=/work/main /work/main/.venv/bin/python benchmarks/prediction_quality.py``
(without ``--shape`` where the config has none)::

    python -m benchmarks.prediction_quality --seeds 0,1 --particles 64 --pushes 12 [--json OUT]
"""

from __future__ import annotations

import argparse
import copy
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import spearmanr

from agents.planner import PredictivePlanner
from agents.prediction import PredictionConfig, predict_ratios
from poke_gym.belief.credal import possibility_expectation_bounds
from training import results_io
from training.evaluate import make_poke_env


def push_subset(world: Any, n: int) -> list[int]:
    """``n`` push behaviours (slides and topples) evenly spread over the library's order."""
    pushes = [b.index for b in world.behaviours if b.kind in ("slide", "topple")]
    pick = np.linspace(0, len(pushes) - 1, min(n, len(pushes))).round().astype(int)
    return [pushes[i] for i in pick]


def belief_quality(object_name: str, seed: int, warm: list[int], particles: int, n_pushes: int,
                   shape: str | None = None
                   ) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Spearman correlation of predicted and realised gains at one belief, and the gains."""
    env = make_poke_env(object_name, n_particles=particles, experiments=len(warm) + 2)
    env.reset(seed=seed)
    for a in warm:
        env.step(a)
    u = env.unwrapped
    pushes = push_subset(u.world, n_pushes)
    extra = {} if shape is None else {"shape": shape}
    table = predict_ratios(u, PredictionConfig(behaviours=tuple(pushes), **extra))
    util = PredictivePlanner().utilities(table)
    lo, hi = possibility_expectation_bounds(util.T, table.contour)
    mid = 0.5 * (np.asarray(lo, float) + np.asarray(hi, float))
    predicted = mid[pushes]
    realised = []
    for b in pushes:
        trial = copy.deepcopy(env)
        _, _, _, _, info = trial.step(b)
        realised.append(float(info["reward_terms"]["width"]))
        trial.close()
    env.close()
    rho = float(spearmanr(predicted, realised).statistic)
    return rho, predicted, np.asarray(realised)


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objects", default="box-0,cylinder-0,prism-0,composite-0")
    p.add_argument("--seeds", default="0", help="env seeds, comma-separated")
    p.add_argument("--warm", default="1,2,3", help="experiments run before each belief")
    p.add_argument("--warm-actions", default="0,20,4,24",
                   help="the pushes run to reach a belief, in order")
    p.add_argument("--particles", type=int, default=64)
    p.add_argument("--pushes", type=int, default=12)
    p.add_argument("--shape", default=None,
                   help="PredictionConfig.shape (default: the config's own default)")
    p.add_argument("--json", default=None, help="write the per-belief results here")
    args = p.parse_args(argv)
    actions = [int(a) for a in args.warm_actions.split(",")]
    rhos, rows = [], []
    print(f"{'object':12s} {'seed':>4s} {'warm':>4s} {'spearman':>8s} {'pred range':>16s} "
          f"{'real range':>16s} {'s':>5s}")
    for seed in (int(x) for x in args.seeds.split(",")):
        for name in args.objects.split(","):
            for n in (int(w) for w in args.warm.split(",")):
                t0 = time.perf_counter()
                rho, pred, real = belief_quality(name, seed, actions[:n], args.particles,
                                                 args.pushes, args.shape)
                rhos.append(rho)
                rows.append({"object": name, "seed": seed, "warm": n, "spearman": _finite(rho),
                             "predicted": pred.tolist(), "realised": real.tolist()})
                print(f"{name:12s} {seed:4d} {n:4d} {rho:8.3f} "
                      f"{pred.min():7.3f}..{pred.max():7.3f} "
                      f"{real.min():7.3f}..{real.max():7.3f} {time.perf_counter() - t0:5.0f}",
                      flush=True)
    print(f"mean Spearman over {len(rhos)} beliefs: {np.nanmean(rhos):.3f} "
          f"(median {np.nanmedian(rhos):.3f})")
    if args.json:
        results_io.write_json(args.json, {
            "args": vars(args), "mean_spearman": _finite(np.nanmean(rhos)),
            "median_spearman": _finite(np.nanmedian(rhos)), "beliefs": rows})


if __name__ == "__main__":
    main()
