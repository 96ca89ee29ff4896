"""The source work's interval rules against independent oracles.

Oracles: the nearest point of each scaled hull by brute force over vertex subsets (the exact
minimiser lies in the relative interior of some face), the farthest point by enumeration of the
vertices, the generalised Bayes rule at each fixed normal force by a linear-fractional program
solved with scipy's linprog through the Charnes-Cooper transformation, and the extreme over the
shared normal force by a dense grid.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

from poke_gym.belief.evidence import Evidence
from poke_gym.belief.rules import make_rule
from poke_gym.belief.rules.interval import (
    CoupledIntervalRule,
    DecoupledIntervalRule,
    KappaIntervalRule,
)
from poke_gym.belief.state import BeliefState

N_SIGMA = 4.0
TOL = 0.02  # outer-bound slack allowed at the fine setting (probability units)


def _case(seed: int, n: int = 5, m: int = 5):
    """A small evidence record: n particles, m unit-normal hull vertices in 6-D.

    The hulls are small against the noise so that the bounds are informative (not vacuous).
    """
    rng = np.random.default_rng(seed)
    v = np.empty((n, m, 6))
    v[..., :2] = rng.uniform(-0.01, 0.01, size=(n, m, 2))
    v[..., 2] = 1.0
    v[..., 3:] = rng.normal(scale=0.001, size=(n, m, 3))
    n_true = rng.uniform(4.9, 5.1, size=n)
    lam = rng.dirichlet(np.ones(m), size=n)
    sd = np.array([0.3, 0.3, 0.4, 0.03, 0.03, 0.03])
    w = n_true[:, None] * np.einsum("nm,nmd->nd", lam, v) + rng.normal(size=(n, 6)) * sd * 0.3
    a = rng.normal(size=(n, 6, 6)) * 0.05
    cov = np.einsum("nij,nkj->nik", a, a) * np.outer(sd, sd) + np.diag(sd**2)[None]
    log_norm = -0.5 * np.linalg.slogdet(2 * np.pi * cov)[1]
    lik = log_norm - rng.uniform(0.0, 3.0, size=n)  # any profile values for the kappa rule
    ev = Evidence(wrench=w, cov=cov, vertices=v, d2_min=np.zeros(n), normal_force=n_true,
                  log_norm=log_norm, log_lik_max=lik, motion="translating", index=0)
    p = rng.dirichlet(np.ones(n))
    lower, upper = 0.7 * p, np.minimum(1.3 * p + 0.02, 1.0)
    return ev, lower, upper


def _nearest_d2(pts: np.ndarray, t: np.ndarray, cov: np.ndarray) -> float:
    """Brute force: min over conv(pts) of the Mahalanobis distance, by face enumeration."""
    lchol = np.linalg.cholesky(np.linalg.inv(cov))
    a = (pts - t) @ lchol          # whitened vertices relative to the point
    best = np.inf
    m = len(a)
    for r in range(1, min(m, 7) + 1):
        for s in itertools.combinations(range(m), r):
            sub = a[list(s)]
            # min |lam @ sub|^2 s.t. sum lam = 1 (KKT system)
            g = sub @ sub.T
            kkt = np.zeros((r + 1, r + 1))
            kkt[:r, :r] = 2 * g
            kkt[:r, r] = kkt[r, :r] = 1.0
            rhs = np.zeros(r + 1)
            rhs[r] = 1.0
            sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
            lam = sol[:r]
            if np.all(lam >= -1e-12) and abs(lam.sum() - 1) < 1e-9:
                best = min(best, float(np.sum((lam @ sub) ** 2)))
    return best


def _far_d2(pts: np.ndarray, t: np.ndarray, cov: np.ndarray) -> float:
    d = pts - t
    return float(np.max(np.einsum("mi,ij,mj->m", d, np.linalg.inv(cov), d)))


def _gbr_lp(lower, upper, lik_b_side, lik_rest, b: int, maximise: bool) -> float:
    """Extreme of p_b L_b / sum_k p_k L_k over the credal set, by Charnes-Cooper + linprog.

    ``lik_b_side[b]`` is particle b's likelihood, ``lik_rest[k]`` the others'.
    """
    n = len(lower)
    lik = lik_rest.copy()
    lik[b] = lik_b_side[b]
    lik = lik / lik.max()
    # variables y (n), t; objective +- L_b y_b
    c = np.zeros(n + 1)
    c[b] = -lik[b] if maximise else lik[b]
    a_eq = np.zeros((2, n + 1))
    a_eq[0, :n] = lik
    a_eq[1, :n] = 1.0
    a_eq[1, n] = -1.0
    b_eq = np.array([1.0, 0.0])
    a_ub = np.zeros((2 * n, n + 1))
    a_ub[:n, :n] = np.eye(n)
    a_ub[:n, n] = -upper
    a_ub[n:, :n] = -np.eye(n)
    a_ub[n:, n] = lower
    res = linprog(c, A_ub=a_ub, b_ub=np.zeros(2 * n), A_eq=a_eq, b_eq=b_eq,
                  bounds=[(0, None)] * (n + 1), method="highs")
    assert res.status == 0
    return -res.fun if maximise else res.fun


def _n_range(ev: Evidence, n_sigma: float = N_SIGMA):
    nz = ev.wrench[:, 2]
    n_hat = nz.mean()
    s = np.sqrt(ev.cov[:, 2, 2].mean() + nz.var())
    return n_hat, s, max(0.0, n_hat - n_sigma * s), n_hat + n_sigma * s


def _oracle_tables(ev: Evidence, grid: np.ndarray):
    """Per grid N and particle: log L_max, log L_min without the density, and log p(N)."""
    n_hat, s, _, _ = _n_range(ev)  # the density's mean and spread do not depend on n_sigma
    lmax = np.empty((len(grid), ev.n))
    lmin = np.empty((len(grid), ev.n))
    for g, nf in enumerate(grid):
        for k in range(ev.n):
            pts = nf * ev.vertices[k]
            lmax[g, k] = ev.log_norm[k] - 0.5 * _nearest_d2(pts, ev.wrench[k], ev.cov[k])
            lmin[g, k] = ev.log_norm[k] - 0.5 * _far_d2(pts, ev.wrench[k], ev.cov[k])
    logp = -0.5 * ((grid - n_hat) / s) ** 2 - np.log(s * np.sqrt(2 * np.pi))
    return lmax, lmin, logp


def _belief(rule, vals, pad_factor=1.0):
    """The rule's belief over per-particle values ``vals`` (n, p), support [-10, 10]."""
    n, p = vals.shape
    return BeliefState(rule=rule, particles=vals, log_lik=np.zeros(n), log_weights=np.zeros(n),
                       support=np.array([[-10.0, 10.0]] * p), weak=np.zeros(p, dtype=bool),
                       pad_factor=pad_factor)


