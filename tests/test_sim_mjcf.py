"""A user's MJCF <body> fragment: truth in the marker frame, and clear errors for bad input."""

from __future__ import annotations

import numpy as np
import pytest

from poke_gym.sim.mjcf import object_from_mjcf
from poke_gym.sim.scene import build_spec
from poke_gym.sim.shapes import quat_to_mat
from poke_gym.sim.truth import object_truth

BOX = '<geom type="box" size=".05 .04 .03" mass="0.8" friction="0.35"/>'


def _euler_z(deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def test_marker_site_defines_the_frame():
    frag = (f'<body name="b">{BOX}'
            '<site name="marker" pos="0.02 -0.01 0.03" euler="0 0 40"/></body>')
    t = object_truth(build_spec(object_from_mjcf(frag)).compile())
    r = _euler_z(40.0)
    com = r.T @ (np.zeros(3) - np.array([0.02, -0.01, 0.03]))
    m = 0.8
    a, b, c = 0.1, 0.08, 0.06
    inertia = r.T @ (m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])) @ r
    assert t["mass"] == pytest.approx(m)
    assert np.allclose([t["com_x"], t["com_y"], t["com_z"]], com, atol=1e-9)
    got = np.array([[t["ixx"], t["ixy"], t["ixz"]], [t["ixy"], t["iyy"], t["iyz"]],
                    [t["ixz"], t["iyz"], t["izz"]]])
    assert np.allclose(got, inertia, atol=1e-9 * m)
    assert t["mu"] == pytest.approx(0.35)
    assert t["volume"] == pytest.approx(a * b * c, rel=1e-9)


def test_density_and_default_marker_on_top_surface():
    frag = ('<body><geom type="box" size=".05 .05 .02" density="500" friction="0.6"/>'
            '<geom type="cylinder" size=".02 .02" pos="0.02 0 0.04" density="3000" '
            'friction="0.6"/></body>')
    obj = object_from_mjcf(frag)
    t = object_truth(build_spec(obj).compile())
    m_box, m_cyl = 500 * 0.1 * 0.1 * 0.04, 3000 * np.pi * 0.02**2 * 0.04
    assert t["mass"] == pytest.approx(m_box + m_cyl, rel=1e-9)
    com_body = np.array([m_cyl * 0.02, 0, m_cyl * 0.04]) / (m_box + m_cyl)
    # marker: straight above the COM on the surface; the COM is at x = com_body[0] < 0.02,
    # inside the cylinder's footprint, so the marker is on the cylinder's top (z = 0.06)
    marker = np.array([com_body[0], 0.0, 0.06])
    rot = quat_to_mat(obj.rest_quat)
    assert np.allclose(rot @ np.array([t["com_x"], t["com_y"], t["com_z"]]),
                       com_body - marker, atol=1e-6)


def test_rest_orientation_is_kept():
    frag = f'<body euler="0 0 90">{BOX}</body>'
    obj = object_from_mjcf(frag)
    assert np.allclose(quat_to_mat(obj.rest_quat), _euler_z(90), atol=1e-9)


@pytest.mark.parametrize(
    ("fragment", "message"),
    [
        ("<body><geom", "malformed XML"),
        ("<geom type='box' size='.1 .1 .1'/>", "must be one <body>"),
        ("<body></body>", "no geoms"),
        ('<body><geom type="box" size=".05 .05 .05" mass="0"/></body>', "zero mass"),
        ('<body><geom type="box" size=".05 .05 .05" friction=".3"/>'
         '<geom type="sphere" size=".03" pos="0 0 .05" friction=".4"/></body>',
         "differing sliding frictions"),
        ('<body><geom type="box" size=".4 .4 .05"/></body>', "too large for the workspace"),
        ('<body><geom type="box" size=".05 .05 .2"/></body>', "too large for the workspace"),
        ('<body euler="30 0 0"><geom type="box" size=".02 .02 .1"/></body>',
         "not resting stably"),
        ('<body><geom type="sphere" size=".03"/></body>', "not resting stably"),
        ('<body><geom type="box" size=".05 .05 .05"/><body><geom type="box" size=".01 .01 .01"/>'
         '</body></body>', "nested bodies"),
        ('<body><joint type="hinge"/><geom type="box" size=".05 .05 .05"/></body>', "joints"),
        ('<body><geom type="box" size="a b c"/></body>', "MuJoCo rejected"),
        ('<body><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>'
         '<geom type="box" size=".05 .05 .05"/></body>', "inertial"),
    ],
)
def test_bad_fragments_name_the_problem(fragment, message):
    with pytest.raises(ValueError, match=message):
        object_from_mjcf(fragment)


