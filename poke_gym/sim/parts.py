"""Plain descriptions of an object before it becomes a MuJoCo body.

An :class:`ObjectSpec` is a list of primitive :class:`Part` s expressed in the object's
*marker frame* (the tracked frame, which is also the MuJoCo body frame), one table friction
coefficient, the orientation in which the object rests on the table and, for an object whose
mass properties MuJoCo is not to compute from the parts (a user's mesh object), its
:class:`Inertial`. The generator
(:mod:`poke_gym.sim.objects`) and the MJCF loader (:mod:`poke_gym.sim.mjcf`) both produce
this; the scene builder (:mod:`poke_gym.sim.scene`) turns it into MjSpec geoms. Ground truth
never comes from here: it is read back from the compiled model (:mod:`poke_gym.sim.truth`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

PART_KINDS: tuple[str, ...] = ("box", "cylinder", "sphere", "capsule", "ellipsoid", "mesh")
"""Primitive kinds a part may have (MuJoCo geom types of the same names)."""


def _array(name: str, x: object, shape: tuple[int, ...] | None) -> NDArray[np.float64]:
    a = np.array(x, dtype=np.float64)
    if shape is not None and a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


@dataclass(frozen=True)
class Part:
    """One rigid primitive of an object.

    Attributes
    ----------
    kind : one of :data:`PART_KINDS`.
    size : (3,) MuJoCo geom size, m (box: half-extents; cylinder/capsule: radius, half-length;
        sphere: radius; ellipsoid: semi-axes; mesh: unused).
    pos : (3,) part centre in the marker frame, m.
    quat : (4,) part orientation in the marker frame, unit quaternion (w, x, y, z).
    mass : part mass, kg (>= 0). The part is homogeneous.
    vertices : (n, 3) mesh vertices in the part frame, m (``kind == "mesh"`` only; the mesh is
        their convex hull).
    """

    kind: str
    size: NDArray[np.float64]
    pos: NDArray[np.float64]
    quat: NDArray[np.float64]
    mass: float
    vertices: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        if self.kind not in PART_KINDS:
            raise ValueError(f"Part.kind: {self.kind!r} is not one of {PART_KINDS}")
        put(self, "size", _array("Part.size", self.size, (3,)))
        put(self, "pos", _array("Part.pos", self.pos, (3,)))
        q = _array("Part.quat", self.quat, (4,))
        if abs(np.linalg.norm(q) - 1.0) > 1e-6:
            raise ValueError("Part.quat: not a unit quaternion")
        put(self, "quat", q)
        if not (np.isfinite(self.mass) and self.mass >= 0.0):
            raise ValueError(f"Part.mass: must be a non-negative finite number, got {self.mass}")
        if self.kind == "mesh":
            if self.vertices is None:
                raise ValueError("Part.vertices: required for a mesh part")
            v = _array("Part.vertices", self.vertices, None)
            if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4:
                raise ValueError(f"Part.vertices: expected shape (n >= 4, 3), got {v.shape}")
            put(self, "vertices", v)
        elif self.vertices is not None:
            raise ValueError("Part.vertices: only a mesh part has vertices")


@dataclass(frozen=True)
class Inertial:
    """Mass properties of an object, marker frame, as MuJoCo stores a body's.

    Attributes
    ----------
    mass : kg (> 0).
    com : (3,) centre of mass, marker frame, m.
    moments : (3,) principal moments of inertia about the COM, kg m^2 (> 0).
    axes : (4,) orientation of the principal axes in the marker frame, unit quaternion
        (w, x, y, z).
    """

    mass: float
    com: NDArray[np.float64]
    moments: NDArray[np.float64]
    axes: NDArray[np.float64]

    def __post_init__(self) -> None:
        put = object.__setattr__
        if not (np.isfinite(self.mass) and self.mass > 0.0):
            raise ValueError(f"Inertial.mass: must be a positive finite number, got {self.mass}")
        put(self, "mass", float(self.mass))
        put(self, "com", _array("Inertial.com", self.com, (3,)))
        moments = _array("Inertial.moments", self.moments, (3,))
        if not np.all(moments > 0.0):
            raise ValueError(f"Inertial.moments: must be positive, got {moments}")
        put(self, "moments", moments)
        q = _array("Inertial.axes", self.axes, (4,))
        if abs(np.linalg.norm(q) - 1.0) > 1e-6:
            raise ValueError("Inertial.axes: not a unit quaternion")
        put(self, "axes", q)


@dataclass(frozen=True)
class ObjectSpec:
    """An unknown object: parts in the marker frame, table friction and resting orientation.

    Attributes
    ----------
    parts : the object's primitives, expressed in the marker frame.
    mu : Coulomb friction coefficient between the object and the table (> 0).
    rest_quat : (4,) world-from-marker orientation in which the object rests stably on the
        table, before a random yaw about world z is applied, unit quaternion (w, x, y, z).
    family : name of the generator family ("box", "cylinder", "prism", "composite", "mjcf").
    name : a label for logs.
    inertial : the object's mass properties, or None for MuJoCo to compute them from the
        parts' masses and shapes. When given, the body carries it as an explicit inertial and
        the parts' masses are not used (they may be 0).
    """

    parts: tuple[Part, ...]
    mu: float
    rest_quat: NDArray[np.float64] = field(default_factory=lambda: np.array([1.0, 0, 0, 0]))
    family: str = "custom"
    name: str = "object"
    inertial: Inertial | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "parts", tuple(self.parts))
        if len(self.parts) == 0:
            raise ValueError("ObjectSpec.parts: an object needs at least one part")
        if not self.mass > 0.0:
            raise ValueError("ObjectSpec.parts: the object has zero mass")
        if not (np.isfinite(self.mu) and self.mu > 0.0):
            raise ValueError(f"ObjectSpec.mu: must be a positive finite number, got {self.mu}")
        q = _array("ObjectSpec.rest_quat", self.rest_quat, (4,))
        if abs(np.linalg.norm(q) - 1.0) > 1e-6:
            raise ValueError("ObjectSpec.rest_quat: not a unit quaternion")
        put(self, "rest_quat", q)

    @property
    def mass(self) -> float:
        """Total mass, kg (the input value; truth is read from the compiled model)."""
        if self.inertial is not None:
            return self.inertial.mass
        return float(sum(p.mass for p in self.parts))
