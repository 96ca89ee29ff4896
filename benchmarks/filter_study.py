"""Filter study: coverage and bound width of every update rule on synthetic pushes.

Usage::

    python -m benchmarks.filter_study --seeds 50 --observations 50 --particles 1024 \\
        --json study.json [--rule NAME] [--workers 2] [--plot widths.png]

Per seed: a true object and K observations from :mod:`benchmarks.synthetic` (the model itself,
an independent forward implementation), a prior from the object's geometry
(:func:`benchmarks.synthetic.make_prior`), and a :class:`BoundedParticleFilter` run over the
observations. Written to the JSON file (atomically):

- ``"coverage"``: parameter -> fraction of seeds whose truth lies in the final 95% interval,
- ``"coverage_by_level"``: level -> parameter -> the same for the marginal intervals at each
  level of ``benchmarks.coverage.LEVELS`` (``"joint_coverage_by_level"``: the joint ones),
- ``"width_ratio"``: parameter -> median final interval width over the prior's,

for the rule run (``--rule``, default ``"likelihood"``). Without ``--rule`` every registered
rule is also run on the same data and ``"rules"`` holds, per rule, its coverage, width ratio
and the median normalised width against the observation count (normalised width: the mean
width ratio of mass, mu, com_x, com_y and com_z). ``"targets"`` checks the design targets of
the default rule. ``--plot`` draws the width-against-observations curves (matplotlib, Agg).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmarks import synthetic
from benchmarks.coverage import KINDS, LEVELS, coverage_table, interval_record
from poke_gym import LEARNED_PARAMETERS, PARAMETER_NAMES
from poke_gym.belief.filter import BoundedParticleFilter
from poke_gym.belief.rules import available_rules

DEFAULT_RULE = "likelihood"
HEADLINE: tuple[str, ...] = ("mass", "mu", "com_x", "com_y", "com_z")
"""Parameters averaged into the normalised width (the ones the design sets targets for)."""
TARGETS: dict[str, Any] = {
    "coverage_min": 0.95, "coverage_params": HEADLINE,
    "width_max": 0.30, "width_params": LEARNED_PARAMETERS,
}
"""The targets for the default rule (1024 particles, 50 observations; docs/architecture.md)."""


@dataclass(frozen=True)
class Job:
    """One (seed, rule) filter run.

    Attributes
    ----------
    seed : seed of the synthetic data (same data for every rule of a seed).
    rule : registered rule name.
    n_observations : K.
    n_particles : P.
    level : credibility level of the intervals.
    levels : the levels whose marginal and joint intervals are recorded for the calibration
        (``benchmarks.coverage``); the marginal intervals' edges are searched at each.
    """

    seed: int
    rule: str
    n_observations: int
    n_particles: int
    level: float = 0.95
    levels: tuple[float, ...] = LEVELS


def run_job(job: Job) -> dict[str, Any]:
    """Run one filter on one seed's data; never raises (errors are recorded).

    Returns
    -------
    dict with ``seed``, ``rule``, ``truth``, ``intervals`` (final, per parameter),
    ``inside`` (truth in the final interval), ``width_ratio`` (final), ``curve`` (per
    observation count: the width ratio of every parameter, list of K dicts), ``seconds``,
    ``error`` (None or the message) and ``diagnostics`` (final filter diagnostics).
    """
    data_rng = np.random.default_rng([20261213, job.seed])
    obj, observations, truth = synthetic.generate(data_rng, job.n_observations)
    prior = synthetic.make_prior(obj)
    out: dict[str, Any] = {"seed": job.seed, "rule": job.rule, "truth": truth, "error": None}
    start = time.perf_counter()
    curve: list[dict[str, float]] = []
    try:
        filt = BoundedParticleFilter(prior, job.n_particles, rule=job.rule,
                                     rng=np.random.default_rng([7, job.seed]),
                                     profile_levels=tuple({job.level, *job.levels}))
        for obs in observations:
            filt.update(obs)
            curve.append({k: float(v) for k, v in filt.width_ratios(job.level).items()})
        intervals = filt.intervals(job.level)
        out["intervals"] = {k: [float(a), float(b)] for k, (a, b) in intervals.items()}
        out["inside"] = {k: bool(intervals[k][0] <= truth[k] <= intervals[k][1])
                         for k in PARAMETER_NAMES}
        out["width_ratio"] = curve[-1]
        out["intervals_by_level"] = interval_record(filt, job.levels)
        sup = prior.support()
        out["support"] = {k: [float(sup[i, 0]), float(sup[i, 1])]
                          for i, k in enumerate(PARAMETER_NAMES)}
        out["diagnostics"] = {k: float(v) for k, v in filt.diagnostics().items()
                              if np.isscalar(v)}
    except Exception as exc:  # a failed run is a result of the study, not a crash of it
        out["error"] = f"{type(exc).__name__}: {exc}"
    out["curve"] = curve
    out["seconds"] = time.perf_counter() - start
    return out


def _normalised(widths: dict[str, float]) -> float:
    return float(np.mean([widths[k] for k in HEADLINE]))


def summarise(results: list[dict[str, Any]], n_observations: int) -> dict[str, Any]:
    """Coverage, median width ratio and width curve of one rule's runs.

    Failed runs count as not covering (their truth is not in any interval) and have width 1.
    """
    ok = [r for r in results if r["error"] is None]
    n = len(results)
    coverage = {k: sum(r["inside"][k] for r in ok) / n if n else float("nan")
                for k in PARAMETER_NAMES}
    width = {k: float(np.median([r["width_ratio"][k] for r in ok] + [1.0] * (n - len(ok))))
             for k in PARAMETER_NAMES}
    med_curve, per_param = [], {k: [] for k in PARAMETER_NAMES}
    for t in range(n_observations):
        rows = [r["curve"][t] for r in results if len(r["curve"]) > t]
        pad = [1.0] * (n - len(rows))
        med_curve.append(float(np.median([_normalised(w) for w in rows] + pad)))
        for k in PARAMETER_NAMES:
            per_param[k].append(float(np.median([w[k] for w in rows] + pad)))
    records = [{"truth": r["truth"], "intervals": r["intervals_by_level"],
                "support": r["support"]} for r in ok]
    by_level = {kind: coverage_table(records, kind) if records else {} for kind in KINDS}
    return {
        "coverage": coverage, "width_ratio": width, "seeds": n, "failures": n - len(ok),
        "coverage_by_level": by_level["marginal"],
        "joint_coverage_by_level": by_level["joint"],
        "errors": sorted({r["error"] for r in results if r["error"]}),
        "seconds_per_seed": float(np.mean([r["seconds"] for r in results])) if n else 0.0,
        "width_vs_observations": {"observations": list(range(1, n_observations + 1)),
                                  "median_normalised_width": med_curve,
                                  "per_parameter": per_param},
    }


def check_targets(summary: dict[str, Any]) -> dict[str, Any]:
    """Whether a rule's summary meets the :data:`TARGETS` (per parameter and overall)."""
    cov = {k: summary["coverage"][k] >= TARGETS["coverage_min"]
           for k in TARGETS["coverage_params"]}
    wid = {k: summary["width_ratio"][k] <= TARGETS["width_max"]
           for k in TARGETS["width_params"]}
    return {"coverage": cov, "width": wid, "all": all(cov.values()) and all(wid.values()),
            "thresholds": {"coverage_min": TARGETS["coverage_min"],
                           "width_max": TARGETS["width_max"]}}


