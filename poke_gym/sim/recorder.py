"""Step the simulation and log every instant of a behaviour (true values; noise comes later).

Per step, the state (time, marker pose and velocity, tip position) is logged *before*
``mj_step`` and the quantities ``mj_step`` computes from that state (accelerations, contact
forces) after it, so each row is one consistent instant.

Cost: the per-step work is what the closed-loop behaviours need (the command, the tip
position, the tip force) plus raw copies into preallocated buffers: ``time``, ``qpos``,
``qvel`` and ``ctrl`` by one ``mj_getState`` call into a state row, ``qacc`` by one
assignment; the tip force is only looked for when a contact involves the tip (a bytes search
of the contact pairs, without a call). Everything derived (the world-frame angular velocity
and acceleration, the field split) is computed once for the whole log by
:meth:`Recorder.arrays`, with the same bits as the former step-by-step computation.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from poke_gym.sim.errors import SimulationUnstable, check_stable
from poke_gym.sim.scene import SceneIndex
from poke_gym.sim.sensors import _int32_bytes, tip_contact
from poke_gym.sim.shapes import quat_to_mats, rotate_rows

_FIELDS = ("time", "pos", "quat", "vel", "omega", "acc", "alpha", "tip", "force", "contact",
           "point", "ctrl")

_CAPACITY = 4096
"""Initial number of rows of the buffers (doubled when full)."""

_STATE_SPEC = (mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS
               | mujoco.mjtState.mjSTATE_QVEL | mujoco.mjtState.mjSTATE_CTRL)
"""What the recorder logs before each step with one ``mj_getState`` call (in this order)."""


def _slice_view(a: NDArray[np.float64], index: NDArray[np.int64]) -> NDArray[np.float64] | None:
    """``a[index]`` as a live view (a slice) when ``index`` is a run of consecutive
    addresses, else None."""
    idx = np.asarray(index, dtype=np.int64)
    if idx.ndim != 1 or idx.size == 0 or np.any(np.diff(idx) != 1):
        return None
    return a[int(idx[0]):int(idx[-1]) + 1]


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
        self._tip_bytes = (_int32_bytes(self._tip_geom)
                           if data.contact.geom.dtype == np.int32 else None)
        # Live views into MjData's memory (they stay valid while ``data`` lives).
        self._qacc, self._ctrl = data.qacc, data.ctrl
        self._warnings = data.warning.number
        self._tip_view = _slice_view(data.qpos, self._tip_qpos)
        # one mj_getState call logs time, qpos, qvel and ctrl (in this order) per step
        self._spec = int(_STATE_SPEC)
        self._width = mujoco.mj_stateSize(model, self._spec)
        self._split = np.cumsum([1, model.nq, model.nv, model.nu])
        self.n_steps = 0
        self._alloc(_CAPACITY)

    def _alloc(self, rows: int) -> None:
        old = self.__dict__.get("_state")
        state = np.empty((rows, self._width))
        qacc = np.empty((rows, self.model.nv))
        # rows without contact keep zero force and a NaN point
        force, point = np.zeros((rows, 3)), np.full((rows, 3), np.nan)
        contact = np.zeros(rows, dtype=bool)
        if old is not None:
            n = self.n_steps
            state[:n], qacc[:n], force[:n] = old[:n], self._qacc_log[:n], self._force[:n]
            point[:n], contact[:n] = self._point[:n], self._contact[:n]
        self._state, self._qacc_log, self._force = state, qacc, force
        self._point, self._contact = point, contact
        self._cap = rows

    def tip(self) -> NDArray[np.float64]:
        """(3,) current true tip position, world, m (a new array)."""
        if self._tip_view is None:
            return self.data.qpos[self._tip_qpos]
        return self._tip_view.copy()

    @property
    def tip_view(self) -> NDArray[np.float64]:
        """(3,) the true tip position, world, m, as a live view of ``data.qpos`` (read it,
        do not write it; a copy if the tip's qpos addresses are not consecutive)."""
        return self.tip() if self._tip_view is None else self._tip_view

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
        ctrl = self._ctrl
        np.maximum(target, self._lo, out=ctrl)  # = np.clip, cheaper, into MjData's ctrl
        np.minimum(ctrl, self._hi, out=ctrl)
        mujoco.mj_getState(m, d, self._state[i], self._spec)  # time, qpos, qvel, ctrl
        mujoco.mj_step(m, d)
        # MuJoCo flags a NaN, inf or huge qpos, qvel or qacc with a warning (mj_checkPos,
        # mj_checkVel, mj_checkAcc); the state an integration step leaves is checked at the
        # next step, and the last one by :meth:`arrays`.
        if np.count_nonzero(self._warnings):  # (cheaper than .any() on 8 ints)
            check_stable(d, self.where)
        self._qacc_log[i] = self._qacc
        self.n_steps = i + 1
        # tip_contact's first tests without the call: no contact, or none with the tip (one
        # bytes search of the geom pairs; a match at an unaligned offset only sends the step
        # on to tip_contact's exact test)
        if d.ncon == 0 or (self._tip_bytes is not None
                           and self._tip_bytes not in d.contact.geom.tobytes()):
            return np.zeros(3), False
        force, point = tip_contact(m, d, self._tip_geom, self.ix.geoms, self._mask)
        if point is None:
            return force, False
        self._force[i] = force
        self._contact[i] = True
        self._point[i] = point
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
        n = self.n_steps
        cols = np.split(self._state[:n], self._split[:-1], axis=1)
        times, qpos, qvel, ctrl = cols[0][:, 0], cols[1], cols[2], cols[3]
        qacc = self._qacc_log[:n]
        if not (np.isfinite(qpos).all() and np.isfinite(qvel).all()
                and np.isfinite(qacc).all()):
            raise SimulationUnstable(f"simulation unstable during {self.where}: non-finite "
                                     "state logged")
        check_stable(self.data, self.where)  # the state after the last step
        a, v = self.ix.obj_qpos, self.ix.obj_dof
        quat = np.ascontiguousarray(qpos[:, a + 3:a + 7])
        rot = quat_to_mats(quat)
        out = {
            "time": np.ascontiguousarray(times),
            "pos": np.ascontiguousarray(qpos[:, a:a + 3]),
            "quat": quat,
            "vel": np.ascontiguousarray(qvel[:, v:v + 3]),
            "omega": rotate_rows(rot, np.ascontiguousarray(qvel[:, v + 3:v + 6])),
            "acc": np.ascontiguousarray(qacc[:, v:v + 3]),
            "alpha": rotate_rows(rot, np.ascontiguousarray(qacc[:, v + 3:v + 6])),
            "tip": np.ascontiguousarray(qpos[:, self._tip_qpos]),
            "force": self._force[:n].copy(),
            "contact": self._contact[:n].copy(),
            "point": self._point[:n].copy(),
            "ctrl": np.ascontiguousarray(ctrl),
        }
        return {k: out[k] for k in _FIELDS}
