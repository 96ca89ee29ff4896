"""Figures of the planner comparison and of PPO training (matplotlib, headless Agg backend).

- ``width.png``: summed normalised bound width against experiments, the IQM over episodes
  with its 95% stratified-bootstrap band, one line per agent;
- ``parameters.png``: the same per parameter (normalised width, 1 = the prior), one panel each;
- ``agents.png``: one panel per agent, the IQM curve of each parameter's normalised width (so
  that terms nothing learns cannot hide an agent's progress on the others).

- ``training_curve.png`` of a PPO run (:func:`plot_training_curve`).

All are written atomically (rendered to memory, then :func:`training.results_io.atomic_write`).
"""

from __future__ import annotations

import io
import math
import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from training.results_io import atomic_write  # noqa: E402


def _band(ax: Any, band: Any, label: str, color: Any) -> None:
    x = np.arange(band.value.size)
    ax.plot(x, band.value, color=color, label=label, lw=1.6)
    ax.fill_between(x, band.lo, band.hi, color=color, alpha=0.2, lw=0)


def save_figure(fig: Any, path: pathlib.Path, dpi: int = 110) -> None:
    """Render ``fig`` to PNG in memory, close it, and write the bytes atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def width_figure(tables: Mapping[str, Any], path: pathlib.Path) -> None:
    """``width.png`` from :func:`training.stats.comparison_tables`."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colors = plt.get_cmap("tab10")
    for i, (a, t) in enumerate(tables["agents"].items()):
        _band(ax, t["width"], a, colors(i % 10))
    ax.set_xlabel("experiments")
    score = list(tables["score"])
    ax.set_ylabel(f"score: summed normalised width\n({', '.join(score)}; support = "
                  f"{len(score)})", fontsize=9)
    ax.set_title(f"Bound width, IQM with {100 * tables['level']:g}% bootstrap bands")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path)


def parameters_figure(tables: Mapping[str, Any], parameters: Sequence[str],
                      path: pathlib.Path) -> None:
    """``parameters.png``: one panel per parameter."""
    cols = 4
    rows = math.ceil(len(parameters) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.5 * rows), sharex=True,
                             squeeze=False)
    colors = plt.get_cmap("tab10")
    for j, p in enumerate(parameters):
        ax = axes.flat[j]
        for i, (a, t) in enumerate(tables["agents"].items()):
            _band(ax, t["param"][p], a, colors(i % 10))
        ax.set_title(p, fontsize=10)
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(parameters):]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right")
    fig.supxlabel("experiments")
    fig.supylabel("normalised width (prior = 1)")
    fig.tight_layout()
    save_figure(fig, path)


def agents_figure(tables: Mapping[str, Any], parameters: Sequence[str],
                  path: pathlib.Path) -> None:
    """``agents.png``: one panel per agent, one IQM curve per parameter (shared y axis)."""
    names = list(tables["agents"])
    cols = min(3, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), sharex=True,
                             sharey=True, squeeze=False)
    colors = plt.get_cmap("tab10")
    for ax, a in zip(axes.flat, names, strict=False):
        for j, p in enumerate(parameters):
            band = tables["agents"][a]["param"][p]
            ax.plot(np.arange(band.value.size), band.value, color=colors(j % 10),
                    ls=("-", "--", ":")[(j // 10) % 3], lw=1.4, label=p)
        ax.set_title(a, fontsize=10)
        ax.set_ylim(0.0, 1.05)
        ax.grid(alpha=0.3)
    spare = list(axes.flat)[len(names):]
    for ax in spare:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if spare:  # the legend in the first empty panel
        spare[0].legend(handles, labels, loc="center", fontsize=9, ncol=2)
    else:
        fig.legend(handles, labels, loc="center right", fontsize=8)
    fig.supxlabel("experiments")
    fig.supylabel("normalised width, IQM (prior = 1)")
    fig.tight_layout(rect=(0, 0, 1 if spare else 0.88, 1))
    save_figure(fig, path)


def write_plots(tables: Mapping[str, Any], out: pathlib.Path,
                parameters: Sequence[str]) -> None:
    """Write ``out/width.png``, ``out/parameters.png`` and ``out/agents.png``."""
    width_figure(tables, pathlib.Path(out) / "width.png")
    parameters_figure(tables, parameters, pathlib.Path(out) / "parameters.png")
    agents_figure(tables, parameters, pathlib.Path(out) / "agents.png")


def _running(ax: Any, x: np.ndarray, y: np.ndarray) -> None:
    ax.plot(x, y, ".", alpha=0.4, label="training episodes")
    k = max(1, min(10, len(y) // 4))
    ax.plot(x[k - 1:], np.convolve(y, np.ones(k) / k, mode="valid"), "-",
            label=f"running mean ({k})")


def plot_training_curve(run_dir: str | os.PathLike[str], out: str | os.PathLike[str]
                        ) -> pathlib.Path:
    """Training curve of a PPO run: episode return and final summed width against timesteps.

    Reads ``episodes.csv`` and ``eval/evaluations.npz`` of ``run_dir`` (whichever exist) and
    writes a two-panel PNG to ``out``.
    """
    from training.ppo_callbacks import EPISODE_COLUMNS, read_episode_log

    run = pathlib.Path(run_dir)
    fig, (ax_r, ax_w) = plt.subplots(1, 2, figsize=(10, 3.8))
    rows = read_episode_log(run / "episodes.csv", upto=np.iinfo(np.int64).max)
    tab = np.array([[r[c] for c in EPISODE_COLUMNS] for r in rows]).reshape(-1, 7)
    if len(tab):
        _running(ax_r, tab[:, 0], tab[:, 2])
        _running(ax_w, tab[:, 0], tab[:, 4])
        ax_w.legend(fontsize=8)
    ev = run / "eval" / "evaluations.npz"
    if ev.exists():
        with np.load(ev) as data:
            ax_r.errorbar(data["timesteps"], data["results"].mean(axis=1),
                          yerr=data["results"].std(axis=1), fmt="o-", label="evaluation")
    ax_r.set(xlabel="timesteps (experiments)", ylabel="episode return (width decrease)")
    ax_r.legend(fontsize=8)
    ax_w.set(xlabel="timesteps (experiments)", ylabel="final summed width ratio (of 11)")
    fig.suptitle(run.name, fontsize=9)
    fig.tight_layout()
    save_figure(fig, pathlib.Path(out))
    return pathlib.Path(out)
