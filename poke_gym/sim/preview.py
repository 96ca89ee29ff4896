"""Open-loop previews of the behaviours' pushes, batched over particles (the planners' sim).

A preview simulates a scene it is given, from a start it is given (:class:`PreviewStart`: a
scene model with an object, its addresses, a physics state, the tip command and a solver warm
start); it reads nothing else and never changes a :class:`poke_gym.sim.world.PokeWorld`.
:class:`PushPreview` holds its own copy of that start (:func:`poke_gym.sim.world.data_at`),
recentred by the world's rule (:func:`poke_gym.sim.world.recentre`), and offers:

- :meth:`PushPreview.view`: the noise-free overhead silhouette of the copy
  (:func:`poke_gym.sim.world.overhead_view`, the camera of ``PokeWorld.silhouette``);
- :meth:`PushPreview.plan_push`: a behaviour's push as an open-loop command. Its approach ray
  is planned from that view (:func:`poke_gym.sim.behaviours.plan_ray`); the first contact
  along it is found by ray casting the tip's cross-section (``mujoco.mj_ray``, centre plus 8
  rim points) and the tip is placed ``gap`` before it, at rest; then it is commanded along
  the ray at the push speed over the gap and by the first ``fraction`` of the behaviour's
  push profile (:func:`poke_gym.sim.behaviours.push_steps`; no leash: the actuators' force
  limit stands in for it). Kinds other than slides and topples (probes, and the ``"v0.2"``
  library's excitation kinds) and rays that miss the object give None;
- :meth:`PushPreview.resting`: which parameter vectors leave the object at rest where it
  starts (tip held, no push);
- :meth:`PushPreview.roll`: every (push, particle) pair of equal-length pushes in one batched
  rollout (:func:`poke_gym.sim.rollout.batch_rollout`, per-particle models of the preview's
  scene, :func:`poke_gym.sim.rollout.particle_models`);
- :meth:`PushPreview.instant`: what a rolled-out push shows around one step, noise-free
  (:class:`PreviewInstant`: window means and least-squares slopes of the velocities, the tip
  force averaged with the slope's kernel, the contact point and the marker pose);
- :meth:`PushPreview.run`: all of it for particles and pushes: the instants at a few steps
  spread over the second half of every push, for every particle (:class:`PreviewRun`).

Turning instants into the env's observations (labels, footprints, covariances) is the
caller's (``agents/preview.py``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from poke_gym.sim.behaviours import Behaviour, Motion, plan_ray, push_steps
from poke_gym.sim.camera import DepthImage
from poke_gym.sim.rollout import STATE_SPEC, batch_rollout, particle_models, state_offset
from poke_gym.sim.scene import SceneIndex
from poke_gym.sim.sensors import tip_contact
from poke_gym.sim.shapes import quat_to_mat, quat_to_mats, rotate_rows
from poke_gym.sim.world import PokeWorld, data_at, overhead_view, recentre

__all__ = ["PreviewInstant", "PreviewRun", "PreviewStart", "Push", "PushPreview",
           "slope_weights"]

_FORCE_EVERY = 5  # the window's force is read at every 5th step (one mj_forward each)


@dataclass(frozen=True)
class PreviewStart:
    """The scene a preview simulates and where it starts.

    Attributes
    ----------
    model : a model of the scene (table, tip, one object body; e.g. ``PokeWorld.model``);
        never modified (the particles get copies).
    index : its addresses (:class:`poke_gym.sim.scene.SceneIndex`).
    state : (nstate,) ``mjSTATE_FULLPHYSICS`` start state (as ``PokeWorld.get_state``).
    ctrl : (nu,) the tip command at the start, world, m.
    warmstart : (nv,) solver warm start of every roll (``MjData.qacc_warmstart``).
    """

    model: mujoco.MjModel
    index: SceneIndex
    state: NDArray[np.float64]
    ctrl: NDArray[np.float64]
    warmstart: NDArray[np.float64]

    @classmethod
    def of_world(cls, world: PokeWorld) -> PreviewStart:
        """The world's own scene in its current state: privileged (the true object, pose and
        solver state), for checking previews against the world; the planners' predictions
        start from what the robot knows instead (``agents.preview.preview_start``)."""
        return cls(model=world.model, index=world.index, state=world.get_state(),
                   ctrl=world.data.ctrl.copy(), warmstart=world.data.qacc_warmstart.copy())


@dataclass(frozen=True)
class Push:
    """The open-loop push of one behaviour.

    Attributes
    ----------
    behaviour : the behaviour's index.
    state : (nstate,) ``mjSTATE_FULLPHYSICS`` start state (the tip ``gap`` before the
        contact, at rest).
    controls : (T, 3) tip commands, one per step, world, m.
    push_start : the first step of the push proper (after the gap).
    """

    behaviour: int
    state: NDArray[np.float64]
    controls: NDArray[np.float64]
    push_start: int


@dataclass(frozen=True)
class PreviewInstant:
    """What a simulated push shows around one step, noise-free (world frame, SI units).

    Attributes
    ----------
    time : s.
    position : (3,) marker position, m; ``rotation`` (3, 3) world-from-marker.
    velocity, omega : (3,) window means of the marker's velocity (m/s) and angular velocity
        (rad/s).
    acceleration, alpha : (3,) their least-squares slopes over the window (m/s^2, rad/s^2).
    force : (3,) tip force on the object, averaged with the velocity slope's kernel, N.
    contact_point : (3,) mean tip-object contact point, m.
    """

    time: float
    position: NDArray[np.float64]
    rotation: NDArray[np.float64]
    velocity: NDArray[np.float64]
    omega: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    alpha: NDArray[np.float64]
    force: NDArray[np.float64]
    contact_point: NDArray[np.float64]


@dataclass
class PreviewRun:
    """The instants of previewed pushes.

    Attributes
    ----------
    instants : ``{(behaviour, j): [PreviewInstant, ...]}`` for every push and particle ``j``,
        in step order (the sampled steps without tip contact left out); the items of
        ``PushPreview.run``'s ``accept`` in their place when it is given one.
    steps : MuJoCo steps the batched rollouts ran.
    seconds : wall time of the batched rollout calls alone, s.
    """

    instants: dict[tuple[int, int], list[Any]]
    steps: int
    seconds: float


def slope_weights(rows: NDArray[np.intp], sampled: NDArray[np.intp]) -> NDArray[np.float64]:
    """Weights (sum 1, >= 0) at ``sampled`` rows of the least-squares velocity slope's kernel.

    The slope ``sum_i t_i v_i / sum_i t_i^2`` over ``rows`` (centred times ``t_i``, ``v`` the
    running sum of the per-step accelerations ``a_j``) equals ``sum_j K_j a_j`` with
    ``K_j = sum_{i >= j} t_i / sum_i t_i^2``: a non-negative bell. Each sampled row gets the
    kernel's mass of the rows nearest to it (the force is only sampled every few steps).

    Parameters
    ----------
    rows : (W,) consecutive step indices of the window.
    sampled : (m,) the steps at which the force is read (a subset of ``rows``).

    Returns
    -------
    (m,) weights.
    """
    t = (rows - rows.mean()).astype(np.float64)
    k = np.clip(np.cumsum(t[::-1])[::-1], 0.0, None)  # K_j up to the common factor
    nearest = np.abs(rows[:, None] - np.asarray(sampled)[None, :]).argmin(axis=1)
    w = np.bincount(nearest, weights=k, minlength=len(sampled))
    total = w.sum()
    return w / total if total > 0 else np.full(len(sampled), 1.0 / len(sampled))


class PushPreview:
    """Open-loop previews from one start of one scene (module docstring).

    Parameters
    ----------
    start : the scene and its start (read, never modified).
    motion : the behaviours' speeds and distances (``PokeWorld.motion``).
    tip_radius : m (``SceneConfig.tip_radius``).
    recentre_radius : the world's recentring radius, m (``PokeWorld.recentre_radius``).
    nthread : threads of the batched rollouts (>= 1).

    Attributes
    ----------
    model, index : the start's scene.
    data : the preview's own copy of the start, recentred.
    state : (nstate,) its ``mjSTATE_FULLPHYSICS`` state.
    """

    def __init__(self, start: PreviewStart, *, motion: Motion, tip_radius: float,
                 recentre_radius: float, nthread: int = 2) -> None:
        if int(nthread) < 1:
            raise ValueError(f"PushPreview: nthread must be >= 1, got {nthread}")
        self.model, self.index = start.model, start.index
        self.motion, self.tip_radius, self.nthread = motion, float(tip_radius), int(nthread)
        self.warmstart = np.asarray(start.warmstart, dtype=np.float64)
        self.data = data_at(self.model, start.state, STATE_SPEC, ctrl=start.ctrl)
        recentre(self.model, self.data, self.index, recentre_radius)
        self.state = np.empty(mujoco.mj_stateSize(self.model, STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, self.state, STATE_SPEC)
        self._oq = state_offset(self.model, mujoco.mjtState.mjSTATE_QPOS)
        self._ov = state_offset(self.model, mujoco.mjtState.mjSTATE_QVEL)

    # --- planning ------------------------------------------------------------------------
    def view(self) -> DepthImage:
        """Noise-free overhead view of the copy (the camera above its marker)."""
        a = self.index.obj_qpos
        return overhead_view(self.model, self.data, self.index, self.data.qpos[a:a + 2])

    def first_contact(self, start: NDArray[np.float64], direction: NDArray[np.float64],
                      reach: float) -> float | None:
        """Distance along the ray at which the tip sphere first meets the object, or None.

        Rays from the centre and 8 rim points of the tip's cross-section; the nearest object
        hit (m, >= 0), None beyond ``reach``.
        """
        m, r = self.model, self.tip_radius
        u = direction / np.linalg.norm(direction)
        e1 = np.cross(u, [0.0, 0.0, 1.0])
        e1 = e1 / np.linalg.norm(e1) if np.linalg.norm(e1) > 1e-9 else np.array([1.0, 0.0, 0.0])
        e2 = np.cross(u, e1)
        obj = self.index.body
        tip_body = int(m.geom_bodyid[self.index.tip_geom])
        geomid = np.zeros(1, dtype=np.int32)
        best = np.inf
        offsets = [np.zeros(3)] + [r * (np.cos(a) * e1 + np.sin(a) * e2)
                                   for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
        for off in offsets:
            dist = mujoco.mj_ray(m, self.data, start + off, u, None, 1, tip_body, geomid)
            if dist >= 0 and int(m.geom_bodyid[geomid[0]]) == obj:
                best = min(best, float(dist) - (r if not off.any() else 0.0))
        if not np.isfinite(best) or best > reach:
            return None
        return max(best, 0.0)

    def plan_push(self, b: Behaviour, view: DepthImage, gap: float,
                  fraction: float = 1.0) -> Push | None:
        """Behaviour ``b``'s open-loop push (module docstring), or None for a kind other than
        ``slide`` and ``topple`` or a ray that misses the object.

        Parameters
        ----------
        b : the behaviour.
        view : the overhead view its ray is planned from (:meth:`view`).
        gap : the tip starts this far before the contact, m.
        fraction : the part of the push profile commanded, in (0, 1].

        Raises
        ------
        ValueError
            If ``gap`` is negative or not finite, or ``fraction`` is not in (0, 1].
        """
        if not (np.isfinite(gap) and gap >= 0):
            raise ValueError(f"PushPreview.plan_push: gap must be finite and >= 0, got {gap}")
        if not 0.0 < float(fraction) <= 1.0:
            raise ValueError(f"PushPreview.plan_push: fraction must be in (0, 1], got {fraction}")
        if b.kind not in ("slide", "topple"):
            return None
        motion, d, ix = self.motion, self.data, self.index
        ray = plan_ray(b, view, self.tip_radius, motion)
        s = self.first_contact(ray.start, ray.direction, ray.reach)
        if s is None:
            return None
        dt = self.model.opt.timestep
        tip0 = ray.start + ray.direction * max(s - gap, 0.0)
        n_gap = int(np.ceil(gap / (motion.push_speed * dt)))
        push = push_steps(b.kind, motion, dt)
        steps = np.concatenate([np.full(n_gap, motion.push_speed * dt),
                                push[:int(np.ceil(fraction * len(push)))]])
        controls = tip0 + ray.direction * np.cumsum(steps)[:, None]
        qpos = d.qpos.copy()
        qvel = d.qvel.copy()
        qpos[ix.tip_qpos] = tip0
        qvel[ix.tip_dof] = 0.0
        state = self.state.copy()
        state[self._oq:self._oq + self.model.nq] = qpos
        state[self._ov:self._ov + self.model.nv] = qvel
        return Push(b.index, state, controls, n_gap)

    # --- batched rollouts ----------------------------------------------------------------
    def _datas(self) -> list[mujoco.MjData]:
        return [mujoco.MjData(self.model) for _ in range(self.nthread)]

    def models(self, thetas: NDArray[np.float64]) -> list[mujoco.MjModel]:
        """One model of the preview's scene per parameter vector ((k, 11), see
        :func:`poke_gym.sim.rollout.particle_models`)."""
        return particle_models(self.model, self.index, thetas)

    def resting(self, thetas: NDArray[np.float64], nstep: int = 50, tol_pos: float = 1e-3,
                tol_rot: float = 0.02) -> NDArray[np.bool_]:
        """Which parameter vectors leave the object at rest where it starts.

        The start is rolled out ``nstep`` steps with the tip command held, once per vector
        (one batched rollout); a vector passes if the object moves less than ``tol_pos`` m and
        turns less than ``tol_rot`` rad, and the state stays finite.

        Parameters
        ----------
        thetas : (n, 11) parameters.
        nstep : steps.
        tol_pos, tol_rot : m, rad.

        Returns
        -------
        (n,) bool.
        """
        th = np.asarray(thetas, dtype=np.float64).reshape(-1, 11)
        if th.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        models = self.models(th)
        x0 = np.repeat(self.state[None], len(models), axis=0)
        ctrl = np.repeat(np.repeat(self.data.ctrl[None, None, :], int(nstep), axis=1),
                         len(models), axis=0)
        states = batch_rollout(models, self._datas(), x0, ctrl, self.warmstart)
        oq = self._oq + self.index.obj_qpos
        p0, q0 = self.state[oq:oq + 3], self.state[oq + 3:oq + 7]
        end = states[:, -1]
        moved = np.linalg.norm(end[:, oq:oq + 3] - p0, axis=1)
        dot = np.clip(np.abs(end[:, oq + 3:oq + 7] @ q0)
                      / np.linalg.norm(end[:, oq + 3:oq + 7], axis=1) / np.linalg.norm(q0),
                      0, 1)
        turned = 2.0 * np.arccos(dot)
        ok = np.all(np.isfinite(end), axis=1)
        return ok & (moved < tol_pos) & (turned < tol_rot)

    def roll(self, models: list[mujoco.MjModel], pushes: list[Push]
             ) -> tuple[NDArray[np.float64], int, float]:
        """Roll every (push, model) pair of equal-length pushes in one batched rollout.

        Parameters
        ----------
        models : k particle models (:meth:`models`).
        pushes : pushes with the same number of commands.

        Returns
        -------
        (len(pushes) * k, T, nstate) states after each step (push-major), the MuJoCo steps run
        and the rollout's wall time, s.
        """
        k = len(models)
        x0 = np.repeat(np.stack([p.state for p in pushes]), k, axis=0)
        ctrl = np.repeat(np.stack([p.controls for p in pushes]), k, axis=0)
        datas = self._datas()
        t0 = time.perf_counter()
        states = batch_rollout(models * len(pushes), datas, x0, ctrl, self.warmstart)
        return states, int(ctrl.shape[0] * ctrl.shape[1]), time.perf_counter() - t0

    # --- what a push shows ---------------------------------------------------------------
    def _window_kinematics(self, states: NDArray[np.float64], rows: NDArray[np.intp]
                           ) -> tuple[NDArray[np.float64], ...]:
        """Mean velocity and angular velocity over ``rows`` and their least-squares slopes:
        v (3,) m/s, w (3,) rad/s (world), acceleration (3,) m/s^2, alpha (3,) rad/s^2."""
        oq = self._oq + self.index.obj_qpos
        ov = self._ov + self.index.obj_dof
        win = states[rows]
        lin = win[:, ov:ov + 3]
        ang = rotate_rows(quat_to_mats(win[:, oq + 3:oq + 7]), win[:, ov + 3:ov + 6])
        t = (rows - rows.mean()) * float(self.model.opt.timestep)
        den = float(t @ t) or 1.0
        return lin.mean(axis=0), ang.mean(axis=0), t @ lin / den, t @ ang / den

    def _contact(self, model: mujoco.MjModel, data: mujoco.MjData, state: NDArray[np.float64],
                 ctrl: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                     NDArray[np.float64] | None]:
        """Tip force on the object (N) and contact point (m, or None) in ``state``."""
        mujoco.mj_setState(model, data, state, STATE_SPEC)
        data.qacc_warmstart[:] = 0.0  # not part of the state: the solver starts from zero
        data.ctrl[:] = ctrl
        mujoco.mj_forward(model, data)
        return tip_contact(model, data, self.index.tip_geom, self.index.geoms)

    def instant(self, model: mujoco.MjModel, data: mujoco.MjData, states: NDArray[np.float64],
                controls: NDArray[np.float64], row: int, half: int) -> PreviewInstant | None:
        """What one rolled-out push shows around step ``row``, or None without tip contact.

        The kinematics are window means and slopes over ``row +- half`` steps (the env's
        estimator also fits a window, so contact vibrations average out); the tip force is
        read at every 5th step of the window and averaged with the slope's own kernel
        (:func:`slope_weights`), as the env's matched force is with its fit's.

        Parameters
        ----------
        model : the particle's model; ``data`` an ``MjData`` of it (overwritten).
        states : (T, nstate) the roll's states (:meth:`roll`).
        controls : (T, 3) its commands.
        row : the step.
        half : half width of the window, steps.
        """
        rows = np.arange(max(row - half, 0), min(row + half, len(states) - 1) + 1)
        forces = []
        point = None
        for r in rows[::_FORCE_EVERY]:
            f, pt = self._contact(model, data, states[r], controls[r])
            if pt is None:
                return None
            forces.append(f)
            if r == row:  # the instant's own step (a pure function of its state and command)
                point = pt
        force = slope_weights(rows, rows[::_FORCE_EVERY]) @ np.asarray(forces)
        if point is None:
            _, point = self._contact(model, data, states[row], controls[row])
            if point is None:
                return None
        else:  # leave ``data`` at the instant's step, as the reads below expect
            mujoco.mj_setState(model, data, states[row], STATE_SPEC)
        v, w, acc, alpha = self._window_kinematics(states, rows)
        a = self.index.obj_qpos
        return PreviewInstant(time=float(data.time), position=data.qpos[a:a + 3].copy(),
                              rotation=quat_to_mat(data.qpos[a + 3:a + 7]), velocity=v,
                              omega=w, acceleration=acc, alpha=alpha, force=force,
                              contact_point=point)

    def run(self, thetas: NDArray[np.float64], pushes: list[Push], n_instants: int,
            half_window: int, accept: Callable[[PreviewInstant], Any] | None = None,
            keep: int | None = None) -> PreviewRun:
        """Preview ``pushes`` for every parameter vector (one batched rollout per push length).

        Parameters
        ----------
        thetas : (k, 11) particle parameters.
        pushes : planned pushes (:meth:`plan_push`).
        n_instants : steps sampled per push, evenly spread over the second half of the push
            proper (after the gap).
        half_window : half width of each instant's window, steps.
        accept : optional ``accept(instant) -> item or None``; each push's list then holds
            the items of its instants, in step order, the refused (None) left out.
        keep : stop a (push, particle) once its list holds ``keep`` entries (None: every
            sampled step). Each instant is a pure function of its own states and commands
            (:meth:`_contact` sets the whole physics state and zeroes the solver's warm
            start), so the kept entries are those of the full list's head; 0 keeps nothing.

        Returns
        -------
        PreviewRun (its lists hold the ``accept`` items when one is given)

        Raises
        ------
        ValueError
            If ``n_instants`` or ``half_window`` is below 1, or ``keep`` below 0.
        """
        if int(n_instants) < 1 or int(half_window) < 1 or (keep is not None and int(keep) < 0):
            raise ValueError(f"PushPreview.run: n_instants and half_window must be >= 1 and "
                             f"keep >= 0, got {n_instants}, {half_window} and {keep}")
        models = self.models(thetas)
        scratch = [mujoco.MjData(model) for model in models]
        out: dict[tuple[int, int], list[Any]] = {}
        steps, seconds = 0, 0.0
        for length in sorted({len(p.controls) for p in pushes}):
            group = [p for p in pushes if len(p.controls) == length]
            states, st, sec = self.roll(models, group)
            steps, seconds = steps + st, seconds + sec
            for g, push in enumerate(group):
                rows = np.linspace(push.push_start + 0.5 * (length - push.push_start),
                                   length - 1, int(n_instants)).astype(int)
                for j, (model, data) in enumerate(zip(models, scratch, strict=True)):
                    items: list[Any] = []
                    for r in rows if keep is None or int(keep) > 0 else ():
                        inst = self.instant(model, data, states[g * len(models) + j],
                                            push.controls, int(r), int(half_window))
                        item = inst if inst is None or accept is None else accept(inst)
                        if item is not None:
                            items.append(item)
                            if keep is not None and len(items) >= int(keep):
                                break
                    out[(push.behaviour, j)] = items
        return PreviewRun(out, steps, seconds)
