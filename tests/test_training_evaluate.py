"""The comparison harness end to end on a tiny fake env with the real env's info contract,
the agent interface, and (if the real env is importable) a real-env smoke run.

Oracles: the fake env replayed by hand with the logged actions (widths, errors, coverage),
scipy's trim_mean and numpy's median on the CSV for the summary, and byte comparison of the
CSV across resumed, parallel and fresh runs.
"""

from __future__ import annotations

import csv
import importlib.util
import os
import pathlib
import re
import zlib

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats as sps

from agents.base import Agent
from agents.random_agent import RandomAgent
from agents.registry import AgentNotAvailable, available_agents, make_agent, register_agent
from poke_gym import LEARNED_PARAMETERS, PARAMETER_NAMES
from training import evaluate as ev
from training import results_io

FACTORY = "test_training_evaluate:make_fake_env"
N_ACTIONS = 4


class FakePokeEnv(gym.Env):
    """Intervals around a hidden truth; action a shrinks parameters i with i % 4 == a fast.

    Parameter ``iyz``'s interval is off-centre so that it sometimes misses the truth.
    """

    metadata: dict = {"render_modes": []}

    def __init__(self, object_name: str, experiments: int) -> None:
        self.object_name = object_name
        self.experiments = experiments
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2 * len(PARAMETER_NAMES),),
                                                np.float32)
        self._base = 1.0 + (zlib.crc32(object_name.encode()) % 1000) / 100.0

    def _info(self) -> dict:
        half = 0.5 * self.prior_w * self.frac
        lo = self.centre - half
        hi = self.centre + half
        return {
            "truth": {**dict(zip(PARAMETER_NAMES, self.truth.tolist(), strict=True)),
                      "volume": 1e-3},
            "intervals": {p: (float(lo[i]), float(hi[i]))
                          for i, p in enumerate(PARAMETER_NAMES)},
            "geometry": {"inner_volume": 1e-3 * (1 - self.frac.mean()), "outer_volume": 2e-3},
            "reward_terms": {"width": self.last_reward},
        }

    def _obs(self) -> np.ndarray:
        return np.concatenate([self.frac, self.centre]).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        r = self.np_random
        n = len(PARAMETER_NAMES)
        self.truth = self._base + r.normal(size=n)
        self.prior_w = r.uniform(1.0, 3.0, size=n)
        self.offset = r.uniform(-0.3, 0.3, size=n)
        self.offset[-1] = r.uniform(0.2, 0.8)  # iyz: the truth may fall outside
        self.frac = np.ones(n)
        self.centre = self.truth + self.offset * self.prior_w * self.frac
        self.k = 0
        self.last_reward = 0.0
        return self._obs(), self._info()

    def step(self, action):
        a = int(action)
        if not self.action_space.contains(a):
            raise ValueError(f"bad action {action}")
        before = self.frac.sum()
        idx = np.arange(len(PARAMETER_NAMES))
        self.frac = self.frac * np.where(idx % N_ACTIONS == a, 0.5, 0.95)
        self.centre = self.truth + self.offset * self.prior_w * self.frac
        self.k += 1
        self.last_reward = float(before - self.frac.sum())
        terminated = bool(np.all(self.frac < 0.3))
        truncated = self.k >= self.experiments
        return self._obs(), self.last_reward, terminated, truncated, self._info()


def make_fake_env(object_name: str, *, n_particles: int, experiments: int) -> gym.Env:
    """Env factory for the harness (importable in spawned workers as test_training_evaluate)."""
    return FakePokeEnv(object_name, experiments)


def make_broken_env(object_name: str, *, n_particles: int, experiments: int) -> gym.Env:
    """Like make_fake_env, but prism objects report a NaN interval after the first step."""
    env = FakePokeEnv(object_name, experiments)
    if object_name.startswith("prism"):
        step = env.step

        def bad_step(action):
            obs, r, term, trunc, info = step(action)
            info["intervals"]["com_z"] = (float("nan"), 0.0)
            return obs, r, term, trunc, info

        env.step = bad_step
    return env


