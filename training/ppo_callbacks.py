"""What a PPO training run writes, written atomically, and what a resumed run reads back.

- :func:`save_atomic`, :class:`AtomicCheckpointCallback`, :class:`SaveBestCallback`: model
  zips through a temporary file and ``os.replace`` (SB3's own callbacks save in place);
- :class:`PublishEvaluations`: SB3's ``EvalCallback`` writes ``evaluations.npz`` in place, so
  it is pointed at a hidden directory and this callback (its ``callback_after_eval``) renames
  each new file over ``eval/evaluations.npz``;
- :class:`EpisodeLog`: one row per finished training episode (``episodes.csv``: return,
  length, final summed width, coverage, ESS), rewritten atomically at the end of every rollout,
  with ``belief/`` TensorBoard tags;
- :class:`TqdmCallback`: a progress bar (SB3's needs ``rich``);
- :func:`latest_checkpoint`, :func:`read_episode_log`, :func:`read_evaluations`: the state a
  resumed run continues from, cut at the checkpoint's timesteps.
"""

from __future__ import annotations

import io
import os
import pathlib
import re
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback

from poke_gym import PARAMETER_NAMES
from poke_gym.atomic import atomic_write

EPISODE_COLUMNS = ("timesteps", "env", "return", "length", "total_width", "coverage", "ess")
"""Columns of ``episodes.csv``."""
_CHECKPOINT = re.compile(r"^ppo_(\d+)_steps\.zip$")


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


class PublishEvaluations(BaseCallback):
    """``callback_after_eval`` of EvalCallback: move the file it just wrote in place
    (``partial``) over ``target`` with ``os.replace``."""

    def __init__(self, partial: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
        super().__init__()
        self.partial, self.target = pathlib.Path(partial), pathlib.Path(target)

    def _on_step(self) -> bool:
        if self.partial.exists():
            os.replace(self.partial, self.target)
        return True


def make_eval_callback(eval_env: Any, run_dir: pathlib.Path, n_episodes: int, freq: int,
                       verbose: int) -> EvalCallback:
    """SB3's EvalCallback writing ``eval/evaluations.npz`` and ``eval/best_model.zip``
    atomically (every ``freq`` calls, ``n_episodes`` deterministic episodes)."""
    hidden = run_dir / "eval" / ".partial"
    return EvalCallback(eval_env, n_eval_episodes=n_episodes, eval_freq=freq,
                        log_path=str(hidden), best_model_save_path=None,
                        callback_on_new_best=SaveBestCallback(run_dir / "eval" / "best_model.zip"),
                        callback_after_eval=PublishEvaluations(
                            hidden / "evaluations.npz", run_dir / "eval" / "evaluations.npz"),
                        deterministic=True, verbose=verbose)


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


class EpisodeLog(BaseCallback):
    """One row per finished training episode, and ``belief/`` TensorBoard tags.

    At each episode's end it records ``belief/total_width``, ``belief/coverage`` and
    ``belief/ess`` (means over the episodes ended since the last dump) and keeps a row of
    :data:`EPISODE_COLUMNS` (the return and length from SB3's ``Monitor``); ``csv_path`` is
    rewritten atomically with every row at the end of each rollout and of training.

    Parameters
    ----------
    csv_path : ``episodes.csv``.
    rows : rows of an earlier part of the run (a resumed run's, up to its checkpoint).
    """

    def __init__(self, csv_path: str | os.PathLike[str],
                 rows: list[dict[str, float]] | None = None) -> None:
        super().__init__()
        self.csv_path = pathlib.Path(csv_path)
        self.rows: list[dict[str, float]] = list(rows or [])

    def _on_step(self) -> bool:
        dones = self.locals.get("dones", ())
        infos = self.locals.get("infos", ())
        for i, (done, info) in enumerate(zip(dones, infos, strict=False)):
            if not done:
                continue
            figures = episode_belief(info)
            for key, value in figures.items():
                self.logger.record_mean(f"belief/{key}", value)
            monitor = info.get("episode") or {}
            self.rows.append({"timesteps": float(self.num_timesteps), "env": float(i),
                              "return": float(monitor.get("r", np.nan)),
                              "length": float(monitor.get("l", np.nan)), **figures})
        return True

    def write(self) -> None:
        """Rewrite ``csv_path`` atomically with every row so far."""
        lines = [",".join(EPISODE_COLUMNS)]
        for r in self.rows:
            cells = [repr(r.get(c, float("nan"))) for c in EPISODE_COLUMNS]
            cells[0], cells[1] = str(int(r["timesteps"])), str(int(r["env"]))
            lines.append(",".join(cells))
        atomic_write(self.csv_path, "\n".join(lines) + "\n")

    def _on_rollout_end(self) -> None:
        self.write()

    def _on_training_end(self) -> None:
        self.write()


class TqdmCallback(BaseCallback):
    """A tqdm progress bar over the run's total timesteps, starting at ``initial``."""

    def __init__(self, total: int, initial: int = 0) -> None:
        super().__init__()
        self.total, self.initial = int(total), int(initial)
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, initial=self.initial, unit="step", desc="ppo",
                        dynamic_ncols=True)

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


def latest_checkpoint(run_dir: str | os.PathLike[str]) -> tuple[pathlib.Path, int] | None:
    """``(path, timesteps)`` of the run's newest ``checkpoints/ppo_<steps>_steps.zip``."""
    found = []
    for p in (pathlib.Path(run_dir) / "checkpoints").glob("ppo_*_steps.zip"):
        m = _CHECKPOINT.match(p.name)
        if m:
            found.append((int(m.group(1)), p))
    if not found:
        return None
    steps, path = max(found)
    return path, steps


def read_episode_log(path: str | os.PathLike[str], upto: int) -> list[dict[str, float]]:
    """The rows of ``episodes.csv`` with ``timesteps <= upto`` (none if it is missing)."""
    p = pathlib.Path(path)
    if not p.exists():
        return []
    lines = p.read_text().splitlines()
    if not lines or tuple(lines[0].split(",")) != EPISODE_COLUMNS:
        raise ValueError(f"{p}: not an episode log (header {lines[:1]})")
    rows = [dict(zip(EPISODE_COLUMNS, (float(x) for x in ln.split(",")), strict=True))
            for ln in lines[1:] if ln]
    return [r for r in rows if r["timesteps"] <= upto]


def read_evaluations(path: str | os.PathLike[str], upto: int
                     ) -> tuple[list[int], list[list[float]], list[list[int]]]:
    """``evaluations.npz`` (timesteps, returns, lengths) up to ``upto`` timesteps."""
    p = pathlib.Path(path)
    if not p.exists():
        return [], [], []
    with np.load(p) as data:
        keep = data["timesteps"] <= upto
        return (data["timesteps"][keep].tolist(), data["results"][keep].tolist(),
                data["ep_lengths"][keep].tolist())
