"""How closely the contact model follows Coulomb friction (figures for docs/sim.md).

Two measurements on a box resting on the table, with the tip parked away and a horizontal
force applied at the box's centre of mass through ``xfrc_applied``
(and the setups of the physics checks of ``benchmarks.identifiability``: :func:`layered_box`,
:func:`square_up`):

- **creep**: under a sub-threshold force ``ratio * mu * m * g`` (ratio < 1) Coulomb friction
  holds the box still; the soft contact lets it creep. We report the displacement.
- **sliding ratio**: a box launched sideways slides; the table's tangential force over its
  normal force (summed over the table-object contacts) should equal mu.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from poke_gym.sim.errors import check_stable
from poke_gym.sim.parts import ObjectSpec, Part
from poke_gym.sim.scene import SceneConfig, SceneIndex, parked_scene

if TYPE_CHECKING:
    from poke_gym.sim.world import PokeWorld

GRAVITY = 9.81


def calibration_box(mu: float, mass: float = 1.0,
                    half: tuple[float, float, float] = (0.05, 0.05, 0.02)) -> ObjectSpec:
    """A box with its marker at the box centre, for the friction measurements."""
    return ObjectSpec((Part("box", np.array(half), np.zeros(3), np.array([1.0, 0, 0, 0]),
                            mass),), mu, family="box", name="calibration_box")


def layered_box(half: tuple[float, float, float], masses: tuple[float, float],
                mu: float = 0.9, axis: int = 2) -> ObjectSpec:
    """A box of two homogeneous halves along body ``axis`` (marker at the box centre).

    Parameters
    ----------
    half : (3,) half-extents, m.
    masses : masses of the lower and upper half along ``axis`` (negative, positive side), kg.
    mu : table friction.
    axis : 0, 1 or 2: the COM sits ``(m_1 - m_0) / (m_0 + m_1) * half[axis] / 2`` from the
        centre along it.
    """
    size = np.array(half, dtype=np.float64)
    size[axis] *= 0.5
    offset = np.zeros(3)
    offset[axis] = size[axis]
    parts = tuple(Part("box", size.copy(), sign * offset, np.array([1.0, 0, 0, 0]), m)
                  for sign, m in ((-1.0, masses[0]), (1.0, masses[1])))
    return ObjectSpec(parts, mu, family="box", name="layered_box")


def square_up(world: PokeWorld) -> PokeWorld:
    """Put the world's object at the origin at yaw 0, at rest (its marker frame world-aligned
    when it rests in it): a push along +x tips a box about its +x bottom edge."""
    a, v = world.index.obj_qpos, world.index.obj_dof
    world.data.qpos[a:a + 2] = 0.0
    world.data.qpos[a + 3:a + 7] = world.obj.rest_quat
    world.data.qvel[v:v + 6] = 0.0
    mujoco.mj_forward(world.model, world.data)
    return world


def _setup(obj: ObjectSpec, config: SceneConfig | None
           ) -> tuple[mujoco.MjModel, mujoco.MjData, SceneIndex]:
    model, data, ix = parked_scene(obj, config)
    for _ in range(200):  # settle onto the table
        mujoco.mj_step(model, data)
    return model, data, ix


def creep(mu: float, ratio: float, duration: float = 2.0, mass: float = 1.0,
          config: SceneConfig | None = None) -> float:
    """Horizontal displacement of a box held by static friction.

    Parameters
    ----------
    mu : friction coefficient.
    ratio : applied horizontal force over ``mu * m * g`` (< 1: should not move).
    duration : how long the force is applied, s.
    mass : box mass, kg.
    config : scene settings.

    Returns
    -------
    float
        Horizontal displacement of the marker after ``duration``, m.
    """
    model, data, ix = _setup(calibration_box(mu, mass), config)
    p0 = data.qpos[ix.obj_qpos:ix.obj_qpos + 2].copy()
    data.xfrc_applied[ix.body, 0] = ratio * mu * mass * GRAVITY
    for _ in range(int(round(duration / model.opt.timestep))):
        mujoco.mj_step(model, data)
    check_stable(data, "creep measurement")
    return float(np.linalg.norm(data.qpos[ix.obj_qpos:ix.obj_qpos + 2] - p0))


def sliding_ratio(mu: float, push: float = 1.5, duration: float = 0.5, mass: float = 1.0,
                  config: SceneConfig | None = None) -> tuple[float, float]:
    """Friction-to-normal force ratio of a box pushed into sliding.

    A horizontal force ``push * mu * m * g`` (push > 1) is applied at the COM; after 0.1 s
    the box slides steadily.

    Parameters
    ----------
    mu : friction coefficient.
    push : applied force over ``mu * m * g``.
    duration : measurement time after the 0.1 s transient, s.
    mass : box mass, kg.
    config : scene settings.

    Returns
    -------
    ratio : mean |tangential| / normal table force while sliding (Coulomb: mu).
    accel_mu : ``push * mu - a / g`` with ``a`` the box's fitted acceleration (Coulomb: mu).
    """
    model, data, ix = _setup(calibration_box(mu, mass), config)
    force = push * mu * mass * GRAVITY
    data.xfrc_applied[ix.body, 0] = force
    out = np.zeros(6)
    ratios, vels, times = [], [], []
    n0 = int(round(0.1 / model.opt.timestep))
    n1 = n0 + int(round(duration / model.opt.timestep))
    for k in range(n1):
        mujoco.mj_step(model, data)
        if k < n0:
            continue
        fn = 0.0
        tang = np.zeros(2)
        for i in range(data.ncon):
            con = data.contact[i]
            if ix.table_geom not in (int(con.geom1), int(con.geom2)):
                continue
            mujoco.mj_contactForce(model, data, i, out)
            fn += out[0]
            tang += out[1:3]
        if fn > 0:
            ratios.append(float(np.linalg.norm(tang)) / fn)
        vels.append(float(data.qvel[ix.obj_dof]))
        times.append(float(data.time))
    check_stable(data, "sliding measurement")
    accel = np.polyfit(times, vels, 1)[0]
    return float(np.mean(ratios)), float(push * mu - accel / GRAVITY)


def main() -> None:
    """Print the friction figures of docs/sim.md as a markdown table."""
    settings = {
        "chosen (impratio 10, noslip 10)": SceneConfig(),
        "no noslip (impratio 10)": SceneConfig(noslip_iterations=0),
        "MuJoCo defaults (impratio 1, noslip 0)": SceneConfig(impratio=1.0, noslip_iterations=0),
    }
    print("| settings | mu | creep 1 s at 0.5 mu m g (um) | creep 1 s at 0.9 mu m g (um) "
          "| sliding |f_t|/f_n | mu from deceleration |")
    print("|---|---|---|---|---|---|")
    for name, cfg in settings.items():
        for mu in (0.1, 0.3, 0.5, 1.0):
            c5 = creep(mu, 0.5, 1.0, config=cfg) * 1e6
            c9 = creep(mu, 0.9, 1.0, config=cfg) * 1e6
            ratio, acc = sliding_ratio(mu, config=cfg)
            print(f"| {name} | {mu} | {c5:.2f} | {c9:.2f} | {ratio:.6f} | {acc:.5f} |")


if __name__ == "__main__":
    main()
