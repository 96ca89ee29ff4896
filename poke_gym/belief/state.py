"""What the credal intervals are computed from, and the one place they are computed.

A :class:`BeliefState` is a frozen snapshot of a belief: the particles' physical values, their
cumulative profile log-likelihoods, the SMC weights of the population, the prior's support and
the update rule. :meth:`BeliefState.interval_array` is the only code that turns such a
snapshot into credal intervals: the rule's :meth:`~poke_gym.belief.rules.base.UpdateRule.extent`
of its credal set, padded outward by ``pad_factor`` times the rule's
:meth:`~poke_gym.belief.rules.base.UpdateRule.margin` and clipped to the support. The filter's
own intervals (:meth:`BoundedParticleFilter.belief`), every what-if
(:meth:`BoundedParticleFilter.what_if`, :meth:`BeliefState.reweighted`: the belief re-weighted
by a per-particle log-likelihood gain, no resampling, no moves) and the intervals of a
derived quantity (:meth:`BeliefState.of`, e.g. ``mu m``) all come from it.

A what-if may restrict the candidates of the rule's set to a subset of the particles (those it
scored: :func:`scored_subset`); the population's spread, which sets the margin's floor, is
still that of every particle.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES
from poke_gym.belief.smc import normalised_weights

if TYPE_CHECKING:
    from poke_gym.belief.rules.base import UpdateRule

__all__ = ["BeliefState", "as_margin", "scored_subset", "weighted_std"]

Array = NDArray[np.float64]


def weighted_std(values: Array, weights: Array) -> Array:
    """(p,) standard deviation of each column of ``values`` (n, p) under normalised
    ``weights`` (n,) (the population's spread the interval margins are measured in)."""
    vals = np.asarray(values, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    mean = w @ vals
    return np.sqrt(np.maximum(w @ (vals - mean) ** 2, 0.0))


def as_margin(pad: Array, p: int) -> Array:
    """``pad`` as a (p, 2) array of non-negative margins (below, above).

    Raises
    ------
    ValueError
        If ``pad`` is neither (p,) nor (p, 2), or holds a negative or non-finite margin.
    """
    arr = np.asarray(pad, dtype=np.float64)
    if arr.shape == (p,):
        arr = np.repeat(arr[:, None], 2, axis=1)
    if arr.shape != (p, 2):
        raise ValueError(f"pad: expected ({p},) or ({p}, 2), got {arr.shape}")
    if not (np.all(np.isfinite(arr)) and np.all(arr >= 0.0)):
        raise ValueError("pad: margins must be finite and >= 0")
    return arr


def scored_subset(log_lik: Array, max_particles: int, room: float) -> NDArray[np.intp]:
    """Particles worth scoring in a what-if: those with ``l >= l_max - room``, thinned to at
    most ``max_particles`` evenly in likelihood order (the best one always kept; at least the
    16 best).

    Parameters
    ----------
    log_lik : (n,) cumulative log-likelihoods.
    max_particles : largest subset.
    room : log-likelihood room below the best particle (>= 0; the rule's
        :meth:`~poke_gym.belief.rules.base.UpdateRule.scoring_room`).

    Returns
    -------
    (s,) sorted indices, ``1 <= s <= max_particles``.
    """
    ll = np.asarray(log_lik, dtype=np.float64)
    order = np.argsort(-ll, kind="stable")
    keep = order[ll[order] >= ll[order[0]] - room]
    if keep.size < min(16, ll.size):
        keep = order[:min(16, ll.size)]
    if keep.size > max_particles:
        keep = keep[np.round(np.linspace(0, keep.size - 1, max_particles)).astype(int)]
    return np.sort(keep)


def _frozen(a: object, dtype: type = np.float64) -> NDArray:
    out = np.array(a, dtype=dtype)  # a copy: the snapshot never aliases its source
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class BeliefState:
    """A belief snapshot: everything its credal intervals are computed from.

    Attributes
    ----------
    rule : the update rule (for a rule that keeps per-particle state, a copy holding it).
    particles : (n, p) physical values of the particles (``PARAMETER_NAMES`` order, SI units,
        body frame, for the filter's own state; any per-particle quantity after :meth:`of`).
    log_lik : (n,) cumulative profile log-likelihoods.
    log_weights : (n,) SMC log-weights of the population (placement only).
    support : (p, 2) the prior's range of each column; intervals are clipped to it.
    weak : (p,) bool, the columns the data identify weakly (the rule may pad them more).
    pad_factor : the filter's multiplier of the rule's margin.
    scored : (k,) sorted indices of the particles the rule's set is taken from (a what-if's
        scored subset), or None for every particle.
    edges : level -> ``(values, resolution)``, each (p, 2): the marginal intervals' edge
        points the filter's search found at that level (physical values, below and above;
        :class:`~poke_gym.belief.profile.ProfileSearch`) and the search's resolution there
        (NaN in both for a parameter not searched).
        Empty for a what-if and a derived state (their likelihood was not searched).

    The arrays are read-only copies.
    """

    rule: UpdateRule
    particles: Array
    log_lik: Array
    log_weights: Array
    support: Array
    weak: NDArray[np.bool_]
    pad_factor: float
    scored: NDArray[np.intp] | None = None
    edges: dict[float, tuple[Array, Array]] = field(default_factory=dict)
    _cache: dict[tuple[float, bool], Array] = field(default_factory=dict, init=False,
                                                    repr=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        vals = _frozen(self.particles)
        if vals.ndim != 2 or vals.shape[0] < 1:
            raise ValueError(f"BeliefState: particles must be (n, p), got {vals.shape}")
        n, p = vals.shape
        for name, shape in (("log_lik", (n,)), ("log_weights", (n,)), ("support", (p, 2))):
            arr = _frozen(getattr(self, name))
            if arr.shape != shape or not np.all(np.isfinite(arr)):
                raise ValueError(f"BeliefState: {name} must be finite {shape}, got {arr.shape}")
            put(self, name, arr)
        weak = _frozen(self.weak, bool)
        if weak.shape != (p,):
            raise ValueError(f"BeliefState: weak must be ({p},), got {weak.shape}")
        if not (np.isfinite(self.pad_factor) and self.pad_factor >= 0):
            raise ValueError(f"BeliefState: pad_factor must be finite and >= 0, got "
                             f"{self.pad_factor!r}")
        if self.scored is not None:
            idx = _frozen(self.scored, np.intp)
            if idx.ndim != 1 or idx.size < 1 or np.any(np.diff(idx) <= 0) or idx[0] < 0 \
                    or idx[-1] >= n:
                raise ValueError("BeliefState: scored must be sorted distinct indices of the "
                                 "particles")
            put(self, "scored", idx)
        put(self, "particles", vals)
        put(self, "weak", weak)
        edges = {}
        for lv, (val, res) in dict(self.edges).items():
            e, r = _frozen(val), _frozen(res)
            same = np.isnan(e) == np.isnan(r)
            if e.shape != (p, 2) or r.shape != (p, 2) or np.any(np.isinf(e)) \
                    or not np.all(same) or np.any(r < 0):
                raise ValueError(f"BeliefState: edges at level {lv} must be ({p}, 2), finite "
                                 "or NaN (not searched) in both arrays, resolutions >= 0")
            edges[float(lv)] = (e, r)
        put(self, "edges", edges)
        put(self, "pad_factor", float(self.pad_factor))

    # ------------------------------------------------------------------ what rules read
    @property
    def candidates(self) -> Array:
        """(k, p) the values of the particles the rule's set is taken from."""
        return self.particles if self.scored is None else self.particles[self.scored]

    @property
    def candidate_log_lik(self) -> Array:
        """(k,) their cumulative log-likelihoods."""
        return self.log_lik if self.scored is None else self.log_lik[self.scored]

    @cached_property
    def weights(self) -> Array:
        """(n,) normalised SMC weights of the population."""
        return normalised_weights(self.log_weights)

    @cached_property
    def spread(self) -> Array:
        """(p,) weighted population standard deviation of every column (physical units)."""
        return weighted_std(self.particles, self.weights)

    # ------------------------------------------------------------------ intervals
    def bounds(self) -> tuple[Array, Array]:
        """Lower and upper probabilities of the candidates, (k,) each (the rule's)."""
        return self.rule.bounds(self)

    def margin(self, level: float = 0.95, joint: bool = False) -> Array:
        """(p, 2) outward margins (below, above): ``pad_factor`` times the rule's margin."""
        m = self.rule.margin(self, float(level), joint=joint)
        return as_margin(self.pad_factor * np.asarray(m, dtype=np.float64),
                         self.particles.shape[1])

    def interval_array(self, level: float = 0.95, joint: bool = False) -> Array:
        """(p, 2) credal intervals ``(lo, hi)`` per column (physical units): the rule's extent
        padded by :meth:`margin` and clipped to the support. ``joint`` False: each column's
        marginal (profile) interval at ``level``; True: the projection of the joint credal
        set at ``level`` (the rule's ``extent``), never narrower than the marginal interval.
        Intervals are nested: at ``level`` they hold those at every lower level whose edges
        were searched (``edges``). Computed once per level and kind; every call returns a new
        array.

        Raises
        ------
        ValueError
            If ``level`` is not in (0, 1).
        """
        if not 0.0 < float(level) < 1.0:
            raise ValueError(f"level must be in (0, 1), got {level}")
        key = (float(level), bool(joint))
        if key not in self._cache:
            ext = np.asarray(self.rule.extent(self, key[0], joint=key[1]), dtype=np.float64)
            pad = self.margin(*key)
            sup = self.support
            lo = np.clip(ext[:, 0] - pad[:, 0], sup[:, 0], sup[:, 1])
            hi = np.clip(ext[:, 1] + pad[:, 1], sup[:, 0], sup[:, 1])
            if key[1]:  # the joint set's projection holds the marginal interval
                marginal = self.interval_array(key[0], False)
                lo, hi = np.minimum(lo, marginal[:, 0]), np.maximum(hi, marginal[:, 1])
            for lower in [lv for lv in self.edges if lv < key[0]]:
                # a lower level's region lies inside this one: so do its searched edges
                inner = self.interval_array(lower, key[1])
                lo, hi = np.minimum(lo, inner[:, 0]), np.maximum(hi, inner[:, 1])
            self._cache[key] = np.stack([lo, hi], axis=1)
        return self._cache[key].copy()

    def intervals(self, level: float = 0.95, joint: bool = False
                  ) -> dict[str, tuple[float, float]]:
        """Per-parameter credal intervals ``{name: (lo, hi)}`` in ``PARAMETER_NAMES`` order
        (for a state of the 11 parameters; ``joint`` as in :meth:`interval_array`)."""
        arr = self.interval_array(level, joint)
        return {name: (float(arr[i, 0]), float(arr[i, 1]))
                for i, name in enumerate(self._names())}

    def width_ratio_array(self, level: float = 0.95, joint: bool = False) -> Array:
        """(p,) interval width over the support's width (1 = nothing learned)."""
        arr = self.interval_array(level, joint)
        return (arr[:, 1] - arr[:, 0]) / (self.support[:, 1] - self.support[:, 0])

    def width_ratios(self, level: float = 0.95, joint: bool = False) -> dict[str, float]:
        """:meth:`width_ratio_array` per parameter name."""
        ratio = self.width_ratio_array(level, joint)
        return {name: float(ratio[i]) for i, name in enumerate(self._names())}

    def spread_ratios(self) -> Array:
        """(p,) :attr:`spread` over the support's width (the one-sigma extent of the cloud)."""
        return self.spread / (self.support[:, 1] - self.support[:, 0])

    def _names(self) -> tuple[str, ...]:
        if self.particles.shape[1] != len(PARAMETER_NAMES):
            raise ValueError("BeliefState: names exist only for the 11 parameters")
        return PARAMETER_NAMES

    # ------------------------------------------------------------------ derived states
    def reweighted(self, gain: Array, *, placement_weights: bool = True) -> BeliefState:
        """The belief after a per-particle log-likelihood gain, no resampling, no moves.

        Parameters
        ----------
        gain : (k,) log-likelihood gain of the candidates (the scored particles, or all).
        placement_weights : keep the SMC weights of the population (re-weighted by the gain,
            for a rule that allows maintenance; a rule that does not never weights its
            particles). False: the population is weighted by the gain alone (each particle
            not scored by the smallest gain of the scored ones), as if its SMC weights were
            equal; the planners' predictions use this.

        Returns
        -------
        A new state; the candidates' log-likelihoods gain ``gain``.
        """
        g = np.asarray(gain, dtype=np.float64)
        k = self.candidate_log_lik.shape[0]
        if g.shape != (k,) or not np.all(np.isfinite(g)):
            raise ValueError(f"reweighted: gain must be finite ({k},), got {g.shape}")
        ll = self.log_lik.copy()
        full = np.full(ll.shape, g.min())
        if self.scored is None:
            ll = ll + g
            full = g
        else:
            ll[self.scored] = ll[self.scored] + g
            full[self.scored] = g
        if not placement_weights:
            logw = full
        else:
            logw = self.log_weights + full if self.rule.maintain else self.log_weights
        return replace(self, log_lik=ll, log_weights=logw, edges={})

    def of(self, values: Array, support: Array, weak: NDArray[np.bool_] | None = None
           ) -> BeliefState:
        """The same belief over another per-particle quantity (e.g. ``mu m``).

        Parameters
        ----------
        values : (n, q) the quantity per particle.
        support : (q, 2) its prior range.
        weak : (q,) bool, its weakly identified columns (default none).
        """
        vals = np.asarray(values, dtype=np.float64)
        q = vals.shape[1] if vals.ndim == 2 else -1
        return replace(self, particles=vals, support=support, edges={},
                       weak=np.zeros(q, dtype=bool) if weak is None else weak)
