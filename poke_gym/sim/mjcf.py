"""A user's own object in MJCF, validated: a ``<body>`` fragment, a ``<mujoco>`` document,
or the path of a file holding either.

- **Fragment**: one ``<body>`` with primitive geoms (box, sphere, cylinder, capsule,
  ellipsoid) that have a ``mass`` or a ``density``.
- **Document**: a ``<mujoco>`` whose ``<worldbody>`` holds one ``<body>`` (and no geoms of
  its own). Its ``<asset>`` may hold meshes: inline ``vertex=`` data, or OBJ/STL files, found
  as MuJoCo finds them (``<compiler meshdir=>``, relative to the document's directory when it
  is given by path, to the working directory when it is given as text). Its compiler
  settings and defaults apply; everything outside the body (options, lights, actuators,
  sensors, keyframes) is ignored.

Both: one rigid body (no nested bodies, no joints but a free one, which the scene replaces,
no explicit ``<inertial>``); every geom collides; all geoms have the same sliding friction
(the object-table mu). A site named ``marker`` is the tracked point if present; otherwise the
point of the top surface above the centre of mass is chosen. The body's ``pos`` is ignored;
its orientation is the resting orientation.

Mass properties. With primitive geoms only, each part keeps its geom's mass (given, or density
times volume) and MuJoCo computes the body's inertia from the parts again in the scene. A
body with a mesh keeps the mass, centre of mass and inertia of its own compile
(:class:`~poke_gym.sim.parts.Inertial`, whatever the mesh's ``inertia`` attribute): MuJoCo
computes them, nothing here does. Geometry: MuJoCo collides with a mesh's convex hull, so a
mesh part is the hull of the compiled vertices (scipy), and the true volume, the resting pose
and the workspace and stability checks use it. A mesh with fewer than 4 vertices or whose
hull has no volume is refused, by name.
"""

from __future__ import annotations

import os
import pathlib
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from types import MappingProxyType

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from poke_gym.sim.errors import SimulationUnstable
from poke_gym.sim.parts import Inertial, ObjectSpec, Part
from poke_gym.sim.scene import SceneConfig, object_points, resting_drift, support_margin
from poke_gym.sim.shapes import mat_to_quat, quat_conj, quat_mul, quat_to_mat

_SUPPORTED = {
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
}

MjcfSource = str | os.PathLike[str]
"""MJCF text (it starts with ``<``) or the path of an MJCF file."""

EXAMPLE_MESH_OBJECT: pathlib.Path = pathlib.Path(__file__).parent / "assets" / "wedge.xml"
"""An example user object: a wooden wedge (right triangular prism, 12 x 8 x 6 cm, density
600 kg/m^3, mu 0.4) whose mesh is an OBJ file next to the document."""
EXAMPLE_OBJECTS: Mapping[str, pathlib.Path] = MappingProxyType({
    "wedge": EXAMPLE_MESH_OBJECT,
    "lamp": pathlib.Path(__file__).parent / "assets" / "lamp.xml",
})
"""The example user objects by name: ``wedge`` (a ``<mujoco>`` document with a mesh) and
``lamp`` (a ``<body>`` fragment of primitive geoms: a steel disc under an off-centre plastic
column, 0.82 kg, mu 0.3). ``training.evaluate`` takes these names as objects."""

REST_SHIFT_TOL: float = 0.005
"""Largest marker displacement, m, for an object left alone to count as resting stably."""
REST_TILT_TOL: float = np.deg2rad(3.0)
"""Largest marker rotation, rad, for an object left alone to count as resting stably."""
TIP_OVER_ANGLE: float = np.deg2rad(3.0)
"""The centre of mass must stay over the support polygon under a tilt of this angle."""