class FirstAgent(Agent):
    """Always behaviour 0 (a deterministic second agent for the comparisons)."""

    name = "first"

    def act(self, obs, info) -> int:
        return 0


register_agent("first", FirstAgent)


def _cfg(out: pathlib.Path, **kw) -> ev.EvalConfig:
    base = {"agents": ("random", "first"), "objects": ("box-0", "prism-1"), "episodes": 3,
            "experiments": 4, "seed": 5, "out": out, "workers": 1, "n_particles": 8,
            "env_factory": FACTORY, "n_boot": 200, "progress": False, "plots": False,
            "score": SCORE}
    base.update(kw)
    return ev.EvalConfig(**base)


SCORE = ("mass", "com_x", "com_y", "com_z", "mu", "ixx", "iyy")
"""The fake env's comparison scores a subset of the parameters (not the default one)."""


def _score(row: dict[str, str]) -> float:
    """The comparison's score, summed here from the CSV's per-parameter widths."""
    return sum(float(row[f"width_{p}"]) for p in SCORE)


def _rows(path: pathlib.Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _replay(obj: str, env_seed: int, actions: list[int]) -> list[dict]:
    """Expected rows by hand: the fake env stepped with the logged actions."""
    env = FakePokeEnv(obj, len(actions))
    _, info = env.reset(seed=env_seed)
    prior = info["intervals"]
    truth = info["truth"]
    out = []
    for k in range(len(actions) + 1):
        if k > 0 and actions[k - 1] >= 0:
            _, _, _, _, info = env.step(actions[k - 1])
        row = {}
        for p in PARAMETER_NAMES:
            (lo, hi), (plo, phi) = info["intervals"][p], prior[p]
            row[f"width_{p}"] = (hi - lo) / (phi - plo)
            row[f"err_{p}"] = abs((lo + hi) / 2 - truth[p]) / (phi - plo)
            row[f"cov_{p}"] = float(lo <= truth[p] <= hi)
        row["width"] = sum(row[f"width_{p}"] for p in PARAMETER_NAMES)
        out.append(row)
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> pathlib.Path:
    out = tmp_path_factory.mktemp("eval")
    ev.evaluate(_cfg(out, plots=True))
    return out


def test_results_csv_columns_and_row_count(run_dir: pathlib.Path) -> None:
    rows = _rows(run_dir / "results.csv")
    required = ["agent", "object", "seed", "experiment", "width"] + [
        f"{k}_{p}" for k in ("width", "err", "cov") for p in PARAMETER_NAMES]
    assert set(required) <= set(rows[0])
    assert len(rows) == 2 * 2 * 3 * (4 + 1)
    keys = {(r["agent"], r["object"], r["seed"], r["experiment"]) for r in rows}
    assert len(keys) == len(rows)


def test_rows_match_a_hand_replay_of_the_env(run_dir: pathlib.Path) -> None:
    rows = _rows(run_dir / "results.csv")
    cfg = _cfg(run_dir)
    for t in cfg.tasks():
        ep = sorted((r for r in rows if (r["agent"], r["object"], r["seed"])
                     == (t.agent, t.obj, str(t.seed_index))), key=lambda r: int(r["experiment"]))
        assert [int(r["experiment"]) for r in ep] == list(range(5))
        actions = [int(r["action"]) for r in ep[1:]]
        expect = _replay(t.obj, t.seeds()[0], actions)
        for got, exp in zip(ep, expect, strict=True):
            for col, v in exp.items():
                assert float(got[col]) == pytest.approx(v, rel=1e-12, abs=1e-12), col


def test_experiment_zero_is_the_prior(run_dir: pathlib.Path) -> None:
    for r in _rows(run_dir / "results.csv"):
        if r["experiment"] == "0":
            assert float(r["width"]) == pytest.approx(len(PARAMETER_NAMES))
            assert all(float(r[f"width_{p}"]) == 1.0 for p in PARAMETER_NAMES)
            assert r["action"] == "-1"


def test_every_agent_faces_the_same_objects_and_seeds(run_dir: pathlib.Path) -> None:
    rows = [r for r in _rows(run_dir / "results.csv") if r["experiment"] == "0"]
    prior_cols = [f"err_{p}" for p in PARAMETER_NAMES]
    by_agent: dict[str, dict] = {}
    for r in rows:
        by_agent.setdefault(r["agent"], {})[(r["object"], r["seed"])] = [r[c] for c in prior_cols]
    assert by_agent["random"] == by_agent["first"]
    # and the seeds do differ between episodes (err at the prior depends on the reset draw)
    assert len({tuple(v) for v in by_agent["random"].values()}) == 6


def test_random_agent_actions_vary_and_first_agent_is_constant(run_dir: pathlib.Path) -> None:
    rows = _rows(run_dir / "results.csv")
    rnd = [int(r["action"]) for r in rows if r["agent"] == "random" and r["experiment"] != "0"]
    fst = {int(r["action"]) for r in rows if r["agent"] == "first" and r["experiment"] != "0"}
    assert set(rnd) <= set(range(N_ACTIONS)) and len(set(rnd)) > 1
    assert fst <= {0, -1}


def _table(text: str, first: str) -> dict[str, dict[str, str]]:
    """The markdown table whose header starts with ``| first |``: row name -> column -> cell."""
    lines = text.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith(f"| {first} |"))
    head = [c.strip() for c in lines[start].strip("|").split("|")]
    out = {}
    for ln in lines[start + 2:]:
        if not ln.startswith("|"):
            break
        cells = [c.strip() for c in ln.strip("|").split("|")]
        out[cells[0]] = dict(zip(head, cells, strict=True))
    return out


