"""The bounded particle filter: Newton-Euler, evidence, SMC maintenance, the likelihood rule.

Oracles: a point-mass cloud's momentum balance (Newton-Euler), Monte Carlo (covariance and MCMC
invariance), piqp on the nearest-point QP (profile likelihood), brute force (possibility
bounds, Wilks region, early rejection, resampling), and a tiny physically exact generator of
pushes written here (synthetic run).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace

import numpy as np
import piqp
import pytest
from scipy.optimize import nnls
from scipy.stats import chi2

from poke_gym import PARAMETER_NAMES
from poke_gym.belief.evidence import compute_evidence
from poke_gym.belief.filter import WEAK_PARAMETERS, BoundedParticleFilter
from poke_gym.belief.hull_generators import hull_generators
from poke_gym.belief.observation import GRAVITY, Observation
from poke_gym.belief.particles import Prior, from_physical, to_physical
from poke_gym.belief.rules.likelihood import LikelihoodRule, edge_spacing, possibility_bounds
from poke_gym.belief.state import BeliefState
from poke_gym.belief.wrench_gaussian import jitter_floor
from poke_gym.mechanics.newton_euler import implied_table_wrench
from poke_gym.mechanics.wrench import support_wrench_hull_batch

G_VEC = np.array([0.0, 0.0, -GRAVITY])


def _rot(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------- Newton-Euler
def _cloud_wrench(pts_b, w, pos, rot, omega, acc, alpha, x_tip, f_tip):
    """Oracle: the table wrench from the momentum balance of a point-mass cloud.

    ``acc, alpha, x_tip, f_tip`` may carry a leading batch axis (..., 3).
    """
    r = pts_b @ rot.T  # (p, 3)
    acc, alpha = np.asarray(acc)[..., None, :], np.asarray(alpha)[..., None, :]
    a_i = acc + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))  # (..., p, 3)
    m = w.sum()
    c = pos + (w @ r) / m
    f_table = np.einsum("p,...pk->...k", w, a_i) - f_tip - m * G_VEC
    dl_dt = np.einsum("p,...pk->...k", w, np.cross(pos + r - c, a_i))  # dL/dt about the COM
    tau_table = dl_dt - np.cross(x_tip - c, f_tip)
    return np.concatenate([f_table, tau_table], axis=-1)


def _cloud_params(pts_b, w):
    m = w.sum()
    c = w @ pts_b / m
    r = pts_b - c
    inertia = np.einsum("i,ijk->jk", w, np.einsum("ij,ij->i", r, r)[:, None, None] * np.eye(3)
                        - np.einsum("ij,ik->ijk", r, r))
    return m, c, inertia


def _kin_obs(rng, **over):
    kw = dict(position=rng.normal(size=3), rotation=_rot(rng), velocity=rng.normal(size=3),
              omega=rng.normal(size=3), acceleration=rng.normal(size=3),
              alpha=rng.normal(size=3), kinematics_cov=np.diag(rng.uniform(0.01, 0.1, 6)),
              contact_point=rng.normal(size=3), force=rng.normal(size=3) * 3,
              force_cov=np.diag(rng.uniform(0.01, 0.1, 3)),
              footprint=np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), motion="rotating",
              contact_cov=np.diag(rng.uniform(1e-4, 1e-3, 3)))
    kw.update(over)
    return Observation(**kw)


def test_newton_euler_matches_point_mass_cloud():
    rng = np.random.default_rng(10)
    obs = _kin_obs(rng)
    clouds = [(rng.uniform(-0.2, 0.2, size=(6, 3)), rng.uniform(0.1, 1.0, 6)) for _ in range(4)]
    params = [_cloud_params(p, w) for p, w in clouds]
    tw = implied_table_wrench(obs, np.array([p[0] for p in params]),
                              np.array([p[1] for p in params]),
                              np.array([p[2] for p in params]))
    for k, (pts, w) in enumerate(clouds):
        oracle = _cloud_wrench(pts, w, obs.position, obs.rotation, obs.omega, obs.acceleration,
                               obs.alpha, obs.contact_point, obs.force)
        np.testing.assert_allclose(tw.wrench[k], oracle, rtol=1e-10, atol=1e-10)
        c = obs.position + obs.rotation @ params[k][1]
        np.testing.assert_allclose(tw.com[k], c, atol=1e-14)
        np.testing.assert_allclose(tw.com_velocity[k],
                                   obs.velocity + np.cross(obs.omega, c - obs.position))


def test_newton_euler_covariance_matches_monte_carlo():
    rng = np.random.default_rng(11)
    obs = _kin_obs(rng)
    pts, w = rng.uniform(-0.2, 0.2, size=(6, 3)), rng.uniform(0.1, 1.0, 6)
    m, c, inertia = _cloud_params(pts, w)
    cov = implied_table_wrench(obs, np.array([m]), c[None], inertia[None]).cov[0]
    n = 20000
    kin = rng.multivariate_normal(np.concatenate([obs.acceleration, obs.alpha]),
                                  obs.kinematics_cov, size=n)
    f = rng.multivariate_normal(obs.force, obs.force_cov, size=n)
    x = rng.multivariate_normal(obs.contact_point, obs.contact_cov, size=n)
    samples = _cloud_wrench(pts, w, obs.position, obs.rotation, obs.omega, kin[:, :3],
                            kin[:, 3:], x, f)
    emp = np.cov(samples, rowvar=False)
    scale = np.sqrt(np.outer(np.diag(emp), np.diag(emp)))
    np.testing.assert_allclose(cov / scale, emp / scale, atol=0.04)


def test_newton_euler_rejects_bad_particles():
    obs = _kin_obs(np.random.default_rng(12))
    with pytest.raises(ValueError, match="positive"):
        implied_table_wrench(obs, np.array([-1.0]), np.zeros((1, 3)), np.eye(3)[None])
    with pytest.raises(ValueError, match="shape|need"):
        implied_table_wrench(obs, np.ones(2), np.zeros((1, 3)), np.eye(3)[None])


# ------------------------------------------------------------------- tiny push generator
@dataclass(frozen=True)
class _Box:
    half: np.ndarray  # (3,) half sizes, m
    mass: float
    com_box: np.ndarray  # (3,) in the box frame (origin at the bottom centre), m
    mu: float
    pos: np.ndarray  # (2,) world x, y of the bottom centre
    yaw: float

    @property
    def marker_box(self) -> np.ndarray:  # marker at the top-face centre, axes of the box
        return np.array([0.0, 0.0, 2 * self.half[2]])

    def truth(self) -> dict[str, float]:
        c = self.com_box - self.marker_box
        return {"mass": self.mass, "com_x": c[0], "com_y": c[1], "com_z": c[2], "mu": self.mu}

    def prior(self) -> Prior:
        lo = np.array([-self.half[0], -self.half[1], -2 * self.half[2]])
        hi = np.array([self.half[0], self.half[1], 0.0])
        return Prior(com_box=(lo, hi))


def _push(box: _Box, rng: np.random.Generator, motion: str) -> Observation:
    """One exactly consistent instant: pressure on the footprint corners, then add noise."""
    rot = _rz(box.yaw)
    pos = np.array([*box.pos, 0.0]) + rot @ box.marker_box
    com = pos + rot @ (box.com_box - box.marker_box)
    hx, hy, hz = box.half
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ rot[:2, :2].T + box.pos
    m = box.mass
    for _ in range(20000):
        f_z = -rng.uniform(0.0, 0.3) * m * GRAVITY
        normal = m * GRAVITY - f_z
        if motion == "translating":
            ang = rng.uniform(-np.pi, np.pi)
            v_hat = np.array([np.cos(ang), np.sin(ang)])
            vel = np.array([*(0.05 * v_hat), 0.0])
            acc = np.array([*(rng.uniform(-1.0, 1.0) * v_hat
                              + rng.uniform(-0.5, 0.5) * np.array([-v_hat[1], v_hat[0]])), 0.0])
            fric = -box.mu * normal * v_hat
        else:
            vel, acc = np.zeros(3), np.zeros(3)
            ang = rng.uniform(-np.pi, np.pi)
            fric = rng.uniform(0.0, 0.9) * box.mu * normal * np.array([np.cos(ang), np.sin(ang)])
        f_tip = np.array([*(m * acc[:2] - fric), f_z])
        t = np.array([*(fric / normal), 1.0])  # force per unit pressure, all corners
        # the table's torque about the COM is (cop - com) x N t, normal to t: the tip's
        # torque must be normal to t as well. Along a side edge at a random height that is
        # linear in the edge coordinate u: solve for u.
        height = rng.uniform(0.05, 1.8) * hz
        side = int(rng.integers(4))
        starts = np.array([(0.0, -hy), (hx, 0.0), (0.0, hy), (-hx, 0.0)])
        dirs = np.array([(hx, 0.0), (0.0, hy), (hx, 0.0), (0.0, hy)])
        e0 = np.array([*(rot[:2, :2] @ starts[side] + box.pos), height])
        e1 = np.array([*(rot[:2, :2] @ dirs[side]), 0.0])
        k0 = np.cross(e0 - com, f_tip) @ t
        k1 = np.cross(e1, f_tip) @ t
        if abs(k1) < 1e-12 or abs(k0 / k1) > 0.95:
            continue
        x_tip = e0 - (k0 / k1) * e1
        arms = np.column_stack([corners, np.zeros(4)]) - com
        a = np.vstack([np.ones(4), np.cross(arms, t).T])
        b = np.concatenate([[normal], -np.cross(x_tip - com, f_tip)])
        lam, res = nnls(a, b)
        if res < 1e-9 * np.abs(b).max():
            break
    else:  # pragma: no cover - the draw above is feasible for the boxes used here
        raise RuntimeError("no feasible push")
    sd_f, sd_x, sd_a, sd_al = 0.05, 1e-3, 0.02, 0.05
    return Observation(
        position=pos, rotation=rot, velocity=vel, omega=np.zeros(3),
        acceleration=acc + sd_a * rng.normal(size=3), alpha=sd_al * rng.normal(size=3),
        kinematics_cov=np.diag([sd_a**2] * 3 + [sd_al**2] * 3),
        contact_point=x_tip + sd_x * rng.normal(size=3), contact_cov=sd_x**2 * np.eye(3),
        force=f_tip + sd_f * rng.normal(size=3), force_cov=sd_f**2 * np.eye(3),
        footprint=corners, motion=motion)


def _box(rng: np.random.Generator) -> _Box:
    half = rng.uniform(0.03, 0.08, size=3)
    return _Box(half=half, mass=float(rng.uniform(0.3, 2.0)),
                com_box=np.array([*(rng.uniform(-0.5, 0.5, 2) * half[:2]),
                                  rng.uniform(0.5, 1.5) * half[2]]),
                mu=float(rng.uniform(0.2, 0.8)), pos=rng.uniform(-0.2, 0.2, 2),
                yaw=float(rng.uniform(-np.pi, np.pi)))


def _pushes(box: _Box, rng: np.random.Generator, k: int) -> list[Observation]:
    return [_push(box, rng, "stationary" if i % 3 == 2 else "translating") for i in range(k)]


# ---------------------------------------------------------------------- evidence vs piqp
def _piqp_d2(verts: np.ndarray, point: np.ndarray, cov: np.ndarray) -> float:
    """Oracle: min over lam >= 0 of the Mahalanobis distance of point to lam @ verts."""
    inv = np.linalg.inv(cov)
    m = verts.shape[0]
    p = verts @ inv @ verts.T
    scale = np.abs(p).max()
    solver = piqp.DenseSolver()
    solver.settings.eps_abs = 1e-13
    solver.settings.eps_rel = 1e-13
    solver.settings.max_iter = 2000
    solver.setup(P=np.asfortranarray(p / scale), c=-(verts @ inv @ point) / scale, A=None,
                 b=None, G=None, h_l=None, h_u=None, x_l=np.zeros(m), x_u=np.full(m, np.inf))
    assert solver.solve() == piqp.PIQP_SOLVED
    r = point - np.clip(solver.result.x, 0, None) @ verts
    return float(r @ inv @ r)


def test_profile_likelihood_matches_piqp_and_public_hull():
    rng = np.random.default_rng(20)
    box = _box(rng)
    prior = box.prior()
    z = prior.sample(6, rng)
    for obs in _pushes(box, rng, 3):
        ev = compute_evidence(obs, z, 0, 1e-2, 0.1)
        mu = np.exp(z[:, 4])
        vel = None if obs.motion == "stationary" else obs.velocity
        om = None if obs.motion == "stationary" else obs.omega
        coms = obs.position + z[:, 1:4] @ obs.rotation.T
        public = support_wrench_hull_batch(obs.footprint, coms, mu, velocity=vel, omega=om,
                                           reference=None if vel is None else obs.position)
        np.testing.assert_allclose(np.sort(ev.vertices, axis=1), np.sort(public, axis=1),
                                   atol=1e-12)
        for k in range(z.shape[0]):
            d2 = _piqp_d2(ev.vertices[k], ev.wrench[k], ev.cov[k])
            assert ev.d2_min[k] == pytest.approx(d2, rel=1e-6, abs=1e-8)
            lognorm = -0.5 * np.linalg.slogdet(2 * np.pi * ev.cov[k])[1]
            assert ev.log_lik_max[k] == pytest.approx(lognorm - d2 / 2, rel=1e-9, abs=1e-6)


def test_model_error_widens_the_distance_but_not_the_normaliser():
    """With model-error covariances, d2 is the distance in noise + model error (oracle: the
    same observation with the model error added to its noise) and the normaliser that of
    the noise alone (oracle: the observation without model error). Particles that differ
    only in mass then get the same normaliser when the kinematics error is model error; as
    noise it ranks them (the test can fail)."""
    from dataclasses import replace

    rng = np.random.default_rng(24)
    box = _box(rng)
    z = box.prior().sample(6, rng)
    z = np.vstack([z, z[:1]])
    z[-1, 0] += np.log(3.0)  # particle 0 three times heavier, everything else equal
    for obs in _pushes(box, rng, 6):
        fm, km = 0.04 * np.eye(3), np.diag([0.01] * 3 + [0.5] * 3)
        obs_m = replace(obs, force_model_cov=fm, kinematics_model_cov=km)
        ev = compute_evidence(obs_m, z, 0, 1e-2, 0.1)
        wide = compute_evidence(replace(obs, force_cov=obs.force_cov + fm,
                                        kinematics_cov=obs.kinematics_cov + km), z, 0, 1e-2, 0.1)
        # the jitter floor follows the total force covariance in both
        np.testing.assert_allclose(ev.d2_min, wide.d2_min, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ev.cov, wide.cov, rtol=1e-12, atol=1e-15)
        floor_shift = np.diag(jitter_floor(obs_m, 1e-2, 0.1) - jitter_floor(obs, 1e-2, 0.1))
        ref = [-0.5 * np.linalg.slogdet(2 * np.pi * (c + floor_shift))[1]  # noise + floor
               for c in compute_evidence(obs, z, 0, 1e-2, 0.1).cov]
        np.testing.assert_allclose(ev.log_norm, ref, rtol=1e-10)
        moved = replace(obs, kinematics_cov=np.zeros((6, 6)), kinematics_model_cov=km)
        ev_moved = compute_evidence(moved, z, 0, 1e-2, 0.1)
        assert ev_moved.log_norm[0] == pytest.approx(ev_moved.log_norm[-1], rel=1e-12)
        as_noise = compute_evidence(replace(obs, kinematics_cov=km), z, 0, 1e-2, 0.1)
        assert abs(as_noise.log_norm[0] - as_noise.log_norm[-1]) > 0.1


def _state(rule, vals, log_lik, log_w=None, weak=None, pad_factor=1.0):
    """A BeliefState of hand-made values (support wide enough to clip nothing)."""
    n, p = vals.shape
    return BeliefState(rule=rule, particles=vals, log_lik=log_lik,
                       log_weights=np.zeros(n) if log_w is None else log_w,
                       support=np.array([[-100.0, 100.0]] * p),
                       weak=np.zeros(p, dtype=bool) if weak is None else weak,
                       pad_factor=pad_factor)


def test_edge_spacing_and_margin_against_hand_computed_values():
    """edge_spacing: the mean of the k outermost gaps of the distinct values; the likelihood
    rule's margin: the larger of edge_factor times that (over the region) and sd_floor
    population standard deviations; the interval: the region's range padded by it."""
    vals = np.array([[0.0, 5.0], [1.0, 5.0], [3.0, 5.0], [6.0, 5.0], [10.0, 5.0], [3.0, 5.0]])
    sp = edge_spacing(vals, k=2)
    assert sp[0] == pytest.approx([(3.0 - 0.0) / 2, (10.0 - 3.0) / 2])
    assert np.array_equal(sp[1], [0.0, 0.0])  # one distinct value
    assert edge_spacing(vals, k=10)[0] == pytest.approx([10.0 / 4, 10.0 / 4])
    with pytest.raises(ValueError, match="k must be"):
        edge_spacing(vals, k=0)
    rule = LikelihoodRule(min_region=1, edge_gaps=2, edge_factor=2.0, sd_floor=0.5)
    state = _state(rule, vals, np.array([0.0, 0.0, 0.0, 0.0, 0.0, -100.0]))  # last: outside
    w = np.full(6, 1 / 6)
    std = np.sqrt(w @ (vals - w @ vals) ** 2)
    got = state.margin(0.95)
    region = edge_spacing(vals[:5], k=2)
    np.testing.assert_allclose(got, np.maximum(2.0 * region, 0.5 * std[:, None]))
    assert got[1, 0] == pytest.approx(0.0, abs=1e-12)  # a constant column: no margin
    iv = state.interval_array(0.95)
    np.testing.assert_allclose(iv[0], [0.0 - got[0, 0], 10.0 + got[0, 1]])
    assert np.array_equal(_state(rule, vals, state.log_lik, pad_factor=2.0).margin(0.95),
                          2.0 * got)


