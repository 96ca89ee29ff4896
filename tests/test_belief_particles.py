"""Particle parameterisation and priors (poke_gym.belief.particles).

Oracles: eigenvalues of the inertia checked directly against the triangle inequalities, a
brute-force point-mass cloud for the pseudo-inertia, and scipy's KS test for the prior's
marginals.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import stats

from poke_gym.belief.particles import (
    Prior,
    from_physical,
    inertia_matrix,
    pseudo_inertia,
    to_physical,
)


def _prior() -> Prior:
    return Prior(com_box=(np.array([-0.08, -0.05, 0.0]), np.array([0.06, 0.05, 0.12])))


def _assert_physical(theta: np.ndarray) -> None:
    """Positive mass, inertia PD, triangle inequalities on the principal moments."""
    assert np.all(theta[:, 0] > 0)
    for row in theta:
        ixx, iyy, izz, ixy, ixz, iyz = row[5:]
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        lam = np.linalg.eigvalsh(inertia)
        assert lam.min() > 0
        tol = 1e-12 * lam.max()
        assert lam[0] + lam[1] >= lam[2] - tol
        assert lam[0] + lam[2] >= lam[1] - tol
        assert lam[1] + lam[2] >= lam[0] - tol


def test_round_trip_on_prior_draws():
    z = _prior().sample(300, np.random.default_rng(1))
    theta = to_physical(z)
    np.testing.assert_allclose(from_physical(theta), z, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(to_physical(from_physical(theta)), theta, rtol=1e-9, atol=1e-14)


def test_any_finite_coordinates_are_physically_consistent():
    rng = np.random.default_rng(2)
    z = rng.normal(scale=2.0, size=(400, 11))
    z[:, 5:8] = rng.uniform(-6, 0, size=(400, 3))
    theta = to_physical(z)
    _assert_physical(theta)
    lam = np.linalg.eigvalsh(pseudo_inertia(z))
    assert np.all(lam > 0)


def test_pseudo_inertia_matches_point_mass_cloud():
    rng = np.random.default_rng(3)
    for _ in range(5):
        pts = rng.uniform(-0.1, 0.1, size=(7, 3))
        w = rng.uniform(0.1, 1.0, size=7)
        m = w.sum()
        c = w @ pts / m
        r = pts - c
        inertia = sum(wi * (ri @ ri * np.eye(3) - np.outer(ri, ri)) for wi, ri in zip(w, r,
                                                                                       strict=True))
        theta = np.array([[m, *c, 0.4, inertia[0, 0], inertia[1, 1], inertia[2, 2],
                           inertia[0, 1], inertia[0, 2], inertia[1, 2]]])
        z = from_physical(theta)
        hom = np.column_stack([pts, np.ones(7)])
        j_cloud = (w[:, None] * hom).T @ hom  # sum_i w_i [x_i; 1][x_i; 1]^T
        np.testing.assert_allclose(pseudo_inertia(z)[0], j_cloud, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(inertia_matrix(z)[0], inertia, rtol=1e-9, atol=1e-14)


@pytest.mark.parametrize(
    "bad, message",
    [
        ({0: -1.0}, "mass"),
        ({4: 0.0}, "friction"),
        ({5: 1.0, 6: 0.1, 7: 0.1}, "triangle"),  # ixx > iyy + izz
        ({1: np.nan}, "NaN"),
    ],
)
def test_from_physical_rejects_inconsistent_rows(bad, message):
    theta = to_physical(_prior().sample(1, np.random.default_rng(4)))
    for k, v in bad.items():
        theta[0, k] = v
    with pytest.raises(ValueError, match=message):
        from_physical(theta)


def test_prior_samples_inside_support_and_marginals():
    prior = _prior()
    z = prior.sample(2000, np.random.default_rng(5))
    assert prior.contains(z).all()
    theta = to_physical(z)
    sup = prior.support()
    assert np.all(theta >= sup[:, 0]) and np.all(theta <= sup[:, 1])
    # mass log-uniform, mu uniform, com uniform in the box (independent of the constraints
    # on the inertia coordinates only through the Bhatia-Davis bound)
    lo, hi = np.log(prior.mass)
    assert stats.kstest(np.log(theta[:, 0]), stats.uniform(lo, hi - lo).cdf).pvalue > 1e-3
    assert stats.kstest(theta[:, 4], stats.uniform(prior.mu[0], np.ptp(prior.mu)).cdf
                        ).pvalue > 1e-3
    # second moments fit inside the box around the COM (Bhatia-Davis)
    s_diag = np.diagonal(inertia_matrix(z), axis1=1, axis2=2)
    second = 0.5 * s_diag.sum(axis=1)[:, None] - s_diag  # Sigma_c diagonal, kg m^2
    bound = (prior.com_box[1] - theta[:, 1:4]) * (theta[:, 1:4] - prior.com_box[0])
    assert np.all(second / theta[:, :1] <= bound * (1 + 1e-9))


def test_prior_refuses_far_points_without_overflow_warnings():
    # the edge search proposes points far outside the support; membership must say no to
    # them quietly (no overflow warning, no NaN), whatever the coordinate that is far
    prior = _prior()
    z = prior.sample(4, np.random.default_rng(7))
    far = np.repeat(z[:1], 4, axis=0)
    far[0, 5] = 900.0  # exp overflows in the Cholesky factor's diagonal
    far[1, 7] = 800.0
    far[2, 8] = 1e300  # an off-diagonal factor entry that squares to inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = prior.contains(far)
    np.testing.assert_array_equal(ok, [False, False, False, True])


def test_prior_membership_callable_and_log_density():
    def inside(p: np.ndarray) -> np.ndarray:  # a sphere inside the box
        return np.linalg.norm(p - np.array([0.0, 0.0, 0.06]), axis=1) <= 0.05

    prior = Prior(com_box=(np.array([-0.08, -0.05, 0.0]), np.array([0.06, 0.05, 0.12])),
                  com_inside=inside)
    z = prior.sample(300, np.random.default_rng(6))
    assert inside(z[:, 1:4]).all()
    out = z.copy()
    out[:, 1] = 0.059  # inside the box, outside the sphere
    assert not prior.contains(out).any()
    assert np.all(np.isneginf(prior.log_density(out)))
    np.testing.assert_allclose(prior.log_density(z), z[:, 4])  # Jacobian of mu = exp(z4)


def test_prior_sampling_is_deterministic():
    a = _prior().sample(50, np.random.default_rng(7))
    b = _prior().sample(50, np.random.default_rng(7))
    assert np.array_equal(a, b)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"mass": (0.0, 1.0)},
        {"mass": (2.0, 1.0)},
        {"mu": (0.0, 1.0)},
        {"com_box": (np.zeros(3), np.zeros(3))},
        {"com_box": (np.zeros(2), np.ones(2))},
        {"min_extent": 0.0},
    ],
)
def test_prior_rejects_bad_settings(kwargs):
    with pytest.raises(ValueError):
        Prior(**kwargs)


def test_shape_errors():
    with pytest.raises(ValueError, match="shape"):
        to_physical(np.zeros((3, 10)))
    with pytest.raises(ValueError):
        _prior().sample(0, np.random.default_rng(0))