def test_summary_statistics_match_an_independent_computation(run_dir: pathlib.Path) -> None:
    rows = _rows(run_dir / "results.csv")
    table = _table((run_dir / "summary.md").read_text(), "agent")
    finals = {}
    for agent in ("random", "first"):
        ep = [r for r in rows if r["agent"] == agent]
        final = {(r["object"], r["seed"]): _score(r) for r in ep if r["experiment"] == "4"}
        finals[agent] = final
        value = float(table[agent]["final score (IQM)"].split()[0])
        assert value == pytest.approx(sps.trim_mean(list(final.values()), 0.25), rel=2e-3)
        halves = []
        for o in ("box-0", "prism-1"):
            for s in range(3):
                curve = {int(r["experiment"]): _score(r) for r in ep
                         if r["object"] == o and r["seed"] == str(s)}
                k = next((k for k in range(1, 5) if curve[k] <= 0.5 * curve[0]), 5)
                halves.append(k)
        med = table[agent]["experiments to halve (median)"].split()[0]
        expect = float(np.median(halves))
        assert med == (">4" if expect >= 5 else f"{expect:.3g}")
    # probability of improvement: pairs of episodes on the same object, counted by hand
    pairs = [(a < b) + 0.5 * (a == b) for o in ("box-0", "prism-1")
             for (oa, _), a in finals["first"].items() if oa == o
             for (ob, _), b in finals["random"].items() if ob == o]
    poi = float(table["first"]["P(narrower than random)"].split()[0])
    assert poi == pytest.approx(np.mean(pairs), abs=5e-3)
    assert table["random"]["P(narrower than random)"] == "-"
    ratio = float(table["first"]["final / random's"].split()[0])
    assert ratio == pytest.approx(sps.trim_mean(list(finals["first"].values()), 0.25)
                                  / sps.trim_mean(list(finals["random"].values()), 0.25),
                                  abs=5e-3)
    text = (run_dir / "summary.md").read_text()
    for p in PARAMETER_NAMES:
        assert f"| {p} |" in text
    per_param = _table(text.split("per parameter", 2)[-1], "parameter")
    assert set(per_param) == set(PARAMETER_NAMES) and set(per_param["mass"]) == {
        "parameter", "first"}