def test_weak_unsearched_columns_report_the_joint_region_and_hold_the_profile_interval():
    """A weak column whose edges were not searched gets the joint region's projection as its
    marginal interval; checked against the analytic profile interval of a Gaussian
    log-likelihood: l = -|x|^2 / 2 in 4-D, whose profile 95% interval is +-1.96 in every
    column. With 400 particles in 4-D the chi2_1 region's own particles fall short of it
    (the approximation this guards against); the joint region's projection does not."""
    from scipy.stats import chi2

    rng = np.random.default_rng(3)
    vals = rng.uniform(-5.0, 5.0, size=(400, 4))
    log_lik = -0.5 * np.sum(vals**2, axis=1)
    rule = LikelihoodRule(min_region=1, region_dof=4, sd_floor=0.0, weak_sd_floor=0.0)
    weak = np.array([False, False, True, True])
    state = _state(rule, vals, log_lik, weak=weak)
    marginal, joint = state.interval_array(0.95), state.interval_array(0.95, joint=True)
    np.testing.assert_array_equal(marginal[2:], joint[2:])  # weak: the joint projection
    assert np.all(marginal[:2, 1] - marginal[:2, 0] < joint[:2, 1] - joint[:2, 0])
    half = np.sqrt(chi2.ppf(0.95, 1))  # 1.96: the exact profile interval
    assert np.all(marginal[2:, 0] <= -half) and np.all(marginal[2:, 1] >= half)
    inside = vals[-2.0 * (log_lik - log_lik.max()) <= chi2.ppf(0.95, 1)]
    assert np.any(inside[:, 2:].max(axis=0) < half)  # the particles alone fall short
    # a searched weak column keeps its marginal (profile) interval
    edges = np.full((4, 2), np.nan), np.full((4, 2), np.nan)
    edges[0][2], edges[1][2] = (-half, half), (0.0, 0.0)
    searched = replace(state, edges={0.95: edges})
    assert rule.joint_columns(searched, 0.95).tolist() == [False, False, False, True]
    iv = searched.interval_array(0.95)
    assert iv[2, 1] - iv[2, 0] < joint[2, 1] - joint[2, 0]
    assert iv[2, 0] <= -half and iv[2, 1] >= half


