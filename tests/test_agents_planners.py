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
from agents.prediction import GainTable, PredictionConfig, hypothetical_ratios
from agents.preview import predict_observations
from agents.registry import make_agent
from poke_gym import PARAMETER_NAMES
from poke_gym.belief.state import scored_subset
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


# ------------------------------------------------------------------ the what-if
def test_hypothetical_ratios_without_data_are_the_filter_ratios():
    env, obs, info = _env(4)
    belief = env.unwrapped.filter
    ours = hypothetical_ratios(belief, [])[0]  # at the prior: equal SMC weights
    theirs = np.array([belief.width_ratios()[k] for k in PARAMETER_NAMES])
    assert ours.tobytes() == theirs.tobytes()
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
        predict_observations(env.unwrapped, np.zeros((2, 3)), [0], PredictionConfig())
