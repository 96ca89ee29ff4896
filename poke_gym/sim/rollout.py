"""Batched prediction of a behaviour for many particles with ``mujoco.rollout``.

Every particle gets its own copy of the world's model that differs only in numbers: the
object's ``body_mass``, ``body_ipos``, ``body_inertia``, ``body_iquat`` and its geoms'
sliding ``geom_friction`` (same structure, so one ``rollout`` call runs them all, on
``nthread`` threads). The recorded tip commands of a behaviour are replayed open loop from its
initial state.

Parameters ``theta`` are the 11 unknowns in :data:`poke_gym.PARAMETER_NAMES` order: mass (kg),
COM (m, marker frame), mu, inertia about the COM (kg m^2, marker frame: ixx, iyy, izz, ixy,
ixz, iyz).
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES
from poke_gym.sim.errors import SimulationUnstable
from poke_gym.sim.scene import SceneIndex
from poke_gym.sim.shapes import mat_to_quat
from poke_gym.sim.truth import object_truth

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
_COMPONENTS = (mujoco.mjtState.mjSTATE_TIME, mujoco.mjtState.mjSTATE_QPOS,
               mujoco.mjtState.mjSTATE_QVEL)


def state_offset(model: mujoco.MjModel, component: mujoco.mjtState) -> int:
    """Offset of a component (TIME, QPOS or QVEL) inside a ``mjSTATE_FULLPHYSICS`` vector."""
    off = 0
    for c in _COMPONENTS:
        if c == component:
            return off
        off += mujoco.mj_stateSize(model, c)
    raise ValueError(f"state_offset: unsupported component {component}")


def inertia_from_theta(theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3, 3) inertia matrix from the 11-vector ``theta`` (entries 5..10), kg m^2."""
    ixx, iyy, izz, ixy, ixz, iyz = theta[5:11]
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=np.float64)