def test_true_object_is_consistent_with_its_pushes():
    """Noise-free pushes of the generator lie in the truth's cone (d2 ~ 0), wrong mass not."""
    rng = np.random.default_rng(21)
    box = _box(rng)
    tr = box.truth()
    inertia = 0.1 * box.mass * np.diag(box.half**2)
    theta = np.array([[tr["mass"], tr["com_x"], tr["com_y"], tr["com_z"], tr["mu"],
                       inertia[0, 0] * 2, inertia[1, 1] * 2, inertia[2, 2] * 2, 0, 0, 0]])
    z = from_physical(theta)
    z_wrong = z.copy()
    z_wrong[0, 0] += np.log(1.5)
    d2_true, d2_wrong = [], []
    for obs in _pushes(box, rng, 6):
        d2_true.append(compute_evidence(obs, z, 0, 1e-2, 0.1).d2_min[0])
        d2_wrong.append(compute_evidence(obs, z_wrong, 0, 1e-2, 0.1).d2_min[0])
    assert np.mean(d2_true) < 12.0  # chi2-sized (6-D wrench with noise), not thousands
    assert np.sum(d2_wrong) > 10 * np.sum(d2_true)


# ------------------------------------------------------------------ filter: whole runs
def _run(box_seed: int, n: int, k: int, **opts):
    rng = np.random.default_rng(box_seed)
    box = _box(rng)
    obs = _pushes(box, rng, k)
    f = BoundedParticleFilter(box.prior(), n, rng=np.random.default_rng(box_seed + 1), **opts)
    return box, obs, f


