"""Compare planners on the same objects and seeds: ``python -m training.evaluate``.

Every agent runs ``--episodes`` episodes on every object of a named, fixed object set; the
episode of object ``o`` and seed index ``i`` resets the env with the same seed for every agent
(derived from ``--seed``, the object's name and ``i``), so agents face identical objects,
initial poses and prior beliefs. Episodes run through :mod:`training.runner`: in local
processes (``--backend local``, the default: ``--workers`` spawned processes, 1 = inline) or
as Ray tasks (``--backend ray [--address ADDR]``, ``docs/cluster.md``), each stored as its
own small file under ``DIR/episodes/`` as soon as it finishes, so an interrupted run resumes
where it stopped. Then ``DIR/results.csv``, ``DIR/summary.md`` and the plots are rebuilt
from the stored episodes; ``results.csv`` is the same, byte for byte, on either backend.
See ``docs/evaluate.md``.

Example::

    python -m training.evaluate --agents random,dominance --episodes 5 --experiments 20 \
        --objects 8 --seed 0 --out runs/compare --workers 2
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import re
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from agents.registry import AgentNotAvailable, available_agents, make_agent
from poke_gym import LEARNED_PARAMETERS, PARAMETER_NAMES, parameter_set
from training import results_io
from training.runner import Backend, add_backend_arguments, run_episodes
from training.runner import EpisodeFailed as EpisodeFailed  # raised by evaluate()

FAMILIES: tuple[str, ...] = ("box", "cylinder", "prism", "composite")
"""Families of the built-in object set (``poke_gym.sim.FAMILIES``)."""
OBJECT_SET_SEED = 20241213
"""Root seed of the built-in object set: ``box-3`` is the same object in every run."""
DEFAULT_ENV_FACTORY = "training.evaluate:make_poke_env"
_OBJECT_NAME = re.compile(r"^([a-z]+)-(\d+)$")


# --- the object set ---------------------------------------------------------------------------
def builtin_objects(count: int) -> list[str]:
    """The first ``count`` names of the built-in set, round-robin over the families
    (``box-0, cylinder-0, prism-0, composite-0, box-1, ...``)."""
    if int(count) < 1:
        raise ValueError(f"--objects must be at least 1, got {count}")
    return [f"{FAMILIES[k % len(FAMILIES)]}-{k // len(FAMILIES)}" for k in range(int(count))]


def parse_object_name(name: str) -> tuple[str, int]:
    """``"prism-2"`` -> ``("prism", 2)``; ValueError for a name outside the built-in set."""
    m = _OBJECT_NAME.match(name)
    if m is None or m.group(1) not in FAMILIES:
        raise ValueError(f"unknown object {name!r}: objects are named <family>-<index> with "
                         f"family in {FAMILIES}, e.g. box-0, or are one of the example user "
                         f"objects {sorted(_examples())}")
    return m.group(1), int(m.group(2))


def _examples() -> Mapping[str, Any]:
    from poke_gym.sim.mjcf import EXAMPLE_OBJECTS  # imports mujoco: not at module import

    return EXAMPLE_OBJECTS


def check_object_name(name: str) -> str:
    """``name`` if it names a built-in or an example object; else ValueError."""
    if name not in _examples():
        parse_object_name(name)
    return name


def object_spec(name: str) -> Any:
    """The ``poke_gym.sim.ObjectSpec`` of an object name: a built-in ``<family>-<index>``
    (seeded; the same every run) or an example user object of
    :data:`poke_gym.sim.EXAMPLE_OBJECTS` (its MJCF)."""
    examples = _examples()
    if name in examples:
        from poke_gym.sim import object_from_mjcf

        return object_from_mjcf(examples[name])
    family, index = parse_object_name(name)
    from poke_gym.sim import random_object

    rng = np.random.default_rng([OBJECT_SET_SEED, FAMILIES.index(family), index])
    return random_object(rng, family)


def make_poke_env(object_name: str, *, n_particles: int, experiments: int) -> gym.Env:
    """``UnknownObjectPoke-v0`` on a named object (:func:`object_spec`), with the belief size
    and budget.

    The env is made with ``gymnasium.make`` (``budget`` = experiments: the episode length).
    If the env takes no object-spec keyword (``obj``/``object_spec``), the spec is set on the
    unwrapped env's ``object_spec`` attribute, which v0 uses at every reset in place of a
    random draw.
    """
    import inspect

    import poke_gym.envs.poke_v0 as poke_v0  # noqa: F401  (registers the id)

    spec = object_spec(object_name)
    params = inspect.signature(poke_v0.UnknownObjectPokeEnv.__init__).parameters
    key = next((k for k in ("obj", "object_spec") if k in params), None)
    kwargs: dict[str, Any] = {key: spec} if key else {}
    env = gym.make("UnknownObjectPoke-v0", n_particles=int(n_particles),
                   budget=int(experiments), **kwargs)
    if key is None:
        if not hasattr(env.unwrapped, "object_spec"):
            raise ValueError("UnknownObjectPoke-v0 accepts no named object (no obj= keyword "
                             "and no object_spec attribute)")
        env.unwrapped.object_spec = spec
    return env


def resolve(path: str) -> Callable[..., Any]:
    """Import ``"package.module:function"``."""
    module, _, attr = path.partition(":")
    if not module or not attr:
        raise ValueError(f"expected 'module:function', got {path!r}")
    fn = getattr(importlib.import_module(module), attr, None)
    if not callable(fn):
        raise ValueError(f"{path!r} is not a callable")
    return fn


# --- one episode ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class EpisodeTask:
    """Everything a worker needs to run one episode (picklable; a runner spec)."""

    agent: str
    obj: str
    seed_index: int
    base_seed: int
    experiments: int
    n_particles: int
    env_factory: str

    def seeds(self) -> tuple[int, int]:
        """(env reset seed, agent seed): the same for every agent on this object and index."""
        crc = zlib.crc32(self.obj.encode("utf-8"))
        s = np.random.SeedSequence([self.base_seed, crc, self.seed_index])
        env_seed, agent_seed = (int(v) for v in s.generate_state(2, dtype=np.uint32))
        return env_seed, agent_seed

    def key(self) -> dict[str, Any]:
        """What the stored result depends on (compared on resume)."""
        env_seed, agent_seed = self.seeds()
        return {**asdict(self), "env_seed": env_seed, "agent_seed": agent_seed}

    @property
    def name(self) -> str:
        """``<agent>__<object>__s<seed index>``: the episode file's stem."""
        return results_io.episode_name(self.agent, self.obj, self.seed_index)


