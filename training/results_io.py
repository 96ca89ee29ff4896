"""Result files of the planner comparison: atomic writes, one file per episode, the CSV.

Layout of an output directory ``DIR``::

    DIR/config.json                 the settings of the last run (episodes and summary)
    DIR/episodes/<agent>__<object>__s<seed>.json   one finished episode (rows + its key)
    DIR/results.csv                 every requested episode's rows, rebuilt from episodes/
    DIR/summary.md, DIR/*.png       built from results.csv's rows

Every file is written to a temporary file in the same directory and renamed over the target
(``os.replace``, atomic on POSIX), so a crash leaves either the old file or the new one, never
half of one; an episode file that exists is therefore complete, and a rerun skips it.
Floats go through ``repr`` (shortest round-trip form) in the CSV and JSON, so rebuilding the
CSV from the same episodes gives byte-identical output.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import pathlib
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from poke_gym.atomic import atomic_write

Row = dict[str, Any]
EPISODE_FORMAT = 2
"""Version of the episode-file layout (bumped on incompatible changes; 2: the widths and
errors are normalised by the env's support, so files of format 1 are run again)."""

_SAFE = re.compile(r"^[A-Za-z0-9_.+-]+$")


def check_name(kind: str, name: str) -> str:
    """``name`` if it is safe in a file name (letters, digits, ``_.+-``); else ValueError."""
    if not isinstance(name, str) or not _SAFE.match(name) or "__" in name:
        raise ValueError(f"{kind} name {name!r} must be letters, digits and _.+- (no '__')")
    return name


def episode_name(agent: str, obj: str, seed: int) -> str:
    """``<agent>__<object>__s<seed>``, the stem of a comparison's episode file."""
    check_name("agent", agent)
    check_name("object", obj)
    return f"{agent}__{obj}__s{int(seed)}"


def episode_file(store: str | os.PathLike[str], name: str) -> pathlib.Path:
    """``<store>/<name>.json``; ValueError for a name that is not safe in a file name."""
    if not isinstance(name, str) or not _SAFE.match(name) or name.startswith("."):
        raise ValueError(f"episode name {name!r} must be letters, digits and _.+- "
                         "(not starting with '.')")
    return pathlib.Path(store) / f"{name}.json"


def write_episode(path: pathlib.Path, key: Mapping[str, Any], rows: Sequence[Row]) -> None:
    """Store one finished episode atomically.

    Parameters
    ----------
    path : from :func:`episode_file`.
    key : what the episode's result depends on (agent, object, seed, settings); a rerun reuses
        the file only if its key is equal.
    rows : the episode's rows (JSON-serialisable scalars).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"format": EPISODE_FORMAT, "key": dict(key), "rows": list(rows)}
    atomic_write(path, json.dumps(doc, sort_keys=True, allow_nan=False))


def read_episode(path: pathlib.Path, key: Mapping[str, Any]) -> list[Row] | None:
    """The stored rows of an episode, or None if the file is missing, unreadable or its key
    differs from ``key`` (the episode must then be run again)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != EPISODE_FORMAT:
        return None
    if doc.get("key") != json.loads(json.dumps(dict(key), sort_keys=True)):
        return None
    rows = doc.get("rows")
    return rows if isinstance(rows, list) and rows else None


def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return repr(v)
    return str(v)


def rows_to_csv(rows: Iterable[Row], columns: Sequence[str]) -> str:
    """CSV text of ``rows`` with exactly ``columns`` (missing cells empty), floats by repr."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r[c]) if c in r and r[c] is not None else "" for c in columns])
    return buf.getvalue()


def write_json(path: str | os.PathLike[str], doc: Mapping[str, Any]) -> None:
    """Atomic, sorted, strict (no NaN) JSON."""
    atomic_write(path, json.dumps(dict(doc), indent=2, sort_keys=True, allow_nan=False) + "\n")


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def _est(e: Any, censor: float | None = None) -> str:
    def one(v: float) -> str:
        return f">{int(censor) - 1}" if censor is not None and v >= censor else _fmt(v)
    return f"{one(e.value)} [{one(e.lo)}, {one(e.hi)}]"


def _reach_section(tables: Mapping[str, Any], agents: Sequence[str], k: int, pct: str
                   ) -> list[str]:
    ref = tables.get("reference")
    if ref is None:
        return []
    final = tables["agents"][ref]["final"].value
    lines = ["", f"## Experiments to reach {ref}'s final score", "",
             f"Experiments until the agent's IQM score curve is down to {ref}'s final IQM score "
             f"({_fmt(final)} after {k}), linear interpolation between experiments; ratio = that "
             f"over {ref}'s budget of {k}. Brackets: {pct} bootstrap intervals (independent "
             f"stratified resamples of {ref}'s episodes, for the target, and of the agent's); "
             f">{k} = not reached within the budget.", "",
             "| agent | experiments | ratio to the budget |", "|---|---|---|"]
    for a in agents:
        t = tables["agents"][a]
        lines.append(f"| {a} | {_reach(t['reach'], float(k))} | "
                     f"{_reach(t['reach_ratio'], 1.0)} |")
    return lines


def _reach(e: Any, budget: float) -> str:
    def one(v: float) -> str:
        return f">{_fmt(budget)}" if not math.isfinite(v) else _fmt(v)
    return f"{one(e.value)} [{one(e.lo)}, {one(e.hi)}]"


def summary_markdown(tables: Mapping[str, Any], cfg: Any) -> str:
    """The comparison's ``summary.md``.

    Parameters
    ----------
    tables : from :func:`training.stats.comparison_tables`.
    cfg : the :class:`training.evaluate.EvalConfig` (for the settings line).
    """
    k = int(tables["experiments"])
    pct = f"{100 * tables['level']:g}%"
    agents = list(tables["agents"])
    ref = tables.get("reference")
    score = list(tables["score"])
    lines = [
        "# Planner comparison", "",
        f"Agents {', '.join(agents)}; {len(cfg.objects)} objects ({', '.join(cfg.objects)}); "
        f"{cfg.episodes} seeds per object (root seed {cfg.seed}); {k} experiments per episode; "
        f"{cfg.n_particles} particles; {cfg.n_boot} bootstrap replicates.", "",
        f"Score = the summed normalised bound width of {', '.join(score)} (each parameter's "
        "95% credal interval width over the prior's support, the env's `width_ratios`; "
        f"{len(score)} = the whole support). The per-parameter tables below give every "
        "parameter. IQM = interquartile mean over "
        f"episodes; brackets: {pct} stratified-bootstrap confidence intervals (seeds resampled "
        "within each object; rliable). "
        + (f"Final / {ref}'s = the final score's IQM over {ref}'s (the two resampled "
           "independently; below 1 = narrower). " if ref else "")
        + "Halving = experiments until the score is at most half its value at reset "
        f"(median; >{k} = not within the budget)."
        + (f" P(narrower than {ref}) = probability of improvement: the chance that the "
           f"agent's final score is below {ref}'s on the same object (ties count half), "
           "averaged over the objects; 0.5 = no difference." if ref else ""), "",
        "| agent | episodes | final score (IQM) | "
        + (f"final / {ref}'s | P(narrower than {ref}) | " if ref else "")
        + "experiments to halve (median) |",
        "|---|---|---|" + ("---|---|" if ref else "") + "---|",
    ]
    for a in agents:
        t = tables["agents"][a]
        imp = "" if not ref else (f"{_est(t['final_ratio'])} | {_est(t['improvement'])} | "
                                  if a != ref else "1 | - | ")
        lines.append(f"| {a} | {t['n_episodes']} | {_est(t['final'])} | {imp}"
                     f"{_est(t['halving'], censor=k + 1)} |")
    lines += _reach_section(tables, agents, k, pct)
    lines += ["", f"## Coverage after {k} experiments", "",
              "Fraction of episodes whose final interval contains the truth, with "
              f"{pct} Clopper-Pearson intervals; the nominal level is 95%. In parentheses: "
              "over all experiments 1..K pooled.", "",
              "| parameter | " + " | ".join(agents) + " |",
              "|---|" + "---|" * len(agents)]
    params = list(next(iter(tables["agents"].values()))["coverage"])
    for p in params:
        cells = []
        for a in agents:
            c, call = tables["agents"][a]["coverage"][p], tables["agents"][a]["coverage_all"][p]
            cells.append(f"{c.value:.2f} [{c.lo:.2f}, {c.hi:.2f}] ({call.value:.2f})")
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    lines += ["", f"## Final normalised width per parameter (IQM, {pct} band)", "",
              "| parameter | " + " | ".join(agents) + " |", "|---|" + "---|" * len(agents)]
    for p in params:
        cells = []
        for a in agents:
            b = tables["agents"][a]["param"][p]
            cells.append(f"{_fmt(b.value[-1])} [{_fmt(b.lo[-1])}, {_fmt(b.hi[-1])}]")
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    others = [a for a in agents if a != ref]
    if ref and others:
        lines += ["", f"## P(narrower final interval than {ref}), per parameter", "",
                  "| parameter | " + " | ".join(others) + " |", "|---|" + "---|" * len(others)]
        for p in params:
            lines.append(f"| {p} | " + " | ".join(
                _est(tables["agents"][a]["param_improvement"][p]) for a in others) + " |")
    lines += ["", "Plots: `width.png` (width against experiments), `parameters.png` (per "
              "parameter, agents compared), `agents.png` (per agent, its parameters' curves).",
              ""]
    return "\n".join(lines)