def test_synthetic_run_covers_truth_and_shrinks():
    box, obs, f = _run(40, 256, 10)
    truth = box.truth()
    f.update(obs[0])
    first = f.width_ratios()
    for o in obs[1:]:
        f.update(o)
    iv, wr = f.intervals(), f.width_ratios()
    for name in ("mass", "mu", "com_x", "com_y"):
        assert iv[name][0] <= truth[name] <= iv[name][1], (name, iv[name], truth[name])
        assert wr[name] < 0.5
    assert wr["mass"] < first["mass"] and wr["mu"] <= first["mu"]
    assert f.total_width() < sum(first.values())
    # possibility bounds: brute force over the particles
    ll = f.log_lik
    up = np.exp(ll - ll.max())
    lo = np.array([1 - np.max(np.delete(up, k)) for k in range(ll.size)])
    np.testing.assert_allclose(f.upper, up)
    np.testing.assert_allclose(f.lower, np.clip(lo, 0, 1), atol=1e-15)
    # the intervals bound the Wilks region -2 (l - l_max) <= chi2_1(0.95) of the parameter
    # space, not only the filter's particles: Monte Carlo oracle with fresh points around the
    # region at several scales, scored afresh over the history (l_max over both sets)
    z = f.coordinates
    sd = z.std(axis=0)
    probe_rng = np.random.default_rng(1)
    base = z[-2 * (ll - ll.max()) <= chi2.ppf(0.95, 11)]
    cand = np.vstack([base[probe_rng.integers(len(base), size=800)]
                      + s * sd * probe_rng.normal(size=(800, 11)) for s in (0.1, 0.3, 1.0, 3.0)])
    cand = cand[f.prior.contains(cand)]
    lc = np.zeros(len(cand))
    for t, o in enumerate(f.history):
        lc += compute_evidence(o, cand, t, f.options["jitter"], f._length).log_lik_max
    # l_max over the particles, the probe and the edge search's best point (the region
    # about a lower maximum is larger than the true one)
    top = max(ll.max(), lc.max(), f._profile.best_log_lik)
    region = -2 * (lc - top) <= chi2.ppf(0.95, 1)
    assert region.sum() >= 50  # the probe does reach the region
    vals = to_physical(cand[region])
    arr = f.interval_array()
    assert np.all(arr[:, 0] <= vals.min(axis=0)) and np.all(arr[:, 1] >= vals.max(axis=0))
    assert not f.degenerate
    d = f.diagnostics()
    assert all(np.isfinite(v) or k == "acceptance" for k, v in d.items())


def test_maintained_log_likelihoods_equal_a_fresh_history_pass():
    """Resampling and moves keep each particle's l_k equal to its own history's sum."""
    _, obs, f = _run(41, 64, 4)
    for o in obs:
        f.update(o)
    fresh = np.zeros(f.n_particles)
    z = f.coordinates
    for t, o in enumerate(f.history):
        fresh += compute_evidence(o, z, t, f.options["jitter"], f._length).log_lik_max
    np.testing.assert_allclose(f.log_lik, fresh, rtol=1e-12, atol=1e-9)


def test_log_lik_at_scores_points_as_a_fresh_history_pass():
    """log_lik_at(theta) is the history's summed evidence at theta (the per-observation
    evidence written out), -inf outside the prior; max_log_lik bounds the particles'; a bad
    shape is named."""
    _, obs, f = _run(43, 64, 4)
    for o in obs:
        f.update(o)
    theta = f.particles[:5].copy()
    theta[1, 0] += 0.01  # a point that is no particle
    fresh = np.zeros(5)
    z = from_physical(theta)
    for t, o in enumerate(f.history):
        fresh += compute_evidence(o, z, t, f.options["jitter"], f._length).log_lik_max
    np.testing.assert_allclose(f.log_lik_at(theta), fresh, rtol=1e-12, atol=1e-9)
    outside = theta[:1].copy()
    outside[0, 0] = 1e3  # a mass beyond the prior
    assert f.log_lik_at(outside)[0] == -np.inf
    assert f.max_log_lik >= f.log_lik.max()
    with pytest.raises(ValueError, match="log_lik_at"):
        f.log_lik_at(np.zeros((2, 3)))


def _fresh_log_lik(f: BoundedParticleFilter) -> np.ndarray:
    """Each particle's log-likelihood summed afresh over the filter's history."""
    fresh = np.zeros(f.n_particles)
    z = f.coordinates
    for t, o in enumerate(f.history):
        fresh += compute_evidence(o, z, t, f.options["jitter"], f._length).log_lik_max
    return fresh


