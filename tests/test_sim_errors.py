"""Every object family survives a second of Halton-noise tip commands without a MuJoCo
warning; an unstable simulation is reported as SimulationUnstable, never passed on."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.stats import qmc

from poke_gym.sim.calibration import calibration_box
from poke_gym.sim.errors import SimulationUnstable, check_stable, warning_counts
from poke_gym.sim.mjcf import object_from_mjcf
from poke_gym.sim.objects import FAMILIES, random_object
from poke_gym.sim.recorder import Recorder
from poke_gym.sim.world import PokeWorld

FRAGMENT = ('<body><geom type="box" size=".05 .04 .03" mass="0.7" friction="0.5"/>'
            '<geom type="capsule" size=".015 .03" pos="0 0 .05" euler="0 90 0" mass="0.2" '
            'friction="0.5"/></body>')


def _halton_drive(world: PokeWorld, seconds: float, rng: np.random.Generator) -> int:
    """Drive the tip through Halton-sequence targets around the object; contacts made."""
    m, d = world.model, world.data
    halton = qmc.Halton(d=3, scramble=True, seed=rng)
    hold = 25  # steps per target (50 ms)
    n = int(seconds / m.opt.timestep)
    pts = halton.random(n // hold + 1)
    lo = np.array([-0.15, -0.15, world.config.tip_radius])
    hi = np.array([0.15, 0.15, 0.2])
    targets = lo + pts * (hi - lo)
    contacts = 0
    for k in range(n):
        d.ctrl[:] = targets[k // hold]
        mujoco.mj_step(m, d)
        contacts += any(world.index.tip_geom in (int(c.geom1), int(c.geom2))
                        for c in d.contact[:d.ncon]) if d.ncon else 0
    return contacts


@pytest.mark.parametrize("family", [*FAMILIES, "mjcf"])
def test_halton_noise_raises_no_warning(family):
    rng = np.random.default_rng(2024)
    for _ in range(2):
        obj = object_from_mjcf(FRAGMENT) if family == "mjcf" else random_object(rng, family)
        world = PokeWorld(obj, rng)
        contacts = _halton_drive(world, 1.0, rng)
        assert warning_counts(world.data) == {}
        assert np.all(np.isfinite(world.data.qpos)) and np.all(np.isfinite(world.data.qacc))
        assert contacts > 0  # the commands did reach the object


def test_non_finite_state_is_detected():
    world = PokeWorld(calibration_box(0.5), np.random.default_rng(0))
    check_stable(world.data)  # a fresh world is fine
    world.data.qvel[world.index.obj_dof] = np.nan
    with pytest.raises(SimulationUnstable, match="non-finite qvel"):
        check_stable(world.data, "test")


def test_blow_up_during_a_behaviour_is_reported():
    world = PokeWorld(calibration_box(0.5), np.random.default_rng(0))
    world.data.xfrc_applied[world.index.body, 0] = 1e30  # MuJoCo would reset and warn
    rec = Recorder(world.model, world.data, world.index, where="blow-up")
    with pytest.raises(SimulationUnstable, match="blow-up"):
        for _ in range(10):
            rec.step(world.home)


def test_same_seed_same_streams_bitwise():
    def run(seed):
        rng = np.random.default_rng(seed)
        world = PokeWorld(random_object(rng, "composite"), rng)
        return world.run_behaviour(1)

    a, b = run(5), run(5)
    for name in ("times", "marker_pos", "marker_quat", "tip_pos", "tip_force",
                 "true_marker_pos", "contact_points", "free_space", "controls"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    c = run(6)
    assert not np.array_equal(a.marker_pos[:5], c.marker_pos[:5])


def _contact_oracle(model, data, tip_geom, object_geoms):
    """Tip force on the object and contact point by a plain loop over every contact."""
    total, pts, weights, out = np.zeros(3), [], [], np.zeros(6)
    for i in range(data.ncon):
        con = data.contact[i]
        g1, g2 = int(con.geom1), int(con.geom2)
        if tip_geom not in (g1, g2) or not ({g1, g2} & set(int(g) for g in object_geoms)):
            continue
        mujoco.mj_contactForce(model, data, i, out)
        f = con.frame.reshape(3, 3).T @ out[:3]
        total += f if g1 == tip_geom else -f
        pts.append(con.pos.copy())
        weights.append(max(out[0], 1e-12))
    if not pts:
        return total, None
    w = np.asarray(weights)
    return total, (np.asarray(pts) * w[:, None]).sum(axis=0) / w.sum()


@pytest.mark.parametrize("family", [None, "composite"])
def test_recorder_log_matches_a_step_by_step_reading_of_the_simulation(family):
    """The buffered log and its once-per-behaviour derived arrays (world-frame omega and
    alpha, the tip force and contact point) equal what a step-by-step reading of MuJoCo's
    state gives, bit for bit, through a slide (contact made and broken); on a box and on an
    object of several parts (the recorder's distance test skips no contact)."""
    from poke_gym.sim.behaviours import execute, plan_ray
    from poke_gym.sim.shapes import quat_to_mat

    obj = calibration_box(0.5) if family is None else random_object(
        np.random.default_rng(5), family)
    world = PokeWorld(obj, np.random.default_rng(3))
    m, d, ix = world.model, world.data, world.index
    rec = Recorder(m, d, ix, where="oracle")
    want: dict[str, list] = {k: [] for k in ("omega", "alpha", "force", "point", "tip")}
    touched = [0]
    advance = rec._advance  # every step of step, step_to, run and hold goes through it

    def reading_step():
        q = d.qpos[ix.obj_qpos + 3:ix.obj_qpos + 7].copy()
        omega = quat_to_mat(q) @ d.qvel[ix.obj_dof + 3:ix.obj_dof + 6]
        tip = d.qpos[ix.tip_qpos].copy()
        force, contact = advance()
        f_want, p_want = _contact_oracle(m, d, ix.tip_geom, ix.geoms)
        assert np.array_equal(force, f_want) and contact == (p_want is not None)
        touched[0] += contact
        want["omega"].append(omega)
        want["alpha"].append(quat_to_mat(q) @ d.qacc[ix.obj_dof + 3:ix.obj_dof + 6])
        want["force"].append(f_want)
        want["point"].append(np.full(3, np.nan) if p_want is None else p_want)
        want["tip"].append(tip)
        return force, contact

    rec._advance = reading_step
    b = world.behaviours[1]  # a slide
    ray = plan_ray(b, world.silhouette(), world.config.tip_radius, world.motion)
    lead = 1.05 * world.config.f_max / world.config.kp
    assert execute(rec, b, ray, world.motion, m.opt.timestep, lead)
    got = rec.arrays()
    assert 100 < touched[0] < rec.n_steps  # contact was made and broken
    assert len(got["time"]) == rec.n_steps == len(want["omega"])
    for k, v in want.items():
        assert np.array_equal(got[k], np.array(v), equal_nan=True), k
    assert np.array_equal(got["contact"], ~np.isnan(got["point"][:, 0]))
    assert np.any(got["omega"] != 0) and np.any(got["alpha"] != 0)


def test_noisy_quats_rows_are_the_row_by_row_products():
    from poke_gym.sim.sensors import noisy_quats, rotvec_to_quat
    from poke_gym.sim.shapes import quat_mul

    rng = np.random.default_rng(8)
    q = rng.standard_normal((300, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    std = np.array([0.01, 0.02, 0.03])
    got = noisy_quats(q, std, np.random.default_rng(9))
    dq = rotvec_to_quat(np.random.default_rng(9).standard_normal((300, 3)) * std)
    want = np.array([quat_mul(a, b) for a, b in zip(q, dq, strict=True)])
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    want = np.where(want[:, :1] < 0, -want, want)
    assert np.array_equal(got, want)


def test_a_non_finite_last_state_is_reported_by_the_log():
    world = PokeWorld(calibration_box(0.5), np.random.default_rng(0))
    rec = Recorder(world.model, world.data, world.index, where="last step")
    for _ in range(5):
        rec.step(world.home)
    world.data.qvel[world.index.obj_dof] = np.nan  # as if the last integration blew up
    with pytest.raises(SimulationUnstable, match="last step"):
        rec.arrays()