def write_json_atomic(path: Path, payload: dict[str, Any]) -> None:
    """Write JSON to ``path`` through a temporary file in the same directory and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(payload, fh, indent=1, sort_keys=False)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def plot_widths(rules: dict[str, dict[str, Any]], path: Path, title: str) -> None:
    """Median normalised width against observation count, one line per rule (PNG, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    styles = ("-", "--", ":", "-.")
    for i, (name, summ) in enumerate(sorted(rules.items())):
        curve = summ["width_vs_observations"]
        ax.plot(curve["observations"], curve["median_normalised_width"], marker=".",
                linestyle=styles[i % len(styles)], linewidth=2.5 - 0.4 * (i % 4), label=name)
    ax.set_xlabel("observations")
    ax.set_ylabel("median normalised 95% width\n(mean of " + ", ".join(HEADLINE) + ")")
    ax.set_yscale("log")
    ax.set_ylim(top=1.5)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)


def markdown_table(payload: dict[str, Any], checkpoints: tuple[int, ...] = (1, 5, 10, 20, 50)
                   ) -> str:
    """The comparison as markdown: coverage and median width ratio per rule and parameter."""
    rules = payload.get("rules") or {payload["rule"]: {
        "coverage": payload["coverage"], "width_ratio": payload["width_ratio"],
        "width_vs_observations": payload["width_vs_observations"],
        "failures": payload["failures"]}}
    names = ("mass", "mu", "com_x", "com_y", "com_z", "izz")
    head = "| rule | " + " | ".join(f"cov {k}" for k in names) + " | " + " | ".join(
        f"width {k}" for k in names) + " | failed runs |"
    lines = [head, "|" + "---|" * (2 * len(names) + 2)]
    for rule, summ in sorted(rules.items()):
        cov = " | ".join(f"{summ['coverage'][k]:.2f}" for k in names)
        wid = " | ".join(f"{summ['width_ratio'][k]:.3f}" for k in names)
        lines.append(f"| {rule} | {cov} | {wid} | {summ['failures']} |")
    curve_rows = []
    for rule, summ in sorted(rules.items()):
        curve = summ["width_vs_observations"]["median_normalised_width"]
        cells = [f"{curve[t - 1]:.3f}" if t <= len(curve) else "" for t in checkpoints]
        curve_rows.append(f"| {rule} | " + " | ".join(cells) + " |")
    lines += ["", "| rule | " + " | ".join(f"K={t}" for t in checkpoints) + " |",
              "|" + "---|" * (len(checkpoints) + 1), *curve_rows]
    return "\n".join(lines)


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.filter_study",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, required=True, help="number of true objects")
    p.add_argument("--observations", type=int, required=True, help="observations per object")
    p.add_argument("--particles", type=int, required=True, help="particles per filter")
    p.add_argument("--rule", default=None,
                   help=f"run only this rule (default: {DEFAULT_RULE!r} and compare all)")
    p.add_argument("--json", required=True, type=Path, help="output JSON file")
    p.add_argument("--workers", type=int, default=1, help="worker processes over seeds")
    p.add_argument("--plot", type=Path, default=None, help="width-vs-observations PNG")
    p.add_argument("--first-seed", type=int, default=0, help="seed of the first object")
    p.add_argument("--rules", default=None,
                   help="comma-separated rules to compare beside the default (default: all)")
    args = p.parse_args(argv)
    for name in ("seeds", "observations", "workers"):
        if getattr(args, name) < 1:
            p.error(f"--{name} must be >= 1")
    if args.particles < 16:
        p.error("--particles must be >= 16")
    rules = available_rules()
    if args.rule is not None and args.rule not in rules:
        p.error(f"--rule {args.rule!r} is not registered; choose from {list(rules)}")
    for name in (args.rules or "").split(","):
        if name and name not in rules:
            p.error(f"--rules: {name!r} is not registered; choose from {list(rules)}")
    return args


