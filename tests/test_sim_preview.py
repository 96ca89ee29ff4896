"""The planners' push preview (poke_gym/sim/preview.py) against the world it previews.

Oracles: the world's own behaviour run (its recentred start, its silhouette with noise-free
sensors, the tip's position when it first touches), physics (a centre of mass far beyond the
support makes the object fall over) and numpy's least-squares slope.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from poke_gym.sim import PokeWorld, SensorNoise, random_object
from poke_gym.sim.preview import PreviewStart, PushPreview, slope_weights
from poke_gym.sim.rollout import theta_of_model


def _world(seed: int = 2, family: str = "box") -> PokeWorld:
    rng = np.random.default_rng(seed)
    return PokeWorld(random_object(rng, family), rng, noise=SensorNoise.none())


def _preview(world: PokeWorld) -> PushPreview:
    return PushPreview(PreviewStart.of_world(world), motion=world.motion,
                       tip_radius=world.config.tip_radius,
                       recentre_radius=world.recentre_radius)


def test_preview_starts_where_the_worlds_behaviour_starts():
    """One recentring rule: moved beyond the radius, the object is brought back alike."""
    world = _world()
    a = world.index.obj_qpos
    world.data.qpos[a:a + 2] = [0.15, -0.05]
    mujoco.mj_forward(world.model, world.data)
    before = world.get_state()
    preview = _preview(world)
    np.testing.assert_array_equal(world.get_state(), before)  # the world is left alone
    result = world.run_behaviour(0)
    assert result.recentred
    np.testing.assert_array_equal(preview.state, result.initial_state)


def test_view_is_the_worlds_silhouette_without_noise():
    world = _world()
    preview = _preview(world)
    ours, theirs = preview.view(), world.silhouette()
    np.testing.assert_array_equal(ours.depth, theirs.depth)
    np.testing.assert_array_equal(ours.points, theirs.points)


@pytest.mark.parametrize("behaviour", [0, 4, 19, 30])
def test_planned_push_starts_before_the_worlds_first_contact(behaviour):
    """The tip starts on the behaviour's ray, at most ``gap`` before the point where the
    world's closed-loop approach first touches the object (the ray-cast contact is a bound:
    a slanted face meets the sphere before its rim rays do; measured 1.5 to 4.0 mm here)."""
    world = _world()
    preview = _preview(world)
    gap = 0.004
    push = preview.plan_push(world.behaviours[behaviour], preview.view(), gap, 0.8)
    assert push is not None and push.behaviour == behaviour
    tip0 = push.state[1 + world.index.tip_qpos]  # state: time, then qpos
    assert push.controls.shape == (len(push.controls), 3)
    step = push.controls[push.push_start - 1] - tip0
    direction = step / np.linalg.norm(step)
    result = world.run_behaviour(behaviour)
    rel = result.true_tip_pos[np.flatnonzero(result.contact)[0]] - tip0
    assert 0.0 < rel @ direction <= gap + 2e-4
    assert np.linalg.norm(np.cross(rel, direction)) < 1e-5


def test_probes_plan_no_push():
    world = _world()
    preview = _preview(world)
    probes = [b for b in world.behaviours if b.kind.startswith("probe")]
    assert all(preview.plan_push(b, preview.view(), 0.004) is None for b in probes)


def test_resting_truth_rests_and_an_outside_com_falls():
    world = _world(1)
    truth = theta_of_model(world.model, world.index)
    outside = truth.copy()
    outside[1:3] += 0.3   # the centre of mass 0.4 m beyond any side of a box of a few cm
    outside[3] += 0.05
    mask = _preview(world).resting(np.stack([truth, outside]))
    assert mask.tolist() == [True, False]
    assert _preview(world).resting(np.zeros((0, 11))).shape == (0,)


def test_run_of_no_push_is_empty():
    world = _world()
    run = _preview(world).run(theta_of_model(world.model, world.index)[None], [], 5, 25)
    assert run.instants == {} and run.steps == 0


def test_accept_and_keep_give_the_head_of_the_full_run():
    """Oracle: the full run (every sampled step), filtered and cut afterwards. Stopping a
    (push, particle) early changes nothing in what it keeps, bit for bit, nor in the other
    pushes' instants (each instant is a pure function of its states)."""
    world = _world()
    preview = _preview(world)
    view = preview.view()
    pushes = [p for p in (preview.plan_push(world.behaviours[i], view, 0.004, 0.8)
                          for i in (0, 4, 19, 30)) if p is not None]
    assert len(pushes) >= 2
    truth = theta_of_model(world.model, world.index)
    thetas = np.stack([truth, truth * np.r_[1.3, 1, 1, 1, 0.6, np.full(6, 1.3)]])
    full = preview.run(thetas, pushes, 5, 25).instants

    def accept(inst):  # refuse some instants: the slow ones
        return None if np.linalg.norm(inst.velocity) < 0.004 else inst.force.tobytes()

    cut = preview.run(thetas, pushes, 5, 25, accept=accept, keep=2).instants
    assert set(cut) == set(full)
    n_cut = 0
    for key, instants in full.items():
        expect = [x for x in (accept(i) for i in instants) if x is not None][:2]
        assert cut[key] == expect
        n_cut += len(expect) < len(instants)
    assert n_cut > 0  # the test exercises the early stop
    with pytest.raises(ValueError, match="keep"):
        preview.run(thetas, pushes, 5, 25, keep=-1)
    empty = preview.run(thetas, pushes, 5, 25, keep=0).instants
    assert set(empty) == set(full) and not any(empty.values())