def _interval(info: Mapping[str, Any], name: str, where: str, key: str = "intervals"
              ) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in info[key][name])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}: info[{key!r}][{name!r}] missing or not (lo, hi)") from exc
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi < lo:
        raise ValueError(f"{where}: interval of {name} is not finite with lo <= hi: {(lo, hi)}")
    return lo, hi


def episode_row(info: Mapping[str, Any], prior: Mapping[str, tuple[float, float]],
                truth: Mapping[str, float], where: str, env_ratios: bool = False
                ) -> dict[str, Any]:
    """Normalised widths, errors and coverage of one ``info``.

    ``prior`` is the normaliser of each parameter (:func:`_prior`: the env's support). With
    ``env_ratios`` a parameter's width is the env's own ``info["width_ratios"]`` (the one
    definition of a width ratio), else the interval's width over the normaliser's.

    Returns
    -------
    dict with ``width`` (sum over the 11 parameters of the normalised widths), ``width_<p>``,
    ``err_<p>`` (\\|midpoint - truth\\| / normaliser width), ``cov_<p>`` (1 if
    lo <= truth <= hi, else 0), ``truth_<p>``, and when the env reports them the geometry
    volumes, the effective particle count ``ess`` and the flags ``degenerate`` and
    ``unstable`` (0/1).
    """
    row: dict[str, Any] = {}
    total = 0.0
    for p in PARAMETER_NAMES:
        lo, hi = _interval(info, p, where)
        plo, phi = prior[p]
        t = float(truth[p])
        w = _env_ratio(info, p, where) if env_ratios else (hi - lo) / (phi - plo)
        total += w
        row[f"width_{p}"] = w
        row[f"err_{p}"] = abs(0.5 * (lo + hi) - t) / (phi - plo)
        row[f"cov_{p}"] = int(lo <= t <= hi)
    row["width"] = total
    for p in PARAMETER_NAMES:
        row[f"truth_{p}"] = float(truth[p])
    geo = info.get("geometry") or {}
    for k in ("inner_volume", "outer_volume"):
        if k in geo:
            row[k] = float(geo[k])
    if "ess" in info:
        row["ess"] = float(info["ess"])
    for k, col in (("degenerate", "degenerate"), ("simulation_unstable", "unstable")):
        if k in info:
            row[col] = int(bool(info[k]))
    return row


