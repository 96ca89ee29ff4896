"""Physics checks for the eleven parameters (issue 15): measured in ``poke_gym.sim``.

Three measurements on boxes of known mass properties, pushed along +x at yaw 0 so that they
tip about their +x bottom edge (docs/identifiability.md holds the figures):

* ``hold``: the quasi-static moment balance about the edge at the holds of a
  ``topple_hold``, ``F h = m g (d0 cos theta - z sin theta)`` (residual with the true
  streams, N m), and ``z`` (and ``d0``) recovered from the noisy streams of each hold
  (Monte Carlo over re-drawn sensor noise).
* ``release``: the fall with the tip off after a ``release``: whether the edge is a clean
  pivot (edge speed, table contacts, rebound), the true angular acceleration against
  ``M_gravity / I_edge``, and ``I_edge`` from the kinematics fits of the noisy streams as the
  env makes them (100 Hz blocks, quadratic fits of +-``half_window`` blocks).
* ``spin``: the yaw balance of ``spin`` pushes: ``izz alpha_z`` against the width of the
  table's friction torque interval (the support wrench hull at the true motion).

Run: ``python -m benchmarks.identifiability [hold|release|spin|all] [--draws 20]``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from poke_gym.envs.experiment import ExperimentConfig, block_average
from poke_gym.estimation.kinematics import estimate_kinematics
from poke_gym.mechanics.wrench import support_wrench_hull
from poke_gym.sim.behaviours import behaviour_library
from poke_gym.sim.calibration import GRAVITY, layered_box, square_up
from poke_gym.sim.parts import ObjectSpec
from poke_gym.sim.sensors import add_noise, noisy_quats
from poke_gym.sim.shapes import quat_to_mats
from poke_gym.sim.truth import inertia_matrix
from poke_gym.sim.world import PokeWorld

LIB = behaviour_library(library="v0.2")


BOXES = {  # name: (half extents, lower mass, upper mass)
    "box 8x7x10 cm, 1.0 kg, COM 1.25 cm low": ((0.04, 0.035, 0.05), 0.75, 0.25),
    "box 8x7x10 cm, 1.0 kg, uniform": ((0.04, 0.035, 0.05), 0.5, 0.5),
    "tall box 6x6x16 cm, 0.6 kg, COM 2 cm high": ((0.03, 0.03, 0.08), 0.15, 0.45),
}


def square_world(obj: ObjectSpec, seed: int = 0) -> PokeWorld:
    """A v0.2 world with the object squared up at the origin (:func:`square_up`)."""
    return square_up(PokeWorld(obj, np.random.default_rng(seed), library="v0.2"))


def two_layer_box(half, m_low, m_high, mu=0.9) -> ObjectSpec:
    """A box whose lower and upper halves have masses ``m_low`` and ``m_high``."""
    return layered_box(half, (m_low, m_high), mu)


def _kind(kind: str, direction: float = 0.0) -> int:
    return next(b.index for b in LIB if b.kind == kind and b.direction == direction)


def edge_frame(rot, pos, half):
    """World edge point (middle of the +x bottom edge) and axis (+y body), per row."""
    e_body = np.array([half[0], 0.0, -half[2]])
    return np.einsum("tij,j->ti", rot, e_body) + pos, rot[:, :, 1]


def edge_moments(rot, pos, contact, force, com_body, mass, half):
    """Moments about the edge axis of the tip force and of gravity, N m (per row)."""
    e, axis = edge_frame(rot, pos, half)
    com = np.einsum("tij,j->ti", rot, com_body) + pos
    m_tip = np.einsum("ti,ti->t", axis, np.cross(contact - e, force))
    m_grav = np.einsum("ti,ti->t", axis, np.cross(com - e, [0.0, 0.0, -mass * GRAVITY]))
    return m_tip, m_grav


def _tilt(rot, rot0):
    return np.arccos(np.clip(np.einsum("ti,i->t", rot[:, :, 2], rot0[:, 2]), -1.0, 1.0))


def hold_segments(r, min_len):
    """[start, stop) sample ranges where the tip command was constant while in contact."""
    still = np.r_[False, np.all(np.abs(np.diff(r.controls, axis=0)) < 1e-12, axis=1)]
    still &= r.contact
    out, i, n = [], 0, len(still)
    while i < n:
        if still[i]:
            j = i
            while j < n and still[j]:
                j += 1
            if j - i >= min_len:
                out.append((i, j))
            i = j
        else:
            i += 1
    return out


def redraw(r, world, rng):
    """The result with freshly drawn sensor noise on its true streams."""
    n = world.noise
    return replace(r, marker_pos=add_noise(r.true_marker_pos, n.marker_pos, rng),
                   marker_quat=noisy_quats(r.true_marker_quat, n.marker_rot, rng),
                   tip_pos=add_noise(r.true_tip_pos, n.tip_pos, rng),
                   tip_force=add_noise(r.true_tip_force, n.tip_force, rng))


def measure_hold(name, draws):
    half, m_lo, m_hi = BOXES[name]
    world = square_world(two_layer_box(half, m_lo, m_hi))
    truth = world.truth()
    mass, com_b = truth["mass"], np.array([truth["com_x"], truth["com_y"], truth["com_z"]])
    d0, z = half[0] - com_b[0], com_b[2] + half[2]
    r = world.run_behaviour(_kind("topple_hold"))
    dt = float(r.times[1] - r.times[0])
    rot = quat_to_mats(r.true_marker_quat)
    segs = [(i + int(0.1 / dt), j) for i, j in hold_segments(r, int(0.3 / dt))]
    m_tip, m_grav = edge_moments(rot, r.true_marker_pos, r.true_contact_point,
                                 r.true_tip_force, com_b, mass, half)
    theta = _tilt(rot, rot[0])
    print(f"\n[hold] {name}: m = {mass:.3f} kg, d0 = {100 * d0:.2f} cm, z = {100 * z:.2f} cm")
    rows = []
    for i, j in segs:
        th = theta[i:j].mean()
        res = (m_tip[i:j] + m_grav[i:j]).mean()
        lever = float(np.mean(r.true_contact_point[i:j, 2]))
        print(f"  hold at {th:.3f} rad ({np.rad2deg(np.ptp(theta[i:j])):.2f} deg spread, "
              f"{(j - i) * dt:.2f} s): tip moment {m_tip[i:j].mean():+.4f}, gravity "
              f"{m_grav[i:j].mean():+.4f}, residual {res:+.5f} N m; "
              f"formula m g (d0 cos - z sin) = "
              f"{mass * GRAVITY * (d0 * np.cos(th) - z * np.sin(th)):.4f}; "
              f"lever h = {100 * lever:.1f} cm")
        rows.append((th, lever))
    rng = np.random.default_rng(1)
    for how in ("tip centre + r F/|F|", "tip centre + r face normal"):
        zs, zd, d0s = [], [], []
        for _ in range(draws):
            rn = redraw(r, world, rng)
            rot_n = quat_to_mats(rn.marker_quat)
            cp = (rn.contact_point_estimate() if how.endswith("|F|")
                  else rn.tip_pos + rn.tip_radius * rot_n[:, :, 0])  # the pushed -x face
            est = []
            for i, j in segs:
                mt, _ = edge_moments(rot_n[i:j], rn.marker_pos[i:j], cp[i:j],
                                     rn.tip_force[i:j], com_b, mass, half)
                est.append((_tilt(rot_n[i:j], rot_n[0]).mean(), mt.mean()))
            th, mt = np.array(est).T
            y = mt / (mass * GRAVITY)  # = d0 cos(theta) - z sin(theta)
            zs.append(np.mean((d0 * np.cos(th) - y) / np.sin(th)))
            if len(th) >= 2:
                a = np.column_stack([np.cos(th), -np.sin(th)])
                sol = np.linalg.lstsq(a, y, rcond=None)[0]
                d0s.append(sol[0])
                zd.append(sol[1])
        zs, zd, d0s = np.array(zs), np.array(zd), np.array(d0s)
        print(f"  contact point = {how}, {draws} noise draws: z with d0 known: bias "
              f"{1000 * (zs.mean() - z):+.2f} mm, sd {1000 * zs.std():.2f} mm", end="")
        if len(zd):
            print(f"; (d0, z) jointly: bias {1000 * (d0s.mean() - d0):+.2f} / "
                  f"{1000 * (zd.mean() - z):+.2f} mm, sd {1000 * d0s.std():.2f} / "
                  f"{1000 * zd.std():.2f} mm")
    for sig_f in (0.05 / np.sqrt(5), 0.1):
        per = [h * sig_f / (mass * GRAVITY * np.sin(th)) for th, h in rows]
        print(f"  formula sigma_z = h sigma_F / (m g sin theta) at sigma_F = {sig_f:.3f} N: "
              + ", ".join(f"{1000 * p:.1f}" for p in per) + " mm per hold")
    return segs


def _fall_window(r, dt):
    """[start, stop) of the tip-off fall after the release, and the landing index."""
    rot = quat_to_mats(r.true_marker_quat)
    theta = _tilt(rot, rot[0])
    signed = rot[:, 0, 2]  # body z's lean along +x: positive while tipped about the +x edge
    off = np.flatnonzero(np.diff(r.contact.astype(int)) == -1)
    start = next(k + 1 for k in off if theta[k] > 0.02)
    landed = start + int(np.argmax(signed[start:] < 2e-3))
    return start, landed, theta


def measure_release(name, draws):
    half, m_lo, m_hi = BOXES[name]
    world = square_world(two_layer_box(half, m_lo, m_hi))
    truth = world.truth()
    mass = truth["mass"]
    com_b = np.array([truth["com_x"], truth["com_y"], truth["com_z"]])
    i_body = inertia_matrix(world.model, world.index.body)
    r = world.run_behaviour(_kind("release"))
    dt = float(r.times[1] - r.times[0])
    start, landed, theta = _fall_window(r, dt)
    rot = quat_to_mats(r.true_marker_quat)
    e, axis = edge_frame(rot, r.true_marker_pos, half)
    com = np.einsum("tij,j->ti", rot, com_b) + r.true_marker_pos
    v_edge = r.true_velocity + np.cross(r.true_omega, e - r.true_marker_pos)
    sl = slice(start, landed)
    _, m_grav = edge_moments(rot, r.true_marker_pos, e, np.zeros_like(e), com_b, mass, half)
    rc = com - e
    i_world = np.einsum("tij,jk,tlk->til", rot, i_body, rot)
    i_edge = (np.einsum("ti,tij,tj->t", axis, i_world, axis)
              + mass * (np.einsum("ti,ti->t", rc, rc) - np.einsum("ti,ti->t", rc, axis) ** 2))
    alpha_true = np.einsum("ti,ti->t", axis, r.true_alpha)
    pred = m_grav / i_edge
    speed_scale = np.abs(np.einsum("ti,ti->t", r.true_omega, axis))[sl].max() * np.linalg.norm(
        rc[start])
    rebound = theta[landed + 5:].max() if landed + 5 < len(theta) else 0.0
    print(f"\n[release] {name}: released at {theta[start]:.3f} rad, fall "
          f"{(landed - start) * dt:.3f} s (tip off the object: {not r.contact[sl].any()})")
    edge_h = np.linalg.norm(v_edge[sl, :2], axis=1).max()
    print(f"  edge speed during the fall: max horizontal {1000 * edge_h:.2f} mm/s, vertical "
          f"{1000 * np.abs(v_edge[sl, 2]).max():.2f} mm/s (COM-edge speed scale "
          f"{1000 * speed_scale:.0f} mm/s); largest tilt after landing (rocking onto the "
          f"other edge, then back) {np.rad2deg(rebound):.2f} deg")
    inner = slice(start + 1, landed - 2)  # without the release and the impact samples
    rel = (alpha_true[inner] - pred[inner]) / np.abs(pred[inner])
    print(f"  true alpha against M_g / I_edge: median |rel. error| {np.median(np.abs(rel)):.4f}, "
          f"95th pct {np.percentile(np.abs(rel), 95):.4f}; alpha "
          f"{alpha_true[sl].min():.1f}..{alpha_true[sl].max():.1f} rad/s^2; I_edge "
          f"{i_edge[start]:.2e} kg m^2, I about the COM along the axis "
          f"{axis[start] @ i_world[start] @ axis[start]:.2e}")
    rng = np.random.default_rng(2)
    cfg = ExperimentConfig()
    for block, hw in ((5, 10), (5, 5), (5, 3), (1, 10)):
        errs, sds = [], []
        for _ in range(draws):
            st = block_average(redraw(r, world, rng), block, cfg.contact_force)
            sc = 1.0 / np.sqrt(block)
            kin = estimate_kinematics(st.times, st.marker_pos, st.marker_quat,
                                      np.asarray(world.noise.marker_pos) * sc,
                                      np.asarray(world.noise.marker_rot) * sc, half_window=hw,
                                      rotation_noise_frame="body")
            k0, k1 = start // block, landed // block
            inside = [k for k in range(k0, k1)
                      if kin.window[k, 0] >= k0 and kin.window[k, 1] <= k1]
            for k in inside:
                t = k * block + block // 2
                est = axis[t] @ kin.alpha[k]
                errs.append(est / pred[t] - 1.0)
                sds.append(np.sqrt(axis[t] @ kin.cov[k, 9:, 9:] @ axis[t]) / abs(pred[t]))
        if errs:
            errs = np.array(errs)
            print(f"  alpha from noisy poses ({1000 * block * dt:.0f} ms samples, +-{hw}): "
                  f"{len(errs) // draws} instants with the fit window inside the fall; "
                  f"fitted alpha / (M_g / I_edge) - 1 (the relative error of I_edge, sign "
                  f"reversed): median {np.median(errs):+.3f}, sd {errs.std():.3f} "
                  f"(fit sd {np.median(sds):.3f})")
        else:
            print(f"  alpha from noisy poses ({1000 * block * dt:.0f} ms samples, +-{hw}): "
                  f"no instant has its fit window ({(2 * hw + 1) * block * dt:.2f} s) "
                  "inside the fall")
    share = 1.0 - (axis[start] @ i_world[start] @ axis[start]) / i_edge[start]
    print(f"  m r^2 is {share:.2f} of I_edge: a relative error eps on I_edge is "
          f"{1 / (1 - share):.1f} eps on the axis' COM inertia (with m and r known)")


def measure_spin(name, draws):
    half, m_lo, m_hi = BOXES[name]
    world = square_world(two_layer_box(half, m_lo, m_hi, mu=0.5))
    truth = world.truth()
    mass, mu = truth["mass"], truth["mu"]
    com_b = np.array([truth["com_x"], truth["com_y"], truth["com_z"]])
    i_body = inertia_matrix(world.model, world.index.body)
    bottom = np.array([[sx * half[0], sy * half[1], -half[2]]
                       for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    print(f"\n[spin] {name} (mu {mu}):")
    rng = np.random.default_rng(3)
    cfg = ExperimentConfig()
    for kind_dir in ((0.0, 0.8), (0.0, -0.8)):
        w = square_world(two_layer_box(half, m_lo, m_hi, mu=0.5))
        b = next(b for b in LIB if b.kind == "spin" and b.direction == kind_dir[0]
                 and b.offset == kind_dir[1])
        r = w.run_behaviour(b.index)
        rot = quat_to_mats(r.true_marker_quat)
        com = np.einsum("tij,j->ti", rot, com_b) + r.true_marker_pos
        izz = np.einsum("tij,jk,tlk->til", rot, i_body, rot)[:, 2, 2]
        spinning = r.contact & (np.abs(r.true_omega[:, 2]) > 0.5) & (_tilt(rot, rot[0]) < 0.02)
        ratios, inside, excess = [], 0, []
        idx = np.flatnonzero(spinning)[::10]
        for t in idx:
            fp = (np.einsum("ij,kj->ki", rot[t], bottom) + r.true_marker_pos[t])[:, :2]
            v_com = r.true_velocity[t] + np.cross(r.true_omega[t], com[t] - r.true_marker_pos[t])
            rows = support_wrench_hull(fp, com[t], mu, v_com, r.true_omega[t], resolution=16)
            normal = mass * (GRAVITY + r.true_acceleration[t, 2]) - r.true_tip_force[t, 2]
            lo, hi = normal * rows[:, 5].min(), normal * rows[:, 5].max()
            tau_tip = np.cross(r.true_contact_point[t] - com[t], r.true_tip_force[t])[2]
            i_w = rot[t] @ i_body @ rot[t].T  # Euler's equation about the COM, z row
            euler = i_w @ r.true_alpha[t] + np.cross(r.true_omega[t], i_w @ r.true_omega[t])
            tau_table = euler[2] - tau_tip
            inside += lo - 1e-3 <= tau_table <= hi + 1e-3
            excess.append(max(tau_table - hi, lo - tau_table, 0.0) / max(hi, -lo))
            ratios.append(abs(izz[t] * r.true_alpha[t, 2]) / (hi - lo))
        ratios = np.array(ratios)
        errs = []
        for _ in range(draws):
            st = block_average(redraw(r, w, rng), cfg.block, cfg.contact_force)
            sc = 1.0 / np.sqrt(cfg.block)
            kin = estimate_kinematics(st.times, st.marker_pos, st.marker_quat,
                                      np.asarray(w.noise.marker_pos) * sc,
                                      np.asarray(w.noise.marker_rot) * sc, half_window=10,
                                      rotation_noise_frame="body")
            ks = np.flatnonzero(spinning[::cfg.block][:len(kin.times)])
            true = r.true_alpha[ks * cfg.block + cfg.block // 2, 2]
            errs.append(np.c_[kin.alpha[ks, 2], true, np.sqrt(kin.cov[ks, 11, 11])])
        e = np.vstack(errs)
        print(f"  {b.name}: {spinning.sum() * 0.002:.2f} s spinning, |alpha_z| median "
              f"{np.median(np.abs(r.true_alpha[spinning, 2])):.0f} rad/s^2 (true, 2 ms); "
              f"izz |alpha_z| / friction-torque width: median {np.median(ratios):.2f}, "
              f"90th pct {np.percentile(ratios, 90):.2f}; true table torque inside the hull's "
              f"interval at {inside} / {len(idx)} instants (largest excess "
              f"{100 * max(excess):.1f}% of the bound)")
        print(f"    fitted alpha_z (100 Hz, +-10): |fit - true| median "
              f"{np.median(np.abs(e[:, 0] - e[:, 1])):.1f} rad/s^2, fit sd median "
              f"{np.median(e[:, 2]):.1f}; |fitted alpha_z| median {np.median(np.abs(e[:, 0])):.1f}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", nargs="?", default="all", choices=["hold", "release", "spin", "all"])
    p.add_argument("--draws", type=int, default=20, help="sensor-noise redraws per run")
    a = p.parse_args(argv)
    for name in BOXES:
        if a.what in ("hold", "all"):
            measure_hold(name, a.draws)
        if a.what in ("release", "all"):
            measure_release(name, a.draws)
    if a.what in ("spin", "all"):
        measure_spin(next(iter(BOXES)), a.draws)


if __name__ == "__main__":
    main()
