"""Sensors: true readings from the simulation and configurable Gaussian noise on them.

Three sensors (docs/architecture.md, "The world"): the tracker (marker pose), the tip
position and the 3-axis tip force. Noise is zero-mean Gaussian, independent per axis and per
sample; every draw takes an explicit ``np.random.Generator``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from poke_gym.sim.shapes import quat_mul_rows


def _std3(name: str, x: object) -> NDArray[np.float64]:
    a = np.broadcast_to(np.asarray(x, dtype=np.float64), (3,)).copy()
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"SensorNoise.{name}: standard deviations must be finite and >= 0")
    return a


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the Gaussian sensor noise, per axis.

    Attributes
    ----------
    marker_pos : (3,) marker position noise, world axes, m.
    marker_rot : (3,) marker orientation noise, rad, as a rotation vector in the marker frame
        (the noisy orientation is ``q_true * exp(delta)``).
    tip_pos : (3,) tip position noise, world axes, m.
    tip_force : (3,) tip force noise, world axes, N.

    A scalar is broadcast to the three axes.
    """

    marker_pos: NDArray[np.float64] = field(default_factory=lambda: np.full(3, 5e-4))
    marker_rot: NDArray[np.float64] = field(default_factory=lambda: np.full(3, 2e-3))
    tip_pos: NDArray[np.float64] = field(default_factory=lambda: np.full(3, 5e-4))
    tip_force: NDArray[np.float64] = field(default_factory=lambda: np.full(3, 0.05))

    def __post_init__(self) -> None:
        for name in ("marker_pos", "marker_rot", "tip_pos", "tip_force"):
            object.__setattr__(self, name, _std3(name, getattr(self, name)))

    @classmethod
    def none(cls) -> SensorNoise:
        """Noise-free sensors."""
        return cls(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))


def rotvec_to_quat(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quaternions (w, x, y, z) of rotation vectors.

    Parameters
    ----------
    v : (n, 3) rotation vectors, rad.

    Returns
    -------
    (n, 4) unit quaternions.
    """
    v = np.asarray(v, dtype=np.float64)
    angle = np.linalg.norm(v, axis=1)
    half = 0.5 * angle
    # sin(a/2)/a -> 1/2 as a -> 0
    k = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.column_stack([np.cos(half), v * k[:, None]])


def add_noise(x: NDArray[np.float64], std: NDArray[np.float64], rng: np.random.Generator
              ) -> NDArray[np.float64]:
    """``x`` plus independent Gaussian noise.

    Parameters
    ----------
    x : (n, 3) true values.
    std : (3,) standard deviation per column.
    rng : random generator.

    Returns
    -------
    (n, 3) a new array.
    """
    return np.asarray(x, dtype=np.float64) + rng.standard_normal(np.shape(x)) * std


def noisy_quats(q: NDArray[np.float64], std: NDArray[np.float64], rng: np.random.Generator
                ) -> NDArray[np.float64]:
    """Orientations perturbed by a Gaussian rotation vector in the body frame.

    Parameters
    ----------
    q : (n, 4) true world-from-marker quaternions (w, x, y, z).
    std : (3,) standard deviation of the rotation vector per marker axis, rad.
    rng : random generator.

    Returns
    -------
    (n, 4) noisy unit quaternions with w >= 0.
    """
    q = np.asarray(q, dtype=np.float64)
    dq = rotvec_to_quat(rng.standard_normal((len(q), 3)) * std)
    out = quat_mul_rows(q, dq)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(out[:, :1] < 0, -out, out)


def _int32_bytes(value: int) -> bytes:
    """The bytes of ``value`` as a native-order int32 (a geom id as MuJoCo stores it)."""
    return int(value).to_bytes(4, sys.byteorder, signed=True)


def tip_contact(model: mujoco.MjModel, data: mujoco.MjData, tip_geom: int,
                object_geoms: NDArray[np.int64], object_mask: NDArray[np.bool_] | None = None
                ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Total contact force of the tip ON the object, and the mean contact point.

    Sums ``mj_contactForce`` over the tip-object contacts of the last step (in contact
    order).

    Parameters
    ----------
    model, data : the simulation (after ``mj_step``, the contacts of that step).
    tip_geom : tip geom id.
    object_geoms : (g,) object geom ids.
    object_mask : optional (ngeom,) bool, True at the object geoms (a precomputed lookup of
        ``object_geoms``; the recorder passes one to save the work per step).

    Returns
    -------
    force : (3,) world force on the object from the tip, N.
    point : (3,) world contact position, m (force-weighted mean), or None without contact.
    """
    total = np.zeros(3)
    if data.ncon == 0:
        return total, None
    if object_mask is None:
        object_mask = np.zeros(model.ngeom, dtype=bool)
        object_mask[np.asarray(object_geoms, dtype=np.int64)] = True
    pairs = data.contact.geom  # (ncon, 2)
    # the usual case, only object-table contacts: one bytes search says so (a match at an
    # unaligned offset only sends the step on to the exact test below)
    if pairs.dtype == np.int32 and _int32_bytes(tip_geom) not in pairs.tobytes():
        return total, None
    return contact_force(model, data, tip_geom, object_mask)


def contact_force(model: mujoco.MjModel, data: mujoco.MjData, tip_geom: int,
                  object_mask: NDArray[np.bool_]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """:func:`tip_contact` after its first tests (some contact exists): the sum over the
    tip-object contacts, in contact order, and their mean point.

    Each contact's world force is its frame's transpose times ``mj_contactForce``'s normal
    and tangential parts, summed term by term in index order (the bits of the (3, 3) @ (3,)
    product numpy forms for it); the contact arrays are read once for all contacts.
    """
    c = data.contact
    hits = []  # tip-object contacts, in contact order (a few contacts: plain Python)
    for i, (g1, g2) in enumerate(c.geom.tolist()):
        if g1 == tip_geom:
            other = g2
        elif g2 == tip_geom:
            other = g1
        else:
            continue
        if object_mask[other]:
            hits.append((i, g1 == tip_geom))
    if not hits:
        return np.zeros(3), None
    frames, positions = c.frame, c.pos
    tx = ty = tz = 0.0
    pts = []
    weights = []
    out = np.zeros(6)
    for i, on_tip in hits:
        mujoco.mj_contactForce(model, data, i, out)
        # Contact frame rows: normal (from geom1 to geom2), then tangents; force acts on geom2.
        r = frames[i].tolist()
        f0, f1, f2 = out[:3].tolist()
        fx = (r[0] * f0 + r[3] * f1) + r[6] * f2
        fy = (r[1] * f0 + r[4] * f1) + r[7] * f2
        fz = (r[2] * f0 + r[5] * f1) + r[8] * f2
        if on_tip:
            tx, ty, tz = tx + fx, ty + fy, tz + fz
        else:
            tx, ty, tz = tx + -fx, ty + -fy, tz + -fz
        pts.append(positions[i].tolist())
        weights.append(max(float(out[0]), 1e-12))
    total = np.array([tx, ty, tz])
    if len(hits) == 1:  # the same operations as the weighted mean below, for one point
        w0 = weights[0]
        return total, np.array([x * w0 / w0 for x in pts[0]])
    w = np.asarray(weights)
    return total, (np.asarray(pts) * w[:, None]).sum(axis=0) / w.sum()
