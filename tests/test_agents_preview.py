"""The planners' predicted observations (agents/preview.py).

Oracles: the env's own step (the observations it really produces) and the closed-loop run on
a world copy; the env's settings for what an observation needs (contact force, motion cases).
"""

from __future__ import annotations

import numpy as np
import pytest

from agents.prediction import PredictionConfig
from agents.preview import (
    observation_context,
    predict_observations,
    predicted_observation,
    push_preview,
    simulate_exact,
)
from poke_gym import PARAMETER_NAMES
from poke_gym.sim.preview import PreviewInstant, PreviewStart
from training.evaluate import make_poke_env


def _env(seed: int = 3):
    env = make_poke_env("box-0", n_particles=32, experiments=2)
    obs, info = env.reset(seed=seed)
    return env, obs, info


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


@pytest.mark.parametrize(("scene", "tol"), [("world", 0.25), ("known", 0.4)])
def test_fast_prediction_with_truth_resembles_env_observation(scene, tol):
    """With the true parameters the fast path sees the motion cases the env sees, and forces
    near its: within 25% + 0.5 N on the world's own scene (the preview's machinery), within
    40% + 0.5 N on the scene the planners use (the default hypothesis at the measured pose;
    on the centred slide's second instant measured 0.32 there, 0.35 with the outer bound,
    against 0.30 on the world's scene)."""
    env, obs, info = _env(1)
    u = env.unwrapped
    truth = np.array([info["truth"][k] for k in PARAMETER_NAMES])
    start = PreviewStart.of_world(u.world) if scene == "world" else None
    for b in (0, 4):
        pred = predict_observations(u, truth[None], [b], PredictionConfig(),
                                    push_preview(u, start=start))
        got = pred.observations[(b, 0)]
        _, actual = simulate_exact(u, b)
        moving = [o for o in actual if o.motion != "stationary"]
        assert got and moving
        for p in got:
            assert p.motion in {o.motion for o in moving}
            near = min(np.linalg.norm(p.force - o.force) for o in moving)
            assert near < tol * np.linalg.norm(p.force) + 0.5
    env.close()


def test_prediction_leaves_probes_empty():
    env, obs, info = _env(2)
    u = env.unwrapped
    probes = [b.index for b in u.world.behaviours if b.kind.startswith("probe")]
    pred = predict_observations(u, u.filter.particles[:2], probes, PredictionConfig())
    assert pred.observations == {} and pred.rollout_steps == 0
    env.close()


def _instant(v, w, force=(2.0, 0.0, 0.0)) -> PreviewInstant:
    return PreviewInstant(time=0.0, position=np.array([0.0, 0.0, 0.03]), rotation=np.eye(3),
                          velocity=np.asarray(v, float), omega=np.asarray(w, float),
                          acceleration=np.zeros(3), alpha=np.zeros(3),
                          force=np.asarray(force, float),
                          contact_point=np.array([-0.05, 0.0, 0.02]))


def test_predicted_observation_follows_the_envs_settings():
    """The env's contact force, its motion cases and the context's band decide; a slide
    gives a translating observation with the env's footprint and covariances."""
    env, _, _ = _env(2)
    u = env.unwrapped
    ctx = observation_context(u, u.world.config.tip_radius, 1.25)
    slide = predicted_observation(_instant([0.05, 0, 0], [0, 0, 0]), ctx)
    assert slide is not None and slide.motion == "translating"
    np.testing.assert_array_equal(slide.force_cov, ctx.force_cov)
    assert len(slide.footprint) >= 3
    weak = _instant([0.05, 0, 0], [0, 0, 0], force=(0.5 * ctx.contact_force, 0, 0))
    assert predicted_observation(weak, ctx) is None
    spin = _instant([0.05, 0, 0], [0, 0, 1.1 * ctx.spin])  # inside the band of 1.25
    assert predicted_observation(spin, ctx) is None
    wide = observation_context(u, u.world.config.tip_radius, 1.05)
    assert predicted_observation(spin, wide) is not None
    if "pivoting" not in ctx.motions:
        assert predicted_observation(_instant([0, 0, 0], [1.0, 0, 0]), ctx) is None
    env.close()
