"""Step the simulation and log every instant of a behaviour (true values; noise comes later).

Per step, the state (time, marker pose and velocity, tip position) is logged *before*
``mj_step`` and the quantities ``mj_step`` computes from that state (accelerations, contact
forces) after it, so each row is one consistent instant.

Cost: the per-step work is what the closed-loop behaviours need (the command, the tip
position, the tip force) plus raw copies of ``time``, ``qpos``, ``qvel``, ``ctrl`` and
``qacc`` into preallocated buffers; everything derived from them (the world-frame angular
velocity and acceleration, the field split) is computed once for the whole log by
:meth:`Recorder.arrays`, with the same bits as the former step-by-step computation.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from poke_gym.sim.errors import SimulationUnstable, check_stable
from poke_gym.sim.scene import SceneIndex
from poke_gym.sim.sensors import tip_contact
from poke_gym.sim.shapes import quat_to_mats, rotate_rows

_FIELDS = ("time", "pos", "quat", "vel", "omega", "acc", "alpha", "tip", "force", "contact",
           "point", "ctrl")

_CAPACITY = 4096
"""Initial number of rows of the buffers (doubled when full)."""


class Recorder:
    """Steps ``model``/``data`` with a tip target and records the true streams.

    Parameters
    ----------
    model, data : the simulation.
    index : scene addresses.
    where : context for instability errors.

    Attributes
    ----------
    n_steps : number of instants logged so far.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, index: SceneIndex,
                 where: str = "") -> None:
        self.model, self.data, self.ix, self.where = model, data, index, where
        self._lo = model.actuator_ctrlrange[:, 0].copy()
        self._hi = model.actuator_ctrlrange[:, 1].copy()
        self._mask = np.zeros(model.ngeom, dtype=bool)
        self._mask[np.asarray(index.geoms, dtype=np.int64)] = True
        self._tip_geom = int(index.tip_geom)
        self._tip_qpos = np.asarray(index.tip_qpos)
        # Live views into MjData's memory (they stay valid while ``data`` lives).
        self._qpos, self._qvel, self._qacc, self._ctrl = data.qpos, data.qvel, data.qacc, data.ctrl
        self._warnings = data.warning.number
        self.n_steps = 0
        self._alloc(_CAPACITY)

    def _alloc(self, rows: int) -> None:
        m = self.model
        old = self.__dict__.get("_buf")
        self._buf = {
            "time": np.empty(rows), "qpos": np.empty((rows, m.nq)),
            "qvel": np.empty((rows, m.nv)), "qacc": np.empty((rows, m.nv)),
            # rows without contact keep zero force and a NaN point
            "ctrl": np.empty((rows, m.nu)), "force": np.zeros((rows, 3)),
            "point": np.full((rows, 3), np.nan), "contact": np.zeros(rows, dtype=bool),
        }
        if old is not None:
            for k, v in old.items():
                self._buf[k][:self.n_steps] = v[:self.n_steps]
        self._cap = rows

    def tip(self) -> NDArray[np.float64]:
        """(3,) current true tip position, world, m."""
        return self.data.qpos[self._tip_qpos]

    def step(self, target: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
        """Advance one step toward the tip target and log the instant.

        Parameters
        ----------
        target : (3,) tip position command, world, m (clipped to the actuator range).

        Returns
        -------
        force : (3,) true tip force on the object at this instant, N.
        contact : whether the tip touched the object.

        Raises
        ------
        SimulationUnstable
            On any MuJoCo warning (MuJoCo warns on a NaN, inf or huge state: a non-finite
            state is caught at the step that produced it or at the next one).
        """
        m, d = self.model, self.data
        i = self.n_steps
        if i == self._cap:
            self._alloc(2 * self._cap)
        b = self._buf
        ctrl = self._ctrl
        np.maximum(target, self._lo, out=ctrl)  # = np.clip, cheaper, into MjData's ctrl
        np.minimum(ctrl, self._hi, out=ctrl)
        b["time"][i] = d.time
        b["qpos"][i] = self._qpos
        b["qvel"][i] = self._qvel
        b["ctrl"][i] = ctrl
        mujoco.mj_step(m, d)
        # MuJoCo flags a NaN, inf or huge qpos, qvel or qacc with a warning (mj_checkPos,
        # mj_checkVel, mj_checkAcc); the state an integration step leaves is checked at the
        # next step, and the last one by :meth:`arrays`.
        if np.count_nonzero(self._warnings):  # (cheaper than .any() on 8 ints)
            check_stable(d, self.where)
        b["qacc"][i] = self._qacc
        force, point = tip_contact(m, d, self._tip_geom, self.ix.geoms, self._mask)
        self.n_steps = i + 1
        if point is None:
            return force, False
        b["force"][i] = force
        b["contact"][i] = True
        b["point"][i] = point
        return force, True

    def arrays(self) -> dict[str, NDArray]:
        """The log as arrays: each key (T, ...) in the order of :data:`_FIELDS`.

        ``omega`` and ``alpha`` are the body's angular velocity and acceleration in world
        axes (``R qvel`` / ``R qacc`` of the rotational dofs, ``R`` from the pre-step
        orientation of each row); ``point`` is NaN where there was no contact.

        Raises
        ------
        SimulationUnstable
            If a logged or the final state is not finite, or MuJoCo has warned.
        """
        n, b = self.n_steps, self._buf
        if not (np.isfinite(b["qpos"][:n]).all() and np.isfinite(b["qvel"][:n]).all()
                and np.isfinite(b["qacc"][:n]).all()):
            raise SimulationUnstable(f"simulation unstable during {self.where}: non-finite "
                                     "state logged")
        check_stable(self.data, self.where)  # the state after the last step
        a, v = self.ix.obj_qpos, self.ix.obj_dof
        qpos, qvel, qacc = b["qpos"][:n], b["qvel"][:n], b["qacc"][:n]
        quat = np.ascontiguousarray(qpos[:, a + 3:a + 7])
        rot = quat_to_mats(quat)
        out = {
            "time": b["time"][:n].copy(),
            "pos": np.ascontiguousarray(qpos[:, a:a + 3]),
            "quat": quat,
            "vel": np.ascontiguousarray(qvel[:, v:v + 3]),
            "omega": rotate_rows(rot, np.ascontiguousarray(qvel[:, v + 3:v + 6])),
            "acc": np.ascontiguousarray(qacc[:, v:v + 3]),
            "alpha": rotate_rows(rot, np.ascontiguousarray(qacc[:, v + 3:v + 6])),
            "tip": np.ascontiguousarray(qpos[:, self._tip_qpos]),
            "force": b["force"][:n].copy(),
            "contact": b["contact"][:n].copy(),
            "point": b["point"][:n].copy(),
            "ctrl": b["ctrl"][:n].copy(),
        }
        return {k: out[k] for k in _FIELDS}
