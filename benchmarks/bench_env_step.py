"""Cost of an env step against the bare MuJoCo cost of the same behaviour, in one run.

Usage::

    python -m benchmarks.bench_env_step [--particles 1024] [--small 128] [--steps 6] [--seed 0]

For each of ``--steps`` experiments (fixed behaviour sequence) the env step is timed, then the
behaviour's recorded controls are replayed from its initial state with a plain ``mj_step``
loop on the same model (the bare simulation cost; no sensing, no estimation, no filter). The
ratio of the summed times is printed (target: at most 10), with the step split into the
behaviour (``PokeWorld.run_behaviour``: MuJoCo plus its per-step recording and checks), the
filter updates and the rest. Then env steps per second with
``--small`` particles (the setting PPO trains with) are printed, together with the same
ratio.

Both clocks are reported: wall time (``time.perf_counter``) and the process's CPU time
(``time.process_time``). Everything measured runs on one thread, so on a shared machine the
CPU-time ratio is the steadier figure (wall time also counts the time other processes held
the core); on an idle machine the two agree.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

import poke_gym  # noqa: F401  (registers the env)
from poke_gym.envs.poke_v0 import UnknownObjectPokeEnv

ACTIONS = (3, 28, 12, 40, 30, 5, 21, 44, 9, 33)
STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


def _clock() -> np.ndarray:
    """(wall, cpu) seconds now."""
    return np.array([time.perf_counter(), time.process_time()])


def bare_replay(env: UnknownObjectPokeEnv, controls: np.ndarray, initial: np.ndarray,
                warm: np.ndarray) -> np.ndarray:
    """(wall, cpu) seconds of a plain ``mj_step`` loop replaying ``controls`` (T, 3) from
    ``initial``."""
    world = env.world
    model = world.model
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, initial, STATE)
    data.qacc_warmstart[:] = warm
    t0 = _clock()
    for u in controls:
        data.ctrl[:] = u
        mujoco.mj_step(model, data)
    return _clock() - t0


def measure(particles: int, steps: int, seed: int
            ) -> tuple[np.ndarray, np.ndarray, int, dict[str, np.ndarray]]:
    """(env seconds, bare seconds, experiments, seconds per part) over ``steps`` experiments;
    every time a (wall, cpu) pair."""
    env = UnknownObjectPokeEnv(n_particles=particles, budget=steps + 1)
    env.reset(seed=seed)
    env.step(ACTIONS[0])  # warm-up: first-call compilation is not a step's cost
    env_t, bare_t, n = np.zeros(2), np.zeros(2), 0
    captured: list = []
    parts = {"behaviour": np.zeros(2), "filter": np.zeros(2)}
    run, update = env.world.run_behaviour, env.filter.update

    def recording(index: int):
        t = _clock()
        res = run(index)
        parts["behaviour"] += _clock() - t
        captured.append(res)
        return res

    def timed_update(obs):
        t = _clock()
        out = update(obs)
        parts["filter"] += _clock() - t
        return out

    env.world.run_behaviour = recording
    env.filter.update = timed_update
    for a in ACTIONS[1:steps + 1]:
        captured.clear()
        t0 = _clock()
        _, _, te, tr, _ = env.step(a)
        env_t += _clock() - t0
        res = captured[0]
        bare_t += bare_replay(env, res.controls, res.initial_state, res.initial_warmstart)
        n += 1
        if te or tr:
            break
    parts["rest (estimation, geometry, summary)"] = env_t - parts["behaviour"] - parts["filter"]
    return env_t, bare_t, n, parts


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--particles", type=int, default=1024)
    p.add_argument("--small", type=int, default=128)
    p.add_argument("--steps", type=int, default=6)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    for label, n in (("large", a.particles), ("small", a.small)):
        env_t, bare_t, k, parts = measure(n, a.steps, a.seed)
        for i, clock in enumerate(("wall", "cpu")):
            print(f"{label} ({clock}): {n} particles, {k} experiments: env step "
                  f"{env_t[i] / k:.3f} s, bare MuJoCo {bare_t[i] / k:.4f} s, ratio "
                  f"{env_t[i] / bare_t[i]:.1f}x (target <= 10x), {k / env_t[i]:.2f} env steps/s")
            print("   per step: " + ", ".join(f"{key} {v[i] / k:.3f} s"
                                              for key, v in parts.items()))


if __name__ == "__main__":
    main()
