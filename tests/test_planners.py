"""The model-based planners (heuristic, dominance, info_gain) and their predictions.

Oracles: the env's own step (the observation it really produces), exact linear programs
over the possibility credal set (scipy linprog), brute-force interval dominance, the filter's
own width ratios at the prior, and direct sums.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

from agents.dominance import DominanceAgent
from agents.heuristic import HeuristicAgent
from agents.info_gain import InfoGainAgent, log_volume
from agents.prediction import (
    GainTable,
    PredictionConfig,
    _label,
    _ObsContext,
    hypothetical_ratios,
    predict_observations,
    representatives,
    rest_pool,
    resting_mask,
    simulate_exact,
)
from agents.registry import make_agent
from poke_gym import PARAMETER_NAMES
from poke_gym.belief.state import scored_subset
from poke_gym.estimation.kinematics import Kinematics
from poke_gym.estimation.labels import motion_labels
from training.evaluate import make_poke_env

# A cheap screening for the env tests: a slide and a topple in two directions, one probe.
SCREEN = PredictionConfig(n_representatives=2, behaviours=(0, 4, 19, 22, 36))
AGENTS = {"heuristic": HeuristicAgent, "dominance": DominanceAgent, "info_gain": InfoGainAgent}


def _env(seed: int = 3):
    env = make_poke_env("box-0", n_particles=32, experiments=2)
    obs, info = env.reset(seed=seed)
    return env, obs, info


def _world_state(env):
    u = env.unwrapped
    return (u.world.get_state(), u.world.rng.bit_generator.state["state"],
            u.filter.log_lik, u.filter.rng.bit_generator.state["state"])


def _episode(name: str, env_seed: int, agent_seed: int) -> tuple[list[int], list]:
    env, obs, info = _env(env_seed)
    agent = AGENTS[name](config=SCREEN)
    agent.reset(env, seed=agent_seed)
    actions, utils = [], []
    while True:
        before = _world_state(env)
        a = agent.act(obs, info)
        after = _world_state(env)
        # the planner simulates on copies: the env is exactly as it was
        assert np.array_equal(before[0], after[0]) and before[1] == after[1]
        assert np.array_equal(before[2], after[2]) and before[3] == after[3]
        assert isinstance(a, int) and env.action_space.contains(a)
        actions.append(a)
        utils.append(agent.last_utilities.copy())
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    env.close()
    return actions, utils


@pytest.mark.parametrize("name", sorted(AGENTS))
def test_agent_valid_and_deterministic(name):
    a1, u1 = _episode(name, 3, 11)
    a2, u2 = _episode(name, 3, 11)
    assert len(a1) == 2
    assert a1 == a2
    for x, y in zip(u1, u2, strict=True):
        assert np.array_equal(x, y)


def test_registry_builds_the_planners():
    for name, cls in AGENTS.items():
        agent = make_agent(name)
        assert isinstance(agent, cls) and agent.model_based


# ------------------------------------------------------------------ dominance
def _possibility_lp_bounds(values: np.ndarray, contour: np.ndarray) -> tuple[float, float]:
    """Min and max of p @ values over {p : p(A) <= max_A contour for every event A} (LP)."""
    k = values.size
    rows, rhs = [], []
    for r in range(1, k + 1):
        for ev in itertools.combinations(range(k), r):
            row = np.zeros(k)
            row[list(ev)] = 1.0
            rows.append(row)
            rhs.append(contour[list(ev)].max())
    kw = dict(A_ub=np.array(rows), b_ub=np.array(rhs), A_eq=np.ones((1, k)), b_eq=[1.0],
              bounds=[(0, 1)] * k, method="highs")
    lo = linprog(values, **kw)
    hi = linprog(-values, **kw)
    assert lo.success and hi.success
    return float(lo.fun), float(-hi.fun)


def _dominated(lo: np.ndarray, hi: np.ndarray, a: int) -> bool:
    return any(lo[b] > hi[a] for b in range(lo.size) if b != a)


def test_dominance_never_picks_dominated_on_env():
    env, obs, info = _env(5)
    agent = DominanceAgent(config=SCREEN)
    agent.reset(env, seed=2)
    for _ in range(2):
        a = agent.act(obs, info)
        u, (lo, hi), table = agent.last_utilities, agent.last_bounds, agent.last_table
        for b in SCREEN.behaviours:
            lp = _possibility_lp_bounds(u[b], table.contour)
            assert lo[b] == pytest.approx(lp[0], abs=1e-7)
            assert hi[b] == pytest.approx(lp[1], abs=1e-7)
        assert not _dominated(lo, hi, a)
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    env.close()


@pytest.mark.parametrize("rule", ["gamma_maximin", "maximality", "e_admissibility", "hurwicz"])
def test_dominance_pick_brute_force(rule):
    rng = np.random.default_rng(7)
    agent = DominanceAgent(rule=rule)
    for _ in range(15):
        n_b, k = int(rng.integers(2, 10)), int(rng.integers(1, 5))
        u = rng.normal(size=(n_b, k)) * rng.uniform(0.1, 3.0)
        u[rng.random(n_b) < 0.3] = 0.0
        contour = rng.uniform(0.0, 1.0, size=k)
        contour[int(rng.integers(k))] = 1.0
        lo, hi = np.array([_possibility_lp_bounds(row, contour) for row in u]).T
        table = GainTable(ratios=np.zeros((n_b, k, 11)), current=np.zeros(11),
                          spread=np.zeros((n_b, k, 11)), current_spread=np.zeros(11),
                          n_obs=np.zeros((n_b, k), dtype=np.int64),
                          representatives=np.arange(k), contour=contour)
        a = agent.pick(u, lo, hi, table)
        assert 0 <= a < n_b
        assert not _dominated(lo, hi, a)
        if rule == "gamma_maximin":
            assert lo[a] >= lo.max() - 1e-9


# ------------------------------------------------------------------ predictions
def test_exact_simulation_matches_env_step():
    env, obs, info = _env(1)
    u = env.unwrapped
    truth = np.array([info["truth"][k] for k in PARAMETER_NAMES])
    _, predicted = simulate_exact(u, 4, truth)
    _, own = simulate_exact(u, 4)
    env.step(4)
    actual = u.filter.history
    assert len(predicted) == len(actual) == len(own) > 0
    for p, o, a in zip(predicted, own, actual, strict=True):
        assert p.motion == a.motion == o.motion
        np.testing.assert_array_equal(o.force, a.force)
        np.testing.assert_allclose(p.force, a.force, atol=1e-8)
        np.testing.assert_allclose(p.acceleration, a.acceleration, atol=1e-8)
        np.testing.assert_allclose(p.position, a.position, atol=1e-10)
    env.close()


def test_fast_prediction_with_truth_resembles_env_observation():
    env, obs, info = _env(1)
    u = env.unwrapped
    truth = np.array([info["truth"][k] for k in PARAMETER_NAMES])
    for b in (0, 4):
        pred = predict_observations(u, truth[None], [b]).observations[(b, 0)]
        _, actual = simulate_exact(u, b)
        moving = [o for o in actual if o.motion != "stationary"]
        assert pred and moving
        for p in pred:
            assert p.motion in {o.motion for o in moving}
            near = min(np.linalg.norm(p.force - o.force) for o in moving)
            assert near < 0.25 * np.linalg.norm(p.force) + 0.5
    env.close()


def test_prediction_leaves_probes_empty():
    env, obs, info = _env(2)
    u = env.unwrapped
    probes = [b.index for b in u.world.behaviours if b.kind.startswith("probe")]
    pred = predict_observations(u, u.filter.particles[:2], probes)
    assert pred.observations == {} and pred.rollout_steps == 0
    env.close()


def test_hypothetical_ratios_without_data_are_the_filter_ratios():
    env, obs, info = _env(4)
    belief = env.unwrapped.filter
    ours = hypothetical_ratios(belief, [])[0]  # at the prior: equal SMC weights
    theirs = np.array([belief.width_ratios()[k] for k in PARAMETER_NAMES])
    assert ours.tobytes() == theirs.tobytes()
    env.close()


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


def _ctx(band: float) -> _ObsContext:
    return _ObsContext(geometry=None, experiment=None, force_cov=np.eye(3),
                       contact_cov=np.eye(3), pose_err=0.0, motions=(), contact_force=0.3,
                       speed=5e-3, spin=5e-2, max_instants=4, band=band)


def test_label_without_band_is_the_envs_noise_free_decision_table():
    """band = 1: the env's ``motion_labels`` on noise-free kinematics (zero covariance)."""
    rng = np.random.default_rng(5)
    n = 400
    v = rng.normal(size=(n, 3)) * rng.choice([1e-3, 5e-3, 3e-2], size=(n, 1))
    w = rng.normal(size=(n, 3)) * rng.choice([1e-2, 5e-2, 3e-1], size=(n, 1))
    v[: n // 4, 2] = 0.0
    w[: n // 2, :2] = 0.0
    kin = Kinematics(times=np.arange(n, dtype=float), position=np.zeros((n, 3)),
                     rotation=np.tile(np.eye(3), (n, 1, 1)), velocity=v, omega=w,
                     acceleration=np.zeros((n, 3)), alpha=np.zeros((n, 3)),
                     cov=np.zeros((n, 12, 12)), window=np.zeros((n, 2), dtype=np.int64),
                     interior=np.ones(n, dtype=bool))
    expect = motion_labels(kin, 5e-3, 5e-2, 3.0)
    got = [_label(v[i], w[i], _ctx(1.0), 1.0) for i in range(n)]
    assert got == expect
    assert {"rotating", "translating", "stationary", "pivoting", None} <= set(expect)


def test_label_band_refuses_only_near_the_thresholds():
    ctx = _ctx(1.25)
    z = np.zeros(3)
    assert _label(np.array([0.05, 0, 0]), np.array([0, 0, 0.07]), ctx, 1.25) == "rotating"
    assert _label(np.array([0.05, 0, 0]), np.array([0, 0, 0.055]), ctx, 1.25) is None
    assert _label(np.array([0.05, 0, 0]), np.array([0, 0, 0.035]), ctx, 1.25) == "translating"
    assert _label(np.array([0.003, 0, 0]), z, ctx, 1.25) == "stationary"
    assert _label(np.array([0.0045, 0, 0]), z, ctx, 1.25) is None
    assert _label(z, np.array([0.07, 0, 0]), ctx, 1.25) == "pivoting"
    assert _label(np.array([0.0, 0, 0.01]), z, ctx, 1.25) is None  # lifted, no tilt


def test_rest_pool_groups_by_hand():
    ll = np.array([0.0, -1.0, -2.0, -50.0, -0.5])
    th = np.zeros((5, 11))
    th[:, 0] = [1.0, 0.2, 3.0, 0.1, 2.0]     # mass; particle 3 is outside the region
    th[:, 4] = [0.5, 0.9, 0.1, 0.05, 0.3]    # mu
    got = rest_pool(ll, th, size=1)
    # best (0), lowest mass in the region (1), highest (2), lowest mu (2), highest mu (1)
    assert got.tolist() == [0, 1, 2]
    assert 3 not in rest_pool(ll, th, size=4).tolist()


def test_resting_mask_truth_rests_and_an_outside_com_falls():
    env, obs, info = _env(1)
    u = env.unwrapped
    truth = np.array([info["truth"][k] for k in PARAMETER_NAMES])
    outside = truth.copy()
    lo, hi = (np.asarray(b) for b in info["geometry"]["com_box"])
    outside[1] = hi[0] + 0.5 * (hi[0] - lo[0])  # centre of mass beyond the object's side
    outside[3] = hi[2]                          # and high
    mask = resting_mask(u.world, np.stack([truth, outside]))
    assert mask.tolist() == [True, False]
    env.close()


def test_scored_subset_keeps_the_best_and_its_size():
    rng = np.random.default_rng(4)
    ll = rng.normal(size=200) * 20
    sub = scored_subset(ll, 32, 1e9)
    assert sub.size == 32 and int(np.argmax(ll)) in sub.tolist()
    assert np.all(np.diff(sub) > 0)
    small = scored_subset(ll, 64, 0.0)
    assert small.size == 16  # a lone best particle is padded to 16 by likelihood order
    top16 = np.argsort(-ll, kind="stable")[:16]
    assert set(small.tolist()) == set(top16.tolist())


def test_log_volume_direct_sum():
    r = np.array([[0.5, 1.0, 1e-4] + [1.0] * 8])
    expect = np.log(0.5) + np.log(0.01)
    assert log_volume(r, 0.01)[0] == pytest.approx(expect, rel=1e-12)
    with pytest.raises(ValueError, match="ratios"):
        log_volume(np.array([np.nan] * 11), 0.01)


def test_heuristic_prefers_slides_then_topples():
    agent = HeuristicAgent(narrow=0.3)
    wide = np.ones(11)
    narrow = np.ones(11)
    narrow[0] = narrow[4] = 0.1
    assert agent.preferred_kind(wide) == "slide"
    assert agent.preferred_kind(narrow) == "topple"


def test_bad_settings_raise():
    with pytest.raises(ValueError, match="n_representatives"):
        PredictionConfig(n_representatives=0)
    with pytest.raises(ValueError, match="push_fraction"):
        PredictionConfig(push_fraction=0.0)
    with pytest.raises(ValueError, match="label_band"):
        PredictionConfig(label_band=0.5)
    with pytest.raises(ValueError, match="rest_steps"):
        PredictionConfig(rest_steps=0)
    with pytest.raises(ValueError, match="rule"):
        DominanceAgent(rule="bogus")
    with pytest.raises(ValueError, match="narrow"):
        HeuristicAgent(narrow=2.0)
    with pytest.raises(ValueError, match="floor"):
        InfoGainAgent(floor=0.0)
    with pytest.raises(ValueError, match="reset"):
        HeuristicAgent().act(np.zeros(60, np.float32), {})
    with pytest.raises(ValueError, match="thetas"):
        env, _, _ = _env(2)
        predict_observations(env.unwrapped, np.zeros((2, 3)), [0])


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


def test_rest_pool_and_label_refuse_silent_defaults():
    with pytest.raises(ValueError, match="size"):
        rest_pool(np.zeros(4), np.zeros((4, 11)), size=0)
    ctx = _ctx(2.0)  # the band travels with the context
    v, w = np.array([0.05, 0, 0]), np.array([0, 0, 0.07])  # omega_z within 2x of 0.05
    assert _label(v, w, ctx) is None
    assert _label(v, w, ctx, 1.25) == "rotating"


def test_slope_weights_reproduce_the_least_squares_slope():
    """Oracle: numpy's polyfit slope of the running sum of random accelerations equals the
    kernel-weighted accelerations (all rows sampled); the weights are a convex combination
    also when only every 5th row is sampled."""
    from agents.prediction import _slope_weights

    rng = np.random.default_rng(3)
    rows = np.arange(40, 91)
    for _ in range(5):
        a = rng.normal(size=len(rows))
        v = np.cumsum(a)
        slope = np.polyfit(rows.astype(float), v, 1)[0]
        assert _slope_weights(rows, rows) @ a == pytest.approx(slope, rel=1e-10, abs=1e-12)
    w = _slope_weights(rows, rows[::5])
    assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
    assert w.argmax() == len(w) // 2  # peaked at the centre
