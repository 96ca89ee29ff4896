"""Step the simulation and log every instant of a behaviour (true values; noise comes later).

Per step, the state (time, marker pose and velocity, tip position) is logged *before*
``mj_step`` and the quantities ``mj_step`` computes from that state (accelerations, contact
forces) after it, so each row is one consistent instant.

Cost: the per-step work is what the closed-loop behaviours need (the command, the tip
position, the tip force) plus one raw copy: ``time``, ``qpos``, ``qvel``, the warm start
(the previous step's ``qacc``) and ``ctrl`` by one ``mj_getState`` call into a preallocated
state row. The tip force is only looked for when a contact can involve the tip: not when the
tip's and the object's frames are farther apart than their geoms' bounding radii and margins
allow (:func:`_reach`), nor when no contact pair names the tip (a bytes search, without a
call). Open-loop parts of a behaviour step through their clipped targets in one call
(:meth:`Recorder.run`, :meth:`Recorder.hold`, :meth:`Recorder.run_until_force`), the leashed
push through :meth:`Recorder.step_to` (Python floats). Everything derived (the world-frame
angular velocity and acceleration, the field split) is computed once for the whole log by
:meth:`Recorder.arrays`, with the same bits as a step-by-step computation.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from poke_gym.sim.errors import SimulationUnstable, check_stable
from poke_gym.sim.scene import SceneIndex
from poke_gym.sim.sensors import _int32_bytes, contact_force
from poke_gym.sim.shapes import quat_to_mats, rotate_rows

_FIELDS = ("time", "pos", "quat", "vel", "omega", "acc", "alpha", "tip", "force", "contact",
           "point", "ctrl")

_CAPACITY = 4096
"""Initial number of rows of the buffers (doubled when full)."""

_STATE_SPEC = (mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS
               | mujoco.mjtState.mjSTATE_QVEL | mujoco.mjtState.mjSTATE_WARMSTART
               | mujoco.mjtState.mjSTATE_CTRL)
"""What the recorder logs before each step with one ``mj_getState`` call (in this order).
The warm start a step leaves is the ``qacc`` it computed, so row ``i + 1``'s warm start is
row ``i``'s acceleration (one more state is read after the last step)."""

_ZERO = np.zeros(3)
_ZERO.flags.writeable = False
"""The force of a step without tip contact (read-only: the same array every time)."""


def _slice_view(a: NDArray[np.float64], index: NDArray[np.int64]) -> NDArray[np.float64] | None:
    """``a[index]`` as a live view (a slice) when ``index`` is a run of consecutive
    addresses, else None."""
    idx = np.asarray(index, dtype=np.int64)
    if idx.ndim != 1 or idx.size == 0 or np.any(np.diff(idx) != 1):
        return None
    return a[int(idx[0]):int(idx[-1]) + 1]


