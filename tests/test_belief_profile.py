"""The marginal intervals' edge search (poke_gym.belief.profile) against an analytic profile.

For a Gaussian log-likelihood ``l(z) = -(z - m)^T S^-1 (z - m) / 2`` the profile region of
coordinate ``j`` at level ``L`` is ``m_j +- sqrt(chi2_1(L) S_jj)`` exactly; the searched edge
points must never pass the region the search itself defines (each is a point of it), must
reach the true projection closely, and with their resolution margin cover it.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from poke_gym import PARAMETER_NAMES
from poke_gym.belief.particles import N_PARAMS
from poke_gym.belief.profile import ProfileSearch

SEARCHED = ("mass", "com_x", "com_y", "com_z", "mu")  # coordinate-aligned: z_j -> theta_j
Z_INDEX = {"mass": 0, "com_x": 1, "com_y": 2, "com_z": 3, "mu": 4}


def _gaussian(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    m = np.concatenate([[np.log(0.8)], rng.uniform(-0.02, 0.02, 3), [np.log(0.4)],
                        np.log(rng.uniform(0.02, 0.05, 3)), rng.uniform(-0.005, 0.005, 3)])
    a = rng.standard_normal((N_PARAMS, N_PARAMS)) * 0.01
    a[:, :5] *= 3.0  # correlated, a ridge through the searched coordinates
    cov = a @ a.T + np.diag(np.full(N_PARAMS, 1e-6))
    return m, cov


def _score(m: np.ndarray, prec: np.ndarray, calls: list[int]):
    def score(zv: np.ndarray, thr: np.ndarray):
        d = zv - m
        ll = -0.5 * np.einsum("ki,ij,kj->k", d, prec, d)
        calls.append(zv.shape[0])
        return ll, ll > thr
    return score


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_edges_lie_in_the_region_and_with_their_margin_cover_its_projection(seed):
    m, cov = _gaussian(seed)
    prec = np.linalg.inv(cov)
    rng = np.random.default_rng(10 + seed)
    z = rng.multivariate_normal(m, cov, size=128)
    d = z - m
    ll = -0.5 * np.einsum("ki,ij,kj->k", d, prec, d)
    level, c = 0.95, chi2.ppf(0.95, 1)
    mask = np.array([n in SEARCHED for n in PARAMETER_NAMES])
    for its in (10, 40):
        search = ProfileSearch((level,), iterations=its, batch=8, parameters=mask, seed=seed)
        search.advance(_score(m, prec, []), z, ll, np.full(N_PARAMS, 1e-6))
        edges, res = search.edges(level), search.resolution(level)
        assert np.all(np.isnan(edges[~mask])) and not np.any(np.isnan(edges[mask]))
        assert np.all(np.isnan(res[~mask])) and np.all(res[mask] >= 0)
        # the search's threshold uses the best log-likelihood it found (<= the true 0): its
        # region, and so its points, may reach past the true one; never past its own
        best = -0.5 * float(np.min(np.einsum("ki,ij,kj->k", d, prec, d)))
        own = np.sqrt((c - 2.0 * min(best, 0.0)) * np.diag(cov)) + 1e-12
        half = np.sqrt(c * np.diag(cov))
        for name in SEARCHED:
            j, k = PARAMETER_NAMES.index(name), Z_INDEX[name]
            lo, hi = edges[j]
            wide = (lo - res[j, 0], hi + res[j, 1])
            if name in ("mass", "mu"):  # log coordinates
                lo, hi, wide = np.log(lo), np.log(hi), np.log(wide)
            assert m[k] - own[k] <= lo and hi <= m[k] + own[k], (its, name)
            if its == 10:  # under way: past 80% of the projection's ends
                assert lo <= m[k] - 0.8 * half[k] and hi >= m[k] + 0.8 * half[k], name
            else:  # converged: within 10%, and the resolution margin covers the rest
                assert lo <= m[k] - 0.9 * half[k] and hi >= m[k] + 0.9 * half[k], name
                assert wide[0] <= m[k] - half[k] and wide[1] >= m[k] + half[k], name


def test_state_round_trip_continues_identically():
    m, cov = _gaussian(3)
    prec = np.linalg.inv(cov)
    z = np.random.default_rng(4).multivariate_normal(m, cov, size=64)
    d = z - m
    ll = -0.5 * np.einsum("ki,ij,kj->k", d, prec, d)
    a = ProfileSearch((0.8, 0.95), iterations=3, batch=4, seed=7)
    score = _score(m, prec, [])
    a.advance(score, z, ll, np.full(N_PARAMS, 1e-6))
    b = ProfileSearch((0.8, 0.95), iterations=3, batch=4, seed=99)
    b.load_state_dict(a.state_dict())
    a.advance(score, z, ll, np.full(N_PARAMS, 1e-6))
    b.advance(score, z, ll, np.full(N_PARAMS, 1e-6))
    for lv in (0.8, 0.95):
        assert np.array_equal(a.edges(lv), b.edges(lv))


def test_levels_are_searched_independently():
    """The edges at 0.95 do not depend on which other levels are searched."""
    m, cov = _gaussian(5)
    prec = np.linalg.inv(cov)
    z = np.random.default_rng(6).multivariate_normal(m, cov, size=64)
    d = z - m
    ll = -0.5 * np.einsum("ki,ij,kj->k", d, prec, d)
    one = ProfileSearch((0.95,), iterations=4, batch=4, seed=1)
    two = ProfileSearch((0.5, 0.95), iterations=4, batch=4, seed=1)
    for s in (one, two):
        s.advance(_score(m, prec, []), z, ll, np.full(N_PARAMS, 1e-6))
    assert np.array_equal(one.edges(0.95), two.edges(0.95))


@pytest.mark.parametrize("kw, word", [({"levels": (1.0,)}, "levels"),
                                      ({"iterations": -1}, "iterations"),
                                      ({"parameters": np.zeros(11, bool)}, "parameters")])
def test_bad_settings_are_refused(kw, word):
    args = {"levels": (0.95,), "iterations": 1, "batch": 2, **kw}
    with pytest.raises(ValueError, match=word):
        ProfileSearch(**args)


def test_a_proposal_beyond_the_float_range_leaves_the_margins_finite():
    """A far edge proposal can overflow ``to_physical`` (a value of inf); the resolution is
    the span of the proposals that have a value. Env seed 62 with halved floors, no friction
    widening and no cap makes such a proposal at its first experiment (an infinite
    resolution makes the step raise "pad: margins must be finite")."""
    import gymnasium

    import poke_gym  # noqa: F401  (registers the env)
    from poke_gym.envs.experiment import ExperimentConfig

    levels = (0.5, 0.8, 0.9, 0.95, 0.99)
    env = gymnasium.make("UnknownObjectPoke-v0", n_particles=128, budget=2,
                         experiment=ExperimentConfig(force_floor=0.05, accel_floor=0.05,
                                                     alpha_floor=0.5, friction_tolerance=0.0,
                                                     d2_cap=float("inf")),
                         filter_options={"profile_levels": levels})
    env.reset(seed=62)
    env.step(int(np.random.default_rng(62).integers(env.action_space.n)))
    belief = env.unwrapped.filter.belief()
    for lv in levels:
        assert np.all(np.isfinite(belief.margin(lv))) and np.all(belief.margin(lv) >= 0)
