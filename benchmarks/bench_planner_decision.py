"""Cost of one planner decision over all behaviours: benchmarks.bench_planner_decision.

For each model-based planner (heuristic, dominance, info_gain) on ``UnknownObjectPoke-v0``
(built-in object, default 256 particles, after ``--warm`` experiments so the belief is not the
prior), one decision is timed (median of ``--repeats``, after one untimed warm-up decision that
loads the compiled kernels), and compared in the same run with:

- ``rollout``: the wall time of the batched ``mujoco.rollout`` calls inside that decision;
- ``bare``: the same number of MuJoCo steps with plain ``mj_step`` on one thread (the world's
  model, from its current state), measured here.

Prints the decision time (issue 16's target: at most 1 s at 256 particles on 2 cores) and
the ratios.

Example::

    python -m benchmarks.bench_planner_decision --particles 256 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from agents.registry import make_agent
from poke_gym.sim.rollout import STATE_SPEC
from training.evaluate import make_poke_env


def bare_steps(world, n_steps: int) -> float:
    """Seconds for ``n_steps`` plain ``mj_step`` calls on a copy of the world's state."""
    d = mujoco.MjData(world.model)
    state = world.get_state()
    mujoco.mj_setState(world.model, d, state, STATE_SPEC)
    t0 = time.perf_counter()
    for i in range(n_steps):
        if i % 1000 == 0:
            mujoco.mj_setState(world.model, d, state, STATE_SPEC)
        mujoco.mj_step(world.model, d)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--object", default="box-0")
    p.add_argument("--particles", type=int, default=256)
    p.add_argument("--warm", type=int, default=1, help="experiments before timing")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--agents", default="heuristic,dominance,info_gain")
    args = p.parse_args(argv)
    env = make_poke_env(args.object, n_particles=args.particles, experiments=args.warm + 5)
    obs, info = env.reset(seed=args.seed)
    for i in range(args.warm):
        obs, _, _, _, info = env.step(i % 18)
    world = env.unwrapped.world
    print(f"object {args.object}, {args.particles} particles, after {args.warm} experiment(s)")
    print(f"{'agent':10s} {'decision s':>10s} {'rollout s':>10s} {'bare s':>8s} "
          f"{'steps':>7s} {'x rollout':>9s} {'x bare':>7s}")
    for name in args.agents.split(","):
        agent = make_agent(name)
        agent.reset(env, seed=1)
        agent.act(obs, info)  # warm-up (compiled kernels, caches)
        times, roll = [], []
        for _ in range(args.repeats):
            agent.reset(env, seed=1)
            t0 = time.perf_counter()
            agent.act(obs, info)
            times.append(time.perf_counter() - t0)
            roll.append(agent.last_table.rollout_seconds)
        steps = agent.last_table.rollout_steps
        bare = bare_steps(world, steps)
        dec, rs = statistics.median(times), statistics.median(roll)
        print(f"{name:10s} {dec:10.2f} {rs:10.2f} {bare:8.2f} {steps:7d} "
              f"{dec / max(rs, 1e-9):9.2f} {dec / max(bare, 1e-9):7.2f}")
    print(f"(target: decision <= 1 s; machine load {np.round(_load(), 1)})")
    env.close()


def _load() -> float:
    try:
        import os

        return float(os.getloadavg()[0])
    except OSError:
        return float("nan")


if __name__ == "__main__":
    main()
