"""A labelled interval panel for videos of an episode (matplotlib, drawn off screen).

Beside the scene of :class:`poke_gym.envs.render.SceneRenderer`: a title (what is running),
then per parameter its name, the prior's range (grey), the 95% credal interval (blue), the
interval before the last experiment (light blue, so a frame shows what the experiment
changed) and the truth (black tick), each normalised by the prior's range; at the bottom the
summed width ratio over the experiments so far. One figure is built and its artists are
updated for each new picture (drawn once per experiment and reused for its frames);
:func:`poke_gym.envs.render.interval_panel` is the fast unlabelled one the env's ``render()``
draws at every step.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES

_BLUE, _LIGHT = "#2858d8", "#b9cdf2"


class LabelledPanel:
    """The panel of one episode.

    Parameters
    ----------
    support : (11, 2) the prior's ranges, physical units (:data:`poke_gym.PARAMETER_NAMES`).
    truth : (11,) true values, same units.
    height, width : image size, pixels.
    """

    def __init__(self, support: NDArray[np.float64], truth: NDArray[np.float64], height: int,
                 width: int = 320) -> None:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.support = np.asarray(support, dtype=np.float64)
        self.height, self.width = int(height), int(width)
        dpi = 100
        fig = Figure(figsize=(self.width / dpi, self.height / dpi), dpi=dpi)
        self._canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.2, 0.37, 0.76, 0.53))
        n = len(PARAMETER_NAMES)
        rows = np.arange(n)
        zeros = np.zeros(n)
        ax.barh(rows, 1.0, left=0.0, height=0.25, color="0.85")
        self._previous = ax.barh(rows, zeros, left=zeros, height=0.7, color=_LIGHT)
        self._current = ax.barh(rows, zeros, left=zeros, height=0.45, color=_BLUE)
        ax.plot(self._unit(np.asarray(truth, dtype=np.float64)[:, None])[:, 0], rows, "|",
                color="k", ms=9, mew=1.6)
        ax.set_yticks(rows)
        ax.set_yticklabels(PARAMETER_NAMES, fontsize=7)
        ax.set_ylim(n - 0.4, -0.6)
        ax.set_xlim(0.0, 1.0)
        ax.set_xticks([0.0, 0.5, 1.0])
        ax.set_xticklabels(["0", "0.5", "1"], fontsize=6)
        ax.set_xlabel("place in the prior's range", fontsize=6, labelpad=1)
        ax.tick_params(length=0)
        for side in ("top", "right", "left"):
            ax.spines[side].set_visible(False)
        self._title = fig.text(0.5, 0.975, "", ha="center", va="top", fontsize=7, wrap=True)
        self._trend_ax = fig.add_axes((0.2, 0.07, 0.76, 0.11))
        self._trend, = self._trend_ax.plot([], [], "-", color=_BLUE, lw=1.2)
        self._trend_ax.set_title("summed width ratio", fontsize=6, pad=2)
        self._trend_ax.tick_params(labelsize=5, length=2)

    def _unit(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        s = self.support
        span = np.maximum(s[:, 1] - s[:, 0], 1e-300)
        return np.clip((v - s[:, 0, None]) / span[:, None], 0.0, 1.0)

    def draw(self, intervals: NDArray[np.float64], widths: Sequence[float], title: str,
             previous: NDArray[np.float64] | None = None) -> NDArray[np.uint8]:
        """The panel as an image.

        Parameters
        ----------
        intervals : (11, 2) credal intervals, physical units.
        widths : summed width ratio after each experiment so far (the prior's is 11).
        title : the text at the top.
        previous : (11, 2) intervals before the last experiment, or None.

        Returns
        -------
        (height, width, 3) uint8 image (a new array).
        """
        u = self._unit(np.asarray(intervals, dtype=np.float64))
        p = self._unit(np.asarray(previous, dtype=np.float64)) if previous is not None else None
        for i, bar in enumerate(self._current):
            bar.set_x(u[i, 0])
            bar.set_width(max(u[i, 1] - u[i, 0], 0.004))
        for i, bar in enumerate(self._previous):
            bar.set_x(0.0 if p is None else p[i, 0])
            bar.set_width(0.0 if p is None else p[i, 1] - p[i, 0])
        self._title.set_text(title)
        w = np.asarray(widths, dtype=np.float64)
        self._trend.set_data(np.arange(w.size), w)
        self._trend_ax.set_xlim(0, max(w.size - 1, 1))
        self._trend_ax.set_ylim(0, max(11.0, float(w.max()) if w.size else 11.0))
        self._canvas.draw()
        img = np.asarray(self._canvas.buffer_rgba())[:self.height, :self.width, :3]
        return np.ascontiguousarray(img)
