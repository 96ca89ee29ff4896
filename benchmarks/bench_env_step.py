"""Cost of an env step against the bare MuJoCo cost of the same behaviour, in one run.

Usage::

    python -m benchmarks.bench_env_step [--particles 64 128 1024] [--steps 6] [--seed 0]
        [--growth-experiments 60] [--repeats 1] [--clock cpu] [--filter-options JSON]
        [--json OUT]

For each particle count:

- ``ratio``: over ``--steps`` experiments (a fixed behaviour sequence on a random object,
  ``reset(seed)``), the summed env step times over the summed times of a plain ``mj_step``
  loop replaying each behaviour's recorded controls from its initial state on the same model
  (the bare simulation cost of the same behaviours, measured in the same run: no sensing, no
  estimation, no filter). The step is split into the behaviour (``PokeWorld.run_behaviour``:
  MuJoCo plus its per-step recording and checks), the filter updates and the rest.
- ``steps_per_s``: env steps per second over those experiments.
- ``growth``: in one episode of ``--growth-experiments`` experiments on a box (the same
  behaviour sequence, repeated), the mean step time over experiments 51-60 over the mean
  over experiments 1-10 (the last ten instead of 51-60 for shorter episodes; NaN when the
  episode ends early or has fewer than 20 experiments).

The first step of each episode is a warm-up (compilation is not a step's cost). With
``--repeats N`` every figure is the median of N runs (each run's figures are printed);
``--json OUT`` writes ``{"64": {"ratio": r, "steps_per_s": s, "growth": g}, ...}`` (atomic
write) and the figures are printed. ``--filter-options`` sets the env's ``filter_options``
(e.g. ``'{"always_move": false}'``).

Clocks: ``--clock cpu`` (default) times with the process's CPU time
(``time.process_time``), ``--clock wall`` with ``time.perf_counter``; both are printed.
Everything measured runs on one thread, so on a shared machine the CPU-time ratio is the
steadier figure (wall time also counts the time other processes held the core); on an idle
machine the two agree.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import mujoco
import numpy as np

import poke_gym  # noqa: F401  (registers the env)
from poke_gym.atomic import atomic_write
from poke_gym.envs.poke_v0 import UnknownObjectPokeEnv

ACTIONS = (3, 28, 12, 40, 30, 5, 21, 44, 9, 33)
STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
CLOCKS = ("wall", "cpu")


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


def measure(particles: int, steps: int, seed: int, filter_options: dict[str, Any] | None = None
            ) -> tuple[np.ndarray, np.ndarray, int, dict[str, np.ndarray]]:
    """(env seconds, bare seconds, experiments, seconds per part) over ``steps`` experiments;
    every time a (wall, cpu) pair."""
    env = UnknownObjectPokeEnv(n_particles=particles, budget=steps + 1,
                               filter_options=filter_options)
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


def growth_times(particles: int, experiments: int, seed: int,
                 filter_options: dict[str, Any] | None = None) -> np.ndarray:
    """(k, 2) (wall, cpu) seconds of each step of one episode of ``experiments``
    experiments on a box (``reset(seed)``, the behaviour sequence repeated); k is shorter
    when the episode ended early."""
    env = UnknownObjectPokeEnv(n_particles=particles, budget=experiments + 1,
                               object_family="box", filter_options=filter_options)
    env.reset(seed=seed)
    env.step(ACTIONS[0])  # warm-up
    times = []
    for k in range(experiments):
        t0 = _clock()
        _, _, te, tr, _ = env.step(ACTIONS[(k + 1) % len(ACTIONS)])
        times.append(_clock() - t0)
        if te or tr:
            break
    return np.array(times).reshape(-1, 2)


def growth_of(times: np.ndarray, clock: int) -> float:
    """Mean of experiments 51-60 over the mean of experiments 1-10 (the last and the first
    ten when fewer than 60) of one clock's column of :func:`growth_times`; NaN for fewer
    than 20 experiments."""
    t = np.asarray(times)[:, clock]
    if t.shape[0] < 20:
        return float("nan")
    late = t[50:60] if t.shape[0] >= 60 else t[-10:]
    return float(late.mean() / t[:10].mean())


def run_once(particles: list[int], steps: int, seed: int, experiments: int, clock: int,
             filter_options: dict[str, Any] | None) -> dict[str, dict[str, float]]:
    """One run's figures per particle count (printed as they come)."""
    out: dict[str, dict[str, float]] = {}
    for n in particles:
        env_t, bare_t, k, parts = measure(n, steps, seed, filter_options)
        for i, name in enumerate(CLOCKS):
            print(f"{n} particles ({name}): {k} experiments: env step {env_t[i] / k:.3f} s, "
                  f"bare MuJoCo {bare_t[i] / k:.4f} s, ratio {env_t[i] / bare_t[i]:.2f}x, "
                  f"{k / env_t[i]:.2f} env steps/s")
            print("   per step: " + ", ".join(f"{key} {v[i] / k:.3f} s"
                                              for key, v in parts.items())
                  + f"; behaviour / bare {parts['behaviour'][i] / bare_t[i]:.2f}x")
        g = float("nan")
        if experiments > 0:
            times = growth_times(n, experiments, seed, filter_options)
            g = growth_of(times, clock) if len(times) == experiments else float("nan")
            late = times[50:60] if len(times) >= 60 else times[-10:]
            print(f"{n} particles: {len(times)} of {experiments} experiments on a box, "
                  f"step {times[:10, clock].mean():.3f} s (first 10) -> "
                  f"{late[:, clock].mean():.3f} s (51-60 or last 10), growth {g:.2f} "
                  f"({CLOCKS[clock]} clock)", flush=True)
        out[str(n)] = {"ratio": float(env_t[clock] / bare_t[clock]),
                       "steps_per_s": float(k / env_t[clock]), "growth": g}
    return out


