"""Settings of a PPO training run and the command line generated from them.

:class:`Args` is the one place a setting of ``python -m training.train_ppo`` is declared: each
field's type, default and docstring become its option (``--total-timesteps``, ``--no-plot``
style switches for the booleans, ``none`` for an optional value) through
:func:`build_parser`. See ``docs/ppo.md``.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import time
import types
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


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
    reward_parameters: str | None = None
    """The env's ``reward_parameters``: ``learned`` (``poke_gym.LEARNED_PARAMETERS``, the
    comparison's default score), ``all`` or comma-separated names
    (``poke_gym.parameter_set``); None = the env's default (all eleven)."""
    geometry_weight: float | None = None
    """The env's ``geometry_weight`` (0: the reward is the parameters' width term alone);
    None = the env's default."""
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
    resume: bool = False
    """Continue the run ``runs_dir/run_name`` from its latest checkpoint (needs run_name)."""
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
    reward = reward_settings(args)
    if reward:  # the env's own checks (they name the setting)
        from poke_gym.envs.config import EnvConfig
        try:
            EnvConfig(**reward)
        except ValueError as exc:
            raise ValueError(f"train_ppo: {exc}") from None
    if not (np.isfinite(args.ent_coef) and args.ent_coef >= 0):
        raise ValueError(f"train_ppo: ent_coef must be finite and >= 0, got {args.ent_coef!r}")
    if args.resume and args.run_name is None:
        raise ValueError("train_ppo: resume needs run_name (the run directory to continue)")
    if args.n_steps * args.n_envs < 2:
        raise ValueError("train_ppo: n_steps * n_envs must be at least 2 (PPO advantage "
                         "normalisation needs two samples)")
    layers(args.net_arch)


def reward_settings(args: Args) -> dict[str, Any]:
    """The env keywords of the reward that ``args`` sets: ``reward_parameters`` (a
    :func:`poke_gym.parameter_set`) and ``geometry_weight``, each only when given."""
    from poke_gym import parameter_set

    out: dict[str, Any] = {}
    if args.reward_parameters is not None:
        out["reward_parameters"] = parameter_set(args.reward_parameters)
    if args.geometry_weight is not None:
        out["geometry_weight"] = float(args.geometry_weight)
    return out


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
