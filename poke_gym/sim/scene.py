"""The MuJoCo scene, built with MjSpec: table, object on a free joint, point tip, marker.

Layout of the compiled model (use the name lookups, not the numbers):

- geom ``table``: the plane z = 0 (friction 0, so object-table contacts take the object's
  friction under MuJoCo's max rule; the tip never collides with the table).
- body ``tip``: a sphere of radius ``tip_radius`` on three world-aligned slide joints
  ``tip_x, tip_y, tip_z`` (so the tip position *is* those three qpos), gravity compensated,
  driven by position actuators ``act_x, act_y, act_z`` whose force is limited to
  ``+-f_max`` per axis; high friction ``tip_friction``.
- body ``object``: free joint ``object_free``; its frame is the marker frame (site ``marker``
  at its origin); geoms ``object_g0 ...`` with the parts' masses, or the object's explicit
  ``inertial`` when it has one.

Contact settings (docs/architecture.md, "The world"; measured in docs/sim.md): elliptic
friction cones, ``impratio`` and no-slip iterations so a stationary object does not creep and a
sliding one feels Coulomb friction within the documented tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from poke_gym.sim.errors import check_stable
from poke_gym.sim.parts import ObjectSpec
from poke_gym.sim.shapes import placed_points, quat_mul, quat_to_mat
from poke_gym.sim.truth import body_points

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


@dataclass(frozen=True)
class SceneConfig:
    """Physical and numerical settings of the scene (SI units).

    Attributes
    ----------
    timestep : integrator step, s.
    impratio : ratio of frictional to normal constraint impedance (elliptic cones).
    noslip_iterations : no-slip solver iterations (removes creep of sticking contacts).
    iterations : main solver iterations.
    tip_radius : tip sphere radius, m.
    tip_mass : tip mass, kg (gravity compensated).
    tip_friction : tip-object friction coefficient (high, so the tip does not slip).
    f_max : actuator force limit per axis, N.
    kp : position gain of the tip actuators, N/m.
    workspace : half-width of the square tip workspace around the origin, m.
    z_max : highest tip position, m.
    max_extent : largest horizontal distance of the object's surface from its centre, m.
    max_height : tallest object, m.
    """

    timestep: float = 0.002
    impratio: float = 10.0
    noslip_iterations: int = 10
    iterations: int = 50
    tip_radius: float = 0.008
    tip_mass: float = 0.05
    tip_friction: float = 1.5
    f_max: float = 15.0
    kp: float = 800.0
    workspace: float = 0.4
    z_max: float = 0.45
    max_extent: float = 0.2
    max_height: float = 0.3


def object_points(obj: ObjectSpec) -> NDArray[np.float64]:
    """Surface samples of all parts, marker frame, shape (k, 3), m."""
    return np.vstack([placed_points(p.kind, p.size, p.pos, p.quat, p.vertices)
                      for p in obj.parts])


def resting_pose(obj: ObjectSpec, xy: NDArray[np.float64], yaw_q: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Marker pose that puts the object's lowest point on the table.

    Parameters
    ----------
    obj : the object.
    xy : (2,) world x, y of the marker, m.
    yaw_q : (4,) extra world rotation about z applied to ``obj.rest_quat``.

    Returns
    -------
    pos : (3,) world marker position, m.
    quat : (4,) world-from-marker orientation (w, x, y, z).
    """
    quat = quat_mul(yaw_q, obj.rest_quat)
    z = (object_points(obj) @ quat_to_mat(quat).T)[:, 2].min()
    return np.array([xy[0], xy[1], -z]), quat


