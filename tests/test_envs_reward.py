"""poke_gym.envs.reward and the env's reward options: the score written out by hand, the
env's width term against the info's width ratios, and the setting's errors."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

import poke_gym  # noqa: F401  (registers the env)
from poke_gym import PARAMETER_NAMES
from poke_gym.envs.reward import RATIO_FLOOR, belief_score, reward_weights

SMALL = {"n_particles": 16, "budget": 3, "object_family": "box"}


def test_belief_score_against_hand_sums():
    rng = np.random.default_rng(0)
    ratios = dict(zip(PARAMETER_NAMES, rng.uniform(0.05, 1.0, 11), strict=True))
    everything = reward_weights(None, "reward_parameters")
    assert belief_score(ratios, "width", everything) == sum(ratios.values())
    two = reward_weights({"mass": 2.0, "mu": 0.5}, "reward_parameters")
    assert two == (("mass", 2.0), ("mu", 0.5))
    assert math.isclose(belief_score(ratios, "log_volume", two),
                        2.0 * math.log(ratios["mass"]) + 0.5 * math.log(ratios["mu"]))
    names = reward_weights(["com_y", "mass"], "reward_parameters")  # parameter order
    assert names == (("mass", 1.0), ("com_y", 1.0))
    zero = dict(ratios, mass=0.0)
    assert belief_score(zero, "log_volume", names) == pytest.approx(
        math.log(RATIO_FLOOR) + math.log(ratios["com_y"]))


@pytest.mark.parametrize("value, word", [
    (["mass", "density"], "unknown parameters"), ({"mass": -1.0}, ">= 0"),
    ({"mass": float("nan")}, "finite"), ({"mass": 0.0}, "positive weight"),
    ("mass", "names"), ({"mass": "a"}, "number")])
def test_bad_reward_parameters_are_named(value, word):
    with pytest.raises(ValueError, match="reward_parameters") as err:
        gymnasium.make("UnknownObjectPoke-v0", reward_parameters=value, **SMALL)
    assert word in str(err.value)


def test_bad_reward_is_named():
    with pytest.raises(ValueError, match="reward must be one of"):
        gymnasium.make("UnknownObjectPoke-v0", reward="volume", **SMALL)


@pytest.mark.parametrize("reward", ["width", "log_volume"])
def test_width_term_is_the_decrease_of_the_chosen_score(reward):
    weights = {"mass": 1.0, "mu": 2.0, "com_x": 0.5}
    env = gymnasium.make("UnknownObjectPoke-v0", reward=reward, reward_parameters=weights,
                         **SMALL)
    _, info = env.reset(seed=4)

    def score(ratios):
        f = (lambda r: math.log(max(r, RATIO_FLOOR))) if reward == "log_volume" else float
        return sum(w * f(ratios[k]) for k, w in weights.items())

    before = score(info["width_ratios"])
    for action in (3, 12):
        _, r, _, _, info = env.step(action)
        after = score(info["width_ratios"])
        assert info["reward_terms"]["width"] == pytest.approx(before - after, abs=1e-12)
        assert r == sum(info["reward_terms"].values())
        before = after


def test_default_reward_is_the_summed_width_decrease():
    env = gymnasium.make("UnknownObjectPoke-v0", **SMALL)
    _, info = env.reset(seed=5)
    before = sum(info["width_ratios"].values())
    _, _, _, _, info = env.step(3)
    assert info["reward_terms"]["width"] == pytest.approx(
        before - sum(info["width_ratios"].values()), abs=1e-12)
