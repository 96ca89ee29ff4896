"""SMC pieces of the bounded particle filter (poke_gym.belief.smc).

Oracles: Kish's formula and the systematic-resampling count bounds (brute force), bisection
checked by re-evaluating the ESS on both sides, Monte Carlo moments of a known target for the
Metropolis kernel, and brute force over draws for the differential-evolution partners.
"""

from __future__ import annotations

import numpy as np
import pytest

from poke_gym.belief.smc import (
    RandomWalkKernel,
    de_partners,
    effective_sample_size,
    next_increment,
    systematic_resample,
)


def test_ess_resampling_and_tempering_step():
    rng = np.random.default_rng(30)
    lw = rng.normal(size=200) * 2
    w = np.exp(lw - lw.max())
    w /= w.sum()
    assert effective_sample_size(lw) == pytest.approx(1 / np.sum(w**2))
    idx = systematic_resample(lw, rng)
    counts = np.bincount(idx, minlength=200)
    assert np.all(counts >= np.floor(200 * w) - 1e-9) and np.all(counts <= np.ceil(200 * w))
    delta = rng.normal(size=200) * 30
    step = next_increment(np.zeros(200), delta, 1.0, 100.0)
    assert effective_sample_size(step * delta) >= 100.0
    assert effective_sample_size((step + 1e-6) * delta) < 100.0 + 1e-6
    assert next_increment(np.zeros(200), delta * 1e-6, 1.0, 100.0) == 1.0


def test_random_walk_kernel_leaves_target_invariant():
    """Monte Carlo oracle: Gaussian target truncated to a box, known moments."""
    rng = np.random.default_rng(31)
    mean, sd = np.array([0.3, -0.2]), np.array([0.5, 0.2])

    def log_t(z):
        return -0.5 * np.sum(((z - mean) / sd) ** 2, axis=1)

    def inside(z):
        return np.all(np.abs(z) < 5.0, axis=1)

    z = mean + sd * rng.normal(size=(4000, 2))  # exact draws (the box clips nothing here)
    kern = RandomWalkKernel(scale=1.0, floor=np.full(2, 1e-3))
    t = log_t(z)
    for _ in range(20):
        z, t, _, _ = kern.sweep(z, t, lambda zz, thr: log_t(zz), inside, rng)
    np.testing.assert_allclose(z.mean(axis=0), mean, atol=0.05)
    np.testing.assert_allclose(z.std(axis=0), sd, rtol=0.08)
    assert 0.05 < kern.last_acceptance < 0.9


def test_de_partners_exclude_the_particle_and_each_other():
    """Brute force over draws: partners differ from the particle and from each other, and
    every other particle is reachable as either partner (uniform offsets)."""
    rng = np.random.default_rng(80)
    for n in (3, 4, 17):
        seen_a, seen_b = np.zeros((n, n), bool), np.zeros((n, n), bool)
        for _ in range(300):
            a, b = de_partners(n, rng)
            i = np.arange(n)
            assert np.all(a != i) and np.all(b != i) and np.all(a != b)
            seen_a[i, a] = True
            seen_b[i, b] = True
        off_diag = ~np.eye(n, dtype=bool)
        assert np.array_equal(seen_a, off_diag) and np.array_equal(seen_b, off_diag)
    with pytest.raises(ValueError, match="3 particles"):
        de_partners(2, rng)


def test_partial_sweeps_move_only_the_active_particles_and_keep_the_target():
    """A sweep restricted to a random subset (drawn independently of the values) leaves the
    others untouched, reports the subset's acceptance, and still leaves the target invariant
    (Monte Carlo oracle as above)."""
    rng = np.random.default_rng(32)
    mean, sd = np.array([0.3, -0.2]), np.array([0.5, 0.2])

    def log_t(z):
        return -0.5 * np.sum(((z - mean) / sd) ** 2, axis=1)

    z = mean + sd * rng.normal(size=(4000, 2))
    kern = RandomWalkKernel(scale=1.0, floor=np.full(2, 1e-3))
    t = log_t(z)
    for _ in range(60):
        active = np.zeros(4000, dtype=bool)
        active[rng.choice(4000, 1000, replace=False)] = True
        z_new, t, acc, _ = kern.sweep(z, t, lambda zz, thr: log_t(zz),
                                      lambda zz, a=active: np.all(np.abs(zz) < 5.0, axis=1) & a,
                                      rng, active=active)
        assert np.array_equal(z_new[~active], z[~active]) and not np.any(acc[~active])
        assert kern.last_acceptance == pytest.approx(acc[active].mean())
        assert np.mean(np.any(z_new[active] != z[active], axis=1)) > 0.05
        z = z_new
    np.testing.assert_allclose(z.mean(axis=0), mean, atol=0.05)
    np.testing.assert_allclose(z.std(axis=0), sd, rtol=0.08)
