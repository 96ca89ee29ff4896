"""A new update rule is a subclass and one registration: it works in the filter, in the env and
in the planners.

The toy rule keeps a fixed-threshold set: every particle within ``drop`` of the best cumulative
log-likelihood, its range the interval (no margin). Oracles: that set's range computed here by
brute force from the filter's particles and log-likelihoods (and, for the planners, from the
what-if's), a fresh pass of the whole history, and the env's own info.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import poke_gym  # noqa: F401  (registers UnknownObjectPoke-v0)
from agents.heuristic import HeuristicAgent
from agents.prediction import PredictionConfig, predict_ratios, scored_particles
from agents.preview import predict_observations
from poke_gym import PARAMETER_NAMES
from poke_gym.belief.evidence import compute_evidence
from poke_gym.belief.filter import BoundedParticleFilter
from poke_gym.belief.rules import LogLikRule, available_rules, register_rule
from tests.test_belief_filter import _box, _pushes

SCREEN = PredictionConfig(n_representatives=2, behaviours=(0, 4, 19, 22, 36))


class FixedDropRule(LogLikRule):
    """The particles within ``drop`` of the best log-likelihood; their range, no margin."""

    name = "test_fixed_drop"

    def __init__(self, drop: float = 3.0) -> None:
        self.drop = float(drop)

    def _inside(self, belief):
        ll = belief.candidate_log_lik
        return ll >= ll.max() - self.drop

    def bounds(self, belief):
        inside = self._inside(belief)
        return np.zeros(inside.size), inside.astype(float)

    def extent(self, belief, level, joint=False):
        vals = belief.candidates[self._inside(belief)]
        return np.stack([vals.min(axis=0), vals.max(axis=0)], axis=1)

    def margin(self, belief, level, joint=False):
        return np.zeros(belief.particles.shape[1])

    def scoring_room(self, level):
        return 2.0 * self.drop


register_rule(FixedDropRule.name, FixedDropRule)


def brute_intervals(theta, log_lik, support, drop):
    """(11, 2): per parameter the smallest and largest value over the particles with
    ``l >= max l - drop``, clipped to the support."""
    out = np.empty((theta.shape[1], 2))
    for j in range(theta.shape[1]):
        vals = [theta[k, j] for k in range(len(log_lik)) if log_lik[k] >= log_lik.max() - drop]
        out[j] = (min(max(min(vals), support[j, 0]), support[j, 1]),
                  min(max(max(vals), support[j, 0]), support[j, 1]))
    return out


def test_a_registered_rule_runs_the_filter_with_maintenance():
    rng = np.random.default_rng(71)
    box = _box(rng)
    obs = _pushes(box, rng, 4)
    f = BoundedParticleFilter(box.prior(), 64, rule="test_fixed_drop", rule_options={"drop": 2.0},
                              rng=np.random.default_rng(72))
    assert "test_fixed_drop" in available_rules() and f.rule.drop == 2.0
    for o in obs:
        f.update(o)
        want = brute_intervals(f.particles, f.log_lik, f.prior.support(), 2.0)
        assert f.interval_array().tobytes() == want.tobytes()
    assert f.diagnostics()["moves"] > 0  # the particles were resampled and moved
    fresh = np.zeros(f.n_particles)  # the maintained log-likelihoods: a fresh history pass
    for t, o in enumerate(f.history):
        fresh += compute_evidence(o, f.coordinates, t, f.options["jitter"], f._length).log_lik_max
    np.testing.assert_allclose(f.log_lik, fresh, rtol=1e-9, atol=1e-9)
    inside = f.log_lik >= f.log_lik.max() - 2.0
    assert np.array_equal(f.upper, inside.astype(float)) and not f.lower.any()


def test_a_registered_rule_is_saved_and_loaded(tmp_path):
    rng = np.random.default_rng(73)
    box = _box(rng)
    obs = _pushes(box, rng, 3)
    f = BoundedParticleFilter(box.prior(), 32, rule="test_fixed_drop", rule_options={"drop": 1.5},
                              rng=np.random.default_rng(74))
    f.update(obs[0])
    f.save(tmp_path / "b.npz")
    g = BoundedParticleFilter.load(tmp_path / "b.npz")
    assert g.rule_name == "test_fixed_drop" and g.rule.drop == 1.5
    for o in obs[1:]:
        f.update(o)
        g.update(o)
    assert g.interval_array().tobytes() == f.interval_array().tobytes()
    assert np.array_equal(g.coordinates, f.coordinates)


def _env(filter_options, seed=5):
    env = gym.make("UnknownObjectPoke-v0", n_particles=32, object_family="box", budget=3,
                   filter_options=filter_options)
    env.reset(seed=seed)
    return env


def test_the_env_runs_a_registered_rule_named_in_filter_options():
    env = _env({"rule": "test_fixed_drop", "rule_options": {"drop": 2.0}})
    u = env.unwrapped
    assert isinstance(u.filter.rule, FixedDropRule) and u.filter.rule.drop == 2.0
    _, _, _, _, info = env.step(3)  # a push
    assert info["n_observations"] > 0
    want = brute_intervals(u.filter.particles, u.filter.log_lik, u.prior.support(), 2.0)
    got = np.array([info["intervals"][k] for k in PARAMETER_NAMES])
    assert got.tobytes() == want.tobytes()
    env.close()
    with pytest.raises(ValueError, match="nope"):
        gym.make("UnknownObjectPoke-v0", filter_options={"rule": "nope"})
    with pytest.raises(ValueError, match="test_fixed_drop"):
        gym.make("UnknownObjectPoke-v0",
                 filter_options={"rule": "test_fixed_drop", "rule_options": {"bogus": 1}})


def test_the_planners_predict_with_the_envs_rule():
    """The planners' what-if uses the env's rule: the current ratios are the toy rule's, and a
    predicted behaviour's ratios are the toy rule's set after the what-if's log-likelihoods
    (the particles within the rule's scoring room scored, the others given the least gain)."""
    env = _env({"rule": "test_fixed_drop", "rule_options": {"drop": 2.0}})
    env.step(3)
    u = env.unwrapped
    sup = u.prior.support()
    width = sup[:, 1] - sup[:, 0]
    table = predict_ratios(u, SCREEN)
    now = brute_intervals(u.filter.particles, u.filter.log_lik, sup, 2.0)
    assert table.current.tobytes() == ((now[:, 1] - now[:, 0]) / width).tobytes()
    pred = predict_observations(u, u.filter.particles[table.representatives], [0, 4, 19, 22, 36],
                                SCREEN)
    checked = 0
    scored = scored_particles(u.filter, SCREEN.level, SCREEN.max_particles)  # as the table's
    assert scored.size < u.filter.particles.shape[0]  # some particles lie beyond the room
    for (b, j), obs in pred.observations.items():
        if obs:
            after = u.filter.what_if(obs, scored=scored, placement_weights=False)
            iv = brute_intervals(u.filter.particles, after.log_lik, sup, 2.0)
            np.testing.assert_array_equal(table.ratios[b, j], (iv[:, 1] - iv[:, 0]) / width)
            checked += 1
    assert checked > 0 and np.abs(table.ratios - table.current).max() > 0.1
    agent = HeuristicAgent(config=SCREEN)
    agent.reset(env, seed=0)
    assert 0 <= agent.act(None, {}) < 47
    env.close()


def test_the_planners_predict_with_a_rule_that_keeps_evidence_state():
    """A rule with per-particle evidence state (interval_kappa) is not replaced by the default
    rule in the planners: its what-if folds the observations into a copy of it."""
    env = _env({"rule": "interval_kappa"})
    env.step(3)
    u = env.unwrapped
    table = predict_ratios(u, SCREEN)
    own = np.array([u.filter.width_ratios()[k] for k in PARAMETER_NAMES])
    assert table.current.tobytes() == own.tobytes()  # no maintenance: equal SMC weights
    assert table.n_obs.sum() > 0 and np.abs(table.ratios - table.current).max() > 0.1
    with pytest.raises(ValueError, match="every particle"):
        u.filter.what_if(scored=np.arange(4))
    env.close()
