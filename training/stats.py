"""Statistics of planner comparisons, on rliable (Agarwal et al. 2021, "Deep reinforcement
learning at the edge of the statistical precipice").

Scores are arranged as rliable arranges them: ``(n_runs, n_tasks, ...)`` = (seeds, objects,
...). Episodes are aggregated by the *interquartile mean* (``rliable.metrics.aggregate_iqm``:
scipy's 25% ``trim_mean``), and intervals are 95% percentile intervals of a *stratified
bootstrap* (``rliable.library.StratifiedBootstrap``: every replicate resamples the seeds with
replacement within each object; arch's ``conf_int(method="percentile")``), so they reflect
seed-to-seed variability on this fixed set of objects. Comparisons with a reference agent
resample the two agents independently (``rliable.library.StratifiedIndependentBootstrap``).
Coverage rates carry Clopper-Pearson intervals (``scipy.stats.binomtest``).

Own code, and why:

- :class:`StratifiedBootstrap` and :class:`IndependentStratifiedBootstrap` override only the
  index draw. rliable draws it from numpy's global generator (``np.random.choice``) whatever
  ``random_state`` it is given, so two runs with the same seed give different intervals
  (``tests/test_training_stats.py::test_rliable_ignores_its_random_state``) unless the global
  generator is seeded, which library code must not do. The same stratified draw is taken here
  from the bootstrap's own generator, one index per episode for all its points (whole
  episodes: a curve's crossing needs coherent curves; rliable draws one index per point, the
  same distribution at each point but not a curve).
- The IQM is rliable's (``aggregate_iqm``, scipy's ``trim_mean(x, 0.25)``; checked equal)
  written as a sort and a slice: scipy's argument-handling wrapper took 1.2 ms of each
  call's 1.3 ms, 90% of a bootstrap's time (8.5 s for the curves and the reach of one agent,
  2000 replicates), the sort ~0.02 ms.
- :func:`probability_of_improvement` is rliable's definition (checked equal to
  ``rliable.metrics.probability_of_improvement``) written as a pair count: rliable calls
  scipy's Mann-Whitney test once per object and replicate, 8 ms per replicate at 4 objects
  and 45 ms at 20 (90 s for 2000 replicates of one agent), the pair count ~0.03 ms.
- :func:`first_below`, :func:`experiments_to_reach` and the reach estimate: not in rliable.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rliable import library
from scipy import stats as sps

FloatArray = NDArray[np.float64]


def _finite(x: ArrayLike, what: str) -> FloatArray:
    a = np.asarray(x, dtype=np.float64)
    if a.size == 0:
        raise ValueError(f"{what}: no values")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: values must be finite (got NaN or inf)")
    return a


def _scores(x: ArrayLike, what: str) -> FloatArray:
    a = _finite(x, what)
    if a.ndim < 2:
        raise ValueError(f"{what}: scores must be (n_runs, n_tasks, ...), got shape {a.shape}")
    return a


def _trimmed(a: FloatArray) -> FloatArray:
    """IQM along axis 0: the mean after cutting ``floor(n / 4)`` values off each end."""
    n = a.shape[0]
    cut = int(0.25 * n)
    return np.sort(a, axis=0)[cut:n - cut].mean(axis=0)


def _points(scores: FloatArray) -> FloatArray:
    return _trimmed(scores.reshape((scores.shape[0] * scores.shape[1],) + scores.shape[2:]))


def iqm(x: ArrayLike) -> float:
    """Interquartile mean of all values: the mean after cutting ``floor(n / 4)`` of the ``n``
    values off each end (rliable's ``aggregate_iqm``; checked equal to it).

    Raises
    ------
    ValueError
        For empty or non-finite input.
    """
    return float(_trimmed(_finite(x, "iqm").ravel()))


def iqm_points(scores: ArrayLike) -> FloatArray:
    """Pointwise IQM over the episodes: the :func:`iqm` of ``scores[:, :, j]`` for every
    point j (rliable's ``aggregate_iqm`` of each point; checked equal to it).

    Parameters
    ----------
    scores : (n_runs, n_tasks, *P) values; finite.

    Returns
    -------
    (*P) array (a 0-d array for 2-D input).
    """
    return _points(_scores(scores, "iqm_points"))


def _episode_indices(generator: np.random.Generator, shape: tuple[int, ...]) -> NDArray:
    """Resampled run indices, one per (run, task), broadcast over the trailing axes."""
    n, m = shape[:2]
    return generator.integers(0, n, size=(n, m) + (1,) * (len(shape) - 2))


class StratifiedBootstrap(library.StratifiedBootstrap):
    """rliable's stratified bootstrap, drawing from its own generator, whole episodes.

    ``StratifiedBootstrap(scores, seed=rng)`` with scores of shape (n_runs, n_tasks, ...):
    each replicate takes, for every task, ``n_runs`` runs of that task with replacement; a
    resampled run keeps all its trailing values (a whole curve). Several arrays are resampled
    with the same indices (paired).
    """

    def update_indices(self) -> tuple[NDArray, ...]:
        if self._task_bootstrap:
            raise ValueError("task_bootstrap is not supported")
        return (_episode_indices(self.generator, self._args_shape), *self._strata_indices)


class IndependentStratifiedBootstrap(library.StratifiedIndependentBootstrap):
    """rliable's independent stratified bootstrap (each array resampled on its own), drawing
    from its own generator, whole episodes (see :class:`StratifiedBootstrap`)."""

    def _get_indices(self, num_runs: int, array_shape: tuple[int, ...],
                     strata_indices: list[NDArray]) -> tuple[NDArray, ...]:
        return (_episode_indices(self.generator, array_shape), *strata_indices)


@dataclass(frozen=True)
class Estimate:
    """A point estimate with a confidence interval.

    Attributes
    ----------
    value : the statistic of the whole sample.
    lo, hi : the confidence interval's ends.
    level : its confidence level.
    n : number of episodes (or trials) behind it.
    """

    value: float
    lo: float
    hi: float
    level: float
    n: int


@dataclass(frozen=True)
class Band:
    """A statistic along a curve with a pointwise confidence band.

    Attributes
    ----------
    value, lo, hi : (T,) arrays: the statistic at each point, and the band's ends.
    level : confidence level.
    """

    value: FloatArray
    lo: FloatArray
    hi: FloatArray
    level: float


def interval(scores: ArrayLike | tuple[ArrayLike, ...], func: Callable[..., FloatArray],
             rng: np.random.Generator, n_boot: int = 2000, level: float = 0.95
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A statistic with its stratified percentile-bootstrap interval.

    Parameters
    ----------
    scores : one (n_runs, n_tasks, ...) array, resampled by :class:`StratifiedBootstrap`, or
        a tuple of them (same n_tasks), resampled independently by
        :class:`IndependentStratifiedBootstrap`; finite.
    func : ``func(*scores) -> (P,)`` array, the statistic.
    rng : the bootstrap's generator (its only source of randomness).
    n_boot : replicates, >= 1.
    level : confidence level in (0, 1).

    Returns
    -------
    (value, lo, hi) : (P,) arrays: ``func`` of the data, and the ``(1 - level) / 2`` and
    ``(1 + level) / 2`` percentiles of its replicates (numpy's linear interpolation).

    Raises
    ------
    ValueError
        For non-finite or mis-shaped scores, ``n_boot < 1``, a level outside (0, 1) or a
        generator that is not a ``numpy.random.Generator``.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"interval: level must be in (0, 1), got {level}")
    if int(n_boot) < 1:
        raise ValueError(f"interval: n_boot must be >= 1, got {n_boot}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError("interval: rng must be a numpy.random.Generator")
    arrays = [_scores(s, f"interval: scores {i}") for i, s in enumerate(
        scores if isinstance(scores, tuple) else (scores,))]
    if len({a.shape[1] for a in arrays}) != 1:
        raise ValueError("interval: every scores array needs the same n_tasks")
    if len(arrays) == 1:
        bs: Any = StratifiedBootstrap(arrays[0], seed=rng)
    else:
        bs = IndependentStratifiedBootstrap(*arrays, seed=rng)
    value = np.atleast_1d(np.asarray(func(*arrays), dtype=np.float64))
    lo, hi = bs.conf_int(func, reps=int(n_boot), method="percentile", size=level)
    return value, lo, hi


def _estimate(value: FloatArray, lo: FloatArray, hi: FloatArray, level: float, n: int,
              j: int = 0) -> Estimate:
    return Estimate(float(value[j]), float(lo[j]), float(hi[j]), float(level), int(n))


def binomial_ci(successes: int, trials: int, level: float = 0.95) -> Estimate:
    """A rate with its Clopper-Pearson (exact, conservative) interval
    (``scipy.stats.binomtest(...).proportion_ci(method="exact")``).

    Raises
    ------
    ValueError
        Unless ``0 <= successes <= trials``, ``trials >= 1`` and ``0 < level < 1``.
    """
    k, n = int(successes), int(trials)
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"binomial_ci: need 0 <= successes <= trials and trials >= 1, "
                         f"got {k}/{n}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"binomial_ci: level must be in (0, 1), got {level}")
    ci = sps.binomtest(k, n).proportion_ci(confidence_level=level, method="exact")
    return Estimate(k / n, float(ci.low), float(ci.high), float(level), n)


def probability_of_improvement(x: ArrayLike, y: ArrayLike) -> FloatArray:
    """P(X > Y) on each task (ties count 1/2), averaged over the tasks.

    The definition of ``rliable.metrics.probability_of_improvement`` (Mann-Whitney U over
    ``n_x n_y`` per task), by counting pairs, for several columns at once.

    Parameters
    ----------
    x, y : (n_x, n_tasks, *P) and (n_y, n_tasks, *P) scores, higher is better.

    Returns
    -------
    (*P) array of probabilities in [0, 1] (0-d for 2-D input).
    """
    a, b = _scores(x, "probability_of_improvement"), _scores(y, "probability_of_improvement")
    if a.shape[1:] != b.shape[1:]:
        raise ValueError(f"probability_of_improvement: shapes {a.shape} and {b.shape} differ "
                         "beyond the runs")
    d = a[:, None] - b[None, :]
    per_task = (d > 0).mean(axis=(0, 1)) + 0.5 * (d == 0).mean(axis=(0, 1))
    return per_task.mean(axis=0)


def first_below(curves: ArrayLike, fraction: float = 0.5) -> FloatArray:
    """Experiments needed to bring each curve to ``fraction`` of its start.

    Parameters
    ----------
    curves : (..., n_experiments + 1) widths, last axis from the prior (index 0); finite,
        positive start.
    fraction : target as a fraction of the start, in (0, 1).

    Returns
    -------
    ``curves.shape[:-1]`` array: the first index k >= 1 with ``curves[..., k] <= fraction *
    curves[..., 0]``; ``n_experiments + 1`` (censored: "not within the budget") if none.

    Raises
    ------
    ValueError
        For non-finite input, a non-positive start or a fraction outside (0, 1).
    """
    c = _finite(curves, "first_below")
    if c.ndim < 1 or c.shape[-1] < 1:
        raise ValueError(f"first_below: curves need an experiments axis, got shape {c.shape}")
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"first_below: fraction must be in (0, 1), got {fraction}")
    if np.any(c[..., 0] <= 0.0):
        raise ValueError("first_below: the prior width (index 0) must be positive")
    hit = c[..., 1:] <= fraction * c[..., :1]
    n_exp = c.shape[-1] - 1
    return np.where(hit.any(axis=-1), hit.argmax(axis=-1) + 1, n_exp + 1).astype(np.float64)


def experiments_to_reach(curves: ArrayLike, target: ArrayLike) -> FloatArray:
    """Experiments a curve needs to come down to a target width, interpolated linearly.

    Curve point k is the width after k experiments (k = 0 the prior). The answer is the
    first crossing of the piecewise-linear curve through the points: if ``curve[0] <=
    target`` it is 0; else, for the first k >= 1 with ``curve[k] <= target``, it is
    ``k - 1 + (curve[k-1] - target) / (curve[k-1] - curve[k])``. A curve that never comes
    down to the target gives ``inf`` (not within the budget).

    Parameters
    ----------
    curves : (T,) or (n, T) widths, T >= 1; finite.
    target : scalar or (n,) targets (one per curve); finite.

    Returns
    -------
    float array of shape ``curves.shape[:-1]``, values in [0, T - 1] or ``inf``.

    Raises
    ------
    ValueError
        For non-finite input or mismatched shapes.
    """
    c = _finite(curves, "experiments_to_reach")
    t = _finite(target, "experiments_to_reach: target")
    if c.ndim not in (1, 2):
        raise ValueError(f"experiments_to_reach: curves must be (T,) or (n, T), got {c.shape}")
    c2 = np.atleast_2d(c)
    if t.ndim > 1 or t.size not in (1, c2.shape[0]):
        raise ValueError(f"experiments_to_reach: {t.size} targets for {c2.shape[0]} curves")
    out = _crossings(c2, np.broadcast_to(t.ravel(), c2.shape[:1]))
    return out if c.ndim == 2 else out[:1].reshape(())


def _crossings(curves: FloatArray, targets: FloatArray) -> FloatArray:
    """:func:`experiments_to_reach` of (n, T) curves and (n,) targets, unchecked."""
    out = np.full(curves.shape[0], np.inf)
    for i, (row, goal) in enumerate(zip(curves, targets, strict=True)):
        hit = np.flatnonzero(row <= goal)
        if hit.size == 0:
            continue
        k = int(hit[0])
        if k == 0:
            out[i] = 0.0
        else:
            prev, cur = float(row[k - 1]), float(row[k])
            out[i] = k - 1 + (prev - float(goal)) / (prev - cur)
    return out


def reach_estimates(reference: ArrayLike, curves: ArrayLike, rng: np.random.Generator,
                    n_boot: int = 2000, level: float = 0.95) -> tuple[Estimate, Estimate]:
    """Experiments an agent needs to reach the reference agent's final IQM width.

    The target is the reference's pointwise-IQM curve at its last point; the agent's figure
    is :func:`experiments_to_reach` of its own IQM curve. Each replicate pairs an independent
    stratified resample of the reference's episodes (the replicate's target) with one of the
    agent's (:class:`IndependentStratifiedBootstrap`); a replicate that never reaches its
    target counts as ``budget + 1`` in the percentiles, and an end above the budget is
    reported as ``inf``: "may need more than the budget".

    Parameters
    ----------
    reference, curves : (n_runs, n_tasks, T) width curves of the reference and of the agent.
    rng : the bootstrap's generator.
    n_boot, level : replicates and confidence level.

    Returns
    -------
    (experiments, ratio) : Estimates; ``ratio`` is ``experiments / (T - 1)``, the fraction
    of the reference's budget.
    """
    ref = _scores(reference, "reach_estimates: reference")
    own = _scores(curves, "reach_estimates: agent")
    if ref.ndim != 3 or own.ndim != 3 or ref.shape[1:] != own.shape[1:]:
        raise ValueError("reach_estimates: both must be (n_runs, n_tasks, T) with equal "
                         f"n_tasks and T, got {ref.shape} and {own.shape}")
    budget = own.shape[2] - 1
    if budget < 1:
        raise ValueError("reach_estimates: curves need at least one experiment")

    def censored(r: FloatArray, o: FloatArray) -> FloatArray:
        k = _crossings(_points(o)[None], _points(r)[-1:])
        return np.minimum(k, budget + 1.0)

    value = float(experiments_to_reach(iqm_points(own), iqm_points(ref)[-1]))
    _, lo, hi = interval((ref, own), censored, rng, n_boot, level)
    ends = [float(e) if e <= budget else np.inf for e in (lo[0], hi[0])]
    n = own.shape[0] * own.shape[1]
    exps = Estimate(value, ends[0], ends[1], float(level), n)
    return exps, Estimate(value / budget, ends[0] / budget, ends[1] / budget, float(level), n)


def _grid(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], agent: str,
          objects: Sequence[str], episodes: int, experiments: int) -> FloatArray:
    """(episodes, n_objects, len(columns), experiments + 1) values of one agent."""
    out = np.full((episodes, len(objects), len(columns), experiments + 1), np.nan)
    pos = {o: j for j, o in enumerate(objects)}
    for r in rows:
        if r["agent"] == agent and r["object"] in pos:
            s, k = int(r["seed"]), int(r["experiment"])
            if s < episodes and k <= experiments:
                out[s, pos[r["object"]], :, k] = [float(r[c]) for c in columns]
    if np.isnan(out).any():
        raise ValueError(f"results of agent {agent!r} miss rows of {list(columns)} "
                         "(every object, seed and experiment is needed)")
    return out


def agent_rng(seed: int, agent: str, stream: int) -> np.random.Generator:
    """``default_rng([seed, crc32(agent), stream])``: an agent's bootstrap streams (0 the
    curves, 1 the halving, 2 the reach, 3 the improvement, 4 the final ratio), whatever the
    other agents."""
    return np.random.default_rng([int(seed), zlib.crc32(agent.encode("utf-8")), int(stream)])


def _median(x: FloatArray) -> FloatArray:
    return np.array([np.median(x)])


def _improvement(a: FloatArray, r: FloatArray) -> FloatArray:
    return probability_of_improvement(-a, -r)  # a narrower width is an improvement


def iqm_ratio(a: FloatArray, r: FloatArray) -> FloatArray:
    """``[iqm(a) / iqm(r)]``: an agent's IQM over the reference's (the final score's ratio to
    random's); NaN where the reference's IQM is not positive (a ratio to a zero score says
    nothing)."""
    ref = iqm(r)
    return np.array([iqm(a) / ref if ref > 0 else np.nan])


def comparison_tables(rows: Sequence[Mapping[str, Any]], agents: Sequence[str],
                      objects: Sequence[str], episodes: int, experiments: int,
                      parameters: Sequence[str], seed: int, n_boot: int = 2000,
                      level: float = 0.95, reference: str = "random",
                      score: Sequence[str] | None = None) -> dict[str, Any]:
    """Per-agent aggregates of a comparison, tasks = objects, runs = seeds.

    The *score* is the summed normalised width of the ``score`` parameters (all of
    ``parameters`` if None): the headline figures (``width``, ``final``, ``halving``,
    ``reach``, ``improvement``, ``final_ratio``) are computed on it.

    Parameters
    ----------
    rows : result rows (``agent, object, seed, experiment, width_<p>, cov_<p>``).
    agents, objects : in report order.
    episodes, experiments : seeds per object; experiments per episode (rows 0..experiments).
    parameters : the parameter names.
    seed : root seed of the bootstrap (streams :func:`agent_rng`), so an agent's intervals do
        not depend on which other agents are compared.
    n_boot, level : bootstrap replicates and confidence level.
    reference : the agent the others are compared with (ignored if not among ``agents``).

    Returns
    -------
    dict
        ``{"experiments": K, "level": level, "score": [names], "agents": {agent: {...}}}``
        where each agent has ``width`` (a :class:`Band` of the score over experiments 0..K),
        ``param`` (parameter -> Band of its normalised width), ``final`` (Estimate: IQM of
        the final summed width), ``halving`` (Estimate: median experiments to halve the
        summed width; K + 1 = not within the budget), ``coverage`` (parameter -> Estimate of
        the final coverage rate, Clopper-Pearson) and ``coverage_all`` (the same over
        experiments 1..K pooled; not independent, so only indicative). If ``reference`` is
        compared, ``out["reference"]`` names it and every other agent also has ``reach`` and
        ``reach_ratio`` (:func:`reach_estimates`), ``improvement`` (Estimate: probability that
        its final score is below the reference's on the same object), ``final_ratio``
        (Estimate: its final IQM score over the reference's, the two resampled independently)
        and ``param_improvement`` (parameter -> that for the parameter's width); the reference
        itself has ``reach`` and ``reach_ratio`` against independent resamples of itself.
    """
    names = list(parameters if score is None else score)
    unknown = sorted(set(names) - set(parameters))
    if not names or unknown:
        raise ValueError(f"comparison_tables: score parameters {unknown or names} are not "
                         f"among {list(parameters)}")
    columns = [f"width_{p}" for p in parameters]
    picks = [list(parameters).index(p) for p in names]

    def grid(agent: str) -> FloatArray:  # (runs, tasks, 1 + len(parameters), K + 1)
        g = _grid(rows, columns, agent, objects, episodes, experiments)
        return np.concatenate([g[:, :, picks].sum(axis=2, keepdims=True), g], axis=2)

    out: dict[str, Any] = {"experiments": experiments, "level": level, "score": names,
                           "agents": {}}
    ref = None
    if reference in agents:
        out["reference"] = reference
        ref = grid(reference)
    for a in agents:
        w = grid(a)
        n = w.shape[0] * w.shape[1]
        t: dict[str, Any] = {"n_episodes": n}
        v, lo, hi = interval(w, lambda x: _points(x).ravel(), agent_rng(seed, a, 0), n_boot,
                             level)
        shape = w.shape[2:]
        bands = [Band(*(np.reshape(z, shape)[c] for z in (v, lo, hi)), float(level))
                 for c in range(shape[0])]
        t["width"], t["param"] = bands[0], dict(zip(parameters, bands[1:], strict=True))
        b = bands[0]
        t["final"] = Estimate(float(b.value[-1]), float(b.lo[-1]), float(b.hi[-1]),
                              float(level), n)
        halves = first_below(w[:, :, 0], 0.5)
        t["halving"] = _estimate(*interval(halves, _median, agent_rng(seed, a, 1), n_boot,
                                           level), level, n)
        t["coverage"], t["coverage_all"] = {}, {}
        cov = _grid(rows, [f"cov_{p}" for p in parameters], a, objects, episodes, experiments)
        for j, p in enumerate(parameters):
            c = cov[:, :, j]
            t["coverage"][p] = binomial_ci(int(c[..., -1].sum()), c[..., -1].size, level)
            t["coverage_all"][p] = binomial_ci(int(c[..., 1:].sum()), c[..., 1:].size, level)
        if ref is not None:
            t["reach"], t["reach_ratio"] = reach_estimates(ref[:, :, 0], w[:, :, 0],
                                                           agent_rng(seed, a, 2), n_boot, level)
            if a != reference:
                imp = interval((w[..., -1], ref[..., -1]), _improvement, agent_rng(seed, a, 3),
                               n_boot, level)
                t["improvement"] = _estimate(*imp, level, n)
                ratio = interval((w[:, :, 0, -1], ref[:, :, 0, -1]), iqm_ratio,
                                 agent_rng(seed, a, 4), n_boot, level)
                t["final_ratio"] = _estimate(*ratio, level, n)
                t["param_improvement"] = {p: _estimate(*imp, level, n, j + 1)
                                          for j, p in enumerate(parameters)}
        out["agents"][a] = t
    return out
