"""Coverage and width of the env's final credal intervals on random objects.

Usage::

    python -m benchmarks.env_coverage --episodes 30 --experiments 20 --particles 256 \\
        [--seed 0] [--json OUT] [--workers 1] [--backend local|ray [--address ADDR]] \\
        [--out DIR] [--filter-options JSON] [--glue KEY=NUMBER ...]

Per episode: ``UnknownObjectPoke-v0`` on a random object (``reset(seed=seed + episode)``),
``--experiments`` uniformly random behaviours (drawn from a generator seeded the same way),
then the final intervals against the truth. Prints, per parameter, the fraction of episodes
whose truth lies inside the final 95% interval and the median final width ratio (interval
width over the prior's), and checks the targets: coverage >= 95% for mass, mu, com_x, com_y,
com_z; median width ratio <= 0.40 for mass, mu, com_x, com_y.

Episodes run through :mod:`training.runner` (local processes or Ray tasks, a progress bar);
with ``--out DIR`` each finished episode is stored under ``DIR`` and a rerun resumes.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from benchmarks.coverage import key_values, parse_glue
from benchmarks.filter_study import HEADLINE
from poke_gym import LEARNED_PARAMETERS
from training import results_io
from training.runner import Backend, add_backend_arguments, run_episodes

COVERAGE_PARAMS = HEADLINE
WIDTH_PARAMS = LEARNED_PARAMETERS
COVERAGE_MIN = 0.95
WIDTH_MAX = 0.40


def run_episode(seed: int, experiments: int, particles: int,
                glue: dict[str, Any] | None = None,
                levels: tuple[float, ...] | None = None,
                filter_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """One episode of random experiments; returns truth, final intervals, widths, flags.

    ``glue`` overrides fields of :class:`poke_gym.envs.experiment.ExperimentConfig`,
    ``filter_options`` the env's ``filter_options`` (over its defaults). With
    ``levels`` the env searches its marginal intervals' edges at each of them too, and the
    record holds the final marginal and joint intervals at every level
    (:func:`benchmarks.coverage.interval_record`), the prior's support, the filter's
    health (ESS and distinct particles over the particle count) and ``lr_truth``, the
    likelihood-ratio statistic of the truth ``2 (l* - l(truth))`` (``l*`` the largest
    log-likelihood found).
    """
    import gymnasium

    import poke_gym  # noqa: F401  (registers the env)
    from benchmarks.coverage import interval_record
    from poke_gym import PARAMETER_NAMES
    from poke_gym.envs.experiment import ExperimentConfig

    options = dict(filter_options or {})
    if levels is not None:
        options["profile_levels"] = tuple(levels)
    env = gymnasium.make("UnknownObjectPoke-v0", n_particles=particles, budget=experiments,
                         experiment=ExperimentConfig(**(glue or {})), filter_options=options)
    _, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    steps, unstable = 0, False
    for _ in range(experiments):
        _, _, terminated, truncated, info = env.step(int(rng.integers(env.action_space.n)))
        steps += 1
        unstable |= bool(info["simulation_unstable"])
        if terminated or truncated:
            break
    truth, iv = info["truth"], info["intervals"]
    out = {
        "seed": seed, "steps": steps, "unstable": unstable, "seconds": time.perf_counter() - t0,
        "inside": {k: bool(iv[k][0] <= truth[k] <= iv[k][1]) for k in iv},
        "width_ratio": dict(info["width_ratios"]), "degenerate": bool(info["degenerate"]),
        "n_observations": int(info["n_observations"]),
    }
    if levels is not None:
        filt = env.unwrapped.filter
        sup = env.unwrapped.prior.support()
        out.update(truth={k: float(truth[k]) for k in PARAMETER_NAMES},
                   support={k: [float(sup[i, 0]), float(sup[i, 1])]
                            for i, k in enumerate(PARAMETER_NAMES)},
                   intervals=interval_record(filt, levels),
                   health={"ess": float(filt.ess) / particles,
                           "unique": float(filt.diagnostics().get("unique", np.nan))},
                   lr_truth=float(2.0 * (filt.max_log_lik - filt.log_lik_at(
                       np.array([truth[k] for k in PARAMETER_NAMES]))[0])))
    env.close()
    return out


@dataclass(frozen=True)
class CoverageEpisode:
    """One episode of the study (a :mod:`training.runner` spec)."""

    seed: int
    experiments: int
    particles: int
    glue: tuple[tuple[str, Any], ...] = ()
    filter_options: tuple[tuple[str, Any], ...] = ()

    @property
    def name(self) -> str:
        return f"s{self.seed}"

    def key(self) -> dict[str, Any]:
        """The stored episode's key (``filter_options`` only when set, so stores written
        without them still resume)."""
        key = {**asdict(self), "glue": key_values(self.glue)}
        options = key.pop("filter_options")
        return {**key, "filter_options": dict(options)} if options else key


def coverage_episode(spec: CoverageEpisode) -> list[dict[str, Any]]:
    """The runner's episode function: :func:`run_episode` as a one-row list."""
    return [run_episode(spec.seed, spec.experiments, spec.particles, dict(spec.glue),
                        filter_options=dict(spec.filter_options))]


