"""The default update rule: the likelihood-based belief function.

Each particle accumulates its profile log-likelihood ``l_k = sum_t log L_max(o_t | k)``. The
belief is the consonant belief function whose contour is the relative likelihood
``pi_k = exp(l_k - max_j l_j)`` (Shafer 1976; Wasserman 1990; Denoeux 2014): the upper
probability of ``{k}`` is ``pi_k``, its lower probability ``1 - max_{j != k} pi_j`` (zero unless
``k`` is the unique maximiser). A parameter's marginal credal interval (``joint=False``, the
filter's default) outer-bounds the projection of the profile-likelihood (Wilks) region
``-2 (l_k - l_max) <= chi2_1(level)``: the range of the particles in that region, joined with
the edge points the profile search found in it (``belief.edges``,
:class:`~poke_gym.belief.profile.ProfileSearch`), padded outward by the larger of the local
particle spacing at the region's edges (:func:`edge_spacing`) and the search's resolution
there (for a parameter not searched, a floor in population standard deviations instead:
:func:`spacing_margin`). The joint interval (``joint=True``) is built the same way on the
joint region ``chi2_{region_dof}(level)``, with the floor. Both are clipped to the prior's
support (docs/calibration.md). Their coverage is measured (``benchmarks.calibration``,
``benchmarks.filter_study``, ``benchmarks.env_coverage``, ``training.fit_log``), not assumed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.chi2 import chi2_quantile
from poke_gym.belief.rules.base import LogLikRule

if TYPE_CHECKING:
    from poke_gym.belief.state import BeliefState

__all__ = ["LikelihoodRule", "edge_spacing", "possibility_bounds", "spacing_margin",
           "wilks_region"]


def possibility_bounds(
    log_lik: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lower and upper probabilities of the singletons under the possibility measure.

    Parameters
    ----------
    log_lik : (n,) cumulative log-likelihoods (finite).

    Returns
    -------
    lower, upper : (n,) each; ``upper = exp(l - max l)`` and
    ``lower_k = 1 - max_{j != k} upper_j``.
    """
    ll = np.asarray(log_lik, dtype=np.float64)
    if ll.ndim != 1 or ll.size == 0 or not np.all(np.isfinite(ll)):
        raise ValueError("possibility_bounds: need a non-empty finite (n,) array")
    upper = np.exp(ll - ll.max())
    if ll.size == 1:
        return np.ones(1), upper
    order = np.argsort(-upper, kind="stable")
    first, second = upper[order[0]], upper[order[1]]
    max_other = np.full(ll.size, first)
    max_other[order[0]] = second
    lower = np.clip(1.0 - max_other, 0.0, 1.0)
    return lower, upper


