"""The contact settings give Coulomb friction within the tolerance documented in docs/sim.md."""

from __future__ import annotations

import pytest

from poke_gym.sim.calibration import creep, sliding_ratio
from poke_gym.sim.scene import SceneConfig

CREEP_TOL = 5e-5
"""Documented bound: a stationary object under 0.9 of the breakaway force moves < 50 um in 1 s."""


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0])
def test_sub_threshold_push_does_not_creep(mu):
    assert creep(mu, 0.9, duration=1.0) < CREEP_TOL


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0])
def test_super_threshold_push_slides(mu):
    # Coulomb: above the breakaway force the box accelerates at (push - 1) mu g from rest
    t = 0.5
    assert creep(mu, 1.1, duration=t) == pytest.approx(0.5 * 0.1 * mu * 9.81 * t * t, rel=0.02)


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0])
def test_sliding_friction_over_normal_is_mu(mu):
    ratio, accel_mu = sliding_ratio(mu, push=1.5, duration=0.3)
    assert ratio == pytest.approx(mu, rel=1e-3)
    assert accel_mu == pytest.approx(mu, rel=5e-3)


def test_without_noslip_the_box_creeps():
    # the setting matters: MuJoCo's soft contacts alone let a held box creep
    c = creep(1.0, 0.9, duration=1.0, config=SceneConfig(impratio=1.0, noslip_iterations=0))
    assert c > 10 * CREEP_TOL
