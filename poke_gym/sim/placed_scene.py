"""A preview's scene from given geometry at a given pose: a convex object in a fresh scene.

What a robot knows of an unknown object is a convex set of points it may occupy (e.g. the
outer geometry bound, marker frame) and where its tracker last saw the marker; this module
turns that into a :class:`poke_gym.sim.preview.PreviewStart` through the scene builder every
world uses (:func:`poke_gym.sim.scene.build_spec`), so a preview of it simulates the same
table, tip, actuators and contact settings as the world, with that object in place of the
world's:

- :func:`convex_object`: an :class:`~poke_gym.sim.parts.ObjectSpec` of one mesh part, the
  convex hull of given vertices (MuJoCo collides with a mesh's hull), with placeholder mass
  properties and friction: a preview writes every particle's own into its copies
  (:func:`poke_gym.sim.rollout.set_params`), so the placeholders are never simulated;
- :func:`placed_start`: that object's scene with the marker at a given orientation and table
  position, lowered or lifted until its lowest point touches the table
  (:func:`poke_gym.sim.scene.resting_pose`), at rest, the tip at rest at a given position
  and commanded to stay there, no solver warm start.

Nothing here reads a :class:`poke_gym.sim.world.PokeWorld`.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from poke_gym.sim.parts import Inertial, ObjectSpec, Part
from poke_gym.sim.preview import PreviewStart
from poke_gym.sim.rollout import STATE_SPEC
from poke_gym.sim.scene import SceneConfig, SceneIndex, build_spec, resting_pose
from poke_gym.sim.shapes import mat_to_quat

__all__ = ["convex_object", "placed_start"]

_PLACEHOLDER_MU = 0.5  # friction of the template model (every preview model gets its particle's)


def convex_object(vertices: NDArray[np.float64], name: str = "convex_object") -> ObjectSpec:
    """One mesh part, the convex hull of ``vertices``, with placeholder mass properties.

    Parameters
    ----------
    vertices : (n >= 4, 3) points spanning the object (its hull is the shape), marker frame, m.
    name : a label for logs.

    Returns
    -------
    ObjectSpec
        Family ``"convex"``; its ``inertial`` (1 kg at the vertices' mean, moments 1e-3 kg m^2)
        and ``mu`` (0.5) are placeholders for a model whose parameters are then written.

    Raises
    ------
    ValueError
        If ``vertices`` is not (n >= 4, 3) and finite.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.all(np.isfinite(v)):
        raise ValueError(f"convex_object: vertices must be finite (n >= 4, 3), got {v.shape}")
    part = Part("mesh", np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), 0.0, v)
    inertial = Inertial(1.0, v.mean(axis=0), np.full(3, 1e-3), np.array([1.0, 0.0, 0.0, 0.0]))
    return ObjectSpec((part,), _PLACEHOLDER_MU, family="convex", name=name, inertial=inertial)


def placed_start(obj: ObjectSpec, pose: tuple[NDArray[np.float64], NDArray[np.float64]],
                 tip: NDArray[np.float64], config: SceneConfig | None = None
                 ) -> PreviewStart:
    """The scene of ``obj`` with its marker at ``pose``, resting on the table (module docstring).

    Parameters
    ----------
    obj : the object (parts in the marker frame; its ``rest_quat`` is not used).
    pose : ``(R (3, 3) world-from-marker, p (3,) world, m)``; the marker keeps ``R`` and
        ``p``'s x and y, and its height is the one that puts the object's lowest point on the
        table.
    tip : (3,) tip position, world, m (at rest, and its command).
    config : scene settings (the world's ``SceneConfig``); default ``SceneConfig()``.

    Returns
    -------
    PreviewStart

    Raises
    ------
    ValueError
        If ``pose`` or ``tip`` has the wrong shape or is not finite, or ``R`` is not a
        rotation.
    """
    rot, pos = (np.asarray(a, dtype=np.float64) for a in pose)
    tip = np.asarray(tip, dtype=np.float64)
    if rot.shape != (3, 3) or pos.shape != (3,) or tip.shape != (3,):
        raise ValueError(f"placed_start: need R (3, 3), p (3,) and tip (3,), got "
                         f"{rot.shape}, {pos.shape}, {tip.shape}")
    if not (np.all(np.isfinite(rot)) and np.all(np.isfinite(pos)) and np.all(np.isfinite(tip))):
        raise ValueError("placed_start: the pose and the tip must be finite")
    if not (np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) and np.linalg.det(rot) > 0):
        raise ValueError("placed_start: R is not a rotation matrix")
    quat = mat_to_quat(rot)
    placed = replace(obj, rest_quat=quat / np.linalg.norm(quat))
    model = build_spec(placed, config).compile()
    index = SceneIndex.of(model)
    data = mujoco.MjData(model)
    p, q = resting_pose(placed, pos[:2], np.array([1.0, 0.0, 0.0, 0.0]))
    a = index.obj_qpos
    data.qpos[a:a + 3], data.qpos[a + 3:a + 7] = p, q
    data.qpos[index.tip_qpos] = tip
    data.ctrl[:] = tip
    mujoco.mj_forward(model, data)
    state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    return PreviewStart(model=model, index=index, state=state, ctrl=data.ctrl.copy(),
                        warmstart=np.zeros(model.nv))
