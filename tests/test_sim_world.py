"""``PokeWorld`` owns its copies and pickles: both continue bit-identically and independently."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from poke_gym import PARAMETER_NAMES
from poke_gym.sim import BehaviourResult, PokeWorld, random_object
from poke_gym.sim.rollout import set_params

_STREAMS = ("times", "marker_pos", "marker_quat", "tip_pos", "tip_force", "true_marker_pos",
            "controls")


def _same(a: BehaviourResult, b: BehaviourResult) -> None:
    for key in _STREAMS:
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)


@pytest.fixture(scope="module")
def world() -> PokeWorld:
    rng = np.random.default_rng(3)
    w = PokeWorld(random_object(rng, "box"), rng)
    w.run_behaviour(1)  # mid-episode: moved object, advanced generator, warm start set
    return w


def test_copy_continues_identically_and_leaves_the_original_alone(world):
    state, rng_state = world.get_state(), copy.deepcopy(world.rng.bit_generator.state)
    clone = world.copy()
    assert clone.model is not world.model and clone.data is not world.data
    assert clone.rng is not world.rng
    first = clone.run_behaviour(5)
    np.testing.assert_array_equal(world.get_state(), state)  # running the copy moved nothing
    assert world.rng.bit_generator.state == rng_state
    again = world.copy().run_behaviour(5)
    _same(first, again)


def test_copy_with_another_model(world):
    model = copy.copy(world.model)
    theta = np.array([world.truth()[k] for k in PARAMETER_NAMES])
    theta[0] *= 2.0
    set_params(model, world.index, theta)
    heavy = world.copy(model)
    assert heavy.model is model
    assert heavy.truth()["mass"] == pytest.approx(2.0 * world.truth()["mass"])
    assert world.truth()["mass"] == pytest.approx(theta[0] / 2.0)


def test_pickle_continues_identically_and_keeps_a_shared_generator(world):
    holder = {"rng": world.rng, "world": world}  # as the env holds its world's generator
    back = pickle.loads(pickle.dumps(holder))
    assert back["world"].rng is back["rng"]
    np.testing.assert_array_equal(back["world"].get_state(), world.get_state())
    _same(world.copy().run_behaviour(30), back["world"].run_behaviour(30))
    assert back["world"].truth() == world.truth()