def test_diffusion_horizon_moves_a_random_share_and_keeps_the_history_sums():
    """With more observations than ``diffusion_horizon`` a diffusion sweep moves
    ceil(n h / T) particles and leaves the others as they were; the maintained
    log-likelihoods stay each particle's own history sum. Off (inf) by default."""
    _, obs, f = _run(41, 64, 6, diffusion_horizon=3)
    assert BoundedParticleFilter(f.prior, 32, rng=np.random.default_rng(0))._diffused() is None
    for o in obs[:3]:
        f.update(o)
    assert f._diffused() is None  # T = h: every particle
    for o in obs[3:]:
        f.update(o)
    np.testing.assert_allclose(f.log_lik, _fresh_log_lik(f), rtol=1e-12, atol=1e-9)
    chosen = f._diffused()
    assert chosen is not None and chosen.sum() == int(np.ceil(64 * 3 / len(obs)))
    z0 = f.coordinates
    f._move(np.ones(len(obs)), chosen)
    assert np.array_equal(f.coordinates[~chosen], z0[~chosen])
    np.testing.assert_allclose(f.log_lik, _fresh_log_lik(f), rtol=1e-12, atol=1e-9)
    for bad in (0, -1.0, True, float("nan")):
        with pytest.raises(ValueError, match="diffusion_horizon"):
            BoundedParticleFilter(f.prior, 32, rng=np.random.default_rng(0),
                                  diffusion_horizon=bad)


def test_early_rejection_is_exact():
    _, obs, f = _run(42, 64, 4)
    for o in obs:
        f.update(o)
    rng = np.random.default_rng(5)
    zp = f.coordinates + 0.05 * rng.normal(size=(64, 11)) * np.std(f.coordinates, axis=0)
    zp = zp[f.prior.contains(zp)]
    full = np.zeros((zp.shape[0], len(obs)))
    for t, o in enumerate(f.history):
        full[:, t] = compute_evidence(o, zp, t, f.options["jitter"], f._length).log_lik_max
    w = np.ones(len(obs))
    thr = np.quantile(full.sum(axis=1), 0.5) + rng.normal(size=zp.shape[0])
    per, alive = f._score(zp, thr, w, np.arange(len(obs))[::-1])
    assert np.array_equal(alive, full.sum(axis=1) > thr)
    np.testing.assert_allclose(per[alive], full[alive], rtol=1e-12, atol=1e-9)


def test_determinism_and_save_load_round_trip(tmp_path):
    runs = []
    for _ in range(2):
        _, obs, f = _run(43, 64, 4)
        for o in obs[:3]:
            f.update(o)
        runs.append((f, obs))
    (a, obs), (b, _) = runs
    assert np.array_equal(a.particles, b.particles)
    assert np.array_equal(a.log_lik, b.log_lik)
    assert a.intervals() == b.intervals()
    path = tmp_path / "belief.npz"
    a.save(path)
    assert sorted(os.listdir(tmp_path)) == ["belief.npz"]  # no temporary left behind
    c = BoundedParticleFilter.load(path)
    assert np.array_equal(c.coordinates, a.coordinates)
    assert np.array_equal(c.log_lik, a.log_lik)
    assert np.array_equal(c.lower, a.lower) and np.array_equal(c.upper, a.upper)
    assert c.intervals() == a.intervals()
    assert c.rng.bit_generator.state == a.rng.bit_generator.state
    assert len(c.history) == 3
    a.update(obs[3])
    c.update(obs[3])
    assert np.array_equal(c.coordinates, a.coordinates)
    assert np.array_equal(c.log_lik, a.log_lik)
    assert c.diagnostics() == a.diagnostics()


def test_nan_observation_raises_and_leaves_belief_untouched():
    _, obs, f = _run(44, 32, 2)
    f.update(obs[0])
    before = (f.coordinates, f.log_lik, f.rng.bit_generator.state, f.intervals())
    bad = obs[1]
    bad.force[0] = np.nan  # the record's arrays are writable: edited after validation
    with pytest.raises(ValueError, match="NaN"):
        f.update(bad)
    after = (f.coordinates, f.log_lik, f.rng.bit_generator.state, f.intervals())
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])
    assert before[2] == after[2] and before[3] == after[3]
    assert len(f.history) == 1
    with pytest.raises(ValueError, match="Observation"):
        f.update("not an observation")  # type: ignore[arg-type]


def test_bad_settings_are_value_errors():
    prior = Prior()
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="unknown options"):
        BoundedParticleFilter(prior, 32, rng=rng, bogus=1)
    with pytest.raises(ValueError, match="n_particles"):
        BoundedParticleFilter(prior, 4, rng=rng)
    with pytest.raises(ValueError, match="unknown rule"):
        BoundedParticleFilter(prior, 32, rule="nope", rng=rng)
    f = BoundedParticleFilter(prior, 32, rng=rng)
    with pytest.raises(ValueError, match="level"):
        f.intervals(level=1.5)
    assert list(f.intervals()) == list(PARAMETER_NAMES)
    # before any observation the intervals span the particles (clipped to the prior)
    sup = f.prior.support()
    arr = f.interval_array()
    assert np.all(arr[:, 0] >= sup[:, 0]) and np.all(arr[:, 1] <= sup[:, 1])
    assert np.all(arr[:, 0] <= f.particles.min(axis=0))


def test_possibility_bounds_brute_force():
    rng = np.random.default_rng(50)
    ll = rng.normal(size=30) * 3
    lo, up = possibility_bounds(ll)
    for k in range(30):
        others = np.delete(np.exp(ll - ll.max()), k)
        assert up[k] == pytest.approx(np.exp(ll[k] - ll.max()))
        assert lo[k] == pytest.approx(max(0.0, 1 - others.max()), abs=1e-15)
    assert np.count_nonzero(lo) == 1


def test_rejuvenate_restores_a_consistent_belief():
    _, obs, f = _run(45, 64, 3)
    for o in obs:
        f.update(o)
    f.rejuvenate()
    fresh = np.zeros(f.n_particles)
    for t, o in enumerate(f.history):
        fresh += compute_evidence(o, f.coordinates, t, f.options["jitter"],
                                  f._length).log_lik_max
    np.testing.assert_allclose(f.log_lik, fresh, rtol=1e-12, atol=1e-9)
    assert f.diagnostics()["recoveries"] >= 1


