"""Calibration of the credal intervals: coverage at several levels, env and synthetic.

Usage::

    python -m benchmarks.calibration --env-episodes 100 --env-seed 10000 --experiments 20 \\
        --particles 128 --synthetic-seeds 50 --observations 50 --synthetic-particles 1024 \\
        --json runs/calibration.json --plot runs/calibration.png \\
        [--out runs/calibration_runs] [--backend local|ray] [--workers 2] [--address ADDR]

For the env: ``UnknownObjectPoke-v0`` on random objects (``reset(seed=env_seed + i)``) with
``--experiments`` uniformly random behaviours (``benchmarks.env_coverage.run_episode``), the
marginal intervals' edges searched at every level. For the synthetic study: the filter on
``--observations`` pushes generated from the contact model (``benchmarks.filter_study``).
Per study and level, for the marginal and the joint intervals: the fraction of runs whose
truth lies inside (coverage), the median width over the prior's, and at the level of the
targets the bias of the interval's centre (the median of (centre - truth) / width). The plot
draws nominal against actual coverage with the band a calibrated interval falls in over that
many runs (binomial, 95%). The runs go through :mod:`training.runner` (local processes or one
Ray task per run, a progress bar); each finished run is stored in ``--out`` (default
``JSON`` with ``.runs`` for its suffix), and a rerun with the same arguments takes the stored
runs and does only the rest. ``--env-episodes 0`` or ``--synthetic-seeds 0`` leaves a study
out.

Tuning discipline: constants are chosen on env seeds 0-999 and synthetic seeds 0-999; the
reported figures come from seeds 10,000 and up (``--env-seed 10000 --synthetic-first-seed
10000``), a block no tuning used.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2

from benchmarks.coverage import (
    KINDS,
    LEVELS,
    bias_table,
    calibration_plot,
    coverage_table,
    key_values,
    parse_glue,
    width_table,
)
from benchmarks.filter_study import HEADLINE
from poke_gym import LEARNED_PARAMETERS
from poke_gym.atomic import atomic_write
from training.runner import Backend, add_backend_arguments, run_episodes

FLAT: float = 1e-3
"""``lr_truth`` at most this: the truth lies on the likelihood's flat top (the set of
parameters whose support wrench hulls hold every observation's wrench up to the noise)."""
ENV_PARAMS: tuple[str, ...] = LEARNED_PARAMETERS
TARGETS: dict[str, Any] = {
    "env": {"coverage_95_min": 0.93, "coverage_80_mean": (0.72, 0.88),
            "width_95_max": {"mass": 0.07, "mu": 0.15, "com_x": 0.09, "com_y": 0.09}},
    "synthetic": {"coverage_95_mean": (0.92, 0.98), "coverage_80_mean": (0.72, 0.88)},
}
"""The calibration issue's targets (env: mass, mu, com_x, com_y; synthetic: the mean over
mass, mu, com_x, com_y and com_z)."""


@dataclass(frozen=True)
class CalibrationRun:
    """One run of a study (a :mod:`training.runner` spec): ``study`` "env" (an env episode of
    ``size`` experiments with ``particles`` particles) or "synthetic" (``size`` synthetic
    observations); ``glue`` and ``options`` (env only) as sorted (key, value) pairs."""

    study: str
    seed: int
    size: int
    particles: int
    levels: tuple[float, ...]
    glue: tuple[tuple[str, float], ...] = ()
    options: tuple[tuple[str, float], ...] = ()

    @property
    def name(self) -> str:
        return f"{self.study}-s{self.seed}"

    def key(self) -> dict[str, Any]:
        return {**asdict(self), "levels": list(self.levels), "glue": key_values(self.glue),
                "options": key_values(self.options)}


def calibration_run(spec: CalibrationRun) -> list[dict[str, Any]]:
    """The runner's episode function: one run's record as a one-row list."""
    if spec.study == "env":
        return [_env_run(spec)]
    return [_synthetic_run(spec)]


def _env_run(spec: CalibrationRun) -> dict[str, Any]:
    from benchmarks.env_coverage import run_episode

    rec = run_episode(spec.seed, spec.size, spec.particles, glue=dict(spec.glue),
                      levels=spec.levels, filter_options=dict(spec.options))
    return {"study": "env", "seed": spec.seed, **{k: rec[k] for k in (
        "truth", "support", "intervals", "health", "steps", "n_observations", "degenerate",
        "unstable", "seconds", "lr_truth")}}


