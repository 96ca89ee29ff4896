"""Train a stable-baselines3 PPO policy on UnknownObjectPoke-v0: ``python -m training.train_ppo``.

The policy maps the env's belief summary (60 floats) to the next experiment (one of 47
behaviours). Training uses SB3's PPO on a vectorised env (``DummyVecEnv`` in process, or
``SubprocVecEnv`` with the spawn start method), SB3's ``EvalCallback`` and
``CheckpointCallback`` (both made to write atomically: a temporary file in the same directory,
then ``os.replace``), TensorBoard with ``belief/`` tags (the episodes' final summed width,
coverage of the truth by the 95% intervals, effective sample size) and a tqdm progress bar.
Every run writes to ``runs/<env>__<exp>__<seed>__<time>/``::

    monitor/        SB3 Monitor CSVs of the training envs (episode return and length)
    eval/           evaluations.npz (EvalCallback) and best_model.zip
    checkpoints/    ppo_<steps>_steps.zip
    tb/             TensorBoard events (charts/, losses/ from SB3, belief/ from this script)
    belief.csv      one row per finished training episode: final width, coverage, ESS
    args.json       the settings, final_model.zip, training_curve.png

Example (the shipped policy; see ``agents/policies/README.md``)::

    python -m training.train_ppo --seed 1 --total-timesteps 768 --n-envs 2 --vec-env subproc \
        --n-particles 64 --budget 10 --save-path agents/policies/ppo_poke_v0.zip

See ``docs/ppo.md``.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import functools
import inspect
import io
import json
import os
import pathlib
import time
import types
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
)
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from poke_gym import PARAMETER_NAMES
from training.results_io import atomic_write


@dataclass(frozen=True)
class Args:
    """Settings of a PPO training run (every field is a command-line option)."""

    env_id: str = "poke_gym:UnknownObjectPoke-v0"
    """Gymnasium id of the env (``module:`` prefix so spawned workers register it)."""
    exp_name: str = "ppo"
    """Experiment name, the second part of the run name ``env__exp__seed__time``."""
    seed: int = 1
    """Seed of PPO (torch, numpy) and of the envs (env i is reset with seed + i)."""
    total_timesteps: int = 1536
    """Env steps (experiments) to train for, summed over the envs."""
    n_envs: int = 2
    """Parallel training envs."""
    vec_env: str = "dummy"
    """``dummy`` (in process) or ``subproc`` (one spawned process per env)."""
    n_particles: int = 64
    """Particles of the env's belief."""
    budget: int = 10
    """Experiments per episode (the env's budget: the episode length)."""
    object_family: str | None = None
    """Object family of the training objects (box, cylinder, prism, composite); None = any."""
    n_steps: int = 96
    """Steps per env between PPO updates (rollout length)."""
    batch_size: int = 64
    """Minibatch size of the PPO update."""
    n_epochs: int = 10
    """Passes over each rollout."""
    learning_rate: float = 1e-3
    """Adam learning rate."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    ent_coef: float = 0.01
    """Entropy bonus coefficient."""
    net_arch: str = "64,64"
    """Hidden layer sizes of the policy and value networks, comma separated."""
    eval_freq: int = 384
    """Evaluate every this many total steps (0 = never)."""
    eval_episodes: int = 2
    """Episodes per evaluation."""
    eval_seed: int = 10_000
    """Seed of the evaluation env."""
    checkpoint_freq: int = 384
    """Write a checkpoint every this many total steps (0 = never)."""
    runs_dir: str = "runs"
    """Directory holding the run directories."""
    run_name: str | None = None
    """Run directory name; None = ``env__exp__seed__time``."""
    save_path: str | None = None
    """Also write the final model here (a ``.zip`` path), atomically."""
    tensorboard: bool = True
    """Write TensorBoard events (needs the tensorboard package)."""
    progress: bool = True
    """Show a tqdm progress bar."""
    catch_env_errors: bool = True
    """End an episode (truncated, reward 0) instead of the run when the env raises in step."""
    torch_threads: int = 1
    """Torch CPU threads (the env, not the network, is the bottleneck)."""
    plot: bool = True
    """Write training_curve.png at the end."""
    verbose: int = 0
    """SB3 verbosity (0, 1 or 2)."""


# --- command line generated from Args -------------------------------------------------------
def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass (the string literal after each field)."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) \
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant) \
                and isinstance(nxt.value.value, str):
            docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def _base_type(annotation: Any) -> tuple[type, bool]:
    """``int`` -> (int, False); ``str | None`` -> (str, True)."""
    args = typing.get_args(annotation)
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1:
            raise ValueError(f"unsupported Args annotation {annotation!r}")
        return rest[0], True
    return annotation, False


def _converter(kind: type, optional: bool, name: str) -> Any:
    def convert(text: str) -> Any:
        if optional and text.lower() in ("none", ""):
            return None
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--{name}: expected {kind.__name__}, "
                                             f"got {text!r}") from None
    convert.__name__ = kind.__name__
    return convert


def build_parser() -> argparse.ArgumentParser:
    """An argparse parser with one option per :class:`Args` field (``--total-timesteps``)."""
    parser = argparse.ArgumentParser(
        prog="python -m training.train_ppo",
        description="Train a PPO policy on UnknownObjectPoke-v0 (docs/ppo.md).")
    docs = field_docs(Args)
    hints = typing.get_type_hints(Args)
    for f in dataclasses.fields(Args):
        flag = "--" + f.name.replace("_", "-")
        kind, optional = _base_type(hints[f.name])
        help_text = f"{docs.get(f.name, '')} (default: {f.default})"
        if kind is bool:
            parser.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction,
                                default=f.default, help=help_text)
        else:
            parser.add_argument(flag, dest=f.name, type=_converter(kind, optional, f.name),
                                default=f.default, help=help_text,
                                metavar=kind.__name__.upper())
    return parser


def parse_args(argv: Sequence[str] | None = None) -> Args:
    """:class:`Args` from the command line (``argv`` None = ``sys.argv[1:]``), validated."""
    ns = build_parser().parse_args(argv)
    args = Args(**vars(ns))
    validate(args)
    return args


def validate(args: Args) -> None:
    """Raise ValueError naming the first bad setting of ``args``."""
    positive = ("total_timesteps", "n_envs", "n_particles", "budget", "n_steps", "batch_size",
                "n_epochs", "eval_episodes", "torch_threads")
    for name in positive:
        if int(getattr(args, name)) < 1:
            raise ValueError(f"train_ppo: {name} must be >= 1, got {getattr(args, name)!r}")
    for name in ("eval_freq", "checkpoint_freq", "seed", "eval_seed"):
        if int(getattr(args, name)) < 0:
            raise ValueError(f"train_ppo: {name} must be >= 0, got {getattr(args, name)!r}")
    if args.vec_env not in ("dummy", "subproc"):
        raise ValueError(f"train_ppo: vec_env must be 'dummy' or 'subproc', got {args.vec_env!r}")
    for name in ("learning_rate", "gamma", "gae_lambda"):
        v = float(getattr(args, name))
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"train_ppo: {name} must be finite and > 0, got {v!r}")
    if not (np.isfinite(args.ent_coef) and args.ent_coef >= 0):
        raise ValueError(f"train_ppo: ent_coef must be finite and >= 0, got {args.ent_coef!r}")
    if args.n_steps * args.n_envs < 2:
        raise ValueError("train_ppo: n_steps * n_envs must be at least 2 (PPO advantage "
                         "normalisation needs two samples)")
    layers(args.net_arch)


def layers(net_arch: str) -> list[int]:
    """``"64,64"`` -> ``[64, 64]``; ValueError for anything but positive integers."""
    try:
        out = [int(s) for s in net_arch.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"train_ppo: net_arch must be comma-separated integers, "
                         f"got {net_arch!r}") from None
    if not out or min(out) < 1:
        raise ValueError(f"train_ppo: net_arch needs positive layer sizes, got {net_arch!r}")
    return out


def run_name(args: Args, now: float | None = None) -> str:
    """``env__exp__seed__time`` (env id without its module prefix and version colon)."""
    env = args.env_id.split(":")[-1]
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(time.time() if now is None else now))
    return f"{env}__{args.exp_name}__{args.seed}__{stamp}"


# --- atomic saving ---------------------------------------------------------------------------
def save_atomic(model: Any, path: str | os.PathLike[str]) -> pathlib.Path:
    """Write ``model.save`` to ``path`` through a temporary file in the same directory.

    The zip is written to a temporary name, flushed to disk and renamed over ``path``
    (``os.replace``), so ``path`` is always either absent, the previous complete file or the
    new complete file.

    Parameters
    ----------
    model : an SB3 model (anything with ``save(file_object)``).
    path : the target; ``.zip`` is appended if missing (as SB3 does).

    Returns
    -------
    The final path.
    """
    target = pathlib.Path(path)
    if target.suffix != ".zip":
        target = target.with_name(target.name + ".zip")
    target.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    model.save(buf)
    atomic_write(target, buf.getvalue())
    return target


class AtomicCheckpointCallback(CheckpointCallback):
    """SB3's CheckpointCallback, each checkpoint written with :func:`save_atomic`."""

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            path = save_atomic(self.model, self._checkpoint_path(extension="zip"))
            if self.verbose >= 2:
                print(f"Saving model checkpoint to {path}")
        return True


