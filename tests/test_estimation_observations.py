"""The matched force: the force averaged with the acceleration fit's own kernel.

Oracles: the Peano kernel identity checked with scipy's adaptive quadrature, and a force
stream built from Newton's law on a known motion (the fit's acceleration then balances the
matched force, not the sample's).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from poke_gym.estimation import build_observations, estimate_kinematics
from poke_gym.estimation.kinematics import fit_filters
from poke_gym.estimation.observations import matched_weights


def _times(rng: np.random.Generator, n: int, dt: float = 0.01) -> np.ndarray:
    return np.cumsum(rng.uniform(0.7 * dt, 1.3 * dt, n))


@pytest.mark.parametrize("degree", [2, 3])
@pytest.mark.parametrize("row", [10, 3])  # centred and shifted (record-edge) windows
def test_fit_is_the_peano_kernel_average_of_the_second_derivative(degree, row):
    """sum_i c_i x(t_i) == integral of K(s) x''(s) ds, K from the weights' construction."""
    rng = np.random.default_rng(7)
    t = _times(rng, 21)
    _, filt = fit_filters(t, 10, degree)
    c, t0 = filt[row, 2], t[row]

    def kernel(s: float) -> float:
        d = t - s
        return float(c @ (np.clip(d, 0, None) if s >= t0 else np.clip(-d, 0, None)))

    for omega, phase in ((5.0, 0.3), (20.0, 1.1), (37.0, -0.4)):
        x = np.sin(omega * t + phase)
        integral = quad(lambda s, om=omega, ph=phase: kernel(s) * -om ** 2 * np.sin(om * s + ph),
                        t[0], t[-1], points=list(t), limit=200)[0]
        assert c @ x == pytest.approx(integral, rel=1e-6, abs=1e-8)
        # the discrete weights: a convex combination close to the same integral; a kernel
        # that goes negative (a cubic fit's rows, here the shifted one) is refused
        if min(kernel(s) for s in t) < -1e-9 * max(kernel(s) for s in t):
            assert degree == 3
            with pytest.raises(ValueError, match="not non-negative"):
                matched_weights(t, c, t0)
            continue
        w = matched_weights(t, c, t0)
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
        assert w @ (-omega ** 2 * np.sin(omega * t + phase)) == pytest.approx(
            integral, rel=0.02, abs=0.02 * omega ** 2)


def test_matched_weights_reject_a_filter_without_mass():
    t = np.arange(5) * 0.01
    with pytest.raises(ValueError, match="not non-negative"):
        matched_weights(t, np.zeros(5), t[2])


def test_matched_force_balances_the_fitted_acceleration():
    """Force = m a(t) + const on a chattering motion: the matched force minus m a_fit is the
    constant to a few per cent of the chatter, the raw sample's is off by the chatter."""
    rng = np.random.default_rng(3)
    t = _times(rng, 120)
    mass, const = 1.7, np.array([2.0, -1.0, 0.5])
    # a ramp in speed plus a 12 Hz chatter of 2 m/s^2 along x
    w = 2 * np.pi * 12.0
    pos = np.zeros((len(t), 3))
    pos[:, 0] = 0.5 * 1.0 * t ** 2 - 2.0 / w ** 2 * np.sin(w * t)
    pos[:, 1] = 0.02 * t
    acc = np.zeros_like(pos)
    acc[:, 0] = 1.0 + 2.0 * np.sin(w * t)
    force = mass * acc + const
    rot = np.broadcast_to(np.eye(3), (len(t), 3, 3))
    kin = estimate_kinematics(t, pos, rot, 1e-6, 1e-6, half_window=10, degree=2)
    idx = np.arange(20, 100, 7)
    labels = ["translating"] * len(t)
    fcov = np.eye(3) * 1e-4
    fp = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])
    tip = kin.position
    matched = build_observations(kin, idx, labels, tip, force, fcov, fp, matched_force=True)
    raw = build_observations(kin, idx, labels, tip, force, fcov, fp)
    err_m = np.array([o.force - mass * o.acceleration - const for o in matched])
    err_r = np.array([o.force - mass * o.acceleration - const for o in raw])
    assert np.abs(err_r[:, 0]).max() > 1.5  # the sample sees the chatter (amplitude 3.4 N)
    assert np.abs(err_m).max() < 0.1
    # the covariance is the weights' sum of squares times the sample's
    w_ = matched_weights(kin.times[kin.window[idx[0], 0]:kin.window[idx[0], 1]],
                         fit_filters(kin.times[kin.window[idx[0], 0]:kin.window[idx[0], 1]],
                                     10, 2)[1][10, 2], kin.times[idx[0]])
    np.testing.assert_allclose(matched[0].force_cov, fcov * np.sum(w_ ** 2), rtol=1e-12)