def test_hull_generators_shared_by_particles():
    """The generators built once per observation give every particle the distance to its own
    hull: oracle = ``support_wrench_hull`` built per particle (COM, mu) plus scipy's NNLS."""
    from poke_gym.mechanics.wrench import support_wrench_hull

    rng = np.random.default_rng(60)
    box = _box(rng)
    obs = _push(box, rng, "translating")
    z = box.prior().sample(5, rng)
    ev = compute_evidence(obs, z, 0, 1e-2, 0.1, generators=hull_generators(obs))
    for k in range(len(z)):
        com = obs.position + obs.rotation @ z[k, 1:4]
        hull = support_wrench_hull(obs.footprint, com, float(np.exp(z[k, 4])), obs.velocity,
                                   obs.omega, reference=obs.position)
        linv = np.linalg.inv(np.linalg.cholesky(ev.cov[k]))
        _, res = nnls(linv @ hull.T, linv @ ev.wrench[k])
        assert ev.d2_min[k] == pytest.approx(res**2, rel=1e-6, abs=1e-9)


def test_degeneracy_flag_triggers_documented_recovery():
    _, obs, f = _run(46, 32, 2, min_unique=1.0, auto_recover=True)  # any duplicate: degenerate
    f.update(obs[0])
    f.update(obs[1])
    d = f.diagnostics()
    assert d["recoveries"] >= 1  # rejuvenated from the prior over the stored history
    fresh = np.zeros(f.n_particles)
    for t, o in enumerate(f.history):
        fresh += compute_evidence(o, f.coordinates, t, f.options["jitter"],
                                  f._length).log_lik_max
    np.testing.assert_allclose(f.log_lik, fresh, rtol=1e-12, atol=1e-9)


def test_save_load_with_membership_prior_needs_the_prior(tmp_path):
    box_prior = _box(np.random.default_rng(47)).prior()

    def inside(p: np.ndarray) -> np.ndarray:
        return np.all(np.abs(p[:, :2]) <= 0.9 * box_prior.half_width[:2], axis=1)

    prior = Prior(com_box=box_prior.com_box, com_inside=inside)
    f = BoundedParticleFilter(prior, 32, rng=np.random.default_rng(48))
    f.save(tmp_path / "b.npz")
    with pytest.raises(ValueError, match="com_inside"):
        BoundedParticleFilter.load(tmp_path / "b.npz")
    g = BoundedParticleFilter.load(tmp_path / "b.npz", prior=prior)
    assert np.array_equal(g.coordinates, f.coordinates)
    assert g.prior.com_inside is inside


def _state_of(f: BoundedParticleFilter):
    return (f.coordinates, f.log_lik, f.lower, f.upper, f.rng.bit_generator.state,
            f.intervals(), len(f.history), f.degenerate, f.diagnostics())


def _assert_same_state(a, b) -> None:
    for x, y in zip(a, b, strict=True):
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y)
        elif isinstance(x, dict) and any(isinstance(v, float) for v in x.values()):
            assert x.keys() == y.keys()
            assert all(np.array_equal(x[k], y[k], equal_nan=True) for k in x)
        else:
            assert x == y


@pytest.mark.parametrize("fail_at", [2, 4])
def test_failure_inside_maintenance_leaves_belief_untouched(monkeypatch, fail_at):
    """An error raised mid-update (during tempering and moves, after the rule has already
    folded the observation in) or mid-recovery restores the belief exactly."""
    import poke_gym.belief.filter as filter_module
    import poke_gym.belief.maintenance as maintenance_module

    _, obs, f = _run(49, 32, 3)
    f.update(obs[0])
    before = _state_of(f)
    real = filter_module.compute_evidence  # what the update calls
    real_profile = maintenance_module.profile_log_lik  # what the recovery calls
    real_warm = maintenance_module.score_history  # what the moves call
    calls = {"n": 0}

    def failing_with(fn):
        def failing(*args, **kwargs):
            calls["n"] += 1
            if calls["n"] >= fail_at:
                raise ValueError("injected failure")
            return fn(*args, **kwargs)
        return failing

    monkeypatch.setattr(filter_module, "compute_evidence", failing_with(real))
    monkeypatch.setattr(maintenance_module, "profile_log_lik", failing_with(real_profile))
    monkeypatch.setattr(maintenance_module, "score_history", failing_with(real_warm))
    with pytest.raises(ValueError, match="injected"):
        f.update(obs[1])
    assert calls["n"] >= fail_at  # the failure did happen inside the maintenance
    _assert_same_state(before, _state_of(f))
    calls["n"] = 0
    with pytest.raises(ValueError, match="injected"):
        f.rejuvenate()
    _assert_same_state(before, _state_of(f))
    monkeypatch.setattr(filter_module, "compute_evidence", real)
    monkeypatch.setattr(maintenance_module, "profile_log_lik", real_profile)
    monkeypatch.setattr(maintenance_module, "score_history", real_warm)
    f.update(obs[1])  # and the belief still works afterwards
    assert len(f.history) == 2



def test_load_rejects_a_corrupted_belief(tmp_path):
    _, obs, f = _run(50, 16, 1)
    f.update(obs[0])
    f.save(tmp_path / "b.npz")
    with np.load(tmp_path / "b.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["per_obs"] = arrays["per_obs"].copy()
    arrays["per_obs"][3, 0] = np.nan
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match="per_obs contains NaN"):
        BoundedParticleFilter.load(tmp_path / "bad.npz")
    arrays["per_obs"] = arrays["per_obs"][:5]
    np.savez(tmp_path / "bad2.npz", **arrays)
    with pytest.raises(ValueError, match="inconsistent"):
        BoundedParticleFilter.load(tmp_path / "bad2.npz")


def test_evidence_fallbacks_match_piqp_or_stay_sound(monkeypatch):
    """When the batched solver gives up, scipy's NNLS answers (checked against piqp); when
    that fails too, the likelihood is its upper bound (never an excluded truth, never NaN)."""
    import poke_gym.belief.evidence as evidence_module

    def gives_up(*args, **kwargs):
        raise RuntimeError("solver gave up")

    rng = np.random.default_rng(22)
    box = _box(rng)
    z = box.prior().sample(4, rng)
    obs = _push(box, rng, "translating")
    monkeypatch.setattr(evidence_module, "cone_mahalanobis", gives_up)
    monkeypatch.setattr(evidence_module, "_fused_cone_d2", lambda *a: None)  # batched: gone
    ev = compute_evidence(obs, z, 0, 1e-2, 0.1)
    for k in range(4):
        d2 = _piqp_d2(ev.vertices[k], ev.wrench[k], ev.cov[k])
        assert ev.d2_min[k] == pytest.approx(d2, rel=1e-6, abs=1e-8)
    monkeypatch.setattr(evidence_module, "nnls_certified", lambda *a: None)  # refused / failed
    with pytest.warns(RuntimeWarning, match="upper bound"):
        ev = compute_evidence(obs, z, 0, 1e-2, 0.1)
    assert np.array_equal(ev.log_lik_max, ev.log_norm) and np.all(np.isfinite(ev.log_norm))


