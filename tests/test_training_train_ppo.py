"""PPO training script and agent (training/train_ppo.py, ppo_args.py, ppo_callbacks.py,
agents/ppo_agent.py).

Oracles: the command-line values given, SB3's own loader (``PPO.load``), TensorBoard's event
reader against our CSV, exact equality of the parameters of two seeded runs (and inequality
for another seed), the policy's probabilities against a chi-square goodness-of-fit test of
sampled actions, and the env's action space.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import pathlib

import gymnasium as gym
import numpy as np
import pytest
import torch
from scipy import stats
from stable_baselines3.common.callbacks import BaseCallback

from agents.ppo_agent import SHIPPED_POLICY, PPOAgent
from training import ppo_args, train_ppo
from training.ppo_args import Args, field_docs, parse_args
from training.ppo_callbacks import read_episode_log, save_atomic
from training.train_ppo import train

FAKE_ID = "PPOTestFake-v0"


class FakeBeliefEnv(gym.Env):
    """Cheap stand-in with the real env's spaces; reward 1 for action 3, else 0."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, n_particles: int = 16, budget: int = 4) -> None:
        self.observation_space = gym.spaces.Box(-10.0, 10.0, (60,), np.float32)
        self.action_space = gym.spaces.Discrete(47)
        self.budget = budget

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self.np_random.normal(size=60).astype(np.float32), {}

    def step(self, action):
        self._t += 1
        obs = self.np_random.normal(size=60).astype(np.float32)
        width = float(self.np_random.uniform(0, 11))
        info = {"width_ratios": {"mass": width}, "ess": 5.0}
        return obs, float(action == 3), False, self._t >= self.budget, info


if FAKE_ID not in gym.registry:
    gym.register(FAKE_ID, entry_point=FakeBeliefEnv)


def tiny(tmp_path: pathlib.Path, **kw) -> Args:
    base = dict(total_timesteps=8, n_envs=2, vec_env="dummy", n_particles=16, budget=2,
                n_steps=4, batch_size=4, n_epochs=1, eval_freq=0, checkpoint_freq=4,
                runs_dir=str(tmp_path), run_name="run", tensorboard=False, progress=False,
                plot=False)
    base.update(kw)
    return Args(**base)


def params(path: pathlib.Path) -> dict[str, np.ndarray]:
    from stable_baselines3 import PPO

    model = PPO.load(path, device="cpu")
    return {k: v.cpu().numpy().copy() for k, v in model.policy.state_dict().items()}


# --- Args -------------------------------------------------------------------------------------
def test_args_parse_from_command_line():
    args = parse_args(["--seed", "7", "--total-timesteps", "123", "--vec-env", "subproc",
                       "--object-family", "box", "--learning-rate", "0.002", "--no-tensorboard",
                       "--net-arch", "32,16", "--run-name", "none"])
    assert (args.seed, args.total_timesteps, args.vec_env) == (7, 123, "subproc")
    assert (args.object_family, args.learning_rate, args.tensorboard) == ("box", 0.002, False)
    assert args.net_arch == "32,16" and args.run_name is None
    assert parse_args([]) == Args()
    docs = field_docs(Args)
    assert set(docs) == {f.name for f in dataclasses.fields(Args)}
    assert all(len(d) > 10 for d in docs.values())
    with pytest.raises(SystemExit):
        parse_args(["--seed", "x"])
    for bad in (["--n-envs", "0"], ["--vec-env", "fork"], ["--net-arch", "a,b"],
                ["--learning-rate", "nan"]):
        with pytest.raises(ValueError, match=bad[0][2:].replace("-", "_")):
            parse_args(bad)


