"""UnknownObjectPoke-v0: the Gymnasium contract, determinism, pickling, vector envs, errors."""

from __future__ import annotations

import pickle
import subprocess
import sys

import gymnasium
import numpy as np
import pytest

import poke_gym  # noqa: F401  (registers the env)
from poke_gym import PARAMETER_NAMES
from poke_gym.envs.config import ENV_FILTER_OPTIONS
from poke_gym.envs.experiment import ExperimentConfig
from poke_gym.envs.poke_v0 import UnknownObjectPokeEnv
from poke_gym.estimation import EstimationSettings
from poke_gym.sim import SimulationUnstable

SMALL = {"n_particles": 32, "budget": 2, "object_family": "box"}
CHEAP = {"n_particles": 16, "budget": 2, "object_family": "box",
         "experiment": ExperimentConfig(estimation=EstimationSettings(
             half_window=10, rotation_noise_frame="body", max_instants=1))}
BOX = """<body>
  <geom type="box" size=".04 .03 .02" density="500" friction=".5"/>
  <site name="marker" pos=".01 0 .02"/>
</body>"""


def _make(**kw):
    return gymnasium.make("UnknownObjectPoke-v0", **{**SMALL, **kw})


def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs, info["intervals"])]
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out.append((obs, info["intervals"], r, te, tr, info["reward_terms"]))
    return out