def _general_path_evidence(monkeypatch, obs, z, gen):
    """compute_evidence with the fused kernel switched off (the path it must reproduce)."""
    import poke_gym.belief.evidence as evidence_module

    with monkeypatch.context() as m:
        m.setattr(evidence_module, "_fused_cone_d2", lambda *a: None)
        m.setattr(evidence_module, "_vertices", evidence_module.wrenches_from_generators)
        return compute_evidence(obs, z, 0, 1e-2, 0.1, generators=gen)


@pytest.mark.parametrize("motion", ["stationary", "translating", "rotating"])
@pytest.mark.parametrize("certify", [True, False])
def test_fused_profile_likelihood_is_bit_identical_to_the_general_path(monkeypatch, motion,
                                                                       certify):
    """profile_log_lik (vertices formed, whitened and solved in one compiled pass) gives the
    same bits as compute_evidence through wrenches_from_generators and cone_mahalanobis, and
    so do compute_evidence's compiled vertices; with the kernel's iteration cap at 1 (no case
    certified) every case takes the general path."""
    import poke_gym.belief.evidence as evidence_module
    import poke_gym.belief.nearest.distance as distance_module

    if not certify:
        monkeypatch.setattr(distance_module, "_MAX_MAJOR", 1)
    rng = np.random.default_rng(31)
    box = _box(rng)
    z = box.prior().sample(200, rng)
    obs = _push(box, rng, motion)
    gen = hull_generators(obs)
    ref = _general_path_evidence(monkeypatch, obs, z, gen)
    log_lik, d2 = evidence_module.profile_log_lik(obs, z, 1e-2, 0.1, generators=gen)
    assert np.array_equal(log_lik, ref.log_lik_max) and np.array_equal(d2, ref.d2_min)
    ev = compute_evidence(obs, z, 0, 1e-2, 0.1, generators=gen)
    for name in ("d2_min", "normal_force", "log_lik_max", "vertices", "wrench", "cov"):
        assert np.array_equal(getattr(ev, name), getattr(ref, name)), name
    assert np.all(np.isfinite(d2)) and np.all(d2 >= 0) and np.any(d2 > 0)
    for k in range(0, 200, 40):  # and against an independent QP solver
        want = _piqp_d2(ref.vertices[k], ref.wrench[k], ref.cov[k])
        assert d2[k] == pytest.approx(want, rel=1e-6, abs=1e-8)


@pytest.mark.parametrize("motion", ["stationary", "translating"])
@pytest.mark.parametrize("model", [False, True])
def test_compiled_gaussian_part_agrees_with_implied_table_wrench(motion, model):
    """The compiled per-particle wrench, covariance and normaliser equal numpy's
    ``implied_table_wrench`` plus the jitter floor and ``slogdet`` (the model error in the
    covariance, not in the normaliser) to round-off, with contact-point noise and a spinning,
    accelerating body so that every term of the covariance is exercised, with and without
    model-error covariances."""
    import dataclasses

    from poke_gym.belief.particles import inertia_matrix
    from poke_gym.belief.wrench_gaussian import gaussian_part

    rng = np.random.default_rng(41)
    box = _box(rng)
    z = box.prior().sample(300, rng)
    obs = _push(box, rng, motion)
    obs = dataclasses.replace(obs, omega=obs.omega + rng.normal(0, 0.5, 3),
                              alpha=obs.alpha + rng.normal(0, 2.0, 3),
                              contact_cov=np.diag(rng.uniform(1e-6, 1e-5, 3)),
                              kinematics_cov=obs.kinematics_cov + np.diag(
                                  rng.uniform(1e-3, 1e-2, 6)))
    if model:
        obs = dataclasses.replace(obs, force_model_cov=np.diag(rng.uniform(0.01, 0.1, 3)),
                                  kinematics_model_cov=np.diag(rng.uniform(0.01, 1.0, 6)))
    fast = gaussian_part(obs, z, 1e-2, 0.1)
    mass, com, inertia = np.exp(z[:, 0]), z[:, 1:4], inertia_matrix(z)
    floor = np.diag(jitter_floor(obs, 1e-2, 0.1))
    tw = implied_table_wrench(obs, mass, com, inertia, gravity=GRAVITY)
    noise = implied_table_wrench(obs, mass, com, inertia, gravity=GRAVITY, model=False).cov
    want = {"wrench": tw.wrench, "cov": tw.cov + floor, "com": tw.com,
            "log_norm": -0.5 * np.linalg.slogdet(2 * np.pi * (noise + floor))[1]}
    for name, b in want.items():
        a = getattr(fast, name)
        assert np.allclose(a, b, rtol=1e-11, atol=1e-13 * np.abs(b).max()), name
    assert not np.array_equal(fast.cov, fast.cov[:1])  # particle-dependent, not broadcast
    with pytest.raises(ValueError, match="not finite"):
        gaussian_part(obs, np.where(np.arange(11) == 1, np.nan, z), 1e-2, 0.1)


def test_cached_intervals_follow_every_change_of_the_belief(tmp_path, monkeypatch):
    """interval_array is computed once per belief state, but never served stale: after an
    update, a recovery, a failed update (state restored) and a save/load it equals a fresh
    computation by the rule; callers get their own copies."""
    _, obs, f = _run(52, 32, 3)

    def fresh(filt, level=0.95):
        return BeliefState(rule=filt.rule, particles=filt.particles, log_lik=filt.log_lik,
                           log_weights=filt._logw, support=filt.prior.support(),
                           weak=WEAK_PARAMETERS, pad_factor=1.0,
                           edges=filt._profile_edges()).interval_array(level)

    before = f.interval_array()
    out = f.interval_array()
    out[:] = 0.0  # a caller's copy: the cache is not touched
    assert np.array_equal(f.interval_array(), before) and np.array_equal(before, fresh(f))
    for o in obs[:2]:
        f.update(o)
        assert np.array_equal(f.interval_array(), fresh(f))
    assert not np.array_equal(f.interval_array(), before)
    f.rejuvenate()
    assert np.array_equal(f.interval_array(), fresh(f))
    kept = f.interval_array()
    import poke_gym.belief.maintenance as maintenance_module

    def failing(*args, **kwargs):
        raise ValueError("injected failure")

    with monkeypatch.context() as m:  # an update that fails inside its moves
        m.setattr(maintenance_module, "profile_log_lik", failing)
        m.setattr(maintenance_module, "score_history", failing)
        with pytest.raises(ValueError, match="injected"):
            f.update(obs[2])
    assert np.array_equal(f.interval_array(), kept)
    f.save(tmp_path / "b.npz")
    g = BoundedParticleFilter.load(tmp_path / "b.npz", prior=f.prior)
    assert np.array_equal(g.interval_array(), kept)
    assert np.array_equal(f.interval_array(0.5), fresh(f, 0.5))