def test_an_instant_does_not_depend_on_what_its_scratch_data_held():
    """A warm start left in the scratch data (MuJoCo before 3.3.6 wrote it in every
    ``mj_forward``) changes no instant, bit for bit: the early stop above relies on it."""
    world = _world()
    preview = _preview(world)
    push = preview.plan_push(world.behaviours[0], preview.view(), 0.004, 0.8)
    truth = theta_of_model(world.model, world.index)
    models = preview.models(truth[None])
    states, _, _ = preview.roll(models, [push])
    row = len(push.controls) - 30
    fresh = preview.instant(models[0], mujoco.MjData(models[0]), states[0], push.controls,
                            row, 25)
    dirty = mujoco.MjData(models[0])
    dirty.qacc_warmstart[:] = np.random.default_rng(0).normal(size=dirty.qacc_warmstart.shape)
    again = preview.instant(models[0], dirty, states[0], push.controls, row, 25)
    assert fresh is not None and again is not None
    for name in ("force", "contact_point", "position", "velocity", "acceleration"):
        assert getattr(again, name).tobytes() == getattr(fresh, name).tobytes(), name


def test_slope_weights_reproduce_the_least_squares_slope():
    """Oracle: numpy's polyfit slope of the running sum of random accelerations equals the
    kernel-weighted accelerations (all rows sampled); the weights are a convex combination
    also when only every 5th row is sampled."""
    rng = np.random.default_rng(3)
    rows = np.arange(40, 91)
    for _ in range(5):
        a = rng.normal(size=len(rows))
        v = np.cumsum(a)
        slope = np.polyfit(rows.astype(float), v, 1)[0]
        assert slope_weights(rows, rows) @ a == pytest.approx(slope, rel=1e-10, abs=1e-12)
    w = slope_weights(rows, rows[::5])
    assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
    assert w.argmax() == len(w) // 2  # peaked at the centre


def test_bad_settings_raise():
    world = _world()
    start = PreviewStart.of_world(world)
    with pytest.raises(ValueError, match="nthread"):
        PushPreview(start, motion=world.motion, tip_radius=0.005, recentre_radius=0.1,
                    nthread=0)
    preview = _preview(world)
    slide = next(b for b in world.behaviours if b.kind == "slide")
    with pytest.raises(ValueError, match="gap"):
        preview.plan_push(slide, preview.view(), -0.001)
    with pytest.raises(ValueError, match="fraction"):
        preview.plan_push(slide, preview.view(), 0.004, fraction=0.0)
    truth = theta_of_model(world.model, world.index)[None]
    with pytest.raises(ValueError, match="n_instants"):
        preview.run(truth, [], 0, 25)