def median_of(runs: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, float]]:
    """The per-figure median over runs (NaN-aware: NaN only if every run's is NaN)."""
    out: dict[str, dict[str, float]] = {}
    for n in runs[0]:
        out[n] = {}
        for key in runs[0][n]:
            vals = np.array([r[n][key] for r in runs], dtype=np.float64)
            out[n][key] = float(np.nanmedian(vals)) if np.any(np.isfinite(vals)) else float("nan")
    return out


def write_json(path: str, figures: dict[str, Any]) -> None:
    """Write ``figures`` as JSON atomically (:func:`poke_gym.atomic.atomic_write`)."""
    atomic_write(path, json.dumps(figures, indent=1))


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    """Command-line entry point; prints the figures and returns them."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--particles", type=int, nargs="+", default=[64, 128, 1024])
    p.add_argument("--steps", type=int, default=6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--growth-experiments", type=int, default=60,
                   help="experiments of the growth episode (0: no growth measured)")
    p.add_argument("--repeats", type=int, default=1, help="runs; figures are their medians")
    p.add_argument("--clock", choices=CLOCKS, default="cpu")
    p.add_argument("--filter-options", type=json.loads, default=None,
                   help='the env\'s filter_options as JSON, e.g. \'{"always_move": false}\'')
    p.add_argument("--json", type=str, default=None)
    a = p.parse_args(argv)
    if a.steps < 1 or a.repeats < 1 or a.growth_experiments < 0:
        p.error("--steps and --repeats must be >= 1, --growth-experiments >= 0")
    clock = CLOCKS.index(a.clock)
    runs = []
    for r in range(a.repeats):
        if a.repeats > 1:
            print(f"--- run {r + 1} of {a.repeats}", flush=True)
        runs.append(run_once(a.particles, a.steps, a.seed, a.growth_experiments, clock,
                             a.filter_options))
    figures = median_of(runs)
    label = f"median of {a.repeats} runs" if a.repeats > 1 else "one run"
    print(f"figures ({label}, {a.clock} clock): " + json.dumps(figures))
    if a.json:
        write_json(a.json, figures)
    return figures


if __name__ == "__main__":
    main()
