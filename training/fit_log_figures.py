"""The pictures of ``training.fit_log`` (matplotlib, headless; written atomically).

- :func:`outline_figure`: the outline, the contact points of each push (object frame), the
  COM particles of the likelihood-ratio region, the joint credal box and the outline's
  centroid; each push is numbered as in the other figure;
- :func:`push_intervals_figure`: per push, its own 95% intervals of ``com_x``, ``com_y`` and
  the friction (``mu`` or ``mu_m``) beside the joint interval (a band) and the centroid.

Both take the same inputs whatever the recordings came from (MIT files, recorded-push files,
ROS 2 bags).
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from poke_gym.logs.planar import to_body
from training.plots import plt, save_figure


def contacts_in_body(obs: Sequence[Any]) -> NDArray[np.float64]:
    """(k, 2) the observations' contact points in the object frame, m."""
    return np.array([to_body(o.contact_point[None, :2],
                             np.array([o.position[0], o.position[1],
                                       np.arctan2(o.rotation[1, 0], o.rotation[0, 0])]))[0]
                     for o in obs])


def outline_figure(path: pathlib.Path, outline: NDArray[np.float64],
                   pushes: Sequence[tuple[str, Sequence[Any]]], com: NDArray[np.float64],
                   iv: Mapping[str, Sequence[float]], centroid: NDArray[np.float64]) -> None:
    """PNG of the outline, the pushes' contacts, the COM region and the credal box.

    Parameters
    ----------
    path : the PNG to write.
    outline : (K, 2) outline, object frame, m.
    pushes : (name, observations) of each push that gave observations, in push order.
    com : (k, 2) COM x, y of the particles in the likelihood-ratio region, m.
    iv : the joint intervals (``com_x``, ``com_y`` as [lo, hi], m).
    centroid : (2,) the outline's area centroid, m.
    """
    fig, ax = plt.subplots(figsize=(6, 6))
    ol = np.vstack([outline, outline[:1]])
    ax.plot(ol[:, 0] * 1e3, ol[:, 1] * 1e3, "k-", lw=1.5, label="outline")
    for k, (_, obs) in enumerate(pushes):
        tips = contacts_in_body(obs)
        line, = ax.plot(tips[:, 0] * 1e3, tips[:, 1] * 1e3, ".", ms=6)
        ax.annotate(str(k + 1), tips.mean(axis=0) * 1e3, color=line.get_color(), fontsize=8,
                    xytext=(4, 4), textcoords="offset points")
    if com.size:
        ax.plot(com[:, 0] * 1e3, com[:, 1] * 1e3, ".", color="tab:red", ms=2, alpha=0.4,
                label="COM particles (95% LR region)")
    (x0, x1), (y0, y1) = iv["com_x"], iv["com_y"]
    ax.add_patch(plt.Rectangle((x0 * 1e3, y0 * 1e3), (x1 - x0) * 1e3, (y1 - y0) * 1e3,
                               fill=False, ec="tab:red", lw=1.5, label="95% credal box"))
    ax.plot(centroid[0] * 1e3, centroid[1] * 1e3, "k+", ms=12, label="outline centroid")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm, object frame)")
    ax.set_ylabel("y (mm, object frame)")
    ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def push_intervals_figure(path: pathlib.Path, names: Sequence[str],
                          per_push: Mapping[str, Mapping[str, Sequence[float]]],
                          iv: Mapping[str, Sequence[float]], friction: str,
                          centroid: NDArray[np.float64]) -> None:
    """PNG of each push's own intervals against the joint ones.

    Parameters
    ----------
    path : the PNG to write.
    names : the pushes that gave observations, in push order (numbered 1, 2, ...).
    per_push : name -> its intervals (pushes without a per-push fit are left blank).
    iv : the joint intervals.
    friction : ``"mu"`` or ``"mu_m"``.
    centroid : (2,) the outline's area centroid, m (drawn on the COM panels).
    """
    keys = ("com_x", "com_y", friction)
    scale = {"com_x": 1e3, "com_y": 1e3, friction: 1.0}
    label = {"com_x": "com_x (mm)", "com_y": "com_y (mm)",
             friction: "mu" if friction == "mu" else "mu * m (kg)"}
    n = max(len(names), 1)
    fig, axes = plt.subplots(1, 3, figsize=(10, 1.2 + 0.32 * n), sharey=True)
    rows = np.arange(1, len(names) + 1)
    for ax, key in zip(axes, keys, strict=True):
        lo, hi = (v * scale[key] for v in iv[key])
        ax.axvspan(lo, hi, color="tab:red", alpha=0.15, lw=0, label="joint 95% interval")
        for r, name in zip(rows, names, strict=True):
            if key in per_push.get(name, {}):
                a, b = (v * scale[key] for v in per_push[name][key])
                ax.plot([a, b], [r, r], "-", color="tab:blue", lw=3, solid_capstyle="butt")
        if key != friction:
            ax.axvline(centroid[keys.index(key)] * 1e3, color="k", lw=0.8, ls="--",
                       label="outline centroid")
        ax.set_xlabel(label[key])
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(rows)
    axes[0].set_yticklabels([str(r) for r in rows])
    axes[0].set_ylabel("push")
    axes[0].set_ylim(len(names) + 0.7, 0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=7, frameon=False)
    fig.suptitle("per-push 95% intervals (blue) and the joint one (band)", fontsize=10)
    fig.tight_layout(rect=(0.0, 0.1, 1.0, 1.0))
    save_figure(fig, path, dpi=120)