def _volume(kind: str, s: NDArray[np.float64]) -> float:
    if kind == "box":
        return float(8.0 * s[0] * s[1] * s[2])
    if kind == "sphere":
        return float(4.0 / 3.0 * np.pi * s[0] ** 3)
    if kind == "cylinder":
        return float(np.pi * s[0] ** 2 * 2.0 * s[1])
    if kind == "capsule":
        return float(np.pi * s[0] ** 2 * 2.0 * s[1] + 4.0 / 3.0 * np.pi * s[0] ** 3)
    return float(4.0 / 3.0 * np.pi * s[0] * s[1] * s[2])  # ellipsoid


def _from_text(text: str, path: pathlib.Path | None) -> mujoco.MjSpec:
    """The MjSpec of a fragment or a document (a document from ``path`` resolves its files
    next to it)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise ValueError(f"object MJCF: malformed XML ({e})") from None
    if root.tag not in ("body", "mujoco"):
        raise ValueError(f"object MJCF: the text must be one <body> or a <mujoco> document, "
                         f"got <{root.tag}>")
    try:
        if root.tag == "body":
            return mujoco.MjSpec.from_string(f"<mujoco><worldbody>{text}</worldbody></mujoco>")
        if path is not None:
            return mujoco.MjSpec.from_file(str(path))
        return mujoco.MjSpec.from_string(text)
    except Exception as e:  # MuJoCo raises a generic error type for schema violations
        raise ValueError(f"object MJCF: MuJoCo rejected the {root.tag} ({e})") from None


def load_spec(source: MjcfSource) -> tuple[mujoco.MjSpec, str]:
    """Parse MJCF text or an MJCF file into an MjSpec.

    Parameters
    ----------
    source : MJCF text (starting with ``<``) or a path.

    Returns
    -------
    (spec, name) : the spec and a default name for the object (the file's stem or
    ``"mjcf_object"``).

    Raises
    ------
    ValueError
        Not text or a path, no such file, malformed XML, another root than ``<body>`` or
        ``<mujoco>``, or MuJoCo's parser refused it.
    """
    if isinstance(source, str) and source.lstrip().startswith("<"):
        return _from_text(source, None), "mjcf_object"
    if not isinstance(source, str | os.PathLike):
        raise ValueError(f"object MJCF: expected a string (MJCF text) or a path, got "
                         f"{type(source).__name__}")
    path = pathlib.Path(source)
    if not path.is_file():
        raise ValueError(f"object MJCF: no file {str(path)!r} (MJCF text must start with '<')")
    return _from_text(path.read_text(), path.resolve()), path.stem


def _the_body(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """The one body of the world, checked (see the module docstring)."""
    wb = spec.worldbody
    bodies = list(wb.bodies)
    if not bodies:
        raise ValueError("object MJCF: no <body> found")
    if len(bodies) > 1:
        raise ValueError(f"object MJCF: the <worldbody> holds {len(bodies)} bodies; it must "
                         "hold one <body> (the object)")
    body = bodies[0]
    if len(wb.geoms) > 0:
        raise ValueError("object MJCF: the <worldbody> has geoms of its own (a floor?); "
                         "the scene brings the table: keep only the object's body")
    if body.first_body() is not None:
        raise ValueError("object MJCF: nested bodies are not supported (one rigid <body>)")
    if body.explicitinertial:
        raise ValueError("object MJCF: explicit <inertial> is not supported; "
                         "give the geoms mass or density")
    for j in body.joints:
        if j.type != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError("object MJCF: the body may not have joints (a free joint is added)")
    if len(body.geoms) == 0:
        raise ValueError("object MJCF: the body has no geoms")
    return body


def hull_vertices(name: str, vertices: NDArray[np.float64]) -> NDArray[np.float64]:
    """The vertices of a mesh's convex hull (what MuJoCo collides with).

    Parameters
    ----------
    name : the mesh's name, for the error.
    vertices : (n, 3) the mesh's vertices, m.

    Returns
    -------
    (k, 3) the hull's vertices, k >= 4, float64.

    Raises
    ------
    ValueError
        If the mesh has fewer than 4 vertices or its hull has no volume (flat, a line, a
        point).
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if len(v) < 4:
        raise ValueError(f"object MJCF: mesh {name!r} has {len(v)} vertices; a mesh needs at "
                         "least 4 that span a volume")
    try:
        hull = ConvexHull(v)
    except (QhullError, ValueError):
        hull = None
    if hull is None or not hull.volume > 0:
        raise ValueError(f"object MJCF: mesh {name!r} is degenerate (its vertices are flat or "
                         "collinear: the convex hull has no volume)")
    return v[np.sort(hull.vertices)]