def _reach(model: mujoco.MjModel, index: SceneIndex) -> float:
    """Distance between the tip body's and the object body's frame origins beyond which
    no tip-object contact can exist, m: the sum of the geoms' bounding radii about those
    origins plus their margins and gaps (MuJoCo creates a contact only within the margin),
    padded by 1 mm."""
    def radius(geoms: NDArray[np.int64]) -> float:
        g = np.asarray(geoms, dtype=np.int64)
        return float(np.max(np.linalg.norm(model.geom_pos[g], axis=1) + model.geom_rbound[g]
                            + model.geom_margin[g] + np.abs(model.geom_gap[g])))
    tip = np.array([index.tip_geom])
    return radius(tip) + radius(np.asarray(index.geoms)) + 1e-3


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
        self._lo_f, self._hi_f = self._lo.tolist(), self._hi.tolist()
        if model.nu != 3 or 0.0 in self._lo_f + self._hi_f:
            raise ValueError("Recorder: expects three tip actuators with non-zero range bounds")
        self._mask = np.zeros(model.ngeom, dtype=bool)
        self._mask[np.asarray(index.geoms, dtype=np.int64)] = True
        self._tip_geom = int(index.tip_geom)
        self._tip_qpos = np.asarray(index.tip_qpos)
        self._tip_bytes = (_int32_bytes(self._tip_geom)
                           if data.contact.geom.dtype == np.int32 else None)
        # Live views into MjData's memory (they stay valid while ``data`` lives).
        self._ctrl = data.ctrl
        self._warnings = data.warning.number
        self._tip_view = _slice_view(data.qpos, self._tip_qpos)
        self._xpos = data.xpos.reshape(-1)  # body frames of the state a step starts from
        self._tb = 3 * int(model.geom_bodyid[self._tip_geom])  # the tip's and the object's
        self._ob = 3 * int(index.body)
        self._reach2 = _reach(model, index) ** 2
        # one mj_getState call logs time, qpos, qvel, the warm start and ctrl per step
        self._spec = int(_STATE_SPEC)
        self._width = mujoco.mj_stateSize(model, self._spec)
        sizes = [mujoco.mj_stateSize(model, int(c)) for c in (
            mujoco.mjtState.mjSTATE_TIME, mujoco.mjtState.mjSTATE_QPOS,
            mujoco.mjtState.mjSTATE_QVEL, mujoco.mjtState.mjSTATE_ACT,
            mujoco.mjtState.mjSTATE_HISTORY, mujoco.mjtState.mjSTATE_WARMSTART)]
        self._cols = np.cumsum([0] + sizes)  # starts of time, qpos, qvel, act, history, warm
        self.n_steps = 0
        self._alloc(_CAPACITY)

    def _alloc(self, rows: int) -> None:
        old = self.__dict__.get("_state")
        state = np.empty((rows + 1, self._width))  # + 1: the state after the last step
        # rows without contact keep zero force and a NaN point
        force, point = np.zeros((rows, 3)), np.full((rows, 3), np.nan)
        contact = np.zeros(rows, dtype=bool)
        if old is not None:
            n = self.n_steps
            state[:n], force[:n] = old[:n], self._force[:n]
            point[:n], contact[:n] = self._point[:n], self._contact[:n]
        self._state, self._force = state, force
        self._rows = list(state)  # row views, indexed per step without numpy's indexing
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

    def clip(self, targets: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k, 3) tip targets clipped to the actuator range (the values :meth:`step`
        commands), for :meth:`run`."""
        return np.minimum(np.maximum(targets, self._lo), self._hi)

    def step(self, target: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
        """Advance one step toward the tip target and log the instant.

        Parameters
        ----------
        target : (3,) tip position command, world, m (clipped to the actuator range).

        Returns
        -------
        force : (3,) true tip force on the object at this instant, N (read-only when there
            was no contact).
        contact : whether the tip touched the object.

        Raises
        ------
        SimulationUnstable
            On any MuJoCo warning (MuJoCo warns on a NaN, inf or huge state: a non-finite
            state is caught at the step that produced it or at the next one).
        """
        ctrl = self._ctrl
        np.maximum(target, self._lo, out=ctrl)  # = np.clip, cheaper, into MjData's ctrl
        np.minimum(ctrl, self._hi, out=ctrl)
        return self._advance()

    def step_to(self, x: float, y: float, z: float) -> tuple[NDArray[np.float64], bool]:
        """:meth:`step` toward the target ``(x, y, z)`` given as floats (the same clipping,
        in Python floats: the actuator range has no zero bound, so ``min`` and ``max`` pick
        the values ``np.minimum`` and ``np.maximum`` pick)."""
        lo, hi, ctrl = self._lo_f, self._hi_f, self._ctrl
        ctrl[0] = min(max(x, lo[0]), hi[0])
        ctrl[1] = min(max(y, lo[1]), hi[1])
        ctrl[2] = min(max(z, lo[2]), hi[2])
        return self._advance()

    def run(self, clipped: NDArray[np.float64]) -> None:
        """:meth:`step` through every row of ``clipped`` (targets already clipped, from
        :meth:`clip`): the same instants as those calls, without their returns."""
        ctrl, advance = self._ctrl, self._advance
        for target in clipped:
            ctrl[:] = target
            advance()

    def hold(self, steps: int) -> None:
        """``steps`` steps with the current command kept (as many :meth:`step` calls with
        ``data.ctrl``, which the recorder keeps inside the actuator range)."""
        advance = self._advance
        for _ in range(int(steps)):
            advance()

    def run_until_force(self, clipped: NDArray[np.float64], threshold: float) -> bool:
        """:meth:`step` through the rows of ``clipped`` (from :meth:`clip`) until a step
        whose tip touches the object with a force of norm above ``threshold`` (N); whether
        one did."""
        ctrl, advance = self._ctrl, self._advance
        for target in clipped:
            ctrl[:] = target
            force, contact = advance()
            if contact and np.linalg.norm(force) > threshold:
                return True
        return False

    def _advance(self) -> tuple[NDArray[np.float64], bool]:
        """One step with the command in ``data.ctrl``; logs it (see :meth:`step`)."""
        m, d = self.model, self.data
        i = self.n_steps
        if i == self._cap:
            self._alloc(2 * self._cap)
        mujoco.mj_getState(m, d, self._rows[i], self._spec)  # time, qpos, qvel, warm, ctrl
        mujoco.mj_step(m, d)
        # MuJoCo flags a NaN, inf or huge qpos, qvel or qacc with a warning (mj_checkPos,
        # mj_checkVel, mj_checkAcc); the state an integration step leaves is checked at the
        # next step, and the last one by :meth:`arrays`.
        if np.count_nonzero(self._warnings):  # (cheaper than .any() on 8 ints)
            check_stable(d, self.where)
        self.n_steps = i + 1
        # tip_contact's first tests without the call: the tip too far from the object for a
        # contact (its frame and the object's as the step found them), no contact, or none
        # with the tip (one bytes search of the geom pairs; a match at an unaligned offset
        # only sends the step on to tip_contact's exact test)
        xp, a, b = self._xpos.tolist(), self._tb, self._ob
        dx, dy, dz = xp[a] - xp[b], xp[a + 1] - xp[b + 1], xp[a + 2] - xp[b + 2]
        if (dx * dx + dy * dy + dz * dz > self._reach2 or d.ncon == 0
                or (self._tip_bytes is not None
                    and self._tip_bytes not in d.contact.geom.tobytes())):
            return _ZERO, False
        force, point = contact_force(m, d, self._tip_geom, self._mask)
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
        mujoco.mj_getState(self.model, self.data, self._rows[n], self._spec)  # after the last
        c = self._cols
        state = self._state[:n + 1]
        times, qpos, qvel = state[:n, 0], state[:n, c[1]:c[2]], state[:n, c[2]:c[3]]
        qacc, ctrl = state[1:, c[5]:c[6]], state[:n, c[6]:]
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