def _bounds(rule):
    """The rule's (lower, upper) bounds of its n particles."""
    return _belief(rule, np.zeros((rule.state_dict()["lower"].size, 1))).bounds()


def _fresh(rule, ev, lower, upper):
    rule.reset(ev.n)
    rule.load_state_dict({"lower": lower, "upper": upper, "count": np.array(0)})
    return rule


@pytest.mark.parametrize("seed", [0, 1])
def test_coupled_bound_matches_grid_and_lp_oracle(seed):
    ev, lower, upper = _case(seed)
    _, _, lo_n, hi_n = _n_range(ev)
    grid = np.linspace(lo_n, hi_n, 121)
    lmax, lmin, _ = _oracle_tables(ev, grid)     # p(N) cancels at a fixed, shared N
    o_up = np.zeros(ev.n)
    o_lo = np.ones(ev.n)
    for g in range(len(grid)):
        la, li = np.exp(lmax[g] - lmax[g].max()), np.exp(lmin[g] - lmax[g].max())
        for b in range(ev.n):
            o_up[b] = max(o_up[b], _gbr_lp(lower, upper, la, li, b, maximise=True))
            o_lo[b] = min(o_lo[b], _gbr_lp(lower, upper, li, la, b, maximise=False))
    fine = {"n_cells": 512, "refine": 0}
    coarse = {"n_cells": 4, "refine": 0}
    previous = None
    for options, tol in ((coarse, None), ({}, None), (fine, TOL)):
        rule = _fresh(CoupledIntervalRule(n_sigma=N_SIGMA, **options), ev, lower, upper)
        rule.observe(ev)
        lo, up = _bounds(rule)
        # sound: never tighter than the exact coupled bound (grid is an inner estimate of it)
        assert np.all(up >= o_up - 1e-7)
        assert np.all(lo <= o_lo + 1e-7)
        if previous is not None:  # finer cells (and bisection) only ever tighten
            assert np.all(up <= previous[1] + 1e-12) and np.all(lo >= previous[0] - 1e-12)
        previous = (lo, up)
        if tol is not None:  # and tight once the cells are fine
            assert np.all(up <= o_up + tol), (up, o_up)
            assert np.all(lo >= o_lo - tol), (lo, o_lo)
    # the case is informative, not vacuous
    assert np.all(o_up < 0.99) and np.all(o_lo > 0.0)