class SaveBestCallback(BaseCallback):
    """``callback_on_new_best`` of EvalCallback: write ``best_model.zip`` atomically."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        super().__init__()
        self.path = pathlib.Path(path)

    def _on_step(self) -> bool:
        save_atomic(self.model, self.path)
        return True


# --- belief logging and progress ---------------------------------------------------------------
def episode_belief(info: dict[str, Any]) -> dict[str, float]:
    """Belief figures of an episode's last ``info``: summed width, coverage, ESS.

    Returns
    -------
    ``total_width`` (sum of the 11 width ratios; 11 at the prior), ``coverage`` (fraction of
    the 11 parameters whose truth lies in its 95% interval), ``ess`` (effective sample size).
    Values missing from ``info`` are left out.
    """
    out: dict[str, float] = {}
    ratios = info.get("width_ratios")
    if ratios:
        out["total_width"] = float(sum(ratios.values()))
    truth, intervals = info.get("truth"), info.get("intervals")
    if truth and intervals:
        inside = [float(intervals[p][0]) <= float(truth[p]) <= float(intervals[p][1])
                  for p in PARAMETER_NAMES if p in truth and p in intervals]
        if inside:
            out["coverage"] = float(np.mean(inside))
    if "ess" in info:
        out["ess"] = float(info["ess"])
    return out


class BeliefCallback(BaseCallback):
    """Log ``belief/`` figures of every finished training episode.

    At each episode's end it records ``belief/total_width``, ``belief/coverage`` and
    ``belief/ess`` (means over the episodes ended since the last dump) and appends a row to
    ``csv_path`` (timesteps, env index and the three figures).
    """

    def __init__(self, csv_path: str | os.PathLike[str] | None = None) -> None:
        super().__init__()
        self.csv_path = None if csv_path is None else pathlib.Path(csv_path)
        self.episodes: list[dict[str, float]] = []

    def _on_training_start(self) -> None:
        if self.csv_path is not None and not self.csv_path.exists():
            self.csv_path.write_text("timesteps,env,total_width,coverage,ess\n")

    def _on_step(self) -> bool:
        dones = self.locals.get("dones", ())
        infos = self.locals.get("infos", ())
        for i, (done, info) in enumerate(zip(dones, infos, strict=False)):
            if not done:
                continue
            figures = episode_belief(info)
            for key, value in figures.items():
                self.logger.record_mean(f"belief/{key}", value)
            self.episodes.append({"timesteps": float(self.num_timesteps), **figures})
            if self.csv_path is not None:
                row = [str(self.num_timesteps), str(i)] + [
                    repr(figures.get(k, float("nan"))) for k in ("total_width", "coverage", "ess")]
                with self.csv_path.open("a") as fh:
                    fh.write(",".join(row) + "\n")
        return True


class TqdmCallback(BaseCallback):
    """A tqdm progress bar over the total timesteps (SB3's own needs ``rich``)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = int(total)
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, unit="step", desc="ppo", dynamic_ncols=True)

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


