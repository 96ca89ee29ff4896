"""PPO training rate: env steps per second end to end, against the env alone in the same run.

Usage::

    python -m benchmarks.bench_ppo_rate [--steps 1920] [--n-envs 2] [--particles 64] \\
        [--budget 10] [--reference-steps 100] [--json OUT]

1. Reference: the training env alone (``training.train_ppo.build_env``, the same settings)
   in one spawned single-threaded process, as a subprocess env runs, uniformly random
   behaviours, resets included: steps per second on one core, with its mean step and reset
   times. Times the cores available, it is what a
   perfectly parallel run could reach.
2. ``training.train_ppo.train`` with ``SubprocVecEnv`` (``--n-envs`` spawned envs), no
   evaluation, checkpoints or TensorBoard, for ``--steps`` steps: steps per second end to end
   (from the call to its return: spawning the envs, training, saving) and inside
   ``model.learn``.

Prints both rates, the ratio of the end-to-end rate to the ideal (cores x the reference), the
target (30 steps per second at 64 particles on 2 cores, issue 16), and the CPU time per step
of the env processes and of the main process (policy and PPO updates) with the rate they
allow on idle cores: on a shared machine wall-clock rates also count the time other
processes held the cores, CPU times much less so.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import resource
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from training.runner import single_threaded_children

TARGET = 30.0


def reference_rate(particles: int, budget: int, steps: int, seed: int = 0) -> dict[str, float]:
    """Steps per second of the training env alone (random behaviours, resets included)."""
    from training.ppo_args import Args
    from training.train_ppo import build_env, env_kwargs

    args = Args(n_particles=particles, budget=budget)
    env = build_env(args.env_id, False, **env_kwargs(args))
    rng = np.random.default_rng(seed)
    t_step = t_reset = 0.0
    n_resets = 0
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    env.reset(seed=seed)
    t_reset += time.perf_counter() - t0
    n_resets += 1
    for _ in range(steps):
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        t_step += time.perf_counter() - t
        if term or trunc:
            t = time.perf_counter()
            env.reset()
            t_reset += time.perf_counter() - t
            n_resets += 1
    cpu = time.process_time() - cpu0
    env.close()
    total = t_step + t_reset
    return {"steps_per_s": steps / total, "step_s": t_step / steps, "reset_s": t_reset / n_resets,
            "resets": n_resets, "cpu_per_step_s": cpu / steps}


def ppo_rate(particles: int, budget: int, steps: int, n_envs: int) -> dict[str, float]:
    """End-to-end and learn-only steps per second of a SubprocVecEnv training run."""
    from training.ppo_args import Args
    from training.train_ppo import train

    children0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu0 = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        args = Args(total_timesteps=steps, n_envs=n_envs, vec_env="subproc",
                    n_particles=particles, budget=budget, eval_freq=0, checkpoint_freq=0,
                    runs_dir=tmp, run_name="bench", tensorboard=False, progress=False,
                    plot=False)
        t0 = time.perf_counter()
        run = train(args)
        wall = time.perf_counter() - t0
        stats = json.loads((run / "stats.json").read_text())
    main_cpu = time.process_time() - cpu0
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    env_cpu = (children.ru_utime + children.ru_stime) - (children0.ru_utime + children0.ru_stime)
    n = stats["timesteps"]
    return {"end_to_end_steps_per_s": n / wall, "wall_s": wall,
            "learn_steps_per_s": stats["steps_per_second"], "timesteps": n,
            "env_cpu_per_step_s": env_cpu / n, "main_cpu_per_step_s": main_cpu / n}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=1920, help="PPO timesteps (10 rollouts of 192)")
    p.add_argument("--n-envs", type=int, default=2)
    p.add_argument("--particles", type=int, default=64)
    p.add_argument("--budget", type=int, default=10)
    p.add_argument("--reference-steps", type=int, default=100)
    p.add_argument("--json", default=None)
    a = p.parse_args(argv)
    cores = len(os.sched_getaffinity(0))
    with single_threaded_children(), ProcessPoolExecutor(
            1, mp_context=multiprocessing.get_context("spawn")) as pool:
        ref = pool.submit(reference_rate, a.particles, a.budget, a.reference_steps).result()
    print(f"env alone, one core: {ref['steps_per_s']:.1f} steps/s (step {ref['step_s']:.3f} s, "
          f"reset {ref['reset_s']:.3f} s, CPU {ref['cpu_per_step_s']:.3f} s per step; "
          f"{a.particles} particles, budget {a.budget}); x {cores} cores = "
          f"{cores * ref['steps_per_s']:.1f} steps/s ideal", flush=True)
    ppo = ppo_rate(a.particles, a.budget, a.steps, a.n_envs)
    ideal = cores * ref["steps_per_s"]
    cpu_bound = cores / (ppo["env_cpu_per_step_s"] + ppo["main_cpu_per_step_s"])
    out = {"cores": cores, "n_envs": a.n_envs, "particles": a.particles, "budget": a.budget,
           "reference": ref, "ppo": ppo,
           "ratio_to_ideal": ppo["end_to_end_steps_per_s"] / ideal,
           "cpu_bound_steps_per_s": cpu_bound,
           "target_met": ppo["end_to_end_steps_per_s"] >= TARGET}
    print(f"PPO, SubprocVecEnv x {a.n_envs}, {ppo['timesteps']} steps in {ppo['wall_s']:.1f} s: "
          f"{ppo['end_to_end_steps_per_s']:.1f} steps/s end to end "
          f"({ppo['learn_steps_per_s']:.1f} inside learn); {out['ratio_to_ideal']:.2f} of the "
          f"ideal; target {TARGET:g} steps/s: {'met' if out['target_met'] else 'not met'}")
    print(f"CPU per step: envs {ppo['env_cpu_per_step_s']:.3f} s, main process (policy, PPO "
          f"updates) {ppo['main_cpu_per_step_s']:.3f} s: {cpu_bound:.1f} steps/s if the "
          f"{cores} cores did nothing else")
    if a.json:
        from training.results_io import write_json

        write_json(a.json, out)
    return out


if __name__ == "__main__":
    main()