def _synthetic_run(spec: CalibrationRun) -> dict[str, Any]:
    from benchmarks.filter_study import Job, run_job

    rec = run_job(Job(spec.seed, "likelihood", spec.size, spec.particles, levels=spec.levels))
    if rec["error"] is not None:
        return {"study": "synthetic", "seed": spec.seed, "error": rec["error"]}
    d = rec["diagnostics"]
    return {"study": "synthetic", "seed": spec.seed, "truth": rec["truth"],
            "support": rec["support"], "intervals": rec["intervals_by_level"], "error": None,
            "health": {"ess": d["ess"] / spec.particles, "unique": d["unique"]},
            "degenerate": bool(d["degenerate"]), "seconds": rec["seconds"]}


def summarise(runs: list[dict[str, Any]], names: tuple[str, ...], level: str = "0.95"
              ) -> dict[str, Any]:
    """Coverage and width tables per kind, the bias at ``level``, and the filter's health."""
    ok = [r for r in runs if r.get("error") is None]
    if not ok:
        return {"runs": len(runs), "failures": len(runs)}
    out: dict[str, Any] = {"runs": len(runs), "failures": len(runs) - len(ok)}
    for kind in KINDS:
        out[kind] = {"coverage": coverage_table(ok, kind), "width": width_table(ok, kind),
                     "bias": bias_table(ok, kind, level)}
        cov = out[kind]["coverage"]
        out[kind]["mean_coverage"] = {lv: float(np.mean([cov[lv][n] for n in names]))
                                      for lv in cov}
    lr = np.array([r["lr_truth"] for r in ok if "lr_truth" in r])
    if lr.size:  # a marginal interval holds the truth whenever 2 (l* - l(truth)) <= chi2_1
        out["lr_truth"] = {"median": float(np.median(lr)), "p90": float(np.percentile(lr, 90)),
                           "flat": float(np.mean(lr <= FLAT)),
                           "below_chi2_1": {lv: float(np.mean(lr <= chi2.ppf(float(lv), 1)))
                                            for lv in out[KINDS[0]]["coverage"]}}
    health = [r["health"] for r in ok]
    out["health"] = {"ess_median": float(np.median([h["ess"] for h in health])),
                     "unique_median": float(np.median([h["unique"] for h in health])),
                     "degenerate_runs": int(sum(bool(r["degenerate"]) for r in ok))}
    return out