def test_weak_parameters_get_the_larger_floor():
    """The weak columns' margin floor is weak_sd_floor population sds (hand-computed), the
    others' sd_floor; the population's weights are the normalised SMC weights."""
    rng = np.random.default_rng(8)
    vals = rng.normal(size=(40, 11)) * np.linspace(1.0, 3.0, 11)
    log_w = np.log(rng.uniform(0.5, 1.5, 40))
    w = np.exp(log_w) / np.exp(log_w).sum()
    std = np.sqrt(w @ (vals - w @ vals) ** 2)
    rule = LikelihoodRule(edge_factor=0.0)  # the floors alone
    got = _state(rule, vals, np.zeros(40), log_w, WEAK_PARAMETERS).margin(0.95)
    want = np.where(WEAK_PARAMETERS, 3.0, 0.5) * std
    np.testing.assert_allclose(got, np.stack([want, want], axis=1), rtol=1e-12)
    assert WEAK_PARAMETERS.tolist() == [name[0] == "i" for name in PARAMETER_NAMES]


def test_hull_resolution_option_sets_the_friction_polygons(tmp_path):
    """``hull_resolution`` is validated, and the filter builds every stored observation's
    generators with it (at rest: that many friction sides per footprint vertex), also when
    a saved belief is loaded. (The polygons' soundness at any resolution: test_wrench.)"""
    with pytest.raises(ValueError, match="hull_resolution"):
        BoundedParticleFilter(_box(np.random.default_rng(0)).prior(), 16,
                              rng=np.random.default_rng(0), hull_resolution=2)
    rng = np.random.default_rng(21)
    box = _box(rng)
    obs = _pushes(box, rng, 6)
    f = BoundedParticleFilter(box.prior(), 32, rng=np.random.default_rng(1), hull_resolution=12)
    for o in obs[:4]:
        f.update(o)
    for o, gen in zip(f.history, f._gens, strict=True):
        np.testing.assert_array_equal(gen.features,
                                      hull_generators(o, resolution=12).features)
        if o.motion == "stationary":
            assert gen.features.shape[0] == 12 * len(o.footprint)
    assert any(o.motion == "stationary" for o in f.history)
    path = tmp_path / "belief.npz"
    f.save(path)
    g = BoundedParticleFilter.load(path)
    assert g.options["hull_resolution"] == 12
    for a, b in zip(f._gens, g._gens, strict=True):
        np.testing.assert_array_equal(a.features, b.features)


def test_pickled_filter_continues_bit_identically():
    import pickle

    _, obs, f = _run(44, 32, 3)
    f.update(obs[0])
    f.interval_array()  # a cached belief travels along
    g = pickle.loads(pickle.dumps(f))
    assert g.options == f.options and g.intervals() == f.intervals()
    for o in obs[1:]:
        f.update(o)
        g.update(o)
    assert np.array_equal(g.coordinates, f.coordinates)
    assert np.array_equal(g.log_lik, f.log_lik)
    assert g.intervals() == f.intervals() and g.diagnostics() == f.diagnostics()


def test_what_if_comes_from_the_filters_own_interval_code():
    """The what-if with no observation is the filter's own belief without its searched edge
    points, bit for bit (SMC weights included); with observations it is the belief whose
    log-likelihoods and SMC weights gain their profile log-likelihoods (compute_evidence as
    the oracle), on a subset too; the filter is left untouched."""
    from dataclasses import replace

    _, obs, f = _run(45, 64, 6)
    for o in obs[:3]:
        f.update(o)
    assert np.ptp(f._logw) > 0  # the last update kept unequal SMC weights
    before = (f.coordinates, f.log_lik, f.rng.bit_generator.state, f.interval_array())
    plain = replace(f.belief(), edges={})  # a what-if's likelihood is not searched
    assert f.belief().edges and not f.what_if().edges
    assert f.what_if().interval_array().tobytes() == plain.interval_array().tobytes()
    assert f.what_if().interval_array(joint=True).tobytes() == \
        plain.interval_array(joint=True).tobytes()
    gain = sum(compute_evidence(o, f.coordinates, 3 + t, f.options["jitter"], f._length,
                                generators=hull_generators(o)).log_lik_max
               for t, o in enumerate(obs[3:]))
    want = replace(plain, log_lik=f.log_lik + gain, log_weights=f._logw + gain)
    got = f.what_if(obs[3:])
    assert got.interval_array().tobytes() == want.interval_array().tobytes()
    assert np.array_equal(got.log_lik, f.log_lik + gain)
    sub = np.flatnonzero(f.log_lik >= np.median(f.log_lik))
    part = f.what_if(obs[3:], scored=sub, placement_weights=False)
    assert np.array_equal(part.candidate_log_lik, (f.log_lik + gain)[sub])
    full = np.full(f.n_particles, gain[sub].min())
    full[sub] = gain[sub]
    np.testing.assert_array_equal(part.weights, np.exp(full - full.max()) / np.exp(
        full - full.max()).sum())
    after = (f.coordinates, f.log_lik, f.rng.bit_generator.state, f.interval_array())
    assert all(np.array_equal(a, b) for a, b in zip(before[:2], after[:2], strict=True))
    assert before[2] == after[2] and np.array_equal(before[3], after[3])
    with pytest.raises(ValueError, match="scored"):
        f.what_if(scored=np.array([3, 1]))


def test_intervals_are_nested_across_searched_levels():
    """With edges searched at several levels, each level's interval (marginal and joint)
    holds every lower level's: the regions are nested, so must be their intervals."""
    levels = (0.5, 0.8, 0.9, 0.95, 0.99)
    _, obs, f = _run(44, 64, 5, profile_levels=levels, profile_iterations=2)
    for o in obs:
        f.update(o)
    for joint in (False, True):
        arrays = [f.interval_array(lv, joint) for lv in levels]
        for inner, outer in zip(arrays[:-1], arrays[1:], strict=True):
            assert np.all(outer[:, 0] <= inner[:, 0]) and np.all(outer[:, 1] >= inner[:, 1])