def test_not_a_string():
    with pytest.raises(ValueError, match="expected a string"):
        object_from_mjcf(None)  # type: ignore[arg-type]


def test_world_accepts_a_fragment_string():
    from poke_gym.sim.world import PokeWorld

    frag = f'<body>{BOX}<site name="marker" pos="0 0 0.03"/></body>'
    world = PokeWorld(frag, np.random.default_rng(0))
    t = world.truth()
    assert t["mass"] == pytest.approx(0.8) and t["com_z"] == pytest.approx(-0.03)
    pos, _ = world.marker_pose()
    assert pos[2] == pytest.approx(0.06, abs=1e-9)  # the marker is on the top face at rest
    with pytest.raises(ValueError, match="no geoms"):
        PokeWorld("<body/>", np.random.default_rng(0))


# --- documents with meshes ---------------------------------------------------------------------
HALF = np.array([0.04, 0.03, 0.02])  # the mesh box's half-extents, m
BOX_VERTS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * HALF


def _numbers(a: np.ndarray) -> str:
    return " ".join(repr(float(x)) for x in np.ravel(a))


def _outward_triangles(verts: np.ndarray) -> np.ndarray:
    """(f, 3) vertex indices of the hull's triangles, counter-clockwise seen from outside."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(verts)
    tris = hull.simplices.copy()
    centre = verts.mean(axis=0)
    for t in tris:
        a, b, c = verts[t]
        if np.cross(b - a, c - a) @ (a - centre) < 0:
            t[[1, 2]] = t[[2, 1]]
    return tris


def _write_obj(path, verts):
    lines = [f"v {_numbers(v)}" for v in verts]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in _outward_triangles(verts)]
    path.write_text("\n".join(lines) + "\n")


def _write_binary_stl(path, verts):
    import struct

    tris = _outward_triangles(verts)
    out = [b"\0" * 80, struct.pack("<I", len(tris))]
    for t in tris:
        a, b, c = verts[t]
        n = np.cross(b - a, c - a)
        out.append(struct.pack("<12fH", *(n / np.linalg.norm(n)), *a, *b, *c, 0))
    path.write_bytes(b"".join(out))


def _document(mesh: str, body: str = '<body name="box" euler="0 0 30">',
              geom: str = 'density="500" friction="0.45"', compiler: str = "") -> str:
    return (f"<mujoco>{compiler}<asset>{mesh}</asset><worldbody>{body}<freejoint/>"
            f'<geom type="mesh" mesh="m" {geom}/><site name="marker" pos="0.01 0.005 0.02"/>'
            "</body></worldbody></mujoco>")


def _analytic_box_truth(density: float) -> dict[str, np.ndarray | float]:
    """A solid box of HALF half-extents at the body origin, marker at (0.01, 0.005, 0.02)."""
    m = density * 8 * HALF.prod()
    a, b, c = 2 * HALF
    return {"mass": m, "com": -np.array([0.01, 0.005, 0.02]),
            "inertia": m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b]),
            "volume": 8 * HALF.prod()}


def _check_truth(obj, want, rtol=1e-6):
    t = object_truth(build_spec(obj).compile())
    assert t["mass"] == pytest.approx(want["mass"], rel=rtol)
    np.testing.assert_allclose([t["com_x"], t["com_y"], t["com_z"]], want["com"], atol=1e-7)
    got = np.array([[t["ixx"], t["ixy"], t["ixz"]], [t["ixy"], t["iyy"], t["iyz"]],
                    [t["ixz"], t["iyz"], t["izz"]]])
    np.testing.assert_allclose(got, want["inertia"], rtol=0, atol=rtol * want["inertia"].max())
    assert t["volume"] == pytest.approx(want["volume"], rel=rtol)
    assert t["mu"] == pytest.approx(0.45)
    return t


def test_document_with_inline_mesh_vertices():
    """Truth (MuJoCo's compile) against the analytic solid box; the volume against scipy's
    hull of the vertices; the marker frame from the site (the body's yaw is its rest pose)."""
    from scipy.spatial import ConvexHull

    verts = _numbers(BOX_VERTS)
    obj = object_from_mjcf(_document(f'<mesh name="m" vertex="{verts}"/>'))
    assert obj.inertial is not None and [p.kind for p in obj.parts] == ["mesh"]
    want = _analytic_box_truth(500.0)
    assert ConvexHull(BOX_VERTS).volume == pytest.approx(want["volume"], rel=1e-12)
    _check_truth(obj, want)
    np.testing.assert_allclose(quat_to_mat(obj.rest_quat), _euler_z(30), atol=1e-9)


@pytest.mark.parametrize("fmt", ["obj", "stl"])
def test_document_file_with_a_mesh_file_next_to_it(tmp_path, fmt):
    """A path to a document whose mesh file (OBJ, binary STL) is resolved relative to it;
    defaults classes apply."""
    (tmp_path / "meshes").mkdir()
    (_write_obj if fmt == "obj" else _write_binary_stl)(tmp_path / "meshes" / f"box.{fmt}",
                                                       BOX_VERTS)
    doc = _document(f'<mesh name="m" file="box.{fmt}"/>', geom='class="wood"',
                    compiler='<compiler meshdir="meshes"/><default><default class="wood">'
                             '<geom density="700" friction="0.45"/></default></default>')
    (tmp_path / "box.xml").write_text(doc)
    for source in (tmp_path / "box.xml", str(tmp_path / "box.xml")):
        obj = object_from_mjcf(source)
        assert obj.name == "box"
        _check_truth(obj, _analytic_box_truth(700.0))


def test_mesh_mass_properties_are_muJoCos_not_recomputed():
    """A shell box (``inertia="shell"``: the mass on the faces) keeps MuJoCo's mass and
    inertia (oracle: six thin plates, by hand), not those of a solid hull."""
    verts = _numbers(BOX_VERTS)
    obj = object_from_mjcf(_document(f'<mesh name="m" vertex="{verts}" inertia="shell"/>',
                                     body='<body name="box">'))
    rho, (a, b, c) = 500.0, 2 * HALF  # rho: kg per m^2 of surface
    inertia, mass = np.zeros(3), 0.0
    for (u, v, w), axis in (((a, b, c), 2), ((a, c, b), 1), ((b, c, a), 0)):
        m = rho * u * v  # one of the two plates normal to `axis`, at +-w/2
        plate = np.zeros(3)
        others = [k for k in range(3) if k != axis]
        sizes = dict(zip(others, (u, v), strict=True))
        for k in range(3):  # moment about axis k through the box centre
            rest = [j for j in range(3) if j != k]
            plate[k] = sum(sizes[j] ** 2 / 12 if j != axis else (w / 2) ** 2 for j in rest)
        inertia += 2 * m * plate
        mass += 2 * m
    want = {"mass": mass, "com": -np.array([0.01, 0.005, 0.02]), "inertia": np.diag(inertia),
            "volume": 8 * HALF.prod()}
    _check_truth(obj, want)


def test_env_runs_on_the_example_mesh_object():
    """The shipped wedge (an OBJ next to its document) in the env: truth analytic (a right
    triangular prism, marker on the slope above the COM), a few steps, truth inside the
    prior's COM box."""
    from poke_gym.envs.poke_v0 import UnknownObjectPokeEnv
    from poke_gym.sim import EXAMPLE_MESH_OBJECT

    env = UnknownObjectPokeEnv(object_mjcf=EXAMPLE_MESH_OBJECT, n_particles=16, budget=3)
    _, info = env.reset(seed=1)
    length, width, height, rho = 0.12, 0.08, 0.06, 600.0
    m = rho * length * width * height / 2
    t = info["truth"]
    assert t["mass"] == pytest.approx(m, rel=1e-6) and t["mu"] == pytest.approx(0.4)
    np.testing.assert_allclose([t["com_x"], t["com_y"], t["com_z"]],
                               [0.0, 0.0, height / 3 - height * 2 / 3], atol=1e-7)
    want = {"ixx": m * (height ** 2 / 18 + width ** 2 / 12),
            "iyy": m * (length ** 2 + height ** 2) / 18,
            "izz": m * (length ** 2 / 18 + width ** 2 / 12), "ixz": m * length * height / 36}
    for k, v in want.items():
        assert t[k] == pytest.approx(v, rel=1e-6), k
    assert t["volume"] == pytest.approx(length * width * height / 2, rel=1e-6)
    lo, hi = info["geometry"]["com_box"]
    com = np.array([t["com_x"], t["com_y"], t["com_z"]])
    assert np.all(lo <= com) and np.all(com <= hi)
    for action in (0, 46, 20):
        obs, _, _, truncated, info = env.step(action)
        assert np.all(np.isfinite(obs)) and not info["simulation_unstable"]
    assert truncated and info["truth"] == t


@pytest.mark.parametrize(
    ("mesh", "message"),
    [
        ('<mesh name="m" vertex=""/>', "mesh 'm' has 0 vertices"),
        ('<mesh name="m" vertex="0 0 0  .1 0 0  0 .1 0"/>', "mesh 'm' has 3 vertices"),
        ('<mesh name="m" vertex="0 0 0  .1 0 0  0 .1 0  .1 .1 0"/>', "mesh 'm' is degenerate"),
        ('<mesh name="m" vertex="0 0 0  .01 0 0  .02 0 0  .03 0 0"/>', "mesh 'm' is degenerate"),
    ],
)
def test_empty_or_degenerate_meshes_are_refused(mesh, message):
    with pytest.raises(ValueError, match=message):
        object_from_mjcf(_document(mesh))


def test_degenerate_mesh_file_is_refused(tmp_path):
    flat = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], float)
    (tmp_path / "flat.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in flat)
                                       + "f 1 2 3\nf 2 4 3\n")
    (tmp_path / "flat.xml").write_text(_document('<mesh name="m" file="flat.obj"/>'))
    with pytest.raises(ValueError, match="object MJCF: .*mesh 'm'"):
        object_from_mjcf(tmp_path / "flat.xml")


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ('<mujoco><worldbody><body><geom type="box" size=".05 .05 .05"/></body>'
         '<body pos="1 0 0"><geom type="box" size=".05 .05 .05"/></body></worldbody></mujoco>',
         "holds 2 bodies"),
        ('<mujoco><worldbody><geom type="plane" size="1 1 .1"/><body>'
         '<geom type="box" size=".05 .05 .05"/></body></worldbody></mujoco>', "geoms of its own"),
        ("<mujoco><worldbody/></mujoco>", "no <body>"),
        ('<mujoco><worldbody><body><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>'
         '<geom type="box" size=".05 .05 .05"/></body></worldbody></mujoco>', "inertial"),
        ("<world/>", "must be one <body> or a <mujoco> document"),
        ("no_such_object.xml", "no file 'no_such_object.xml'"),
    ],
)
def test_bad_documents_name_the_problem(doc, message):
    with pytest.raises(ValueError, match=message):
        object_from_mjcf(doc)


def test_mesh_object_pickles_and_primitive_document_matches_its_fragment():
    import pickle

    from poke_gym.sim.world import PokeWorld

    verts = _numbers(BOX_VERTS)
    world = PokeWorld(_document(f'<mesh name="m" vertex="{verts}"/>'), np.random.default_rng(0))
    back = pickle.loads(pickle.dumps(world))
    assert back.truth() == world.truth()
    for key in ("mass", "com", "moments", "axes"):
        np.testing.assert_array_equal(getattr(back.obj.inertial, key),
                                      getattr(world.obj.inertial, key))
    frag = f'<body name="b">{BOX}<site name="marker" pos="0 0 0.03"/></body>'
    doc = f"<mujoco><worldbody>{frag}</worldbody></mujoco>"
    a, b = object_from_mjcf(frag), object_from_mjcf(doc)
    assert a.inertial is None and b.inertial is None
    assert object_truth(build_spec(a).compile()) == object_truth(build_spec(b).compile())