def _report(spec: CoverageEpisode, rows: list[dict[str, Any]]) -> None:
    r = rows[0]
    tqdm.write(f"seed {r['seed']}: steps {r['steps']} obs {r['n_observations']} "
               f"{r['seconds']:.0f}s out={[k for k in COVERAGE_PARAMS if not r['inside'][k]]}"
               f" w={ {k: round(r['width_ratio'][k], 2) for k in WIDTH_PARAMS} }")


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Coverage and median width ratio per parameter, and the target checks."""
    names = list(runs[0]["inside"])
    coverage = {k: float(np.mean([r["inside"][k] for r in runs])) for k in names}
    width = {k: float(np.median([r["width_ratio"][k] for r in runs])) for k in names}
    return {
        "episodes": len(runs), "coverage": coverage, "width_ratio": width,
        "coverage_ok": all(coverage[k] >= COVERAGE_MIN for k in COVERAGE_PARAMS),
        "width_ok": all(width[k] <= WIDTH_MAX for k in WIDTH_PARAMS),
        "unstable_episodes": int(sum(r["unstable"] for r in runs)),
        "seconds_per_step": float(np.sum([r["seconds"] for r in runs])
                                  / max(np.sum([r["steps"] for r in runs]), 1)),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command-line entry point; prints the table and returns the summary."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--experiments", type=int, default=20)
    p.add_argument("--particles", type=int, default=256)
    p.add_argument("--seed", type=int, default=0)
    add_backend_arguments(p)
    p.add_argument("--out", default=None, help="episode store: a rerun resumes from it")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", type=str, default=None)
    p.add_argument("--tilt-max", type=float, default=None,
                   help="ExperimentConfig.tilt_max, rad (a large value disables the tilt drop)")
    p.add_argument("--guard", type=int, default=None, help="ExperimentConfig.guard, samples")
    p.add_argument("--glue", nargs="*", default=[], metavar="KEY=VALUE",
                   help="other ExperimentConfig fields (numbers), e.g. d2_cap=9 force_floor=0.05")
    p.add_argument("--filter-options", type=json.loads, default={},
                   help='the env\'s filter_options as JSON, e.g. \'{"diffusion_horizon": 24}\'')
    a = p.parse_args(argv)
    try:
        glue = parse_glue(a.glue)
    except ValueError as exc:
        p.error(f"--glue: {exc}")
    glue.update({k: v for k, v in (("tilt_max", a.tilt_max), ("guard", a.guard))
                 if v is not None})
    options = tuple(sorted(a.filter_options.items()))
    specs = [CoverageEpisode(a.seed + i, a.experiments, a.particles, tuple(sorted(glue.items())),
                             options) for i in range(a.episodes)]
    runs = [rows[0] for rows in run_episodes(
        coverage_episode, specs, a.out, Backend.from_args(a),
        progress=not a.no_progress, desc="env_coverage", on_result=_report)]
    out = summarise(runs)
    print(f"{'parameter':>10} {'coverage':>9} {'median width':>13}")
    for k in out["coverage"]:
        print(f"{k:>10} {out['coverage'][k]:9.3f} {out['width_ratio'][k]:13.3f}")
    print(f"coverage target met: {out['coverage_ok']}, width target met: {out['width_ok']}, "
          f"unstable episodes: {out['unstable_episodes']}, "
          f"{out['seconds_per_step']:.2f} s per step")
    if a.json:
        results_io.write_json(a.json, {"summary": out, "runs": runs})
    return out


if __name__ == "__main__":
    main()