def _env_ratio(info: Mapping[str, Any], name: str, where: str) -> float:
    try:
        w = float(info["width_ratios"][name])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}: info['width_ratios'][{name!r}] missing or not a number"
                         ) from exc
    if not np.isfinite(w) or w < 0:
        raise ValueError(f"{where}: info['width_ratios'][{name!r}] is not finite and >= 0: {w}")
    return w


def _prior(info: Mapping[str, Any]
           ) -> tuple[dict[str, tuple[float, float]], dict[str, float], bool]:
    """From reset's ``info``: the normalisers, the truth and whether the env's own width
    ratios are used. An env that reports both ``support`` and ``width_ratios`` (v0) is
    normalised by its support and its ratios are taken; any other by its reset intervals,
    the widths computed here."""
    env_ratios = "support" in info and "width_ratios" in info
    key = "support" if env_ratios else "intervals"
    prior = {p: _interval(info, p, "reset", key) for p in PARAMETER_NAMES}
    for p, (lo, hi) in prior.items():
        if not hi > lo:
            raise ValueError(f"reset: the prior range of {p} has zero width {(lo, hi)}; "
                             "widths are normalised by it")
    try:
        truth = {p: float(info["truth"][p]) for p in PARAMETER_NAMES}
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError("reset: info['truth'] must hold the 11 parameters") from exc
    bad = [p for p, v in truth.items() if not np.isfinite(v)]
    if bad:
        raise ValueError(f"reset: info['truth'] is not finite for {bad}")
    return prior, truth, env_ratios


def run_episode(task: EpisodeTask) -> list[dict[str, Any]]:
    """Run one episode; rows for experiments 0 (the prior) to ``task.experiments``.

    An episode that terminates early (every width below the env's tolerance) is carried
    forward: the remaining rows repeat the last belief with ``action = -1`` and ``padded = 1``.
    """
    env_seed, agent_seed = task.seeds()
    env = resolve(task.env_factory)(task.obj, n_particles=task.n_particles,
                                    experiments=task.experiments)
    try:
        agent = make_agent(task.agent)
        obs, info = env.reset(seed=env_seed)
        agent.reset(env, seed=agent_seed)
        prior, truth, env_ratios = _prior(info)
        base = {"agent": task.agent, "object": task.obj, "seed": task.seed_index,
                "env_seed": env_seed}
        row = episode_row(info, prior, truth, "reset", env_ratios)
        rows = [{**base, "experiment": 0, "action": -1, "reward": 0.0, "padded": 0, **row}]
        done = False
        for k in range(1, task.experiments + 1):
            if not done:
                agent.observe(info)
                action = int(agent.act(obs, info))
                obs, reward, terminated, truncated, info = env.step(action)
                row = episode_row(info, prior, truth, f"experiment {k}", env_ratios)
                rows.append({**base, "experiment": k, "action": action,
                             "reward": float(reward), "padded": 0, **row})
                done = bool(terminated or truncated)
            else:
                rows.append({**rows[-1], "experiment": k, "action": -1, "reward": 0.0,
                             "padded": 1})
    finally:
        env.close()
    return rows


