"""Train a stable-baselines3 PPO policy on UnknownObjectPoke-v0: ``python -m training.train_ppo``.

The policy maps the env's belief summary (60 floats) to the next experiment (one of 47
behaviours). Training uses SB3's PPO on a vectorised env (``DummyVecEnv`` in process, or
``SubprocVecEnv`` with the spawn start method), SB3's ``EvalCallback`` and
``CheckpointCallback`` made to write atomically, TensorBoard with ``belief/`` tags and a tqdm
progress bar (:mod:`training.ppo_callbacks`); the settings are :class:`training.ppo_args.Args`.
Every run writes to ``runs/<env>__<exp>__<seed>__<time>/`` (or ``runs/<run_name>/``)::

    args.json       the settings                  stats.json      wall time, steps/s
    episodes.csv    one row per training episode  final_model.zip (and --save-path)
    checkpoints/    ppo_<steps>_steps.zip         eval/           evaluations.npz, best_model.zip
    tb/             TensorBoard events            training_curve.png

Everything but the TensorBoard events (append-only) is replaced atomically. ``--resume``
continues a named run from its latest checkpoint.

Example (the shipped policy; see ``agents/policies/README.md``)::

    python -m training.train_ppo --seed 1 --total-timesteps 6144 --n-envs 2 --vec-env subproc \
        --n-particles 64 --budget 10 --save-path agents/policies/ppo_poke_v0.zip

See ``docs/ppo.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import pathlib
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from training import ppo_callbacks as cb
from training.ppo_args import Args, layers, parse_args, reward_settings, run_name, validate
from training.results_io import write_json
from training.runner import single_threaded_children

RESUMABLE = ("total_timesteps", "resume", "progress", "plot", "verbose", "save_path")
"""Settings a resumed run may change; any other difference from its args.json is an error."""


def env_kwargs(args: Args) -> dict[str, Any]:
    """Keyword arguments of ``gymnasium.make`` for the env (belief size, budget, object
    family, the reward's parameters and geometry weight; defaults left out)."""
    kw: dict[str, Any] = {"n_particles": args.n_particles, "budget": args.budget}
    if args.object_family is not None:
        kw["object_family"] = args.object_family
    kw.update(reward_settings(args))
    return kw


class SurviveEnvErrors(gym.Wrapper):
    """Turn an exception raised by the env's ``step`` into the end of the episode.

    A long training run should not die because one simulated experiment out of thousands hit
    a numerical failure. The failing step returns the previous observation, reward 0,
    ``truncated=True`` and ``info["env_error"]`` (the exception's type and message); the
    count is kept in :attr:`errors`. ``reset`` is retried (continuing the env's generator)
    up to ``retries`` times before its exception is passed on. For training only: evaluation
    and tests run the env unwrapped, so failures stay visible.
    """

    def __init__(self, env: gym.Env, retries: int = 3) -> None:
        super().__init__(env)
        self.retries = int(retries)
        self.errors = 0
        self._last_obs: Any = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        for attempt in range(self.retries + 1):
            try:
                obs, info = self.env.reset(**kwargs)
                break
            except Exception:
                self.errors += 1
                if attempt == self.retries:
                    raise
                kwargs = {k: v for k, v in kwargs.items() if k != "seed"}
        self._last_obs = obs
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        try:
            obs, reward, terminated, truncated, info = self.env.step(action)
        except Exception as exc:  # any failure of one experiment ends only its episode
            self.errors += 1
            info = {"env_error": f"{type(exc).__name__}: {exc}"[:500], "env_errors": self.errors}
            return self._last_obs, 0.0, False, True, info
        self._last_obs = obs
        return obs, reward, terminated, truncated, info


def build_env(env_id: str, catch_errors: bool, **kwargs: Any) -> gym.Env:
    """``gymnasium.make(env_id, **kwargs)``, wrapped in :class:`SurviveEnvErrors` if asked."""
    env = gym.make(env_id, **kwargs)
    return SurviveEnvErrors(env) if catch_errors else env


def make_envs(args: Args, n_envs: int, seed: int, subproc: bool,
              catch_errors: bool = False) -> VecEnv:
    """A vectorised env of SB3 ``Monitor``-wrapped envs (episode return and length in the
    last ``info``, no file); env i is reset first with ``seed + i``. Subprocess envs are
    spawned with one BLAS/OpenMP thread each (:func:`training.runner.single_threaded_children`).
    """
    cls = SubprocVecEnv if subproc and n_envs > 1 else DummyVecEnv
    vec_kwargs = {"start_method": "spawn"} if cls is SubprocVecEnv else None
    factory = functools.partial(build_env, args.env_id, catch_errors)
    with single_threaded_children():
        return make_vec_env(factory, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs(args),
                            vec_env_cls=cls, vec_env_kwargs=vec_kwargs)


def build_model(args: Args, env: VecEnv, tb_dir: str | None) -> PPO:
    """The PPO model of ``args`` on ``env`` (CPU, MLP policy)."""
    arch = layers(args.net_arch)
    batch = min(args.batch_size, args.n_steps * args.n_envs)
    return PPO("MlpPolicy", env, learning_rate=args.learning_rate, n_steps=args.n_steps,
               batch_size=batch, n_epochs=args.n_epochs, gamma=args.gamma,
               gae_lambda=args.gae_lambda, ent_coef=args.ent_coef,
               policy_kwargs={"net_arch": {"pi": arch, "vf": arch}}, tensorboard_log=tb_dir,
               seed=args.seed, device="cpu", verbose=args.verbose)


@dataclasses.dataclass
class _Start:
    """Where a run starts: from scratch, or from a checkpoint of an earlier part."""

    checkpoint: pathlib.Path | None = None
    timesteps: int = 0
    episodes: list[dict[str, float]] = dataclasses.field(default_factory=list)
    evaluations: tuple[list, list, list] = dataclasses.field(
        default_factory=lambda: ([], [], []))


def _callbacks(args: Args, run_dir: pathlib.Path, eval_env: VecEnv | None,
               start: _Start) -> list[BaseCallback]:
    out: list[BaseCallback] = [cb.EpisodeLog(run_dir / "episodes.csv", start.episodes)]
    if args.checkpoint_freq > 0:
        out.append(cb.AtomicCheckpointCallback(
            save_freq=max(args.checkpoint_freq // args.n_envs, 1),
            save_path=str(run_dir / "checkpoints"), name_prefix="ppo"))
    if eval_env is not None:
        ev = cb.make_eval_callback(eval_env, run_dir, args.eval_episodes,
                                   max(args.eval_freq // args.n_envs, 1), args.verbose)
        ev.evaluations_timesteps, ev.evaluations_results, ev.evaluations_length = \
            start.evaluations
        if start.evaluations[1]:
            ev.best_mean_reward = max(sum(r) / len(r) for r in start.evaluations[1])
        out.append(ev)
    if args.progress:
        out.append(cb.TqdmCallback(args.total_timesteps, start.timesteps))
    return out


def _prepare(args: Args, run_dir: pathlib.Path) -> _Start:
    """Check ``run_dir`` against ``args`` and read what a resumed run continues from."""
    stored = run_dir / "args.json"
    if not args.resume:
        if stored.exists():
            raise ValueError(f"train_ppo: {run_dir} holds a run already; pass --resume to "
                             "continue it, or another --run-name")
        return _Start()
    if not stored.exists():
        return _Start()
    before = json.loads(stored.read_text())
    now = dataclasses.asdict(args)
    changed = sorted(k for k in now if k not in RESUMABLE and before.get(k) != now[k])
    if changed:
        raise ValueError(f"train_ppo: --resume with other settings than {stored}: {changed}")
    found = cb.latest_checkpoint(run_dir)
    if found is None:
        return _Start()
    path, steps = found
    return _Start(path, steps, cb.read_episode_log(run_dir / "episodes.csv", steps),
                  cb.read_evaluations(run_dir / "eval" / "evaluations.npz", steps))


def train(args: Args) -> pathlib.Path:
    """Run (or, with ``args.resume``, continue) a training run; returns the run directory.

    A resumed run loads the latest checkpoint (weights, optimiser, timesteps), keeps the
    episode log and evaluations up to its timesteps, and trains up to ``total_timesteps``; its
    envs are first reset with ``seed + t + i`` (t the checkpoint's timesteps), so it is not
    bit-identical to an uninterrupted run (the envs' states are not in a checkpoint).

    Raises
    ------
    ValueError
        For bad settings (:func:`training.ppo_args.validate`), TensorBoard requested but not
        installed, an existing run without ``resume``, or ``resume`` with changed settings.
    """
    import torch

    validate(args)
    torch.set_num_threads(args.torch_threads)
    run_dir = pathlib.Path(args.runs_dir) / (args.run_name or run_name(args))
    start = _prepare(args, run_dir)
    (run_dir / "eval").mkdir(parents=True, exist_ok=True)
    tb_dir = None
    if args.tensorboard:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            raise ValueError("train_ppo: --tensorboard needs the tensorboard package "
                             "(pip install tensorboard), or pass --no-tensorboard") from None
        tb_dir = str(run_dir / "tb")
    write_json(run_dir / "args.json", dataclasses.asdict(args))
    env = make_envs(args, args.n_envs, args.seed + start.timesteps,
                    args.vec_env == "subproc", catch_errors=args.catch_env_errors)
    eval_env = None
    if args.eval_freq > 0:
        eval_env = make_envs(args, 1, args.eval_seed, False, catch_errors=args.catch_env_errors)
    try:
        if start.checkpoint is None:
            model = build_model(args, env, tb_dir)
        else:
            model = PPO.load(start.checkpoint, env=env, device="cpu", tensorboard_log=tb_dir)
            model.set_random_seed(args.seed + start.timesteps)
        t0 = time.time()
        model.learn(total_timesteps=max(args.total_timesteps - start.timesteps, 0),
                    callback=CallbackList(_callbacks(args, run_dir, eval_env, start)),
                    tb_log_name="ppo", reset_num_timesteps=start.checkpoint is None,
                    progress_bar=False)
        wall = time.time() - t0
        cb.save_atomic(model, run_dir / "final_model.zip")
        if args.save_path is not None:
            cb.save_atomic(model, args.save_path)
    finally:
        env.close()
        if eval_env is not None:
            eval_env.close()
        hidden = run_dir / "eval" / ".partial"
        if hidden.is_dir() and not any(hidden.iterdir()):
            hidden.rmdir()
    done = int(model.num_timesteps) - start.timesteps
    write_json(run_dir / "stats.json", {
        "wall_seconds": wall, "timesteps": int(model.num_timesteps),
        "resumed_from": start.timesteps, "steps_per_second": done / max(wall, 1e-9)})
    if args.plot:
        from training.plots import plot_training_curve

        plot_training_curve(run_dir, run_dir / "training_curve.png")
    return run_dir


def main(argv: Sequence[str] | None = None) -> None:
    """Command-line entry point."""
    args = parse_args(argv)
    run_dir = train(args)
    print(f"run directory: {run_dir}")
    print((run_dir / "stats.json").read_text())


if __name__ == "__main__":
    main()