def build_spec(obj: ObjectSpec, config: SceneConfig | None = None) -> mujoco.MjSpec:
    """Build the scene's MjSpec for one object.

    Parameters
    ----------
    obj : the object (parts in the marker frame).
    config : scene settings; defaults to ``SceneConfig()``.

    Returns
    -------
    mujoco.MjSpec
        Uncompiled; ``spec.compile()`` gives the model. The object starts in its resting pose
        at the origin (with ``rest_quat``).
    """
    c = config or SceneConfig()
    spec = mujoco.MjSpec()
    spec.modelname = "poke_gym"
    opt = spec.option
    opt.timestep = c.timestep
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = c.impratio
    opt.noslip_iterations = c.noslip_iterations
    opt.iterations = c.iterations
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.compiler.autolimits = True
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480

    wb = spec.worldbody
    wb.add_light(name="sun", pos=[0, 0, 2.0], dir=[0, 0, -1])
    wb.add_camera(name="overview", pos=[0.6, -0.6, 0.6], xyaxes=[1, 1, 0, -0.4, 0.4, 1])
    wb.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                friction=[0.0, 0.0, 0.0], contype=1, conaffinity=1, condim=3,
                rgba=[0.8, 0.8, 0.75, 1])

    tip = wb.add_body(name="tip", gravcomp=1.0)
    for axis, name in zip(np.eye(3), ("x", "y", "z"), strict=True):
        tip.add_joint(name=f"tip_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis,
                      damping=0.5)
    tip.add_geom(name="tip", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[c.tip_radius, 0, 0],
                 mass=c.tip_mass, friction=[c.tip_friction, 0.0, 0.0], contype=2,
                 conaffinity=2, condim=3, rgba=[0.9, 0.2, 0.2, 1])
    tip.add_site(name="tip_site", size=[0.002, 0, 0])
    kv = 2.0 * np.sqrt(c.kp * c.tip_mass)
    lo = (-c.workspace, -c.workspace, c.tip_radius)
    hi = (c.workspace, c.workspace, c.z_max)
    for k, name in enumerate(("x", "y", "z")):
        act = spec.add_actuator(name=f"act_{name}", target=f"tip_{name}",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=c.kp, kv=kv)
        act.ctrlrange = [lo[k], hi[k]]
        act.forcerange = [-c.f_max, c.f_max]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE

    pos, quat = resting_pose(obj, np.zeros(2), np.array([1.0, 0, 0, 0]))
    body = wb.add_body(name="object", pos=pos, quat=quat)
    body.add_freejoint(name="object_free")
    body.add_site(name="marker", size=[0.004, 0, 0], rgba=[0.1, 0.6, 0.1, 1])
    if obj.inertial is not None:
        body.explicitinertial = True
        body.mass = obj.inertial.mass
        body.ipos = obj.inertial.com
        body.iquat = obj.inertial.axes
        body.inertia = obj.inertial.moments
    for i, part in enumerate(obj.parts):
        kwargs = {}
        if part.kind == "mesh":
            mesh = spec.add_mesh(name=f"object_mesh{i}")
            mesh.uservert = part.vertices.ravel().tolist()  # type: ignore[union-attr]
            kwargs["meshname"] = mesh.name
        body.add_geom(name=f"object_g{i}", type=_GEOM_TYPES[part.kind], size=part.size,
                      pos=part.pos, quat=part.quat, mass=part.mass,
                      friction=[obj.mu, 0.0, 0.0], contype=3, conaffinity=3, condim=3,
                      rgba=[0.2, 0.4, 0.8, 1], **kwargs)
    return spec


@dataclass(frozen=True)
class SceneIndex:
    """Addresses in a compiled scene, looked up by name.

    Attributes
    ----------
    body : object body id.
    geoms : (g,) object geom ids.
    tip_geom : tip geom id.
    tip_qpos : (3,) qpos addresses of the tip slide joints.
    tip_dof : (3,) dof addresses of the tip.
    obj_qpos : first qpos address of the object's free joint (7 entries).
    obj_dof : first dof address of the object's free joint (6 entries).
    marker_site : marker site id.
    table_geom : table geom id.
    """

    body: int
    geoms: NDArray[np.int64]
    tip_geom: int
    tip_qpos: NDArray[np.int64]
    tip_dof: NDArray[np.int64]
    obj_qpos: int
    obj_dof: int
    marker_site: int
    table_geom: int

    @classmethod
    def of(cls, model: mujoco.MjModel) -> SceneIndex:
        """Look the addresses up in ``model``."""
        def jid(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
        geoms = np.flatnonzero(model.geom_bodyid == body)
        tj = [jid(f"tip_{a}") for a in "xyz"]
        fj = jid("object_free")
        return cls(
            body=body,
            geoms=geoms,
            tip_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tip"),
            tip_qpos=np.array([model.jnt_qposadr[j] for j in tj]),
            tip_dof=np.array([model.jnt_dofadr[j] for j in tj]),
            obj_qpos=int(model.jnt_qposadr[fj]),
            obj_dof=int(model.jnt_dofadr[fj]),
            marker_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "marker"),
            table_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table"),
        )


