"""Statistics of planner comparisons: IQM, stratified bootstrap confidence intervals, rates.

The comparison follows Agarwal et al. (2021), "Deep reinforcement learning at the edge of the
statistical precipice": aggregate episodes by the *interquartile mean* (the mean of the middle
half, robust to a few outlying episodes yet less noisy than the median) and report 95%
percentile confidence intervals from a *stratified bootstrap*: every replicate resamples
episodes (seeds) with replacement within each object, keeping the number per object, so the
interval reflects seed-to-seed variability on this fixed set of objects and no replicate
over-represents an object. Written here with numpy (no rliable dependency).
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats as sps

FloatArray = NDArray[np.float64]
Statistic = Callable[[FloatArray], FloatArray]
"""Maps a (n_boot, n) array of resampled values to the (n_boot,) statistics, row-wise."""


def _finite(x: ArrayLike, what: str) -> FloatArray:
    a = np.asarray(x, dtype=np.float64)
    if a.size == 0:
        raise ValueError(f"{what}: no values")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: values must be finite (got NaN or inf)")
    return a


def iqm(x: ArrayLike, axis: int = -1) -> FloatArray | float:
    """Interquartile mean: the mean after cutting ``floor(n / 4)`` values off each end.

    The same convention as ``scipy.stats.trim_mean(x, 0.25)`` (and rliable's IQM).

    Parameters
    ----------
    x : values, any shape with ``n >= 1`` along ``axis``; finite.
    axis : axis to reduce.

    Returns
    -------
    float or array
        ``x``'s shape without ``axis`` (a float for 1-D input).

    Raises
    ------
    ValueError
        For empty or non-finite input.
    """
    a = np.sort(_finite(x, "iqm"), axis=axis)
    n = a.shape[axis]
    cut = int(0.25 * n)
    out = np.take(a, np.arange(cut, n - cut), axis=axis).mean(axis=axis)
    return float(out) if np.ndim(out) == 0 else out


def _iqm_rows(x: FloatArray) -> FloatArray:
    return np.asarray(iqm(x, axis=1))


def _median_rows(x: FloatArray) -> FloatArray:
    return np.median(x, axis=1)


def _mean_rows(x: FloatArray) -> FloatArray:
    return x.mean(axis=1)


STATISTICS: dict[str, Statistic] = {"iqm": _iqm_rows, "median": _median_rows,
                                    "mean": _mean_rows}
"""Row-wise statistics usable by :func:`stratified_bootstrap` by name."""


def _statistic(statistic: str | Statistic) -> Statistic:
    if isinstance(statistic, str):
        if statistic not in STATISTICS:
            raise ValueError(f"unknown statistic {statistic!r}; choose from {list(STATISTICS)}")
        return STATISTICS[statistic]
    if not callable(statistic):
        raise ValueError(f"statistic must be a name or a callable, got {statistic!r}")
    return statistic


def _strata(strata: Sequence[ArrayLike]) -> list[FloatArray]:
    if len(strata) == 0:
        raise ValueError("stratified bootstrap: no strata")
    out = []
    for i, s in enumerate(strata):
        a = _finite(s, f"stratified bootstrap: stratum {i}").ravel()
        out.append(a)
    return out


def stratified_bootstrap(strata: Sequence[ArrayLike], statistic: str | Statistic,
                         n_boot: int, rng: np.random.Generator) -> FloatArray:
    """Bootstrap replicates of a statistic, resampling within each stratum.

    Replicate b draws, for every stratum s in order, ``n_s`` indices uniformly with
    replacement from that stratum's ``n_s`` values (one ``rng.integers(0, n_s, (n_boot, n_s))``
    call per stratum), concatenates the strata, and applies ``statistic`` to the pooled
    values.

    Parameters
    ----------
    strata : sequence of 1-D arrays, stratum s of shape (n_s,), n_s >= 1 (e.g. one stratum per
        object, one value per seed); finite.
    statistic : ``"iqm"``, ``"median"``, ``"mean"`` or a row-wise callable (see
        :data:`Statistic`).
    n_boot : number of replicates, >= 1.
    rng : random generator (the only source of randomness).

    Returns
    -------
    (n_boot,) array of the statistic's replicates.

    Raises
    ------
    ValueError
        For empty strata, non-finite values, ``n_boot < 1`` or an unknown statistic name.
    """
    statistic = _statistic(statistic)
    if int(n_boot) < 1:
        raise ValueError(f"stratified bootstrap: n_boot must be >= 1, got {n_boot}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError("stratified bootstrap: rng must be a numpy.random.Generator")
    parts = []
    for a in _strata(strata):
        idx = rng.integers(0, a.size, size=(int(n_boot), a.size))
        parts.append(a[idx])
    reps = np.asarray(statistic(np.concatenate(parts, axis=1)), dtype=np.float64)
    if reps.shape != (int(n_boot),) or not np.all(np.isfinite(reps)):
        raise ValueError("stratified bootstrap: the statistic must return n_boot finite values")
    return reps


@dataclass(frozen=True)
class Estimate:
    """A point estimate with a confidence interval.

    Attributes
    ----------
    value : the statistic of the pooled sample.
    lo, hi : the confidence interval's ends.
    level : its confidence level.
    n : number of values the statistic pooled.
    """

    value: float
    lo: float
    hi: float
    level: float
    n: int


def bootstrap_ci(strata: Sequence[ArrayLike], statistic: str | Statistic,
                 rng: np.random.Generator, n_boot: int = 2000, level: float = 0.95
                 ) -> Estimate:
    """Statistic of the pooled strata with a stratified percentile-bootstrap interval.

    Parameters
    ----------
    strata, statistic, n_boot, rng : as in :func:`stratified_bootstrap`.
    level : confidence level in (0, 1).

    Returns
    -------
    Estimate
        ``value`` the statistic of all values pooled; ``lo, hi`` the ``(1 - level) / 2`` and
        ``(1 + level) / 2`` quantiles of the replicates (numpy's default linear quantiles).

    Raises
    ------
    ValueError
        For a level outside (0, 1), and as :func:`stratified_bootstrap`.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"bootstrap_ci: level must be in (0, 1), got {level}")
    arrays = _strata(strata)
    stat = _statistic(statistic)
    reps = stratified_bootstrap(arrays, stat, n_boot, rng)
    pooled = np.concatenate(arrays)[None, :]
    value = float(np.asarray(stat(pooled)).ravel()[0])
    lo, hi = np.quantile(reps, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return Estimate(value, float(lo), float(hi), float(level), int(pooled.size))


def binomial_ci(successes: int, trials: int, level: float = 0.95) -> Estimate:
    """A rate with its Clopper-Pearson (exact, conservative) confidence interval.

    Parameters
    ----------
    successes, trials : counts, ``0 <= successes <= trials``, ``trials >= 1``.
    level : confidence level in (0, 1).

    Returns
    -------
    Estimate
        ``value = successes / trials`` and the interval.

    Raises
    ------
    ValueError
        For invalid counts or level.
    """
    k, n = int(successes), int(trials)
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"binomial_ci: need 0 <= successes <= trials and trials >= 1, "
                         f"got {k}/{n}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"binomial_ci: level must be in (0, 1), got {level}")
    alpha = 1.0 - level
    lo = 0.0 if k == 0 else float(sps.beta.ppf(alpha / 2.0, k, n - k + 1))
    hi = 1.0 if k == n else float(sps.beta.ppf(1.0 - alpha / 2.0, k + 1, n - k))
    return Estimate(k / n, lo, hi, float(level), n)


def first_below(curves: ArrayLike, fraction: float = 0.5) -> FloatArray:
    """Experiments needed to bring each curve to ``fraction`` of its start.

    Parameters
    ----------
    curves : (n_episodes, n_experiments + 1) widths, column 0 the prior; finite, positive
        start.
    fraction : target as a fraction of column 0, in (0, 1).

    Returns
    -------
    (n_episodes,) array: the first column index k >= 1 with ``curves[:, k] <= fraction *
    curves[:, 0]``; ``n_experiments + 1`` (censored: "not within the budget") if none.

    Raises
    ------
    ValueError
        For non-finite input, a non-positive start or a fraction outside (0, 1).
    """
    c = _finite(curves, "first_below")
    if c.ndim != 2 or c.shape[1] < 1:
        raise ValueError(f"first_below: curves must be (n_episodes, n_experiments + 1), got "
                         f"shape {c.shape}")
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"first_below: fraction must be in (0, 1), got {fraction}")
    if np.any(c[:, 0] <= 0.0):
        raise ValueError("first_below: the prior width (column 0) must be positive")
    hit = c[:, 1:] <= fraction * c[:, :1]
    n_exp = c.shape[1] - 1
    return np.where(hit.any(axis=1), hit.argmax(axis=1) + 1, n_exp + 1).astype(np.float64)