# --- envs, model, run ------------------------------------------------------------------------
def env_kwargs(args: Args) -> dict[str, Any]:
    """Keyword arguments of ``gymnasium.make`` for the env (belief size, budget)."""
    kw: dict[str, Any] = {"n_particles": args.n_particles, "budget": args.budget}
    if args.object_family is not None:
        kw["object_family"] = args.object_family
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


def make_envs(args: Args, n_envs: int, seed: int, monitor_dir: str | None, subproc: bool,
              catch_errors: bool = False) -> VecEnv:
    """A Monitor-wrapped vectorised env; env i is reset first with ``seed + i``."""
    cls = SubprocVecEnv if subproc and n_envs > 1 else DummyVecEnv
    vec_kwargs = {"start_method": "spawn"} if cls is SubprocVecEnv else None
    factory = functools.partial(build_env, args.env_id, catch_errors)
    return make_vec_env(factory, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs(args),
                        monitor_dir=monitor_dir, vec_env_cls=cls, vec_env_kwargs=vec_kwargs)


def build_model(args: Args, env: VecEnv, tb_dir: str | None) -> PPO:
    """The PPO model of ``args`` on ``env`` (CPU, MLP policy)."""
    arch = layers(args.net_arch)
    batch = min(args.batch_size, args.n_steps * args.n_envs)
    return PPO("MlpPolicy", env, learning_rate=args.learning_rate, n_steps=args.n_steps,
               batch_size=batch, n_epochs=args.n_epochs, gamma=args.gamma,
               gae_lambda=args.gae_lambda, ent_coef=args.ent_coef,
               policy_kwargs={"net_arch": {"pi": arch, "vf": arch}}, tensorboard_log=tb_dir,
               seed=args.seed, device="cpu", verbose=args.verbose)


