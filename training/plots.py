"""Figures of the planner comparison (matplotlib, headless Agg backend).

- ``width.png``: summed normalised bound width against experiments, the IQM over episodes
  with its 95% stratified-bootstrap band, one line per agent;
- ``parameters.png``: the same per parameter (normalised width, 1 = the prior), one panel each;
- ``agents.png``: one panel per agent, the IQM curve of each parameter's normalised width (so
  that terms nothing learns cannot hide an agent's progress on the others).

Both are written atomically (rendered to memory, then :func:`training.results_io.atomic_write`).
"""

from __future__ import annotations

import io
import math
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
    ax.set_ylabel("summed normalised width (prior = 11)")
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
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8)
    fig.supxlabel("experiments")
    fig.supylabel("normalised width, IQM (prior = 1)")
    fig.tight_layout(rect=(0, 0, 0.88, 1))
    _save(fig, path)


def write_plots(tables: Mapping[str, Any], out: pathlib.Path,
                parameters: Sequence[str]) -> None:
    """Write ``out/width.png``, ``out/parameters.png`` and ``out/agents.png``."""
    width_figure(tables, pathlib.Path(out) / "width.png")
    parameters_figure(tables, parameters, pathlib.Path(out) / "parameters.png")
    agents_figure(tables, parameters, pathlib.Path(out) / "agents.png")