def _check_inline_meshes(spec: mujoco.MjSpec) -> None:
    """Refuse an empty or degenerate inline mesh before MuJoCo does (files: after compile)."""
    for mesh in spec.meshes:
        if not mesh.file:
            hull_vertices(mesh.name, np.array(list(mesh.uservert)))


def _one_friction(geoms: list[mujoco.MjsGeom]) -> float:
    mus = np.array([g.friction[0] for g in geoms])
    if np.ptp(mus) > 1e-12:
        raise ValueError(f"object MJCF: geoms have differing sliding frictions {mus.tolist()}; "
                         "give them one friction (the object-table mu)")
    if not mus[0] > 0:
        raise ValueError(f"object MJCF: sliding friction must be positive, got {mus[0]}")
    return float(mus[0])


def _marker_pose(model: mujoco.MjModel, data: mujoco.MjData
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Marker position and orientation in the object body's frame."""
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "marker")
    if sid >= 0:
        return model.site_pos[sid].copy(), model.site_quat[sid].copy()
    rb = data.xmat[1].reshape(3, 3)
    top = float(data.geom_xpos[:, 2].max() + model.geom_rbound.max() + 0.1)
    pnt = np.array([data.xipos[1, 0], data.xipos[1, 1], top])
    geomid = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(model, data, pnt, np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid)
    if dist < 0:
        raise ValueError("object MJCF: no surface above the centre of mass for the marker; "
                         "add a site named 'marker'")
    hit = pnt + dist * np.array([0.0, 0.0, -1.0])
    return rb.T @ (hit - data.xpos[1]), np.array([1.0, 0.0, 0.0, 0.0])


def object_from_mjcf(source: MjcfSource, config: SceneConfig | None = None,
                     check_rest: bool = True) -> ObjectSpec:
    """Load and validate a user's object (the forms and rules: the module docstring).

    Parameters
    ----------
    source : MJCF text, a ``<body>`` fragment or a ``<mujoco>`` document (it starts with
        ``<``), or the path of a file holding either.
    config : scene settings (workspace limits).
    check_rest : simulate the object alone for 1 s and require it to stay put.

    Returns
    -------
    ObjectSpec
        Parts in the marker frame, family "mjcf"; ``inertial`` set when the body has a mesh.

    Raises
    ------
    ValueError
        Naming the problem: no such file, malformed XML, not a body or a document, more than
        one body or geoms in the worldbody, nested bodies, joints, an explicit inertial, no
        geoms, an empty or degenerate mesh, unsupported geom type, zero mass, differing or
        non-positive frictions, too large for the workspace, not resting stably.
    """
    c = config or SceneConfig()
    spec, name = load_spec(source)
    body = _the_body(spec)
    _check_inline_meshes(spec)
    sgeoms = list(body.geoms)
    mu = _one_friction(sgeoms)
    try:
        model = spec.compile()
    except Exception as e:
        raise ValueError(f"object MJCF: does not compile ({e})") from None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    if model.body_mass[1] <= 0:
        raise ValueError("object MJCF: the object has zero mass")
    p_m, q_m = _marker_pose(model, data)
    parts = _parts(model, sgeoms, p_m, q_m)
    inertial = None
    if any(p.kind == "mesh" for p in parts):
        r_m = quat_to_mat(q_m)
        axes = quat_mul(quat_conj(q_m), model.body_iquat[1])
        inertial = Inertial(float(model.body_mass[1]), r_m.T @ (model.body_ipos[1] - p_m),
                            model.body_inertia[1].copy(), axes / np.linalg.norm(axes))
    elif sum(p.mass for p in parts) <= 0:
        raise ValueError("object MJCF: the object has zero mass")
    rest = quat_mul(mat_to_quat(data.xmat[1].reshape(3, 3)), q_m)
    obj = ObjectSpec(tuple(parts), mu, rest_quat=rest / np.linalg.norm(rest), family="mjcf",
                     name=body.name or name, inertial=inertial)
    _check_size(obj, c)
    _check_rests(obj, c, check_rest)
    return obj