def _callbacks(args: Args, run_dir: pathlib.Path, eval_env: VecEnv | None) -> list[BaseCallback]:
    out: list[BaseCallback] = [BeliefCallback(run_dir / "belief.csv")]
    if args.checkpoint_freq > 0:
        out.append(AtomicCheckpointCallback(save_freq=max(args.checkpoint_freq // args.n_envs, 1),
                                            save_path=str(run_dir / "checkpoints"),
                                            name_prefix="ppo"))
    if eval_env is not None:
        out.append(EvalCallback(eval_env, n_eval_episodes=args.eval_episodes,
                                eval_freq=max(args.eval_freq // args.n_envs, 1),
                                log_path=str(run_dir / "eval"), best_model_save_path=None,
                                callback_on_new_best=SaveBestCallback(
                                    run_dir / "eval" / "best_model.zip"),
                                deterministic=True, verbose=args.verbose))
    if args.progress:
        out.append(TqdmCallback(args.total_timesteps))
    return out


def train(args: Args) -> pathlib.Path:
    """Run one training run; returns the run directory (holding ``final_model.zip``).

    Raises
    ------
    ValueError
        For bad settings (:func:`validate`), or TensorBoard requested but not installed.
    """
    import torch

    validate(args)
    torch.set_num_threads(args.torch_threads)
    name = args.run_name or run_name(args)
    run_dir = pathlib.Path(args.runs_dir) / name
    (run_dir / "monitor").mkdir(parents=True, exist_ok=True)
    (run_dir / "eval").mkdir(exist_ok=True)
    tb_dir = None
    if args.tensorboard:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            raise ValueError("train_ppo: --tensorboard needs the tensorboard package "
                             "(pip install tensorboard), or pass --no-tensorboard") from None
        tb_dir = str(run_dir / "tb")
    (run_dir / "args.json").write_text(json.dumps(dataclasses.asdict(args), indent=2) + "\n")
    env = make_envs(args, args.n_envs, args.seed, str(run_dir / "monitor"),
                    args.vec_env == "subproc", catch_errors=args.catch_env_errors)
    eval_env = None
    if args.eval_freq > 0:
        eval_env = make_envs(args, 1, args.eval_seed, str(run_dir / "eval"), False,
                             catch_errors=args.catch_env_errors)
    try:
        model = build_model(args, env, tb_dir)
        start = time.time()
        model.learn(total_timesteps=args.total_timesteps,
                    callback=CallbackList(_callbacks(args, run_dir, eval_env)),
                    tb_log_name="ppo", progress_bar=False)
        wall = time.time() - start
        save_atomic(model, run_dir / "final_model.zip")
        if args.save_path is not None:
            save_atomic(model, args.save_path)
    finally:
        env.close()
        if eval_env is not None:
            eval_env.close()
    stats = {"wall_seconds": wall, "timesteps": int(model.num_timesteps),
             "steps_per_second": model.num_timesteps / max(wall, 1e-9)}
    (run_dir / "stats.json").write_text(json.dumps(stats, indent=2) + "\n")
    if args.plot:
        plot_training_curve(run_dir, run_dir / "training_curve.png")
    return run_dir


def _read_monitor(monitor_dir: pathlib.Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(timesteps, return) of every training episode, ordered by end time (all envs)."""
    rows = []
    for path in sorted(monitor_dir.glob("*.monitor.csv")):
        lines = path.read_text().splitlines()[2:]
        rows += [tuple(float(x) for x in line.split(",")[:3]) for line in lines if line]
    if not rows:
        return np.zeros(0), np.zeros(0)
    arr = np.array(sorted(rows, key=lambda r: r[2]))
    return np.cumsum(arr[:, 1]), arr[:, 0]


def plot_training_curve(run_dir: str | os.PathLike[str], out: str | os.PathLike[str]
                        ) -> pathlib.Path:
    """Training curve of a run: episode return and final summed width against timesteps.

    Reads ``monitor/*.monitor.csv``, ``belief.csv`` and ``eval/evaluations.npz`` of
    ``run_dir`` (whichever exist) and writes a two-panel PNG to ``out`` atomically.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = pathlib.Path(run_dir)
    fig, (ax_r, ax_w) = plt.subplots(1, 2, figsize=(10, 3.8))
    steps, returns = _read_monitor(run / "monitor")
    if len(steps):
        ax_r.plot(steps, returns, ".", alpha=0.4, label="training episodes")
        k = max(1, min(10, len(returns) // 4))
        smooth = np.convolve(returns, np.ones(k) / k, mode="valid")
        ax_r.plot(steps[k - 1:], smooth, "-", label=f"running mean ({k})")
    ev = run / "eval" / "evaluations.npz"
    if ev.exists():
        data = np.load(ev)
        ax_r.errorbar(data["timesteps"], data["results"].mean(axis=1),
                      yerr=data["results"].std(axis=1), fmt="o-", label="evaluation")
    ax_r.set(xlabel="timesteps (experiments)", ylabel="episode return (width decrease)")
    ax_r.legend(fontsize=8)
    belief = run / "belief.csv"
    if belief.exists() and len(belief.read_text().splitlines()) > 1:
        tab = np.genfromtxt(belief, delimiter=",", skip_header=1, ndmin=2)
        ax_w.plot(tab[:, 0], tab[:, 2], ".", alpha=0.4, label="training episodes")
        k = max(1, min(10, len(tab) // 4))
        ax_w.plot(tab[k - 1:, 0], np.convolve(tab[:, 2], np.ones(k) / k, mode="valid"), "-",
                  label=f"running mean ({k})")
        ax_w.legend(fontsize=8)
    ax_w.set(xlabel="timesteps (experiments)", ylabel="final summed width ratio (of 11)")
    fig.suptitle(run.name, fontsize=9)
    fig.tight_layout()
    target = pathlib.Path(out)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(target, buf.getvalue())
    return target


def main(argv: Sequence[str] | None = None) -> None:
    """Command-line entry point."""
    args = parse_args(argv)
    run_dir = train(args)
    print(f"run directory: {run_dir}")
    print((run_dir / "stats.json").read_text())


if __name__ == "__main__":
    main()