def _fresh_python(code: str) -> str:
    """What ``code`` prints in a new interpreter (nothing imported yet)."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return out.stdout.strip()


def test_registration_both_ways():
    assert _fresh_python("import gymnasium\n"
                         "env = gymnasium.make('poke_gym:UnknownObjectPoke-v0', n_particles=16)\n"
                         "print(type(env.unwrapped).__name__)") == "UnknownObjectPokeEnv"
    env = gymnasium.make("UnknownObjectPoke-v0", **SMALL)  # poke_gym imported above
    assert isinstance(env.unwrapped, UnknownObjectPokeEnv)
    spec = gymnasium.spec("UnknownObjectPoke-v0")
    assert spec.max_episode_steps is None  # the env's budget ends episodes
    assert spec.entry_point == "poke_gym.envs.poke_v0:UnknownObjectPokeEnv"
    env.close()


def test_importing_poke_gym_registers_without_mujoco():
    assert _fresh_python("import sys, poke_gym, gymnasium\n"
                         "assert 'mujoco' not in sys.modules and 'torch' not in sys.modules\n"
                         "print(gymnasium.spec('UnknownObjectPoke-v0').entry_point)"
                         ) == "poke_gym.envs.poke_v0:UnknownObjectPokeEnv"


def _episode_length(env, action=46):
    """Steps until the episode ends, with the cheapest behaviour (a top probe)."""
    env.reset(seed=0)
    for n in range(1, 100):
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            assert truncated and not terminated and info["experiments"] == n
            return n
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize("budget, limit", [(3, None), (3, "budget"), (3, -1), (40, None),
                                           (40, "budget")])
def test_budget_is_the_episode_length(budget, limit):
    """budget=N gives N experiments with max_episode_steps omitted, equal to N, or -1 (no
    TimeLimit), past the 20 of the default budget."""
    kw = {**CHEAP, "budget": budget, "width_tolerance": 1e-9}
    if limit is not None:
        kw["max_episode_steps"] = budget if limit == "budget" else limit
    env = gymnasium.make("UnknownObjectPoke-v0", **kw)
    assert _episode_length(env) == budget
    env.close()


@pytest.mark.parametrize("kw, limit", [({"budget": 40}, 20), ({}, 40), ({"budget": 3}, 2)])
def test_conflicting_max_episode_steps_is_refused(kw, limit):
    with pytest.raises(ValueError, match=f"max_episode_steps={limit} differs from budget"):
        gymnasium.make("UnknownObjectPoke-v0", max_episode_steps=limit, **kw)


def test_sb3_vector_env_ends_at_the_budget():
    from stable_baselines3.common.env_util import make_vec_env

    vec = make_vec_env("UnknownObjectPoke-v0", n_envs=2, seed=0,
                       env_kwargs={**CHEAP, "budget": 3, "width_tolerance": 1e-9})
    vec.reset()
    for step in range(1, 4):
        _, _, dones, infos = vec.step(np.array([46, 45]))
        assert dones.tolist() == [step == 3] * 2
    assert all(i["TimeLimit.truncated"] for i in infos)
    vec.close()


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    env = UnknownObjectPokeEnv(**CHEAP)
    check_env(env, skip_render_check=True)


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(UnknownObjectPokeEnv(**CHEAP), warn=True)


def test_info_contract_and_reward_sum():
    env = _make()
    _, info0 = env.reset(seed=3)
    prior = env.unwrapped.prior.support()
    for i, name in enumerate(PARAMETER_NAMES[:5]):  # inertia ranges are loose outer bounds
        lo, hi = info0["intervals"][name]
        # the reset intervals are the prior's: they reach its range up to particle sampling
        assert lo <= prior[i, 0] + 0.2 * (prior[i, 1] - prior[i, 0])
        assert hi >= prior[i, 1] - 0.2 * (prior[i, 1] - prior[i, 0])
    assert set(info0["truth"]) == set(PARAMETER_NAMES) | {"volume"}
    assert {"inner_volume", "outer_volume"} <= set(info0["geometry"])
    for key in ("ess", "degenerate", "simulation_unstable", "reward_terms"):
        assert key in info0
    obs, r, te, tr, info = env.step(0)
    assert isinstance(r, float)
    assert r == sum(info["reward_terms"].values())
    assert env.observation_space.contains(obs)
    # the truth lies between the geometry's inner and outer volumes
    g, vol = info["geometry"], info["truth"]["volume"]
    assert g["inner_volume"] <= vol * 1.02 and vol <= g["outer_volume"] * 1.001


def test_seeded_episodes_are_bit_identical():
    a = _rollout(_make(), 11, [0, 19])
    b = _rollout(_make(), 11, [0, 19])
    for sa, sb in zip(a, b, strict=True):
        np.testing.assert_array_equal(sa[0], sb[0])
        assert sa[1:] == sb[1:]
    c = _rollout(_make(), 12, [])
    assert not np.array_equal(a[0][0], c[0][0])


def test_pickle_mid_episode_continues_identically():
    env = UnknownObjectPokeEnv(**SMALL, render_mode="rgb_array")
    env.reset(seed=5)
    env.step(1)
    copy = pickle.loads(pickle.dumps(env))
    o1, r1, *_, i1 = env.step(20)
    o2, r2, *_, i2 = copy.step(20)
    np.testing.assert_array_equal(o1, o2)
    assert r1 == r2 and i1["intervals"] == i2["intervals"]


def test_vector_envs_run():
    kw = {**SMALL, "budget": 1}
    sync = gymnasium.vector.SyncVectorEnv([lambda: _make(**kw) for _ in range(2)])
    obs, _ = sync.reset(seed=[0, 1])
    assert obs.shape == (2, 60)
    obs, rew, *_ = sync.step(np.array([0, 1]))
    assert obs.shape == (2, 60) and rew.shape == (2,)
    sync.close()
    asyn = gymnasium.vector.AsyncVectorEnv([lambda: _make(**kw) for _ in range(2)],
                                           context="spawn")
    obs, _ = asyn.reset(seed=[0, 1])
    obs2, rew2, *_ = asyn.step(np.array([0, 1]))
    assert obs2.shape == (2, 60) and np.all(np.isfinite(obs2))
    asyn.close()


@pytest.mark.parametrize("action", [-1, 47, 2.5, "3"])
def test_action_outside_space(action):
    env = UnknownObjectPokeEnv(**SMALL)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


@pytest.mark.parametrize("kw, word", [
    ({"n_particles": 4}, "n_particles"), ({"n_particles": "many"}, "n_particles"),
    ({"budget": 0}, "budget"), ({"object_family": "sphere"}, "object_family"),
    ({"mass_range": (2.0, 1.0)}, "mass_range"), ({"mu_range": "low"}, "mu_range"),
    ({"noise": {"bogus": 1.0}}, "noise"), ({"render_mode": "human"}, "render_mode"),
    ({"object_mjcf": "<body><geom type='box'"}, "malformed XML"),
    ({"object_mjcf": 3}, "object_mjcf"), ({"budget": True}, "budget"),
    ({"budget": 2.0}, "budget"), ({"width_tolerance": 0.0}, "width_tolerance"),
    ({"width_tolerance": "small"}, "width_tolerance"), ({"geometry_weight": -1}, "geometry_weight"),
    ({"geometry_weight": float("nan")}, "geometry_weight"), ({"noise": 3}, "noise"),
    ({"filter_options": [("jitter", 1)]}, "filter_options"), ({"experiment": {}}, "experiment"),
    ({"mass_range": (0.0, 1.0)}, "mass_range"), ({"mu_range": (0.1, float("inf"))}, "mu_range"),
])
def test_malformed_keywords(kw, word):
    with pytest.raises(ValueError, match=word):
        UnknownObjectPokeEnv(**{**SMALL, **kw})


def test_settings_are_one_frozen_normalised_record():
    import dataclasses

    from poke_gym.envs.config import EnvConfig
    from poke_gym.sim import SensorNoise

    env = UnknownObjectPokeEnv(n_particles=np.int64(32), budget=np.int32(3), mass_range=[1, 2],
                               noise={"tip_force": 0.1}, filter_options={"jitter": 0.5})
    cfg = env.config
    assert isinstance(cfg, EnvConfig) and type(cfg.n_particles) is int and cfg.budget == 3
    assert cfg.mass_range == (1.0, 2.0) and isinstance(cfg.noise, SensorNoise)
    np.testing.assert_array_equal(cfg.noise.tip_force, [0.1, 0.1, 0.1])
    assert cfg.filter_options == {**ENV_FILTER_OPTIONS, "jitter": 0.5}
    assert isinstance(cfg.experiment, ExperimentConfig)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.budget = 5  # type: ignore[misc]
    # the env's keywords are exactly the record's fields, each with a check and a doc line
    for f in dataclasses.fields(EnvConfig):
        assert callable(f.metadata["check"]) and f.metadata["doc"], f.name
    default = UnknownObjectPokeEnv().config
    assert (default.budget, default.n_particles, default.mass_range) == (20, 256, (0.05, 5.0))


def test_unknown_keyword_is_rejected():
    with pytest.raises(TypeError):
        UnknownObjectPokeEnv(particles=10)


def test_unstable_simulation_truncates_and_keeps_belief():
    env = UnknownObjectPokeEnv(**{**SMALL, "budget": 5})
    env.reset(seed=2)
    env.step(0)
    before = env.filter.interval_array().copy()
    n_obs = len(env.filter.history)

    def boom(index):
        raise SimulationUnstable("injected")

    env.world.run_behaviour = boom
    obs, r, te, tr, info = env.step(1)
    assert tr and not te and info["simulation_unstable"] and r == 0.0
    np.testing.assert_array_equal(env.filter.interval_array(), before)
    assert len(env.filter.history) == n_obs


def test_a_tumbling_object_gives_no_observation_and_no_exception(monkeypatch):
    """Seed 165 of random experiments tumbles its object in the 7th (the kinematics fit's
    TooFastError used to escape env.step); the experiment now gives no observation."""
    import poke_gym.envs.experiment as glue
    from poke_gym.estimation import TooFastError

    raised = []
    original = glue.experiment_observations

    def spy(*args, **kwargs):
        try:
            return original(*args, **kwargs)
        except TooFastError:
            raised.append(True)
            raise

    monkeypatch.setattr(glue, "experiment_observations", spy)
    env = UnknownObjectPokeEnv(n_particles=32, budget=7)
    env.reset(seed=165)
    rng = np.random.default_rng(165)
    for _ in range(7):
        n_obs = len(env.filter.history)
        _, _, te, tr, info = env.step(int(rng.integers(env.action_space.n)))
    assert raised, "seed 165 no longer tumbles: pick another tumbling episode for this test"
    assert tr and not info["simulation_unstable"]
    assert len(env.filter.history) == n_obs  # the tumbling experiment added nothing


def test_user_object_truth_is_analytic():
    env = UnknownObjectPokeEnv(object_mjcf=BOX, n_particles=32, budget=1)
    _, info = env.reset(seed=0)
    t = info["truth"]
    a, b, c = 0.04, 0.03, 0.02
    m = 500 * 8 * a * b * c
    assert t["mass"] == pytest.approx(m, rel=1e-9)
    assert (t["com_x"], t["com_y"], t["com_z"]) == pytest.approx((-0.01, 0.0, -0.02), abs=1e-9)
    assert t["izz"] == pytest.approx(m * (4 * a * a + 4 * b * b) / 12, rel=1e-6)
    assert t["mu"] == pytest.approx(0.5)
    # the COM prior holds the true COM (outer geometry bound from the overhead view)
    lo, hi = info["geometry"]["com_box"]
    com = np.array([t["com_x"], t["com_y"], t["com_z"]])
    assert np.all(lo <= com) and np.all(com <= hi)


def test_truth_inside_intervals_after_a_few_experiments():
    """A short episode: the belief learns and keeps the simulator's truth (coverage spot check;
    the 30-episode study is benchmarks/env_coverage.py). Seed 4's object slides under these
    pushes (translating and rotating instants); on seed 0's the three slides only give
    stationary instants, which bound m mu from below but identify neither alone."""
    env = _make(n_particles=64, budget=3, object_family=None)
    env.reset(seed=4)
    for a in (1, 7, 13):  # slides from three directions
        *_, info = env.step(a)
    truth, iv = info["truth"], info["intervals"]
    for name in ("mass", "mu", "com_x", "com_y", "com_z"):
        assert iv[name][0] <= truth[name] <= iv[name][1], name
    motions = {o.motion for o in env.unwrapped.filter.history}
    assert {"translating", "rotating"} <= motions
    assert min(info["width_ratios"][k] for k in ("mass", "mu", "com_x", "com_y")) < 0.8
    # the slides' accelerating part separates m from mu: both narrow, not only their product
    # (0.08 and 0.12 of the prior here; constant-speed slides, slide_accel = 0: 0.40 and 0.97)
    assert info["width_ratios"]["mass"] < 0.3 and info["width_ratios"]["mu"] < 0.3


def test_render_rgb_array():
    import mujoco

    try:  # probe the OpenGL backend alone, so a rendering bug in the env is not a skip
        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8).close()
    except Exception as exc:  # no OpenGL on this machine
        pytest.skip(f"no rendering backend: {exc}")
    env = UnknownObjectPokeEnv(**SMALL, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 0
    env.close()
    assert UnknownObjectPokeEnv(**SMALL).render() is None


def test_env_filter_options_merge_under_the_users():
    """The env's filter defaults (12-sided friction polygons) apply unless the user's
    ``filter_options`` say otherwise; a malformed option is refused by the filter."""
    from poke_gym.envs.config import ENV_FILTER_OPTIONS

    env = UnknownObjectPokeEnv(**SMALL)
    env.reset(seed=0)
    assert env.filter.options["hull_resolution"] == ENV_FILTER_OPTIONS["hull_resolution"] == 12
    env = UnknownObjectPokeEnv(**SMALL, filter_options={"hull_resolution": 16})
    env.reset(seed=0)
    assert env.filter.options["hull_resolution"] == 16
    with pytest.raises(ValueError, match="hull_resolution"):
        UnknownObjectPokeEnv(**SMALL, filter_options={"hull_resolution": 2})
