"""The table wrench each rigid-body hypothesis implies, by Newton-Euler about its own COM.

For a particle with mass ``m``, body-frame COM ``c_b`` and body-frame inertia about the COM
``I_b``, an observation of the marker frame (pose ``p, R``, twist ``v, omega``, accelerations
``a, alpha``) and of the tip (contact point ``x``, force ``f`` on the object) gives, in the
world frame,

    r = R c_b,   c = p + r,   a_c = a + alpha x r + omega x (omega x r),   I_w = R I_b R^T
    f_table   = m a_c - f - m g_vec                                  (g_vec = (0, 0, -g))
    tau_table = I_w alpha + omega x (I_w omega) - (x - c) x f        (about c)

and its covariance, linearised per particle, from the force noise, the contact-point noise and
the noise of ``(a, alpha)``. Pure numpy (no mujoco).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from poke_gym.mechanics.rigid import skew

if TYPE_CHECKING:  # type only: mechanics imports no higher layer at run time (docs/architecture.md)
    from poke_gym.belief.observation import Observation

STANDARD_GRAVITY: float = 9.81
"""m/s^2, the same value as ``poke_gym.belief.observation.GRAVITY``."""

__all__ = ["STANDARD_GRAVITY", "TableWrench", "cross", "implied_table_wrench", "skew"]


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.cross`` of (..., 3) arrays (broadcast), several times faster on small batches."""
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=-1)


@dataclass(frozen=True)
class TableWrench:
    """Per-particle implied table wrench of one observation (world frame).

    Attributes
    ----------
    wrench : (n, 6) force (N) then torque about the particle's COM (N m), on the object.
    cov : (n, 6, 6) its linearised covariance (N^2, N^2 m, N^2 m^2).
    com : (n, 3) the particle's COM in the world, m.
    com_velocity : (n, 3) world velocity of that COM, ``v + omega x r``, m/s.
    """

    wrench: NDArray[np.float64]
    cov: NDArray[np.float64]
    com: NDArray[np.float64]
    com_velocity: NDArray[np.float64]


def implied_table_wrench(
    obs: Observation,
    mass: NDArray[np.float64],
    com_body: NDArray[np.float64],
    inertia_body: NDArray[np.float64],
    gravity: float = STANDARD_GRAVITY,
    model: bool = True,
) -> TableWrench:
    """Newton-Euler table wrench and covariance for ``n`` rigid-body hypotheses.

    Parameters
    ----------
    obs : the observation (world frame, SI units): any object with the attributes of
        :class:`poke_gym.belief.observation.Observation`.
    mass : (n,) kg, positive.
    com_body : (n, 3) COM in the body (marker) frame, m.
    inertia_body : (n, 3, 3) inertia about the COM in the body frame, kg m^2.
    gravity : gravitational acceleration along -z, m/s^2.
    model : also map the observation's model-error covariances (``force_model_cov``,
        ``kinematics_model_cov``, where it has them) into ``cov``; False: the noise alone.

    Returns
    -------
    TableWrench with (n, ...) arrays.

    Raises
    ------
    ValueError
        On mismatched shapes, non-positive mass or non-finite input.
    """
    m = np.asarray(mass, dtype=np.float64)
    cb = np.asarray(com_body, dtype=np.float64)
    ib = np.asarray(inertia_body, dtype=np.float64)
    n = m.shape[0] if m.ndim == 1 else -1
    if m.ndim != 1 or cb.shape != (n, 3) or ib.shape != (n, 3, 3):
        raise ValueError(
            f"implied_table_wrench: need mass (n,), com (n, 3), inertia (n, 3, 3); got "
            f"{m.shape}, {cb.shape}, {ib.shape}"
        )
    if not (np.all(np.isfinite(m)) and np.all(np.isfinite(cb)) and np.all(np.isfinite(ib))):
        raise ValueError("implied_table_wrench: parameters contain NaN or inf")
    if np.any(m <= 0):
        raise ValueError("implied_table_wrench: mass must be positive")

    rot, om, al = obs.rotation, obs.omega, obs.alpha
    r = cb @ rot.T  # (n, 3) world offset marker -> COM
    com = obs.position + r
    a_c = obs.acceleration + cross(al, r) + cross(om, cross(om, r))
    iw = rot @ ib @ rot.T  # (n, 3, 3)
    g_vec = np.array([0.0, 0.0, -float(gravity)])
    f_tab = m[:, None] * (a_c - g_vec) - obs.force
    d = obs.contact_point - com  # (n, 3) lever arm of the tip about the COM
    iw_om = iw @ om
    t_tab = iw @ al + cross(om, iw_om) - cross(d, obs.force)
    wrench = np.concatenate([f_tab, t_tab], axis=1)

    # Jacobians of the wrench with respect to the noisy inputs.
    j_force = np.zeros((n, 6, 3))
    j_force[:, :3, :] = -np.eye(3)
    j_force[:, 3:, :] = -skew(d)
    j_kin = np.zeros((n, 6, 6))
    j_kin[:, :3, :3] = m[:, None, None] * np.eye(3)
    j_kin[:, :3, 3:] = -m[:, None, None] * skew(r)
    j_kin[:, 3:, 3:] = iw
    cov_f, cov_k = obs.force_cov, obs.kinematics_cov
    if model:
        cov_f = cov_f + getattr(obs, "force_model_cov", 0.0)
        cov_k = cov_k + getattr(obs, "kinematics_model_cov", 0.0)
    cov = j_force @ cov_f @ np.swapaxes(j_force, 1, 2)
    cov += j_kin @ cov_k @ np.swapaxes(j_kin, 1, 2)
    if np.any(obs.contact_cov):
        j_x = skew(obs.force)  # d tau / d x = [f]x, same for all particles
        cov[:, 3:, 3:] += j_x @ obs.contact_cov @ j_x.T
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    v_c = obs.velocity + cross(om, r)
    return TableWrench(wrench=wrench, cov=cov, com=com, com_velocity=v_c)