def test_reward_settings_reach_the_env():
    """``--reward-parameters`` and ``--geometry-weight`` become the env's reward settings
    (``learned`` is poke_gym.LEARNED_PARAMETERS); by default neither is passed."""
    import gymnasium as gym

    from poke_gym import LEARNED_PARAMETERS
    assert "reward_parameters" not in train_ppo.env_kwargs(Args())
    assert "geometry_weight" not in train_ppo.env_kwargs(Args())
    args = parse_args(["--reward-parameters", "learned", "--geometry-weight", "0"])
    kw = train_ppo.env_kwargs(args)
    assert kw["reward_parameters"] == tuple(LEARNED_PARAMETERS) and kw["geometry_weight"] == 0.0
    cfg = gym.make("UnknownObjectPoke-v0", **kw).unwrapped.config
    assert {n for n, _ in cfg.reward_parameters} == set(LEARNED_PARAMETERS)
    assert cfg.geometry_weight == 0.0
    kw = train_ppo.env_kwargs(parse_args(["--reward-parameters", "mass, mu"]))
    assert kw["reward_parameters"] == ("mass", "mu")
    for bad in (["--reward-parameters", "mass,foo"], ["--reward-parameters", ","],
                ["--geometry-weight", "-1"], ["--geometry-weight", "inf"]):
        with pytest.raises(ValueError, match=bad[0][2:].replace("-", "_")):
            parse_args(bad)


def test_run_name_format():
    name = ppo_args.run_name(Args(seed=4, exp_name="x"), now=0.0)
    assert name == "UnknownObjectPoke-v0__x__4__19700101-000000"


# --- atomic saving -----------------------------------------------------------------------------
class _Broken:
    """A model whose save writes half a file and fails."""

    def save(self, fh):
        fh.write(b"PK half")
        raise OSError("disk full")


class _Good:
    def __init__(self, payload: bytes) -> None:
        self.payload = payload

    def save(self, fh):
        fh.write(self.payload)


def test_save_atomic_keeps_old_file_on_failure(tmp_path):
    target = tmp_path / "model.zip"
    save_atomic(_Good(b"complete"), target)
    with pytest.raises(OSError, match="disk full"):
        save_atomic(_Broken(), target)
    assert target.read_bytes() == b"complete"
    assert target.stat().st_mode & 0o777 == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip"]
    assert save_atomic(_Good(b"x"), tmp_path / "other") == tmp_path / "other.zip"