# --- the whole comparison -------------------------------------------------------------------------
@dataclass(frozen=True)
class EvalConfig:
    """Settings of a comparison (see the command-line help for each)."""

    agents: tuple[str, ...]
    objects: tuple[str, ...]
    episodes: int
    experiments: int
    seed: int
    out: pathlib.Path
    workers: int | None = None
    n_particles: int = 256
    env_factory: str = DEFAULT_ENV_FACTORY
    n_boot: int = 2000
    progress: bool = True
    plots: bool = True
    backend: str = "local"
    address: str | None = None
    score: tuple[str, ...] = LEARNED_PARAMETERS

    def validate(self) -> None:
        """ValueError naming the first bad setting."""
        for name in ("episodes", "experiments", "n_particles", "n_boot"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        self.runner_backend().validate()
        if self.seed < 0:
            raise ValueError(f"seed must be non-negative, got {self.seed}")
        if not self.agents or len(set(self.agents)) != len(self.agents):
            raise ValueError(f"agents must be a non-empty list without repeats: {self.agents}")
        if not self.objects or len(set(self.objects)) != len(self.objects):
            raise ValueError(f"objects must be a non-empty list without repeats: {self.objects}")
        for a in self.agents:
            results_io.check_name("agent", a)
        for o in self.objects:
            results_io.check_name("object", o)
            if self.env_factory == DEFAULT_ENV_FACTORY:
                check_object_name(o)
        unknown = sorted(set(self.score) - set(PARAMETER_NAMES))
        if not self.score or unknown or len(set(self.score)) != len(self.score):
            raise ValueError(f"score must be distinct parameters of {PARAMETER_NAMES}, got "
                             f"{self.score}")

    def tasks(self) -> list[EpisodeTask]:
        """Every episode, in the results' order: agent, object, seed index."""
        return [EpisodeTask(a, o, i, self.seed, self.experiments, self.n_particles,
                            self.env_factory)
                for a in self.agents for o in self.objects for i in range(self.episodes)]

    def runner_backend(self) -> Backend:
        """Where the episodes run (:class:`training.runner.Backend`)."""
        return Backend(self.backend, self.workers, self.address)


def evaluate(cfg: EvalConfig) -> pathlib.Path:
    """Run (or resume) a comparison and write its results; returns the output directory.

    Raises
    ------
    ValueError
        For bad settings.
    agents.registry.AgentNotAvailable
        If a requested agent is not implemented yet (before any episode runs).
    training.runner.EpisodeFailed
        If an episode raises (naming it; the finished episodes stay stored).
    """
    cfg.validate()
    resolve(cfg.env_factory)  # import it first: its module may register agents
    for a in cfg.agents:
        make_agent(a)  # fail fast, with the registry's message
    out = pathlib.Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    results_io.write_json(out / "config.json", {
        **{k: v for k, v in asdict(cfg).items() if k not in ("out", "progress", "plots")},
        "agents": list(cfg.agents), "objects": list(cfg.objects), "score": list(cfg.score)})
    episodes = run_episodes(run_episode, cfg.tasks(), out / "episodes", cfg.runner_backend(),
                            progress=cfg.progress, desc="evaluate")
    write_outputs([r for rows in episodes for r in rows], cfg)
    return out


def result_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """CSV columns: the keys first, then widths, errors, coverage, then any others."""
    head = ["agent", "object", "seed", "experiment", "action", "reward", "padded", "width",
            "env_seed"]
    head += [f"{k}_{p}" for k in ("width", "err", "cov", "truth") for p in PARAMETER_NAMES]
    extra = sorted({k for r in rows for k in r} - set(head))
    return head + extra


def write_outputs(rows: Sequence[Mapping[str, Any]], cfg: EvalConfig) -> None:
    """results.csv, summary.md and the plots (:mod:`training.plots`) from the rows."""
    from training.stats import comparison_tables  # not imported by the workers

    out = pathlib.Path(cfg.out)
    results_io.atomic_write(out / "results.csv",
                            results_io.rows_to_csv(rows, result_columns(rows)))
    tables = comparison_tables(rows, cfg.agents, cfg.objects, cfg.episodes, cfg.experiments,
                               PARAMETER_NAMES, cfg.seed, cfg.n_boot, score=cfg.score)
    results_io.atomic_write(out / "summary.md", results_io.summary_markdown(tables, cfg))
    if cfg.plots:
        from training import plots  # matplotlib: not imported by the workers

        plots.write_plots(tables, out, PARAMETER_NAMES)


# --- command line ---------------------------------------------------------------------------------
QUICK = {"objects": "4", "episodes": 2, "experiments": 5, "n_particles": 64, "seed": 10_000}
DEFAULTS = {"objects": "8", "episodes": 5, "experiments": 20, "n_particles": 256, "seed": 0}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m training.evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agents", default="random",
                   help="comma-separated agent names, or 'all' for every available one "
                        f"(now: {','.join(available_agents())})")
    p.add_argument("--episodes", type=int, help="seeds per object (default 5; quick 2)")
    p.add_argument("--experiments", type=int, help="experiments per episode (default 20)")
    p.add_argument("--objects", help="a count N (the first N built-in objects box-0, "
                   "cylinder-0, prism-0, composite-0, box-1, ...) or comma-separated names "
                   "(built-in, or the example user objects of poke_gym.sim.EXAMPLE_OBJECTS)")
    p.add_argument("--seed", type=int, help="root seed of the episodes (default 0; quick "
                   "10,000, the report block: no constant is chosen on it)")
    p.add_argument("--out", required=True, type=pathlib.Path, help="output directory")
    add_backend_arguments(p)
    p.add_argument("--quick", action="store_true",
                   help="small configuration: 4 objects, 2 episodes, 5 experiments, 64 particles")
    p.add_argument("--n-particles", type=int, dest="n_particles", help="belief particles")
    p.add_argument("--n-boot", type=int, default=2000, dest="n_boot",
                   help="bootstrap replicates for the confidence intervals")
    p.add_argument("--env-factory", default=DEFAULT_ENV_FACTORY, dest="env_factory",
                   help="'module:function' building the env (object_name, n_particles=, "
                        "experiments=)")
    p.add_argument("--score", default="learned",
                   help="parameters whose summed normalised width is the comparison's score: "
                        "'learned' (" + ",".join(LEARNED_PARAMETERS) + "), 'all' (the 11) or "
                        "comma-separated names")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    return p


