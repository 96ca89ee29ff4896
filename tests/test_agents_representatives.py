"""The representatives a decision simulates (agents/representatives.py).

Oracles: brute force over the likelihood region (chi2_11(0.95) = 19.675...), orders written
by hand, and the env's own rest (the true parameters leave the resting object at rest).
"""

from __future__ import annotations

import numpy as np
import pytest

from agents.preview import push_preview
from agents.representatives import choose_representatives, representatives, rest_pool
from poke_gym import PARAMETER_NAMES
from training.evaluate import make_poke_env


def test_representatives_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(20):
        n = int(rng.integers(5, 60))
        ll = -rng.exponential(10.0, size=n)
        th = rng.normal(size=(n, 11))
        idx = representatives(ll, th, 5)
        assert idx[0] == int(np.argmax(ll))
        assert len(set(idx.tolist())) == idx.size == min(5, n)
        region = [i for i in range(n) if -2 * (ll[i] - ll.max()) <= 19.675137572682495]
        lo_mass = min(region, key=lambda i: (th[i, 0], i))
        assert lo_mass in idx.tolist()


def test_rest_pool_groups_by_hand():
    ll = np.array([0.0, -1.0, -2.0, -50.0, -0.5])
    th = np.zeros((5, 11))
    th[:, 0] = [1.0, 0.2, 3.0, 0.1, 2.0]     # mass; particle 3 is outside the region
    th[:, 4] = [0.5, 0.9, 0.1, 0.05, 0.3]    # mu
    got = rest_pool(ll, th, size=1)
    # best (0), lowest mass in the region (1), highest (2), lowest mu (2), highest mu (1)
    assert got.tolist() == [0, 1, 2]
    assert 3 not in rest_pool(ll, th, size=4).tolist()


def test_representatives_of_a_subset_use_the_beliefs_region():
    """Extremes come from the whole belief's likelihood region, not the subset's own
    (0.5 chi2_11(0.95) = 9.84): index 0 is plausible within the subset only."""
    ll = np.array([-10.0, -1.0, -2.0])
    theta = np.zeros((3, 11))
    theta[:, 0] = [5.0, 1.0, 2.0]  # mass
    theta[:, 4] = [0.5, 0.5, 0.5]
    assert list(representatives(ll, theta, 2)) == [1, 0]  # the subset's own region
    assert list(representatives(ll, theta, 2, ll_max=0.0)) == [1, 2]
    # no subset particle in the belief's region: the plausibility order alone
    assert list(representatives(ll - 50.0, theta, 3, ll_max=0.0)) == [1, 2, 0]


def test_rest_pool_refuses_silent_defaults():
    with pytest.raises(ValueError, match="size"):
        rest_pool(np.zeros(4), np.zeros((4, 11)), size=0)


def test_rest_check_drops_a_particle_that_falls_over():
    """The most plausible particle puts the centre of mass beyond the object's side: the rest
    check drops it (it falls over), without the check it comes first."""
    env = make_poke_env("box-0", n_particles=32, experiments=2)
    _, info = env.reset(seed=1)
    truth = np.array([info["truth"][k] for k in PARAMETER_NAMES])
    lo, hi = (np.asarray(b) for b in info["geometry"]["com_box"])
    outside = truth.copy()
    outside[1] = hi[0] + 0.5 * (hi[0] - lo[0])
    outside[3] = hi[2]
    theta = np.stack([outside, truth, truth])
    ll = np.array([0.0, -1.0, -2.0])
    without, steps, _ = choose_representatives(ll, theta, 2, 0.95)
    assert without.tolist()[0] == 0 and steps == 0
    preview = push_preview(env.unwrapped)
    with_check, steps, _ = choose_representatives(ll, theta, 2, 0.95, preview, rest_steps=50)
    assert with_check.tolist() == [1, 2] and steps == 3 * 50
    env.close()
