"""Coverage of credal intervals at several levels: records, tables, bias and the plot.

One owner for what the studies report about calibration (``benchmarks.calibration``,
``benchmarks.filter_study``, ``benchmarks.env_coverage``): per run, the marginal and joint
intervals at every level (:func:`interval_record`); over runs, the fraction whose truth lies
inside (:func:`coverage_table`) with its Clopper-Pearson band (:func:`clopper_pearson`), the
median width over the prior's (:func:`width_table`), the bias of the interval's centre
(:func:`bias_table`), and the calibration plot (:func:`calibration_plot`).
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.stats import beta

from poke_gym import PARAMETER_NAMES
from poke_gym.atomic import atomic_write

LEVELS: tuple[float, ...] = (0.5, 0.8, 0.9, 0.95, 0.99)
"""The levels the calibration is measured at."""

KINDS: tuple[str, ...] = ("marginal", "joint")


def key_values(pairs: Sequence[tuple[str, Any]]) -> dict[str, Any]:
    """``(key, value)`` pairs as a run store's JSON key: a non-finite float as its repr
    (``"inf"``; JSON has no inf)."""
    return {k: v if not isinstance(v, float) or math.isfinite(v) else repr(v)
            for k, v in pairs}


def parse_glue(items: Sequence[str]) -> dict[str, float]:
    """``KEY=NUMBER`` command-line pairs (``ExperimentConfig`` fields, e.g. ``d2_cap=inf``)
    as a dict; ValueError naming the pair that is not one."""
    out = {}
    for item in items:
        key, sep, val = item.partition("=")
        try:
            out[key] = float(val)
        except ValueError:
            raise ValueError(f"{item!r} is not KEY=NUMBER") from None
        if not sep or not key:
            raise ValueError(f"{item!r} is not KEY=NUMBER")
    return out


def interval_record(filt: Any, levels: Sequence[float] = LEVELS) -> dict[str, Any]:
    """``{kind: {level: {name: [lo, hi]}}}`` of a filter's intervals (JSON-ready; levels as
    strings), for both kinds."""
    return {kind: {f"{lv:g}": {k: [float(a), float(b)] for k, (a, b) in
                               filt.intervals(lv, joint=kind == "joint").items()}
                   for lv in levels}
            for kind in KINDS}


def _inside(rec: dict[str, Any], kind: str, level: str, name: str) -> bool:
    lo, hi = rec["intervals"][kind][level][name]
    return bool(lo <= rec["truth"][name] <= hi)


def coverage_table(records: Sequence[dict[str, Any]], kind: str,
                   names: Sequence[str] = PARAMETER_NAMES) -> dict[str, dict[str, float]]:
    """``{level: {name: fraction of records whose truth lies in the interval}}``.

    Each record has ``"truth"`` ({name: value}) and ``"intervals"`` (:func:`interval_record`).
    """
    levels = list(records[0]["intervals"][kind])
    return {lv: {n: float(np.mean([_inside(r, kind, lv, n) for r in records])) for n in names}
            for lv in levels}


def width_table(records: Sequence[dict[str, Any]], kind: str,
                names: Sequence[str] = PARAMETER_NAMES) -> dict[str, dict[str, float]]:
    """``{level: {name: median interval width over the record's prior width}}`` (records carry
    ``"support"``: {name: [lo, hi]})."""
    levels = list(records[0]["intervals"][kind])
    out: dict[str, dict[str, float]] = {}
    for lv in levels:
        out[lv] = {}
        for n in names:
            w = [(r["intervals"][kind][lv][n][1] - r["intervals"][kind][lv][n][0])
                 / (r["support"][n][1] - r["support"][n][0]) for r in records]
            out[lv][n] = float(np.median(w))
    return out


def bias_table(records: Sequence[dict[str, Any]], kind: str, level: str,
               names: Sequence[str] = PARAMETER_NAMES) -> dict[str, float]:
    """``{name: median of (interval centre - truth) / interval width}`` at ``level``: 0 for
    intervals centred on the truth, +-0.5 for a truth at an end."""
    out = {}
    for n in names:
        vals = []
        for r in records:
            lo, hi = r["intervals"][kind][level][n]
            if hi > lo:
                vals.append((0.5 * (lo + hi) - r["truth"][n]) / (hi - lo))
        out[n] = float(np.median(vals)) if vals else float("nan")
    return out


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact binomial confidence interval of a proportion ``k / n``."""
    if n <= 0:
        return 0.0, 1.0
    a = (1.0 - confidence) / 2.0
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - a, k + 1, n - k))
    return lo, hi


def nominal_band(level: float, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The range of coverage fractions a calibrated interval shows over ``n`` runs with
    probability ``confidence`` (binomial quantiles of ``n`` draws at ``level``, over ``n``)."""
    from scipy.stats import binom

    a = (1.0 - confidence) / 2.0
    return float(binom.ppf(a, n, level) / n), float(binom.ppf(1.0 - a, n, level) / n)


def calibration_plot(panels: dict[str, dict[str, dict[str, dict[str, float]]]], n_runs:
                     dict[str, int], names: dict[str, Sequence[str]], path: str) -> None:
    """PNG: nominal level against actual coverage, one panel per study (``panels[study]
    [kind][level][name]``), one line per kind (the mean over the study's ``names[study]``)
    and thin lines per name, with the 95% binomial band a calibrated interval would fall
    in."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.6), squeeze=False)
    for ax, (study, kinds) in zip(axes[0], panels.items(), strict=True):
        grid = np.linspace(0.4, 1.0, 61)
        band = np.array([nominal_band(x, n_runs[study]) for x in grid])
        ax.fill_between(grid, band[:, 0], band[:, 1], color="0.85", label="calibrated, 95% band")
        ax.plot([0.4, 1.0], [0.4, 1.0], color="0.4", lw=0.8)
        study_names = names[study]
        for kind, colour in (("marginal", "tab:blue"), ("joint", "tab:red")):
            table = kinds[kind]
            lv = np.array([float(x) for x in table])
            for n in study_names:
                ax.plot(lv, [table[x][n] for x in table], color=colour, lw=0.6, alpha=0.35)
            ax.plot(lv, [np.mean([table[x][n] for n in study_names]) for x in table], "o-",
                    color=colour, lw=2, label=f"{kind} (mean of {len(study_names)})")
        ax.set_xlim(0.45, 1.0)
        ax.set_ylim(0.45, 1.01)
        ax.set_xlabel("nominal level")
        ax.set_ylabel("coverage")
        ax.set_title(f"{study} ({n_runs[study]} runs)")
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(path, buf.getvalue())
