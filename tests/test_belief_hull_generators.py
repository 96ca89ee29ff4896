"""The support wrench hull the filter builds from a noisy measured twist.

Oracle: the table wrenches of single-point pressures at footprint points (the extreme points
of the exact set), with friction opposing the material velocity of the TRUE twist (computed
here with ``np.cross``), tested for membership in the hull of the MEASURED twist by a linear
programme (``scipy.optimize.linprog``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from poke_gym.belief.hull_generators import hull_generators, velocity_error_bound
from poke_gym.belief.observation import Observation
from poke_gym.mechanics.wrench import wrenches_from_generators


def _lp_residual(rows: np.ndarray, w: np.ndarray) -> float:
    """Oracle: min over convex weights of max_i |(rows^T lam - w)_i| (scipy linprog)."""
    m = len(rows)
    cost = np.zeros(m + 1)
    cost[-1] = 1.0
    a_ub = np.block([[rows.T, -np.ones((6, 1))], [-rows.T, -np.ones((6, 1))]])
    res = linprog(cost, A_ub=a_ub, b_ub=np.concatenate([w, -w]),
                  A_eq=np.concatenate([np.ones(m), [0.0]])[None, :], b_eq=[1.0],
                  bounds=[(0, None)] * (m + 1), method="highs")
    assert res.status == 0, res.message
    return float(res.x[-1])


@pytest.mark.parametrize("case", ["icr_inside", "translating"])
def test_hull_is_sound_under_twist_noise(case):
    """The truth's friction (from the TRUE twist) lies in the hull of the MEASURED twist when
    the observation carries the twist covariance; taking the noisy twist as exact does not.

    Oracle: single-point pressures at footprint points (the extreme table wrenches), friction
    opposing the true material velocity computed here with np.cross, LP membership."""
    rng = np.random.default_rng(70)
    fp = np.array([[-0.05, -0.04], [0.05, -0.04], [0.05, 0.04], [-0.05, 0.04]])
    pos = np.array([0.0, 0.0, 0.06])
    com = np.array([0.004, -0.003, 0.03])
    mu = 0.6
    x0 = np.array([0.01, 0.005, 0.0])  # instantaneous centre inside the footprint
    omega = np.array([0.0, 0.0, 0.8])
    vel = np.cross(omega, pos - x0)
    sd_v, sd_w = 2e-3, 2e-2
    if case == "translating":  # every point slides fast: the adaptive widening asin(e/u_low)
        omega, vel = np.zeros(3), np.array([0.04, 0.03, 0.0])
        sd_v, sd_w = 5e-4, 5e-3
    cov = np.diag([sd_v**2] * 3 + [sd_w**2] * 3)
    base = Observation(position=pos, rotation=np.eye(3), velocity=vel, omega=omega,
                       acceleration=np.zeros(3), alpha=np.zeros(3),
                       kinematics_cov=1e-4 * np.eye(6), contact_point=np.array([0.06, 0, 0.03]),
                       force=np.array([-1.0, 0.0, 0.0]), force_cov=1e-3 * np.eye(3),
                       footprint=fp, motion="rotating")
    gx, gy = np.meshgrid(np.linspace(-0.05, 0.05, 7), np.linspace(-0.04, 0.04, 6))
    ring = x0[:2] + 0.004 * np.column_stack([np.cos(np.arange(8) * np.pi / 4),
                                              np.sin(np.arange(8) * np.pi / 4)])
    pts = np.vstack([np.column_stack([gx.ravel(), gy.ravel()]), ring])
    worst_exact, worst_noisy = 0.0, 0.0
    for _ in range(3):
        d_v, d_w = rng.normal(size=3), rng.normal(size=3)  # 4.5 sigma: near the bound
        d_v, d_w = 4.5 * sd_v * d_v / np.linalg.norm(d_v), 4.5 * sd_w * d_w / np.linalg.norm(d_w)
        true_v, true_w = vel + d_v, omega + d_w
        r = np.column_stack([pts, np.zeros(len(pts))]) - pos
        u = (true_v + np.cross(true_w, r))[:, :2]
        t = -mu * u / np.linalg.norm(u, axis=1, keepdims=True)
        f = np.column_stack([t, np.ones(len(pts))])
        lever = np.column_stack([pts, np.zeros(len(pts))]) - com
        wr = np.hstack([f, np.cross(lever, f)])
        for tc, name in ((np.zeros((6, 6)), "exact"), (cov, "noisy")):
            obs = Observation(**{**base.__dict__, "twist_cov": tc})
            rows = wrenches_from_generators(hull_generators(obs).features, com[None],
                                            np.array([mu]))[0]
            worst = max(_lp_residual(rows, w) for w in wr)
            if name == "exact":
                worst_exact = max(worst_exact, worst)
            else:
                worst_noisy = max(worst_noisy, worst)
    assert worst_noisy < 1e-7
    assert worst_exact > 1e-3  # the hole that twist_cov closes is real



def test_velocity_error_bound_is_a_bound_monte_carlo():
    """Monte Carlo: twist errors inside the 5-sigma ellipsoids move no footprint point's
    velocity by more than the bound (and the bound is not vacuous: some come close)."""
    rng = np.random.default_rng(71)
    fp = np.array([[-0.05, -0.04], [0.05, -0.04], [0.05, 0.04], [-0.05, 0.04]])
    a = rng.normal(size=(6, 6))
    cov = 1e-4 * (a @ a.T + 0.1 * np.eye(6))
    obs = Observation(position=np.array([0.01, 0.0, 0.06]), rotation=np.eye(3),
                      velocity=np.array([0.1, 0.0, 0.0]), omega=np.zeros(3),
                      acceleration=np.zeros(3), alpha=np.zeros(3),
                      kinematics_cov=1e-4 * np.eye(6), contact_point=np.zeros(3),
                      force=np.zeros(3), force_cov=1e-3 * np.eye(3), footprint=fp,
                      motion="translating", twist_cov=cov)
    bound = velocity_error_bound(obs, 5.0)
    worst = 0.0
    chol_v, chol_w = np.linalg.cholesky(cov[:3, :3]), np.linalg.cholesky(cov[3:, 3:])
    r = np.column_stack([fp, np.zeros(4)]) - obs.position
    for _ in range(2000):
        dv = rng.normal(size=3)
        dw = rng.normal(size=3)
        dv *= 5.0 / np.linalg.norm(dv)  # on the 5-sigma spheres (worst case of the ellipsoid)
        dw *= 5.0 / np.linalg.norm(dw)
        du = (chol_v @ dv + np.cross(chol_w @ dw, r))[:, :2]
        worst = max(worst, float(np.linalg.norm(du, axis=1).max()))
    assert worst <= bound * (1 + 1e-12)
    assert worst > 0.3 * bound
    assert velocity_error_bound(Observation(**{**obs.__dict__, "twist_cov": np.zeros((6, 6))})
                                ) == 0.0


def test_hull_generators_rejects_bad_settings():
    fp = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]])
    obs = Observation(position=np.zeros(3), rotation=np.eye(3), velocity=np.array([0.1, 0, 0]),
                      omega=np.zeros(3), acceleration=np.zeros(3), alpha=np.zeros(3),
                      kinematics_cov=np.eye(6), contact_point=np.zeros(3), force=np.zeros(3),
                      force_cov=np.eye(3), footprint=fp, motion="translating")
    with pytest.raises(ValueError, match="direction_tolerance"):
        hull_generators(obs, direction_tolerance=0.0)
    with pytest.raises(ValueError, match="twist_sigmas"):
        hull_generators(obs, twist_sigmas=float("nan"))
    with pytest.raises(ValueError, match="twist_cov"):
        Observation(**{**obs.__dict__, "twist_cov": -np.eye(6)})


def test_twist_cov_survives_save_and_load(tmp_path):
    from poke_gym.belief.filter import BoundedParticleFilter
    from poke_gym.belief.particles import Prior

    fp = np.array([[-0.05, -0.04], [0.05, -0.04], [0.05, 0.04], [-0.05, 0.04]])
    cov = np.diag([1e-6] * 3 + [1e-4] * 3)
    obs = Observation(position=np.array([0.0, 0.0, 0.06]), rotation=np.eye(3),
                      velocity=np.array([0.05, 0.0, 0.0]), omega=np.array([0.0, 0.0, 0.3]),
                      acceleration=np.zeros(3), alpha=np.zeros(3),
                      kinematics_cov=1e-4 * np.eye(6), contact_point=np.array([-0.05, 0, 0.03]),
                      force=np.array([2.0, 0.0, -1.0]), force_cov=1e-2 * np.eye(3),
                      footprint=fp, motion="rotating", twist_cov=cov)
    prior = Prior(com_box=(np.array([-0.05, -0.04, -0.06]), np.array([0.05, 0.04, 0.0])))
    f = BoundedParticleFilter(prior, 16, rng=np.random.default_rng(3), n_moves=1, max_moves=1)
    f.update(obs)
    f.save(tmp_path / "b.npz")
    g = BoundedParticleFilter.load(tmp_path / "b.npz")
    assert np.array_equal(g.history[0].twist_cov, cov)
    assert np.array_equal(g.log_lik, f.log_lik)
    f.update(obs)
    g.update(obs)
    assert np.array_equal(g.coordinates, f.coordinates)