def parked_scene(obj: ObjectSpec, config: SceneConfig | None = None
                 ) -> tuple[mujoco.MjModel, mujoco.MjData, SceneIndex]:
    """Compile the scene and park the tip in the far corner of the workspace (forward only).

    Parameters
    ----------
    obj : the object, in its resting pose at the origin.
    config : scene settings.

    Returns
    -------
    model, data (after ``mj_forward``), and the scene's element indices.
    """
    c = config or SceneConfig()
    model = build_spec(obj, c).compile()
    data = mujoco.MjData(model)
    ix = SceneIndex.of(model)
    park = np.array([c.workspace, c.workspace, c.z_max])
    data.qpos[ix.tip_qpos] = park
    data.ctrl[:] = park
    mujoco.mj_forward(model, data)
    return model, data, ix


def resting_drift(obj: ObjectSpec, config: SceneConfig | None = None, duration: float = 1.0
                  ) -> tuple[float, float]:
    """How far the object moves when left alone on the table (tip parked far away).

    Parameters
    ----------
    obj : the object, placed in its resting pose at the origin.
    config : scene settings.
    duration : simulated time, s.

    Returns
    -------
    shift : largest displacement of the marker, m.
    tilt : largest rotation of the marker frame, rad.

    Raises
    ------
    SimulationUnstable
        If MuJoCo warns or produces a non-finite state.
    """
    model, data, ix = parked_scene(obj, config)
    p0 = data.site_xpos[ix.marker_site].copy()
    r0 = data.site_xmat[ix.marker_site].reshape(3, 3).copy()
    shift = tilt = 0.0
    for _ in range(int(round(duration / model.opt.timestep))):
        mujoco.mj_step(model, data)
        p = data.site_xpos[ix.marker_site]
        r = data.site_xmat[ix.marker_site].reshape(3, 3)
        shift = max(shift, float(np.linalg.norm(p - p0)))
        cos = np.clip((np.trace(r0.T @ r) - 1.0) / 2.0, -1.0, 1.0)
        tilt = max(tilt, float(np.arccos(cos)))
    check_stable(data, "resting check")
    return shift, tilt


def support_margin(obj: ObjectSpec, config: SceneConfig | None = None, tol: float = 1e-5
                   ) -> tuple[float, float]:
    """Static stability of the resting pose: COM distance inside the support polygon.

    The support polygon is the convex hull (table x, y) of the surface samples within ``tol``
    of the lowest point; the COM is read from the compiled model.

    Parameters
    ----------
    obj : the object in its resting pose.
    config : scene settings.
    tol : height band that counts as touching the table, m.

    Returns
    -------
    margin : distance of the COM's projection inside the support polygon, m (<= 0 when
        outside, or when the support is a point or a segment).
    com_height : height of the COM above the table, m.
    """
    model = build_spec(obj, config).compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    ix = SceneIndex.of(model)
    rot = data.xmat[ix.body].reshape(3, 3)
    pts = body_points(model, ix.body) @ rot.T + data.xpos[ix.body]
    base = pts[pts[:, 2] < pts[:, 2].min() + tol, :2]
    com = data.xipos[ix.body]
    try:
        hull = ConvexHull(base)
    except (QhullError, ValueError):
        return 0.0, float(com[2] - pts[:, 2].min())
    margin = float(-(hull.equations[:, :2] @ com[:2] + hull.equations[:, 2]).max())
    return margin, float(com[2] - pts[:, 2].min())