@dataclass(frozen=True)
class Band:
    """A statistic along a curve with a pointwise confidence band.

    Attributes
    ----------
    value, lo, hi : (T,) arrays: the statistic of the pooled curves at each point, and the
        band's ends.
    level : confidence level.
    """

    value: FloatArray
    lo: FloatArray
    hi: FloatArray
    level: float


def curve_band(strata: Sequence[ArrayLike], rng: np.random.Generator, n_boot: int = 2000,
               level: float = 0.95) -> Band:
    """Pointwise IQM of curves with a stratified-bootstrap band.

    Whole curves (episodes) are resampled, so one replicate uses the same episodes at every
    point; at each point the draw is exactly that of :func:`stratified_bootstrap` with the IQM
    (the same generator state gives the same replicates column by column).

    Parameters
    ----------
    strata : sequence of (n_s, T) arrays: stratum s holds n_s curves of T points; finite.
    rng : random generator.
    n_boot : replicates, >= 1.
    level : confidence level in (0, 1).

    Returns
    -------
    Band
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"curve_band: level must be in (0, 1), got {level}")
    if int(n_boot) < 1:
        raise ValueError(f"curve_band: n_boot must be >= 1, got {n_boot}")
    if len(strata) == 0:
        raise ValueError("curve_band: no strata")
    arrays = [_finite(s, f"curve_band: stratum {i}") for i, s in enumerate(strata)]
    if any(a.ndim != 2 for a in arrays) or len({a.shape[1] for a in arrays}) != 1:
        raise ValueError("curve_band: every stratum must be (n_s, T) with the same T")
    reps = _curve_replicates(arrays, rng, int(n_boot))
    lo, hi = np.quantile(reps, [(1.0 - level) / 2.0, (1.0 + level) / 2.0], axis=0)
    value = np.asarray(iqm(np.concatenate(arrays, axis=0), axis=0))
    return Band(value, lo, hi, float(level))


def _curve_replicates(arrays: Sequence[FloatArray], rng: np.random.Generator, n_boot: int
                      ) -> FloatArray:
    """(n_boot, T) pointwise IQMs of whole-curve stratified resamples."""
    parts = [a[rng.integers(0, a.shape[0], size=(n_boot, a.shape[0]))] for a in arrays]
    return np.asarray(iqm(np.concatenate(parts, axis=1), axis=1))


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
    t2 = np.broadcast_to(t.ravel(), c2.shape[:1])
    out = np.full(c2.shape[0], np.inf)
    for i, (row, goal) in enumerate(zip(c2, t2, strict=True)):
        hit = np.flatnonzero(row <= goal)
        if hit.size == 0:
            continue
        k = int(hit[0])
        if k == 0:
            out[i] = 0.0
        else:
            prev, cur = float(row[k - 1]), float(row[k])
            out[i] = k - 1 + (prev - float(goal)) / (prev - cur)
    return out if c.ndim == 2 else out[:1].reshape(())


def reach_estimates(reference: Sequence[ArrayLike], strata: Sequence[ArrayLike],
                    rng_reference: np.random.Generator, rng: np.random.Generator,
                    n_boot: int = 2000, level: float = 0.95) -> tuple[Estimate, Estimate]:
    """Experiments an agent needs to reach the reference agent's final IQM width.

    The target is the reference's IQM curve at its last point (its final width); the
    agent's experiments are :func:`experiments_to_reach` of the agent's IQM curve. The
    percentile interval comes from replicates that pair an independent stratified
    whole-curve resample of the reference (its final IQM, the replicate's target) with one
    of the agent (its IQM curve); a replicate that never reaches the target counts as
    ``budget + 1`` in the quantiles, and an end above the budget (it touches such a
    replicate) is reported as ``inf``: "may need more than the budget".

    Parameters
    ----------
    reference, strata : sequences of (n_s, T) curves (episodes per object) of the reference
        agent and of the agent, same T.
    rng_reference, rng : generators of the two resamples (the reference's own, so that its
        replicates do not depend on which agent is compared with it).
    n_boot, level : replicates and confidence level.

    Returns
    -------
    (experiments, ratio) : Estimates; ``ratio`` is ``experiments / (T - 1)``, the fraction
    of the reference's budget.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"reach_estimates: level must be in (0, 1), got {level}")
    ref = [_finite(s, "reach_estimates: reference") for s in reference]
    own = [_finite(s, "reach_estimates: agent") for s in strata]
    shapes = {a.shape[1] for a in ref + own if a.ndim == 2}
    if any(a.ndim != 2 for a in ref + own) or len(shapes) != 1:
        raise ValueError("reach_estimates: every stratum must be (n_s, T) with the same T")
    budget = shapes.pop() - 1
    if budget < 1:
        raise ValueError("reach_estimates: curves need at least one experiment")
    target = float(iqm(np.concatenate(ref, axis=0), axis=0)[-1])
    value = float(experiments_to_reach(iqm(np.concatenate(own, axis=0), axis=0), target))
    targets = _curve_replicates(ref, rng_reference, int(n_boot))[:, -1]
    reps = experiments_to_reach(_curve_replicates(own, rng, int(n_boot)), targets)
    q = [(1.0 - level) / 2.0, (1.0 + level) / 2.0]
    ends = np.quantile(np.where(np.isinf(reps), budget + 1.0, reps), q)
    lo, hi = (float(x) if x <= budget else np.inf for x in ends)
    n = int(sum(a.shape[0] for a in own))
    exps = Estimate(value, lo, hi, float(level), n)
    return exps, Estimate(value / budget, lo / budget, hi / budget, float(level), n)


def _grid(rows: Sequence[Mapping[str, Any]], column: str, agent: str, objects: Sequence[str],
          episodes: int, experiments: int) -> FloatArray:
    """(n_objects, episodes, experiments + 1) values of ``column`` for one agent."""
    out = np.full((len(objects), episodes, experiments + 1), np.nan)
    pos = {o: j for j, o in enumerate(objects)}
    for r in rows:
        if r["agent"] == agent and r["object"] in pos:
            s, k = int(r["seed"]), int(r["experiment"])
            if s < episodes and k <= experiments:
                out[pos[r["object"]], s, k] = float(r[column])
    if np.isnan(out).any():
        raise ValueError(f"results of agent {agent!r} miss rows of {column!r} "
                         "(every object, seed and experiment is needed)")
    return out


def comparison_tables(rows: Sequence[Mapping[str, Any]], agents: Sequence[str],
                      objects: Sequence[str], episodes: int, experiments: int,
                      parameters: Sequence[str], seed: int, n_boot: int = 2000,
                      level: float = 0.95, reference: str = "random") -> dict[str, Any]:
    """Per-agent aggregates of a comparison, strata = objects, samples = seeds.

    Parameters
    ----------
    rows : result rows (``agent, object, seed, experiment, width, width_<p>, cov_<p>``).
    agents, objects : in report order.
    episodes, experiments : seeds per object; experiments per episode (rows 0..experiments).
    parameters : the parameter names.
    seed : root seed of the bootstrap; agent ``a`` uses ``default_rng([seed, crc32(a)])``, so
        an agent's intervals do not depend on which other agents are compared.
    n_boot, level : bootstrap replicates and confidence level.
    reference : the agent whose final width the others must reach (ignored if it is not
        among ``agents``).

    Returns
    -------
    dict
        ``{"experiments": K, "level": level, "agents": {agent: {...}}}`` where each agent has
        ``width`` (a :class:`Band` over experiments 0..K of the summed normalised width),
        ``param`` (parameter -> Band of its normalised width), ``final`` (Estimate: IQM of
        the width after K experiments), ``halving`` (Estimate: median experiments to halve
        the width; K + 1 = not within the budget), ``coverage`` (parameter -> Estimate of the
        final coverage rate, Clopper-Pearson) and ``coverage_all`` (the same over experiments
        1..K pooled; those are not independent, so its interval is only indicative).
        If ``reference`` is compared, ``out["reference"]`` names it and every agent also has
        ``reach`` and ``reach_ratio`` (:func:`reach_estimates`: experiments to bring the IQM
        curve down to the reference's final IQM width, and that over K), their replicates
        drawn from ``default_rng([seed, crc32(reference), 1])`` (the target) and
        ``default_rng([seed, crc32(agent), 2])`` (the agent's curve).
    """
    out: dict[str, Any] = {"experiments": experiments, "level": level, "agents": {}}
    ref_curves = None
    if reference in agents:
        out["reference"] = reference
        ref_curves = list(_grid(rows, "width", reference, objects, episodes, experiments))
    for a in agents:
        rng = np.random.default_rng([int(seed), zlib.crc32(a.encode("utf-8"))])
        w = _grid(rows, "width", a, objects, episodes, experiments)
        t: dict[str, Any] = {"n_episodes": len(objects) * episodes}
        t["width"] = curve_band(list(w), rng, n_boot, level)
        t["param"] = {p: curve_band(list(_grid(rows, f"width_{p}", a, objects, episodes,
                                               experiments)), rng, n_boot, level)
                      for p in parameters}
        t["final"] = bootstrap_ci([s[:, -1] for s in w], "iqm", rng, n_boot, level)
        halves = [first_below(s, 0.5) for s in w]
        t["halving"] = bootstrap_ci(halves, "median", rng, n_boot, level)
        t["coverage"], t["coverage_all"] = {}, {}
        for p in parameters:
            c = _grid(rows, f"cov_{p}", a, objects, episodes, experiments)
            t["coverage"][p] = binomial_ci(int(c[:, :, -1].sum()), c[:, :, -1].size, level)
            t["coverage_all"][p] = binomial_ci(int(c[:, :, 1:].sum()), c[:, :, 1:].size, level)
        if ref_curves is not None:
            t["reach"], t["reach_ratio"] = reach_estimates(
                ref_curves, list(w), _reach_rng(seed, reference, 1), _reach_rng(seed, a, 2),
                n_boot, level)
        out["agents"][a] = t
    return out


def _reach_rng(seed: int, name: str, stream: int) -> np.random.Generator:
    """Bootstrap stream of one side of the reach estimate: the reference's target resamples
    (stream 1, the same for every agent) and each agent's curve resamples (stream 2), so the
    two sides are independent even when the agent is the reference itself."""
    return np.random.default_rng([int(seed), zlib.crc32(name.encode("utf-8")), int(stream)])