def test_reach_of_randoms_final_width_matches_the_csv(run_dir: pathlib.Path) -> None:
    rows = _rows(run_dir / "results.csv")
    text = (run_dir / "summary.md").read_text()
    section = text.split("## Experiments to reach random's final score")[1].split("##")[0]

    def curve(agent: str) -> np.ndarray:
        ep = [r for r in rows if r["agent"] == agent]
        return np.array([sps.trim_mean([_score(r) for r in ep
                                        if r["experiment"] == str(k)], 0.25) for k in range(5)])

    target = curve("random")[-1]
    for agent in ("random", "first"):
        c = curve(agent)
        k = next((k for k in range(5) if c[k] <= target), None)
        if k is None:
            expect = None
        else:
            expect = 0.0 if k == 0 else k - 1 + (c[k - 1] - target) / (c[k - 1] - c[k])
        line = next(ln for ln in section.splitlines() if ln.startswith(f"| {agent} |"))
        cells = re.split(r"\s*\|\s*", line.strip("| "))
        if expect is None:
            assert cells[1].startswith(">4") and cells[2].startswith(">1")
        else:
            # summary.md prints 3 significant digits: allow half a unit in the third
            assert float(cells[1].split()[0]) == pytest.approx(expect, rel=5e-3)
            assert float(cells[2].split()[0]) == pytest.approx(expect / 4, rel=5e-3)
    assert curve("first")[-1] > target  # the fake "first" agent learns less than random


def test_coverage_in_summary_matches_csv(run_dir: pathlib.Path) -> None:
    rows = _rows(run_dir / "results.csv")
    text = (run_dir / "summary.md").read_text()
    section = text.split("## Coverage")[1].split("##")[0]
    line = next(ln for ln in section.splitlines() if ln.startswith("| iyz |"))
    cells = re.split(r"\s*\|\s*", line.strip("| "))
    for agent, cell in zip(("random", "first"), cells[1:], strict=True):
        cov = [float(r["cov_iyz"]) for r in rows if r["agent"] == agent and r["experiment"] == "4"]
        assert float(cell.split()[0]) == pytest.approx(np.mean(cov), abs=0.006)