# --- training ----------------------------------------------------------------------------------
def test_tiny_training_real_env_writes_loadable_checkpoints(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run = train(tiny(tmp_path, tensorboard=True, plot=True))
    ckpts = sorted((run / "checkpoints").glob("*.zip"))
    assert [p.name for p in ckpts] == ["ppo_4_steps.zip", "ppo_8_steps.zip"]
    final = params(run / "final_model.zip")
    for ckpt in ckpts:  # saved mid-rollout, before the update: same tensors, other values
        last = params(ckpt)
        assert {k: v.shape for k, v in last.items()} == {k: v.shape for k, v in final.items()}
    assert not [p for p in run.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"]
    assert (run / "training_curve.png").stat().st_size > 1000
    # belief/ tags: TensorBoard's reader against the per-episode CSV
    with open(run / "episodes.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    rows = {k: np.array([float(r[k]) for r in table]) for k in table[0]}
    assert len(table) == 4  # 8 steps over 2 envs with budget 2: 4 episodes
    assert np.all((rows["total_width"] >= 0) & (rows["total_width"] <= 11.0 + 1e-9))
    assert np.all((rows["coverage"] >= 0) & (rows["coverage"] <= 1))
    assert np.all(rows["length"] == 2) and np.all(np.isfinite(rows["return"]))
    acc = EventAccumulator(str(next((run / "tb").iterdir()))).Reload()
    assert {"belief/total_width", "belief/coverage", "belief/ess"} <= set(acc.Tags()["scalars"])
    logged = [e.value for e in acc.Scalars("belief/total_width")]
    assert len(logged) == 1  # one rollout of 2 x 4 steps, one dump
    assert np.isclose(logged[0], rows["total_width"].mean(), rtol=1e-6)


def test_training_is_deterministic_given_seed(tmp_path):
    kw = dict(env_id=FAKE_ID, total_timesteps=256, n_steps=64, batch_size=32, n_epochs=2,
              budget=4, checkpoint_freq=0)
    a = params(train(tiny(tmp_path / "a", seed=3, **kw)) / "final_model.zip")
    b = params(train(tiny(tmp_path / "b", seed=3, **kw)) / "final_model.zip")
    c = params(train(tiny(tmp_path / "c", seed=4, **kw)) / "final_model.zip")
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not all(np.array_equal(a[k], c[k]) for k in a)


# --- the agent ---------------------------------------------------------------------------------
needs_policy = pytest.mark.skipif(not SHIPPED_POLICY.is_file(),
                                  reason="shipped policy not trained yet")


@needs_policy
def test_shipped_policy_acts_on_real_env():
    env = gym.make("poke_gym:UnknownObjectPoke-v0", n_particles=16, budget=2)
    obs, info = env.reset(seed=5)
    agent = PPOAgent()
    agent.reset(env, seed=1)
    for _ in range(2):
        agent.observe(info)
        action = agent.act(obs, info)
        assert env.action_space.contains(action)
        probs = agent.action_probabilities(obs)
        assert action == int(np.argmax(probs))
        batch, _ = agent.predict(np.stack([obs, obs]))
        assert batch.shape == (2,) and np.all(batch == action)
        obs, _, term, trunc, info = env.step(action)
    env.close()


@needs_policy
def test_stochastic_mode_samples_the_policy_distribution():
    env = FakeBeliefEnv()
    obs, _ = env.reset(seed=0)
    agent = PPOAgent(deterministic=False)
    agent.reset(env, seed=11)
    draws = [agent.act(obs, {}) for _ in range(3000)]
    agent.reset(env, seed=11)
    assert draws[:50] == [agent.act(obs, {}) for _ in range(50)]
    probs = agent.action_probabilities(obs)
    counts = np.bincount(draws, minlength=47)
    # pool rare actions so every expected count is >= 5 (chi-square validity)
    expected = probs * len(draws)
    keep = expected >= 5
    f_obs = np.append(counts[keep], counts[~keep].sum())
    f_exp = np.append(expected[keep], expected[~keep].sum())
    if f_exp[-1] < 5:
        f_obs, f_exp = f_obs[:-1], f_exp[:-1]
        f_exp = f_exp * f_obs.sum() / f_exp.sum()
    assert stats.chisquare(f_obs, f_exp).pvalue > 1e-4


@needs_policy
def test_space_mismatch_is_named():
    class Wrong(FakeBeliefEnv):
        def __init__(self):
            super().__init__()
            self.observation_space = gym.spaces.Box(-10.0, 10.0, (59,), np.float32)

    agent = PPOAgent()
    with pytest.raises(ValueError, match=r"observation shape is \(59,\)"):
        agent.reset(Wrong(), seed=0)
    env = FakeBeliefEnv()
    env.action_space = gym.spaces.Discrete(40)
    with pytest.raises(ValueError, match="Discrete"):
        agent.reset(env, seed=0)
    with pytest.raises(ValueError, match="reset"):
        PPOAgent().act(np.zeros(60, np.float32), {})


def test_missing_or_bad_policy_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="train_ppo"):
        PPOAgent(path=tmp_path / "nothing.zip")
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a loadable"):
        PPOAgent(path=bad)


def test_agent_loads_a_trained_path(tmp_path):
    run = train(tiny(tmp_path, env_id=FAKE_ID, total_timesteps=16, n_steps=8, budget=4,
                     checkpoint_freq=0))
    agent = PPOAgent(path=run / "final_model.zip")
    env = FakeBeliefEnv()
    obs, _ = env.reset(seed=2)
    agent.reset(env, seed=0)
    x = torch.as_tensor(obs[None])
    with torch.no_grad():
        logits = agent.model.policy.action_net(
            agent.model.policy.mlp_extractor.forward_actor(agent.model.policy.extract_features(
                x, agent.model.policy.pi_features_extractor)))
    assert agent.act(obs, {}) == int(torch.argmax(logits))


class _Flaky(FakeBeliefEnv):
    """Raises in step number ``fail_at`` (1-based) and in the first ``bad_resets`` resets."""

    def __init__(self, fail_at: int, bad_resets: int = 0) -> None:
        super().__init__(budget=10)
        self.fail_at, self.bad_resets = fail_at, bad_resets

    def reset(self, *, seed=None, options=None):
        if self.bad_resets > 0:
            self.bad_resets -= 1
            raise RuntimeError("qhull precision error")
        return super().reset(seed=seed)

    def step(self, action):
        if self._t + 1 == self.fail_at:
            self._t += 1
            raise RuntimeError("QH6297 precision error")
        return super().step(action)


def test_env_errors_end_the_episode_not_the_run():
    env = train_ppo.SurviveEnvErrors(_Flaky(fail_at=2, bad_resets=2))
    obs0, _ = env.reset(seed=1)
    obs, *_ = env.step(0)
    out = env.step(3)
    assert out[1:4] == (0.0, False, True) and "QH6297" in out[4]["env_error"]
    assert np.array_equal(out[0], obs) and env.errors == 3  # 2 failed resets + 1 step
    with pytest.raises(RuntimeError, match="qhull"):
        train_ppo.SurviveEnvErrors(_Flaky(fail_at=0, bad_resets=9)).reset(seed=0)


# --- resuming ----------------------------------------------------------------------------------
class _Interrupt(BaseCallback):
    """Raise KeyboardInterrupt (as Ctrl-C would) once ``at`` timesteps are reached."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True


def test_interrupted_run_resumes_from_its_latest_checkpoint(tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    kw = dict(env_id=FAKE_ID, total_timesteps=64, n_steps=8, batch_size=8, budget=4,
              checkpoint_freq=16, eval_freq=16, eval_episodes=1)
    whole = train(tiny(tmp_path / "whole", **kw))
    original = train_ppo._callbacks
    monkeypatch.setattr(train_ppo, "_callbacks", lambda *a: original(*a) + [_Interrupt(40)])
    with pytest.raises(KeyboardInterrupt):
        train(tiny(tmp_path, **kw))
    monkeypatch.undo()
    run = tmp_path / "run"
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "ppo_16_steps.zip", "ppo_32_steps.zip"]
    before = read_episode_log(run / "episodes.csv", upto=10**9)  # written at rollout ends
    assert max(r["timesteps"] for r in before) == 32 and len(before) == 8
    with pytest.raises(ValueError, match="--resume"):
        train(tiny(tmp_path, **kw))  # an existing run is never overwritten
    with pytest.raises(ValueError, match="learning_rate"):
        train(tiny(tmp_path, resume=True, learning_rate=0.5, **kw))
    train(tiny(tmp_path, resume=True, **kw))
    assert PPO.load(run / "final_model.zip", device="cpu").num_timesteps == 64
    after = read_episode_log(run / "episodes.csv", upto=10**9)
    assert repr(after[:8]) == repr(before) and len(after) == 16  # 2 envs, 4 episodes per 32
    assert [r["timesteps"] for r in after] == sorted(r["timesteps"] for r in after)
    with np.load(run / "eval" / "evaluations.npz") as ev:
        assert ev["timesteps"].tolist() == [16, 32, 48, 64]
    with np.load(whole / "eval" / "evaluations.npz") as ev:
        assert ev["timesteps"].tolist() == [16, 32, 48, 64]
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == sorted(
        p.name for p in (whole / "checkpoints").iterdir())
    stats_doc = json.loads((run / "stats.json").read_text())
    assert stats_doc["resumed_from"] == 32 and stats_doc["timesteps"] == 64
    assert not [p for p in run.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"]