def build_payload(args: argparse.Namespace, command: str, rules: list[str], rule: str,
                  results: list[dict[str, Any]], seconds: float) -> dict[str, Any]:
    """The JSON payload from the runs so far (``complete`` tells whether all are in)."""
    by_rule = {r: summarise([x for x in results if x["rule"] == r], args.observations)
               for r in rules}
    payload: dict[str, Any] = {
        "command": command,
        "config": {"seeds": args.seeds, "first_seed": args.first_seed,
                   "observations": args.observations, "particles": args.particles,
                   "level": 0.95, "noise": synthetic.SensorNoise().__dict__,
                   "ranges": {k: list(v) for k, v in synthetic.ObjectRanges().__dict__.items()}},
        "complete": len(results) == args.seeds * len(rules),
        "runs_done": len(results),
        "rule": rule,
        "coverage": by_rule[rule]["coverage"],
        "coverage_by_level": by_rule[rule]["coverage_by_level"],
        "joint_coverage_by_level": by_rule[rule]["joint_coverage_by_level"],
        "width_ratio": by_rule[rule]["width_ratio"],
        "targets": check_targets(by_rule[rule]),
        "seconds": seconds,
    }
    if len(rules) > 1:
        payload["rules"] = by_rule
    else:
        payload["width_vs_observations"] = by_rule[rule]["width_vs_observations"]
        payload["failures"] = by_rule[rule]["failures"]
    payload["runs"] = [{k: v for k, v in r.items() if k != "curve"} for r in results]
    return payload


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the study; returns (and writes) the JSON payload.

    The JSON file is rewritten (atomically) after every completed seed, with
    ``"complete": false`` until the last run is in, so an interrupted study keeps its results.
    """
    args = _parse(argv)
    command = "python -m benchmarks.filter_study " + " ".join(
        sys.argv[1:] if argv is None else argv)
    rule = DEFAULT_RULE if args.rule is None else args.rule
    if args.rule is not None:
        rules = [rule]
    elif args.rules:
        rules = [rule, *[r for r in args.rules.split(",") if r and r != rule]]
    else:
        rules = list(available_rules())
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    jobs = [Job(s, r, args.observations, args.particles) for s in seeds for r in rules]
    results: list[dict[str, Any]] = []
    start = time.perf_counter()
    bar = tqdm(total=len(jobs), desc="filter study", unit="run", file=sys.stderr)

    def collect(res: dict[str, Any]) -> None:
        results.append(res)
        bar.update()
        if len(results) % len(rules) == 0 and len(results) < len(jobs):
            write_json_atomic(args.json, build_payload(args, command, rules, rule, results,
                                                       time.perf_counter() - start))

    if args.workers == 1:
        for job in jobs:
            collect(run_job(job))
    else:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            for res in pool.map(run_job, jobs):
                collect(res)
    bar.close()
    payload = build_payload(args, command, rules, rule, results, time.perf_counter() - start)
    write_json_atomic(args.json, payload)
    if args.plot is not None:
        plot_widths(payload.get("rules") or {rule: {"width_vs_observations":
                                                    payload["width_vs_observations"]}},
                    args.plot, f"{args.seeds} seeds, {args.particles} particles")
    print(markdown_table(payload))
    return payload


if __name__ == "__main__":
    main()