def test_decoupled_matches_oracle_and_is_looser():
    ev, lower, upper = _case(3)
    n_sigma = 1.0  # a narrow normal-force range: the decoupled bounds are informative there
    _, _, lo_n, hi_n = _n_range(ev, n_sigma)
    grid = np.linspace(lo_n, hi_n, 121)
    lmax, lmin, logp = _oracle_tables(ev, grid)
    # decoupled: each particle's likelihood (with the density) extremised over N on its own
    la = (lmax + logp[:, None]).max(axis=0)
    li = (lmin + logp[:, None]).min(axis=0)
    top = la.max()
    o_up = np.array([_gbr_lp(lower, upper, np.exp(la - top), np.exp(li - top), b, True)
                     for b in range(ev.n)])
    o_lo = np.array([_gbr_lp(lower, upper, np.exp(li - top), np.exp(la - top), b, False)
                     for b in range(ev.n)])
    fine = {"n_cells": 512, "refine": 0, "n_sigma": n_sigma}
    dec = _fresh(DecoupledIntervalRule(**fine), ev, lower, upper)
    dec.observe(ev)
    lo, up = _bounds(dec)
    assert np.all(up >= o_up - 1e-7) and np.all(up <= o_up + TOL), (up, o_up)
    assert np.all(lo <= o_lo + 1e-7) and np.all(lo >= o_lo - TOL), (lo, o_lo)
    assert np.all(o_up < 0.99) and np.all(o_lo > 0.0)
    cou = _fresh(CoupledIntervalRule(**fine), ev, lower, upper)
    cou.observe(ev)
    clo, cup = _bounds(cou)
    assert np.all(up >= cup - 1e-12) and np.all(lo <= clo + 1e-12)


def test_kappa_rule_matches_lp_oracle():
    ev, lower, upper = _case(4)
    kappa = 0.2
    rule = _fresh(KappaIntervalRule(kappa=kappa), ev, lower, upper)
    rule.observe(ev)
    lo, up = _bounds(rule)
    la = np.exp(ev.log_lik_max - ev.log_lik_max.max())
    li = kappa * la
    for b in range(ev.n):
        assert up[b] == pytest.approx(_gbr_lp(lower, upper, la, li, b, True), abs=1e-7)
        assert lo[b] == pytest.approx(_gbr_lp(lower, upper, li, la, b, False), abs=1e-7)


def test_registered_and_intervals_contain_credal_mass():
    ev, _, _ = _case(5, n=6)
    for name in ("interval", "interval_decoupled", "interval_kappa"):
        rule = make_rule(name)
        assert rule.name == name and rule.maintain is False
        rule.reset(ev.n)
        lo0, up0 = _bounds(rule)
        assert np.allclose(lo0, 1 / ev.n) and np.allclose(up0, 1 / ev.n)
        rule.observe(ev)
        lo, up = _bounds(rule)
        assert np.all((0 <= lo) & (lo <= up) & (up <= 1))
        assert lo.sum() <= 1 + 1e-9 <= up.sum() + 2e-9
        vals = np.random.default_rng(0).normal(size=(ev.n, 2))
        iv = _belief(rule, vals, pad_factor=0.0).interval_array(0.95)
        for j in range(2):
            inside = (vals[:, j] >= iv[j, 0]) & (vals[:, j] <= iv[j, 1])
            # lower probability of the interval (credal set of the intervals) is >= level
            assert max(lo[inside].sum(), 1 - up[~inside].sum()) >= 0.95 - 1e-9


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="n_cells"):
        CoupledIntervalRule(n_cells=0)
    with pytest.raises(ValueError, match="kappa"):
        KappaIntervalRule(kappa=0.0)
    ev, _, _ = _case(6)
    rule = CoupledIntervalRule()
    rule.reset(ev.n + 1)
    with pytest.raises(ValueError, match="particles"):
        rule.observe(ev)


def test_solver_failure_falls_back_outward(monkeypatch):
    from poke_gym.belief.rules import interval as interval_rule

    ev, _, _ = _case(7)
    ok = interval_rule._cell_log_likelihoods(ev, 4.0, 5.5, 5.0, 0.5, True)

    def fail(*args, **kwargs):
        raise RuntimeError("solver gave up")

    monkeypatch.setattr(interval_rule, "hull_mahalanobis", fail)
    lmin, lmax = interval_rule._cell_log_likelihoods(ev, 4.0, 5.5, 5.0, 0.5, True)
    assert np.allclose(lmin, ok[0], rtol=1e-12, atol=1e-9)  # farthest vertex: enumerated
    assert np.all(lmax >= ok[1])  # nearest distance taken as 0: never a narrower bound