def check_targets(summary: dict[str, Any]) -> dict[str, Any]:
    """The targets of :data:`TARGETS` met or not, with the figures."""
    out: dict[str, Any] = {}
    env = summary.get("env", {}).get("marginal")
    if env is not None:
        t = TARGETS["env"]
        c95 = {n: env["coverage"]["0.95"][n] for n in ENV_PARAMS}
        m80 = float(np.mean([env["coverage"]["0.8"][n] for n in ENV_PARAMS]))
        w95 = {n: env["width"]["0.95"][n] for n in ENV_PARAMS}
        out["env"] = {
            "coverage_95": {"figures": c95, "met": all(v >= t["coverage_95_min"]
                                                       for v in c95.values())},
            "coverage_80_mean": {"figure": m80, "met": t["coverage_80_mean"][0] <= m80
                                 <= t["coverage_80_mean"][1]},
            "width_95": {"figures": w95, "met": all(w95[n] <= t["width_95_max"][n]
                                                    for n in ENV_PARAMS)}}
    syn = summary.get("synthetic", {}).get("marginal")
    if syn is not None:
        t = TARGETS["synthetic"]
        m95, m80 = syn["mean_coverage"]["0.95"], syn["mean_coverage"]["0.8"]
        out["synthetic"] = {
            "coverage_95_mean": {"figure": m95, "met": t["coverage_95_mean"][0] <= m95
                                 <= t["coverage_95_mean"][1]},
            "coverage_80_mean": {"figure": m80, "met": t["coverage_80_mean"][0] <= m80
                                 <= t["coverage_80_mean"][1]}}
    return out


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m benchmarks.calibration",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--env-episodes", type=int, default=100)
    p.add_argument("--env-seed", type=int, default=10_000)
    p.add_argument("--experiments", type=int, default=20)
    p.add_argument("--particles", type=int, default=128)
    p.add_argument("--synthetic-seeds", type=int, default=50)
    p.add_argument("--synthetic-first-seed", type=int, default=10_000)
    p.add_argument("--observations", type=int, default=50)
    p.add_argument("--synthetic-particles", type=int, default=1024)
    p.add_argument("--levels", type=float, nargs="+", default=list(LEVELS))
    p.add_argument("--glue", nargs="*", default=[], metavar="KEY=VALUE",
                   help="ExperimentConfig fields for the env (floats), e.g. accel_floor=0.03")
    p.add_argument("--filter", nargs="*", default=[], metavar="KEY=VALUE",
                   help="filter options for the env (numbers), e.g. hull_resolution=32")
    add_backend_arguments(p)
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--out", type=Path, default=None,
                   help="run store (default: JSON with the suffix .runs); a rerun resumes")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--plot", type=Path, default=None)
    a = p.parse_args(argv)
    if any(not 0.0 < x < 1.0 for x in a.levels) or not {0.8, 0.95} <= set(a.levels):
        p.error("--levels must lie in (0, 1) and include 0.8 and 0.95 (the targets')")
    for name in ("env_episodes", "synthetic_seeds"):
        if getattr(a, name) < 0:
            p.error(f"--{name.replace('_', '-')} must be >= 0")
    try:
        a.glue = parse_glue(a.glue)
        a.filter = {k: int(v) if v.isdigit() else float(v)
                    for k, v in (x.split("=", 1) for x in a.filter)}
    except ValueError:
        p.error("--glue and --filter take KEY=NUMBER pairs")
    if not a.json.parent.is_dir():
        p.error(f"--json: the folder {a.json.parent} does not exist")
    return a


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the studies; prints the tables and writes the JSON (and the plot)."""
    a = _parse(argv)
    levels = tuple(sorted(a.levels))
    glue, options = tuple(sorted(a.glue.items())), tuple(sorted(a.filter.items()))
    specs = [CalibrationRun("env", a.env_seed + i, a.experiments, a.particles, levels, glue,
                            options) for i in range(a.env_episodes)]
    specs += [CalibrationRun("synthetic", a.synthetic_first_seed + i, a.observations,
                             a.synthetic_particles, levels) for i in range(a.synthetic_seeds)]
    store = a.out if a.out is not None else a.json.with_suffix(".runs")
    runs = [rows[0] for rows in run_episodes(calibration_run, specs, store,
                                             Backend.from_args(a), progress=not a.no_progress,
                                             desc="calibration")]
    env_seeds = set(range(a.env_seed, a.env_seed + a.env_episodes))
    syn_seeds = set(range(a.synthetic_first_seed, a.synthetic_first_seed + a.synthetic_seeds))
    studies = {"env": ([r for r in runs if r["study"] == "env" and r["seed"] in env_seeds],
                       ENV_PARAMS),
               "synthetic": ([r for r in runs if r["study"] == "synthetic"
                              and r["seed"] in syn_seeds], HEADLINE)}
    summary = {name: summarise(rs, names) for name, (rs, names) in studies.items() if rs}
    payload = {"command": "python -m benchmarks.calibration " + " ".join(
        sys.argv[1:] if argv is None else argv), "levels": list(levels), **summary,
        "targets": check_targets(summary)}
    atomic_write(a.json, json.dumps(payload, indent=1).encode())
    if a.plot is not None and summary:
        panels = {n: {k: summary[n][k]["coverage"] for k in KINDS} for n in summary
                  if "marginal" in summary[n]}
        calibration_plot(panels, {n: summary[n]["runs"] - summary[n]["failures"]
                                  for n in panels},
                         {n: studies[n][1] for n in panels}, str(a.plot))
    print(report(payload))
    return payload


def report(payload: dict[str, Any]) -> str:
    """Markdown tables of the coverage and widths per study and kind."""
    lines = []
    for study in ("env", "synthetic"):
        s = payload.get(study)
        if not s or "marginal" not in s:
            continue
        names = ENV_PARAMS if study == "env" else HEADLINE
        lines.append(f"\n### {study}: {s['runs'] - s['failures']} runs "
                     f"({s['failures']} failed), health {s['health']}\n")
        for kind in KINDS:
            t = s[kind]
            lines.append(f"{kind}: coverage (median width ratio)\n")
            lines.append("| level | " + " | ".join(names) + " | mean |")
            lines.append("|---" * (len(names) + 2) + "|")
            for lv in t["coverage"]:
                cells = [f"{t['coverage'][lv][n]:.2f} ({t['width'][lv][n]:.3f})" for n in names]
                lines.append(f"| {lv} | " + " | ".join(cells)
                             + f" | {t['mean_coverage'][lv]:.3f} |")
            lines.append("\nbias at 0.95 (median (centre - truth) / width): " + ", ".join(
                f"{n} {t['bias'][n]:+.2f}" for n in HEADLINE) + "\n")
        if "lr_truth" in s:
            lr = s["lr_truth"]
            lines.append(f"truth's 2 (l* - l): median {lr['median']:.3f}, p90 {lr['p90']:.2f}, "
                         f"on the flat top (<= {FLAT:g}) in {lr['flat']:.2f} of runs; "
                         "at most chi2_1(level) in " + ", ".join(
                             f"{v:.2f} ({lv})" for lv, v in lr["below_chi2_1"].items()) + "\n")
    lines.append(f"targets: {json.dumps(payload['targets'])}")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