def wilks_region(
    log_lik: NDArray[np.float64], level: float, min_count: int = 1, slack: float = 0.0
) -> NDArray[np.bool_]:
    """Particles inside the likelihood-ratio region ``-2 (l - l_max) <= chi2_1(level)``.

    Parameters
    ----------
    log_lik : (n,) cumulative log-likelihoods.
    level : in (0, 1).
    min_count : if fewer particles qualify, the ``min_count`` best are taken instead (a
        larger set: the outer side).
    slack : added to ``chi2_1(level)`` (>= 0, a larger set).

    Returns
    -------
    (n,) bool mask.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    ll = np.asarray(log_lik, dtype=np.float64)
    thr = 0.5 * (chi2_quantile(level, 1) + float(slack))
    mask = ll >= ll.max() - thr
    k = min(int(min_count), ll.size)
    if mask.sum() < k:
        mask = np.zeros(ll.size, dtype=bool)
        mask[np.argsort(-ll, kind="stable")[:k]] = True
    return mask


def edge_spacing(values: NDArray[np.float64], k: int = 3) -> NDArray[np.float64]:
    """Local particle spacing at both ends of each coordinate of a particle set.

    For each column, the mean of the ``k`` outermost gaps between its distinct sorted values:
    ``(x_(k+1) - x_(1)) / k`` below and ``(x_(m) - x_(m-k)) / k`` above (``k`` shrinks to
    the number of gaps when fewer values are distinct). It estimates how far the set's true
    edge lies beyond its outermost particle: for particles spread over a region, the gap
    from the last particle to the edge is of the order of the last spacings.

    Parameters
    ----------
    values : (n, p) the set's parameter values.
    k : number of outermost gaps averaged (>= 1).

    Returns
    -------
    (p, 2) spacings below and above (0 for a column with one distinct value).
    """
    vals = np.asarray(values, dtype=np.float64)
    if vals.ndim != 2 or vals.shape[0] == 0 or not np.all(np.isfinite(vals)):
        raise ValueError("edge_spacing: need a non-empty finite (n, p) array")
    if int(k) < 1:
        raise ValueError(f"edge_spacing: k must be >= 1, got {k}")
    out = np.zeros((vals.shape[1], 2))
    for j in range(vals.shape[1]):
        u = np.unique(vals[:, j])
        kk = min(int(k), u.size - 1)
        if kk >= 1:
            out[j] = ((u[kk] - u[0]) / kk, (u[-1] - u[-1 - kk]) / kk)
    return out


def spacing_margin(inside: NDArray[np.float64], std: NDArray[np.float64], edge_gaps: int,
                   edge_factor: float, sd_floor: float | NDArray[np.float64]
                   ) -> NDArray[np.float64]:
    """The likelihood rule's margin: per side the larger of ``edge_factor`` times the
    :func:`edge_spacing` of the region's values ``inside`` (k, p) and ``sd_floor`` (scalar or
    (p,)) times the population standard deviations ``std`` (p,). Returns (p, 2)."""
    floor = np.broadcast_to(np.asarray(sd_floor, dtype=np.float64), std.shape) * std
    return np.maximum(edge_factor * edge_spacing(inside, edge_gaps), floor[:, None])


class LikelihoodRule(LogLikRule):
    """Relative profile likelihood as a possibility distribution over the particles.

    Parameters
    ----------
    min_region : minimum number of particles the Wilks region is taken to contain (the best
        ones are added when fewer qualify).
    region_dof : the joint credal set (``joint=True``) is the region
        ``-2 (l - l_max) <= chi2_{region_dof}(level)`` (default 11, the number of
        parameters), a superset of the Wilks region of the marginal intervals
        (``chi2_1``); its projection is never narrower than a marginal interval.
    slack : further room added to that threshold (>= 0).
    edge_gaps, edge_factor, sd_floor, weak_sd_floor : the margin (:meth:`margin`) per side is
        the larger of ``edge_factor`` times the :func:`edge_spacing` of the region's particles
        over their ``edge_gaps`` outermost gaps and a floor of ``sd_floor`` weighted population
        standard deviations (``weak_sd_floor`` for the coordinates marked weak: the filter marks
        the inertia terms); for a marginal interval whose edge was searched, the search's
        resolution takes the floor's place. The spacing covers the gap between the region's
        outermost particle and its edge where the particles fill the region; where the data
        identify a coordinate weakly the likelihood region reaches past the particle cloud (the
        particles follow the prior there), which the floor covers.
        Measured in docs/filter_rules.md, "The interval margin" (on the joint region, before
        the edge search): 0.5 sd sufficed for mass, mu and the COM in every study; the
        inertia terms needed 3 sd (synthetic study: ixy covered in 66% of 50 seeds with 0.5
        sd, 94% with 3 sd).
    """

    name = "likelihood"
    maintain = True

    def __init__(self, min_region: int = 8, region_dof: int = 11, slack: float = 0.0,
                 edge_gaps: int = 3, edge_factor: float = 2.0, sd_floor: float = 0.5,
                 weak_sd_floor: float = 3.0) -> None:
        if int(min_region) < 1:
            raise ValueError("LikelihoodRule: min_region must be >= 1")
        if int(region_dof) < 1:
            raise ValueError("LikelihoodRule: region_dof must be >= 1")
        if not (np.isfinite(slack) and slack >= 0):
            raise ValueError("LikelihoodRule: slack must be finite and >= 0")
        if int(edge_gaps) < 1:
            raise ValueError("LikelihoodRule: edge_gaps must be >= 1")
        for key, val in (("edge_factor", edge_factor), ("sd_floor", sd_floor),
                         ("weak_sd_floor", weak_sd_floor)):
            if not (np.isfinite(val) and val >= 0):
                raise ValueError(f"LikelihoodRule: {key} must be finite and >= 0")
        self.min_region = int(min_region)
        self.slack = float(slack)
        self.region_dof = int(region_dof)
        self.edge_gaps = int(edge_gaps)
        self.edge_factor = float(edge_factor)
        self.sd_floor = float(sd_floor)
        self.weak_sd_floor = float(weak_sd_floor)

    def bounds(self, belief: BeliefState) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return possibility_bounds(belief.candidate_log_lik)

    def region_mask(self, log_lik: NDArray[np.float64], level: float, joint: bool = True
                    ) -> NDArray[np.bool_]:
        """(k,) the particles whose range bounds the intervals (``log_lik`` (k,) their
        cumulative log-likelihoods), at least ``min_region`` of them: for the joint set
        ``-2 (l - l_max) <= chi2_{region_dof}(level) + slack``, for the marginal intervals
        the profile region ``-2 (l - l_max) <= chi2_1(level) + slack``."""
        extra = float(chi2_quantile(level, self.region_dof) - chi2_quantile(level, 1)) if joint \
            else 0.0
        return wilks_region(log_lik, level, self.min_region, self.slack + extra)

    def extent(self, belief: BeliefState, level: float, joint: bool = False
               ) -> NDArray[np.float64]:
        """(p, 2) the range of the region's particles (:meth:`region_mask`), joined with the
        searched edge points of the profile region at ``level`` (``belief.edges``,
        :class:`~poke_gym.belief.profile.ProfileSearch`): points of the marginal region, so of
        the joint one too (the joint set's projection then contains the marginal interval).
        For the marginal intervals, the columns of :meth:`joint_columns` take the joint
        region's range."""
        inside = belief.candidates[self.region_mask(belief.candidate_log_lik, level, joint)]
        out = np.stack([inside.min(axis=0), inside.max(axis=0)], axis=1)
        edges = belief.edges.get(float(level))
        if edges is not None:  # (NaN where a parameter was not searched)
            out[:, 0] = np.fmin(out[:, 0], edges[0][:, 0])
            out[:, 1] = np.fmax(out[:, 1], edges[0][:, 1])
        wide = self.joint_columns(belief, level) if not joint else None
        if wide is not None and wide.any():
            out[wide] = self.extent(belief, level, joint=True)[wide]
        return out

    def joint_columns(self, belief: BeliefState, level: float) -> NDArray[np.bool_]:
        """(p,) the columns whose marginal interval at ``level`` is the joint one: those
        marked weak (the inertia terms) whose edges were not searched at ``level``. The
        particles of the profile region do not resolve such a column's profile (measured:
        the synthetic study's marginal inertia intervals from those particles held the truth
        in 0.78-1.00 of 50 seeds at 95%, docs/filter_rules.md); the joint region's
        projection holds the profile region's (R_1 lies in R_11), so it errs wide."""
        weak = np.asarray(belief.weak, dtype=bool)
        edges = belief.edges.get(float(level))
        if edges is None:
            return weak
        return weak & np.isnan(edges[1]).all(axis=1)

    def margin(self, belief: BeliefState, level: float, joint: bool = False
               ) -> NDArray[np.float64]:
        """(p, 2) per side the larger of ``edge_factor`` times the :func:`edge_spacing` of
        the region's particles and, for the joint set and the marginal intervals of the
        parameters not searched, ``sd_floor`` (``weak_sd_floor`` where ``belief.weak``)
        weighted population standard deviations; for the marginal intervals of the searched
        parameters, the edge search's resolution
        (:meth:`~poke_gym.belief.profile.ProfileSearch.resolution`, the extent of its last
        step at each edge) instead of the floor; the columns of :meth:`joint_columns` take
        the joint set's margin."""
        inside = belief.candidates[self.region_mask(belief.candidate_log_lik, level, joint)]
        floor = spacing_margin(inside, belief.spread, self.edge_gaps, self.edge_factor,
                               self.sd_floors(belief.weak))
        if joint:
            return floor
        wide = self.joint_columns(belief, level)
        if wide.any():
            floor[wide] = self.margin(belief, level, joint=True)[wide]
        edges = belief.edges.get(float(level))
        if edges is None:
            return floor
        spacing = self.edge_factor * edge_spacing(inside, self.edge_gaps)
        searched = ~np.isnan(edges[1])
        return np.where(searched, np.fmax(spacing, edges[1]), floor)

    def sd_floors(self, weak: NDArray[np.bool_]) -> NDArray[np.float64]:
        """(p,) the margin's floor per column, in population standard deviations, for the
        (p,) weakly identified columns ``weak``."""
        weak = np.asarray(weak, dtype=bool)
        return np.where(weak, self.weak_sd_floor, np.full(weak.shape, self.sd_floor))

    def scoring_room(self, level: float) -> float:
        """``chi2_{region_dof}(level)``: twice the region's log-likelihood threshold (a
        particle that far below the best rarely enters the region after more data unless
        the best ones lose a lot)."""
        return chi2_quantile(level, self.region_dof)

    def diagnostics(self, belief: BeliefState) -> dict[str, float]:
        ll = belief.candidate_log_lik
        mask = wilks_region(ll, 0.95, 1)
        return {"max_log_lik": float(ll.max()), "region_size": float(mask.sum())}