def test_plots_are_png_and_no_temp_files_are_left(run_dir: pathlib.Path) -> None:
    for name in ("width.png", "parameters.png", "agents.png"):
        assert (run_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    left = [p for p in run_dir.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"]
    assert left == []
    assert len(list((run_dir / "episodes").glob("*.json"))) == 12


def test_resume_after_deleting_episodes_reproduces_identical_csv(tmp_path: pathlib.Path) -> None:
    cfg = _cfg(tmp_path)
    ev.evaluate(cfg)
    before = (tmp_path / "results.csv").read_bytes()
    summary = (tmp_path / "summary.md").read_bytes()
    files = sorted((tmp_path / "episodes").glob("*.json"))
    deleted = files[::3]
    kept = {p: p.stat().st_mtime_ns for p in files if p not in deleted}
    for p in deleted:
        p.unlink()
    (tmp_path / "results.csv").unlink()
    ev.evaluate(cfg)
    assert (tmp_path / "results.csv").read_bytes() == before
    assert (tmp_path / "summary.md").read_bytes() == summary
    assert all(p.exists() for p in deleted)
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # not rerun


def test_changed_settings_invalidate_stored_episodes(tmp_path: pathlib.Path) -> None:
    ev.evaluate(_cfg(tmp_path, agents=("random",), episodes=1, experiments=2))
    ev.evaluate(_cfg(tmp_path, agents=("random",), episodes=1, experiments=3))
    rows = _rows(tmp_path / "results.csv")
    assert sorted({int(r["experiment"]) for r in rows}) == [0, 1, 2, 3]


def test_parallel_spawn_workers_give_the_same_csv(tmp_path: pathlib.Path, run_dir) -> None:
    ev.evaluate(_cfg(tmp_path, workers=2))
    assert (tmp_path / "results.csv").read_bytes() == (run_dir / "results.csv").read_bytes()


def test_cli_quick_configuration_and_run(tmp_path: pathlib.Path) -> None:
    cfg = ev.config_from_args(["--quick", "--out", str(tmp_path)])
    assert cfg.objects == ("box-0", "cylinder-0", "prism-0", "composite-0")
    assert cfg.episodes >= 1 and cfg.experiments >= 1 and cfg.n_particles <= 128
    assert cfg.seed == 10_000  # the report block
    assert ev.config_from_args(["--quick", "--seed", "3", "--out", str(tmp_path)]).seed == 3
    assert ev.config_from_args(["--out", str(tmp_path)]).seed == 0
    ev.main(["--agents", "random", "--episodes", "2", "--experiments", "3", "--objects",
             "cylinder-2,box-1", "--out", str(tmp_path), "--env-factory", FACTORY,
             "--n-boot", "100", "--no-progress", "--no-plots"])
    rows = _rows(tmp_path / "results.csv")
    assert {r["object"] for r in rows} == {"cylinder-2", "box-1"}
    assert len(rows) == 2 * 2 * 4


def test_early_termination_is_carried_forward(tmp_path: pathlib.Path) -> None:
    """With 'first', params 0,4,8 shrink by 0.5 and the rest by 0.95: no early stop; with
    many experiments of 'random' the env may terminate; padded rows repeat the last belief."""
    ev.evaluate(_cfg(tmp_path, agents=("random",), episodes=2, experiments=40))
    rows = _rows(tmp_path / "results.csv")
    padded = [r for r in rows if r["padded"] == "1"]
    assert padded, "the fake env should terminate before 40 experiments"
    for r in padded:
        prev = next(q for q in rows if (q["object"], q["seed"]) == (r["object"], r["seed"])
                    and int(q["experiment"]) == int(r["experiment"]) - 1)
        assert r["width"] == prev["width"] and r["action"] == "-1"


def test_missing_agent_fails_before_running(tmp_path: pathlib.Path, monkeypatch) -> None:
    """A registered name whose module does not exist (all five real planners do exist now)."""
    import agents.registry as registry

    monkeypatch.setitem(registry.AGENT_PATHS, "ghost", "agents.ghost_agent:GhostAgent")
    assert "ghost" not in available_agents()
    with pytest.raises(AgentNotAvailable, match="ghost"):
        ev.evaluate(_cfg(tmp_path, agents=("random", "ghost")))
    assert not list(tmp_path.rglob("*.json"))
    with pytest.raises(NotImplementedError, match=r"\.py"):
        make_agent("ghost")
    with pytest.raises(SystemExit, match="ghost.*not implemented"):
        ev.main(["--agents", "ghost", "--out", str(tmp_path), "--env-factory", FACTORY])


@pytest.mark.parametrize(("kw", "match"), [
    ({"episodes": 0}, "episodes"), ({"agents": ()}, "agents"),
    ({"objects": ("box-0", "box-0")}, "objects"), ({"agents": ("ran dom",)}, "agent name"),
])
def test_bad_settings_raise(tmp_path: pathlib.Path, kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ev.evaluate(_cfg(tmp_path, **kw))


def test_failing_episode_is_named_and_others_are_kept(tmp_path: pathlib.Path) -> None:
    cfg = _cfg(tmp_path, agents=("first",), objects=("box-0", "prism-0"), episodes=1,
               env_factory="test_training_evaluate:make_broken_env")
    with pytest.raises(ev.EpisodeFailed, match=r"first__prism-0__s0.*com_z"):
        ev.evaluate(cfg)
    # inline order: box-0 ran (and was stored) before prism-0 failed
    stored = sorted(p.name for p in (tmp_path / "episodes").glob("*.json"))
    assert stored == ["first__box-0__s0.json"]


def test_an_agents_intervals_do_not_depend_on_the_other_agents(tmp_path, run_dir) -> None:
    ev.evaluate(_cfg(tmp_path, agents=("random",)))
    alone = (tmp_path / "summary.md").read_text().splitlines()
    together = (run_dir / "summary.md").read_text().splitlines()
    line = next(ln for ln in alone if ln.startswith("| random |"))
    assert line in together


def test_nan_interval_is_rejected() -> None:
    env = FakePokeEnv("box-0", 3)
    _, info = env.reset(seed=0)
    prior, truth, env_ratios = ev._prior(info)
    assert not env_ratios  # the fake env reports no support: widths over its reset intervals
    info["intervals"]["mu"] = (np.nan, 1.0)
    with pytest.raises(ValueError, match="mu"):
        ev.episode_row(info, prior, truth, "experiment 1", env_ratios)


def test_a_bad_env_width_ratio_is_named() -> None:
    env = FakePokeEnv("box-0", 3)
    _, info = env.reset(seed=0)
    info["support"] = {p: (lo - 1.0, hi + 1.0) for p, (lo, hi) in info["intervals"].items()}
    info["width_ratios"] = {p: 0.5 for p in PARAMETER_NAMES}
    prior, truth, env_ratios = ev._prior(info)
    assert env_ratios and prior == info["support"]
    assert ev.episode_row(info, prior, truth, "reset", env_ratios)["width_com_z"] == 0.5
    del info["width_ratios"]["com_z"]
    with pytest.raises(ValueError, match=r"width_ratios'\]\['com_z'\] missing"):
        ev.episode_row(info, prior, truth, "experiment 1", env_ratios)


def test_builtin_object_names() -> None:
    assert ev.builtin_objects(6) == ["box-0", "cylinder-0", "prism-0", "composite-0", "box-1",
                                     "cylinder-1"]
    with pytest.raises(ValueError, match="unknown object"):
        ev.parse_object_name("sphere-0")


def test_atomic_write_failure_leaves_old_file_and_no_temp(tmp_path, monkeypatch) -> None:
    target = tmp_path / "x.txt"
    results_io.atomic_write(target, "old")

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        results_io.atomic_write(target, "new")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.txt"]


# --- the agent interface ------------------------------------------------------------------------
def test_random_agent_is_seeded_uniform_and_sb3_compatible() -> None:
    env = FakePokeEnv("box-0", 5)
    obs, info = env.reset(seed=1)
    a, b = RandomAgent(), RandomAgent()
    a.reset(env, seed=3)
    b.reset(env, seed=3)
    draws = [a.act(obs, info) for _ in range(4000)]
    assert draws[:50] == [int(b.predict(obs)[0]) for _ in range(50)]
    counts = np.bincount(draws, minlength=N_ACTIONS)
    assert sps.chisquare(counts).pvalue > 1e-4  # uniform over the 4 behaviours
    act, state = a.predict(np.stack([obs, obs, obs]), state="s")
    assert act.shape == (3,) and state == "s"
    with pytest.raises(ValueError, match="shape"):
        a.predict(obs[:3])
    with pytest.raises(ValueError, match="belief"):
        _ = a.belief
    with pytest.raises(ValueError, match="reset"):
        RandomAgent().act(obs, info)
    with pytest.raises(ValueError, match="Discrete"):
        a.reset(_BoxActionEnv(), seed=0)


def test_predict_works_in_sb3_evaluate_policy() -> None:
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: Monitor(FakePokeEnv("box-0", 3)),
                        lambda: Monitor(FakePokeEnv("box-1", 3))])
    agent = RandomAgent()
    agent.reset(venv.envs[0], seed=0)
    rewards, lengths = evaluate_policy(agent, venv, n_eval_episodes=4,
                                       return_episode_rewards=True)
    assert lengths == [3, 3, 3, 3]
    # each episode's reward is the drop of the summed width fraction: between 3 x 0.05 x 11
    # (all slow shrinks) and the prior's 11
    assert all(0.05 * 3 * 8 < r < 11 for r in rewards)


class _BoxActionEnv(gym.Env):
    action_space = gym.spaces.Box(-1.0, 1.0, (2,))
    observation_space = gym.spaces.Box(-1.0, 1.0, (2,))


def test_registry_lists_random() -> None:
    assert "random" in available_agents()
    assert isinstance(make_agent("random"), RandomAgent)
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("nope")


# --- the real env --------------------------------------------------------------------------------
_REAL = importlib.util.find_spec("poke_gym.envs.poke_v0") is not None


@pytest.mark.skipif(not _REAL, reason="poke_gym/envs/poke_v0.py (UnknownObjectPoke-v0) is not "
                    "in the tree yet")
def test_real_env_smoke(tmp_path: pathlib.Path) -> None:
    cfg = ev.EvalConfig(("random",), ("box-0",), 1, 2, 0, tmp_path, 1, 32, n_boot=50,
                        progress=False)
    ev.evaluate(cfg)
    rows = _rows(tmp_path / "results.csv")
    assert [int(r["experiment"]) for r in rows] == [0, 1, 2]
    # the widths are the env's own width ratios (normalised by its support), bit for bit
    env = ev.make_poke_env("box-0", n_particles=32, experiments=2)
    _, info = env.reset(seed=cfg.tasks()[0].seeds()[0])
    env.close()
    for p in PARAMETER_NAMES:
        assert float(rows[0][f"width_{p}"]) == info["width_ratios"][p]
        # oracle: the interval over the support, and the error over the same denominator
        (lo, hi), (slo, shi) = info["intervals"][p], info["support"][p]
        assert float(rows[0][f"width_{p}"]) == pytest.approx((hi - lo) / (shi - slo), rel=1e-12)
        assert float(rows[0][f"err_{p}"]) == pytest.approx(
            abs(0.5 * (lo + hi) - info["truth"][p]) / (shi - slo), rel=1e-12)
    assert float(rows[0]["width"]) == pytest.approx(sum(info["width_ratios"].values()))
    for r in rows:
        assert np.isfinite(float(r["width"]))
        assert r["cov_mass"] in ("0", "1")
    # the env ran the named object: its truth (from the compiled model) has the spec's mass
    spec = ev.object_spec("box-0")
    assert float(rows[0]["truth_mass"]) == pytest.approx(spec.mass, rel=1e-6)
    assert float(rows[0]["truth_mu"]) == pytest.approx(spec.mu, rel=1e-6)


@pytest.mark.skipif(not _REAL, reason="poke_gym/envs/poke_v0.py is not in the tree yet")
def test_model_based_access_on_the_real_env() -> None:
    from poke_gym.belief.filter import BoundedParticleFilter
    from poke_gym.sim import PokeWorld

    env = ev.make_poke_env("cylinder-0", n_particles=16, experiments=1)
    obs, info = env.reset(seed=3)
    agent = RandomAgent()
    agent.reset(env, seed=0)
    assert isinstance(agent.belief, BoundedParticleFilter)
    assert isinstance(agent.world, PokeWorld)
    assert agent.belief.n_particles == 16
    assert 0 <= agent.act(obs, info) < env.action_space.n
    env.close()


@pytest.mark.skipif(not _REAL, reason="poke_gym/envs/poke_v0.py is not in the tree yet")
@pytest.mark.parametrize("name", ["wedge", "lamp"])
def test_example_user_objects_are_objects_of_the_comparison(name: str) -> None:
    from poke_gym.sim import EXAMPLE_OBJECTS, object_from_mjcf

    env = ev.make_poke_env(name, n_particles=16, experiments=1)
    _, info = env.reset(seed=0)
    env.close()
    assert info["truth"]["mass"] == pytest.approx(object_from_mjcf(EXAMPLE_OBJECTS[name]).mass,
                                                  rel=1e-6)
    ev.check_object_name(name)


def test_an_unknown_object_or_score_is_refused_before_any_episode(tmp_path) -> None:
    with pytest.raises(ValueError, match="unknown object 'ball-0'.*wedge"):
        ev.evaluate(ev.EvalConfig(("random",), ("ball-0",), 1, 1, 0, tmp_path, 1, 16,
                                  progress=False))
    with pytest.raises(ValueError, match="score must be distinct parameters"):
        ev.evaluate(ev.EvalConfig(("random",), ("box-0",), 1, 1, 0, tmp_path, 1, 16,
                                  progress=False, score=("mass", "weight")))
    assert not (tmp_path / "episodes").exists()


def test_score_option_names_the_parameters() -> None:
    base = ["--out", "x", "--quick"]
    assert ev.config_from_args(base).score == LEARNED_PARAMETERS
    assert ev.config_from_args(base + ["--score", "all"]).score == PARAMETER_NAMES
    assert ev.config_from_args(base + ["--score", "mass, mu"]).score == ("mass", "mu")