def check_theta(theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """Validate one parameter vector.

    Parameters
    ----------
    theta : (11,) parameters.

    Returns
    -------
    (11,) float64 copy.

    Raises
    ------
    ValueError
        If not finite, mass or mu not positive, the inertia not positive definite or violating
        the triangle inequalities.
    """
    t = np.array(theta, dtype=np.float64)
    if t.shape != (11,):
        raise ValueError(f"theta: expected shape (11,), got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("theta: contains NaN or inf")
    if t[0] <= 0 or t[4] <= 0:
        raise ValueError(f"theta: mass and mu must be positive, got {t[0]}, {t[4]}")
    ev = np.linalg.eigvalsh(inertia_from_theta(t))
    if ev.min() <= 0:
        raise ValueError(f"theta: inertia is not positive definite (eigenvalues {ev})")
    if ev[0] + ev[1] < ev[2] * (1 - 1e-9):
        raise ValueError(f"theta: principal moments {ev} violate the triangle inequality")
    return t


def set_params(model: mujoco.MjModel, index: SceneIndex, theta: NDArray[np.float64]) -> None:
    """Write one particle's parameters into ``model`` (in place) and refresh its constants.

    Parameters
    ----------
    model : a copy of the scene model (modified).
    index : scene addresses.
    theta : (11,) parameters (see the module docstring).
    """
    t = check_theta(theta)
    ev, vec = np.linalg.eigh(inertia_from_theta(t))
    if np.linalg.det(vec) < 0:
        vec[:, 0] = -vec[:, 0]
    b = index.body
    model.body_mass[b] = t[0]
    model.body_ipos[b] = t[1:4]
    model.body_inertia[b] = ev
    model.body_iquat[b] = mat_to_quat(vec)
    model.geom_friction[index.geoms, 0] = t[4]
    mujoco.mj_setConst(model, mujoco.MjData(model))


def particle_models(base: mujoco.MjModel, index: SceneIndex, thetas: NDArray[np.float64]
                    ) -> list[mujoco.MjModel]:
    """One model per particle.

    Parameters
    ----------
    base : the world's model (not modified).
    index : scene addresses.
    thetas : (n, 11) parameters.

    Returns
    -------
    list of n MjModel
    """
    th = np.asarray(thetas, dtype=np.float64)
    if th.ndim != 2 or th.shape[1] != 11:
        raise ValueError(f"thetas: expected shape (n, 11), got {th.shape}")
    out = []
    for t in th:
        m = copy.copy(base)
        set_params(m, index, t)
        out.append(m)
    return out


def batch_rollout(models: list[mujoco.MjModel], datas: list[mujoco.MjData],
                  initial_states: NDArray[np.float64], controls: NDArray[np.float64],
                  initial_warmstart: NDArray[np.float64] | None = None
                  ) -> NDArray[np.float64]:
    """Roll ``n`` (model, start, commands) triples out in one ``mujoco.rollout`` call.

    The package's one batched rollout (:class:`BatchPredictor` and the planners' preview,
    :mod:`poke_gym.sim.preview`, call it). No check of the result: the callers decide what
    an unstable roll means.

    Parameters
    ----------
    models : n models of one scene (e.g. :func:`particle_models`).
    datas : one ``MjData`` of that scene per thread (their contents are overwritten).
    initial_states : (n, nstate) ``mjSTATE_FULLPHYSICS`` start states.
    controls : (n, T, nu) tip commands, one per step, m.
    initial_warmstart : (nv,) solver warm start of every roll, or None.

    Returns
    -------
    (n, T, nstate) full physics states *after* each step.
    """
    n = len(models)
    warm = None
    if initial_warmstart is not None:
        warm = np.tile(np.asarray(initial_warmstart, dtype=np.float64), (n, 1))
    state, _ = rollout.rollout(models, datas, initial_states, controls, nstep=controls.shape[1],
                               initial_warmstart=warm)
    return state


class BatchPredictor:
    """Predict one behaviour's object motion for many particles at once.

    Parameters
    ----------
    model : the world's model (``world.model``); copied, never modified.
    index : its addresses (``world.index``).
    nthread : worker threads (one MjData each).
    """

    def __init__(self, model: mujoco.MjModel, index: SceneIndex, nthread: int = 2) -> None:
        if nthread < 1:
            raise ValueError("BatchPredictor: nthread must be >= 1")
        self.base, self.index = model, index
        self.datas = [mujoco.MjData(model) for _ in range(nthread)]

    def predict(self, thetas: NDArray[np.float64], controls: NDArray[np.float64],
                initial_state: NDArray[np.float64],
                initial_warmstart: NDArray[np.float64] | None = None
                ) -> dict[str, NDArray[np.float64]]:
        """Roll the behaviour out for every particle.

        Parameters
        ----------
        thetas : (n, 11) particle parameters.
        controls : (T, 3) tip commands, one per step (``BehaviourResult.controls``), m.
        initial_state : (nstate,) ``mjSTATE_FULLPHYSICS`` start state
            (``BehaviourResult.initial_state``).
        initial_warmstart : (nv,) optional solver warm start.

        Returns
        -------
        dict
            ``state`` (n, T, nstate) full physics states *after* each step; ``marker_pos``
            (n, T, 3) m and ``marker_quat`` (n, T, 4) world-from-marker, after each step.

        Raises
        ------
        SimulationUnstable
            If a rollout produced non-finite values or MuJoCo warnings.
        """
        models = particle_models(self.base, self.index, thetas)
        return self.predict_models(models, controls, initial_state, initial_warmstart)

    def predict_models(self, models: list[mujoco.MjModel], controls: NDArray[np.float64],
                       initial_state: NDArray[np.float64],
                       initial_warmstart: NDArray[np.float64] | None = None
                       ) -> dict[str, NDArray[np.float64]]:
        """As :meth:`predict`, for ready particle models (e.g. reused across behaviours)."""
        n = len(models)
        ctrl = np.asarray(controls, dtype=np.float64)
        if ctrl.ndim != 2 or ctrl.shape[1] != self.base.nu:
            raise ValueError(f"controls: expected shape (T, {self.base.nu}), got {ctrl.shape}")
        nstate = mujoco.mj_stateSize(self.base, STATE_SPEC)
        x0 = np.asarray(initial_state, dtype=np.float64)
        if x0.shape != (nstate,):
            raise ValueError(f"initial_state: expected shape ({nstate},), got {x0.shape}")
        for d in self.datas:
            mujoco.mj_resetData(self.base, d)
        state = batch_rollout(models, self.datas, np.tile(x0, (n, 1)),
                              np.tile(ctrl[None], (n, 1, 1)), initial_warmstart)
        if not np.all(np.isfinite(state)):
            raise SimulationUnstable("batched rollout: non-finite state")
        bad = [d.warning[int(w)].number for d in self.datas
               for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                         mujoco.mjtWarning.mjWARN_BADQVEL)]
        if any(bad):
            raise SimulationUnstable("batched rollout: MuJoCo warnings (unstable particle)")
        q = state_offset(self.base, mujoco.mjtState.mjSTATE_QPOS) + self.index.obj_qpos
        return {"state": state, "marker_pos": state[:, :, q:q + 3],
                "marker_quat": state[:, :, q + 3:q + 7]}


def theta_of_model(model: mujoco.MjModel, index: SceneIndex) -> NDArray[np.float64]:
    """(11,) parameters currently in ``model`` (the inverse of :func:`set_params`)."""
    t = object_truth(model, index.body)
    return np.array([t[k] for k in PARAMETER_NAMES])