def config_from_args(argv: Sequence[str] | None = None) -> EvalConfig:
    """Parse the command line into an :class:`EvalConfig` (``--quick`` fills unset values)."""
    a = build_parser().parse_args(argv)
    base = QUICK if a.quick else DEFAULTS
    val = {k: getattr(a, k) if getattr(a, k) is not None else v for k, v in base.items()}
    objs = str(val["objects"])
    objects = builtin_objects(int(objs)) if objs.isdigit() else [
        o.strip() for o in objs.split(",") if o.strip()]
    agents = available_agents() if a.agents == "all" else [
        s.strip() for s in a.agents.split(",") if s.strip()]
    backend = Backend.from_args(a)
    score = parameter_set(a.score)
    return EvalConfig(tuple(agents), tuple(objects), int(val["episodes"]),
                      int(val["experiments"]), int(val["seed"]), a.out, backend.workers,
                      int(val["n_particles"]), a.env_factory, a.n_boot, not a.no_progress,
                      not a.no_plots, backend.kind, backend.address, tuple(score))


def main(argv: Sequence[str] | None = None) -> None:
    cfg = config_from_args(argv)
    try:
        out = evaluate(cfg)
    except (AgentNotAvailable, ValueError, ImportError) as exc:
        raise SystemExit(f"python -m training.evaluate: error: {exc}") from None
    names = ["results.csv", "summary.md"] + (
        ["width.png", "parameters.png", "agents.png"] if cfg.plots else [])
    print("wrote " + ", ".join(str(out / n) for n in names))


if __name__ == "__main__":
    main()