def _parts(model: mujoco.MjModel, sgeoms: list[mujoco.MjsGeom], p_m: NDArray[np.float64],
           q_m: NDArray[np.float64]) -> list[Part]:
    """The body's geoms as parts in the marker frame (pose ``p_m``, ``q_m`` in the body's).

    A primitive part has its geom's mass (given, or density times volume); a mesh part is
    its compiled mesh's convex hull, with mass 0 (the object then carries its inertial).
    """
    r_m = quat_to_mat(q_m)
    parts = []
    for gid, g in enumerate(sgeoms):
        t = int(model.geom_type[gid])
        if t not in _SUPPORTED:
            raise ValueError(f"object MJCF: geom {g.name or gid} has unsupported type "
                             f"{mujoco.mjtGeom(t).name}")
        kind = _SUPPORTED[t]
        pos = r_m.T @ (model.geom_pos[gid] - p_m)
        quat = quat_mul(quat_conj(q_m), model.geom_quat[gid])
        if kind == "mesh":
            mid = int(model.geom_dataid[gid])
            a, n = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
            verts = hull_vertices(model.mesh(mid).name, model.mesh_vert[a:a + n])
            parts.append(Part(kind, np.zeros(3), pos, quat, 0.0, verts))
            continue
        size = model.geom_size[gid].copy()
        mass = float(g.mass) if np.isfinite(g.mass) else float(g.density) * _volume(kind, size)
        if mass < 0:
            raise ValueError(f"object MJCF: geom {g.name or gid} has negative mass")
        parts.append(Part(kind, size, pos, quat, mass))
    return parts


def _check_rests(obj: ObjectSpec, c: SceneConfig, simulate: bool) -> None:
    """Refuse an object that would tip, roll or (``simulate``: in 1 s alone) move."""
    margin, height = support_margin(obj, c)
    need = max(0.002, height * np.tan(TIP_OVER_ANGLE))
    if margin < need:
        raise ValueError(f"object MJCF: not resting stably (the centre of mass is "
                         f"{margin * 1000:.1f} mm inside the support polygon, less than "
                         f"{need * 1000:.1f} mm: it would tip or roll)")
    if not simulate:
        return
    try:
        shift, tilt = resting_drift(obj, c)
    except SimulationUnstable as e:
        raise ValueError(f"object MJCF: not resting stably (simulation unstable: {e})") from None
    if shift > REST_SHIFT_TOL or tilt > REST_TILT_TOL:
        raise ValueError(f"object MJCF: not resting stably (left alone for 1 s it moved "
                         f"{shift * 1000:.1f} mm and turned {np.rad2deg(tilt):.1f} deg)")


def _check_size(obj: ObjectSpec, c: SceneConfig) -> None:
    pts = object_points(obj) @ quat_to_mat(obj.rest_quat).T
    centre = 0.5 * (pts.max(axis=0) + pts.min(axis=0))
    extent = float(np.linalg.norm(pts[:, :2] - centre[:2], axis=1).max())
    height = float(np.ptp(pts[:, 2]))
    if extent > c.max_extent or height > c.max_height:
        raise ValueError(f"object MJCF: too large for the workspace (horizontal extent "
                         f"{extent:.3f} m > {c.max_extent} m or height {height:.3f} m > "
                         f"{c.max_height} m)")
