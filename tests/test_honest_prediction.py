"""The planners predict from what the robot knows only (agents/preview.py, sim/placed_scene.py).

Oracles: the world itself swapped for another object, or for a guard that raises whenever
the world's true object, model or state is read (the decisions must not change); the env's
own measurement record (the tracker pose the geometry views use); MuJoCo's compiled mesh
against the vertices it was given; the box's own corners.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from agents.dominance import DominanceAgent
from agents.heuristic import HeuristicAgent
from agents.info_gain import InfoGainAgent
from agents.prediction import PredictionConfig
from agents.preview import SHAPES, predict_observations, preview_start, push_preview, shape_vertices
from poke_gym.geometry.polytope import hull_volume
from poke_gym.sim import PokeWorld, random_object
from poke_gym.sim.placed_scene import convex_object, placed_start
from poke_gym.sim.preview import PreviewStart
from poke_gym.sim.rollout import STATE_SPEC
from poke_gym.sim.shapes import quat_to_mat
from training.evaluate import make_poke_env

# a cheap screening: slides and topples in a few directions, a probe
SCREEN = PredictionConfig(n_representatives=2, max_particles=16,
                          behaviours=(0, 4, 10, 19, 22, 36))
_TRUE = ("model", "data", "get_state", "obj", "spec", "truth", "marker_pose", "silhouette",
         "tip_view", "run_behaviour", "copy", "index", "rng")


class _Blindfold:
    """The world with everything about its object out of reach (reading it raises)."""

    def __init__(self, world: PokeWorld) -> None:
        self._world = world

    def __getattr__(self, name: str):
        if name in _TRUE:
            raise AssertionError(f"the prediction read the world's true {name}")
        return getattr(self._world, name)


def _decision(agent, env, obs, info):
    agent.reset(env, seed=5)
    action = agent.act(obs, info)
    t = agent.last_table
    return action, agent.last_utilities.copy(), t.ratios.copy(), t.n_obs.copy()


def _forces(pred) -> list[bytes]:
    return [o.force.tobytes() for key in sorted(pred.observations)
            for o in pred.observations[key]]


def _same(a, b) -> None:
    assert a[0] == b[0]
    for x, y in zip(a[1:], b[1:], strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("cls", [HeuristicAgent, DominanceAgent, InfoGainAgent])
def test_decisions_do_not_depend_on_the_true_object(cls):
    """The same belief, geometry and measurements give the same decision whatever object the
    world holds: the true one, one that refuses to be read, or a different one."""
    env = make_poke_env("box-0", n_particles=24, experiments=3)
    obs, info = env.reset(seed=4)
    obs, _, _, _, info = env.step(0)
    u = env.unwrapped
    agent = cls(config=SCREEN)
    honest = _decision(agent, env, obs, info)
    assert honest[3].sum() > 0  # some push predicts observations: the check has teeth
    world = u.world
    try:
        u.world = _Blindfold(world)
        _same(_decision(agent, env, obs, info), honest)
        rng = np.random.default_rng(11)
        other = PokeWorld(random_object(rng, "cylinder"), rng, noise=world.noise,
                          config=world.config, motion=world.motion,
                          recentre_radius=world.recentre_radius, library=world.library)
        assert not np.allclose(other.truth()["mass"], world.truth()["mass"])
        u.world = other
        _same(_decision(agent, env, obs, info), honest)
        # the swap has teeth: a preview of the other world's own scene predicts otherwise
        theta, pushes = u.filter.particles[:2], [0, 4, 22]
        own = predict_observations(u, theta, pushes, SCREEN,
                                   push_preview(u, start=PreviewStart.of_world(other)))
        assert _forces(own) != _forces(predict_observations(u, theta, pushes, SCREEN))
    finally:
        u.world = world
    env.close()


@pytest.mark.parametrize("shape", SHAPES)
def test_preview_start_is_the_shape_at_the_measured_pose(shape):
    env = make_poke_env("box-0", n_particles=16, experiments=2)
    env.reset(seed=2)
    env.step(4)
    u = env.unwrapped
    start = preview_start(u, shape)
    assert start.model is not u.world.model
    data = mujoco.MjData(start.model)
    mujoco.mj_setState(start.model, data, start.state, STATE_SPEC)
    mujoco.mj_forward(start.model, data)
    rot, pos = u.measured_pose
    ix = start.index
    np.testing.assert_allclose(quat_to_mat(data.xquat[ix.body]), rot, atol=1e-9)
    np.testing.assert_allclose(data.xpos[ix.body][:2], pos[:2], atol=1e-12)
    placed = shape_vertices(u, shape) @ rot.T + data.xpos[ix.body]
    assert abs(placed[:, 2].min()) < 1e-9  # resting on the table
    np.testing.assert_allclose(data.qpos[ix.tip_qpos], u.measured_tip, atol=1e-12)
    assert not np.any(start.warmstart)
    env.close()


def test_extruded_inner_hull_lies_between_the_bounds():
    """It holds every inner point, reaches the table at the measured pose and stays inside
    the outer bound (checked against the bounds' own half-spaces)."""
    env = make_poke_env("cylinder-0", n_particles=16, experiments=2)
    env.reset(seed=0)
    env.step(0)
    u = env.unwrapped
    verts = shape_vertices(u, "inner_extruded")
    hull = ConvexHull(verts)
    inner = u.geometry.inner_vertices()
    assert np.all(inner @ hull.equations[:, :3].T + hull.equations[:, 3] <= 1e-9)
    normals, offsets = u.geometry.outer_halfspaces()
    assert np.all(verts @ normals.T <= offsets + 1e-9)
    rot, pos = u.measured_pose
    assert abs((verts @ rot.T + pos)[:, 2].min()) < 1e-12
    assert hull.volume > hull_volume(inner)
    np.testing.assert_array_equal(shape_vertices(u, "outer"), u.geometry.outer_vertices())
    with pytest.raises(ValueError, match="shape"):
        shape_vertices(u, "true")
    env.close()


def test_measured_pose_and_tip_are_the_trackers():
    """Close to the truth within the tracker's noise, not equal to it; copies."""
    env = make_poke_env("box-0", n_particles=16, experiments=2)
    env.reset(seed=1)
    u = env.unwrapped
    np.testing.assert_array_equal(u.measured_tip, u.world.home)
    env.step(0)
    rot, pos = u.measured_pose
    p_true, q_true = u.world.marker_pose()
    err = np.linalg.norm(pos - p_true)
    assert 0.0 < err < 5e-3
    assert np.abs(rot - quat_to_mat(q_true)).max() < 0.05
    tip_true = u.world.data.qpos[u.world.index.tip_qpos]
    assert 0.0 < np.linalg.norm(u.measured_tip - tip_true) < 5e-3
    pos[:] = 0.0
    assert np.any(u.measured_pose[1] != 0.0)
    env.close()


def test_placed_box_is_the_box():
    """A convex object of a box's 8 corners compiles to those corners, placed as asked."""
    corners = np.array([[x, y, z] for x in (-0.05, 0.05) for y in (-0.03, 0.03)
                        for z in (-0.02, 0.02)])
    yaw = 0.3
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    start = placed_start(convex_object(corners), (rot, np.array([0.01, -0.02, 0.5])),
                         np.array([0.1, 0.1, 0.3]))
    m, ix = start.model, start.index
    data = mujoco.MjData(m)
    mujoco.mj_setState(m, data, start.state, STATE_SPEC)
    mujoco.mj_forward(m, data)
    g = int(ix.geoms[0])
    mid = int(m.geom_dataid[g])
    verts = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    world = verts @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
    expected = corners @ rot.T + np.array([0.01, -0.02, 0.02])
    dist = np.linalg.norm(world[:, None] - expected[None], axis=2).min(axis=1)
    assert len(world) == 8 and dist.max() < 1e-7  # MuJoCo stores mesh vertices as float32


def test_placed_scene_refuses_bad_input():
    with pytest.raises(ValueError, match="vertices"):
        convex_object(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="vertices"):
        convex_object(np.full((5, 3), np.nan))
    obj = convex_object(np.random.default_rng(0).normal(size=(10, 3)) * 0.03)
    with pytest.raises(ValueError, match="rotation"):
        placed_start(obj, (2.0 * np.eye(3), np.zeros(3)), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        placed_start(obj, (np.eye(3), np.array([np.inf, 0, 0])), np.zeros(3))
    with pytest.raises(ValueError, match="shape|need"):
        placed_start(obj, (np.eye(3), np.zeros(2)), np.zeros(3))
