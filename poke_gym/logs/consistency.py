"""Set-membership check of recorded pushes: which centres of mass and friction coefficients
could have produced them? (A linear-programming cross-check, independent of the filter.)

For a hypothesis (mass m, friction interval [mu_a, mu_b], COM c in the body frame at known
height), the observations of one push are consistent when pressures ``w_j >= 0`` at sample
points ``x_j`` of the footprint, with friction magnitudes ``u_j`` in ``[mu_a w_j, mu_b w_j]``
opposing each point's velocity, balance every observation's 6-D wrench within ``n_sigma``
standard deviations. Written with torques about the MARKER origin P (known), the balance

    normal:  sum_j w_j                                  = m g
    force:   f_xy + sum_j u_j t_j                       = m a_xy
    torque:  (p - P) x f + sum_j (x_j - P) x (w_j z + u_j t_j) - m r x (a + g z) = I_zz alpha z

(``r = R c`` the COM offset in the world, ``t_j`` the unit friction direction at x_j) is
linear in (c, w, u), so bounds on c are linear programs (scipy's HiGHS). The friction cell
[mu_a, mu_b] is covered exactly, as a relaxation that lets mu vary over the footprint
within the cell. The footprint is sampled on its boundary, plus the instantaneous centre of
rotation with a ring of friction directions when it lies inside (docs/wrench_hull.md).
Rotational inertia is the known I_zz; the COM's acceleration is taken as the marker's (the
error, |alpha| |r|, is added to the tolerance). The inner sampling of the footprint and the
slack of the tolerances are the approximations; this is a check of the data, not a
replacement for the filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path as MplPath
from numpy.typing import NDArray
from scipy import sparse
from scipy.optimize import linprog

from poke_gym.belief.observation import GRAVITY, Observation
from poke_gym.mechanics.rigid import skew


@dataclass(frozen=True)
class ComBox:
    """Outer box of the consistent COM positions for one friction cell.

    Attributes
    ----------
    mu : (mu_a, mu_b), the friction cell.
    lo, hi : (2,) bounds of com_x, com_y in the body frame, m.
    exact : False when the solver could not decide a bound and the prior's was kept.
    """

    mu: tuple[float, float]
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    exact: bool = True


def boundary_samples(footprint: NDArray[np.float64], spacing: float) -> NDArray[np.float64]:
    """Points along a convex polygon's boundary, at most ``spacing`` apart, vertices included.

    Parameters
    ----------
    footprint : (K, 2) convex polygon, m.
    spacing : largest distance between neighbours, m.

    Returns
    -------
    (M, 2) points, m.
    """
    out = []
    for a, b in zip(footprint, np.roll(footprint, -1, axis=0), strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.append(a + np.arange(n)[:, None] / n * (b - a))
    return np.vstack(out)


def _directions(obs: Observation, spacing: float) -> tuple[NDArray[np.float64],
                                                             NDArray[np.float64]]:
    """Sample points and unit friction directions spanning the footprint's friction wrenches.

    Along a ray from the instantaneous centre x0 the friction direction is constant and the
    unit-pressure wrench affine in the radius, so boundary points plus x0 with every friction
    direction span the set (docs/wrench_hull.md). x0 gets a 16-gon of directions circumscribing
    the unit disc (a superset); a translating instant needs the boundary only.

    Returns
    -------
    (M, 2) points (world, m) and (M, 2) friction directions (|t| <= 1.02).
    """
    pts = boundary_samples(obs.footprint, spacing)
    rel = pts - obs.position[:2]
    w = obs.omega[2]
    vel = obs.velocity[:2] + w * np.column_stack([-rel[:, 1], rel[:, 0]])
    speed = np.linalg.norm(vel, axis=1)
    keep = speed > 1e-12
    p_out, d_out = [pts[keep]], [-vel[keep] / speed[keep, None]]
    if abs(w) > 1e-12:
        v = obs.velocity[:2]
        x0 = obs.position[:2] + np.array([-v[1], v[0]]) / w
        if MplPath(np.vstack([obs.footprint, obs.footprint[:1]])).contains_point(x0):
            k = 16
            ang = 2 * np.pi * np.arange(k) / k
            ring = np.column_stack([np.cos(ang), np.sin(ang)]) / np.cos(np.pi / k)
            p_out.append(np.repeat(x0[None, :], k, axis=0))
            d_out.append(ring)
    return np.vstack(p_out), np.vstack(d_out)


def _instant_rows(obs: Observation, spacing: float, mass: float, izz: float,
                  com_z: float, n_sigma: float, com_radius: float):
    """Rows of one observation's balance: (A_c (6, 2), A_w (6, M), A_u (6, M), b (6,),
    tol (6,)); the balance is |A_c c + A_w w + A_u u - b| <= tol."""
    x, t = _directions(obs, spacing)
    rel = np.column_stack([x - obs.position[:2], np.zeros(x.shape[0])])
    z = np.array([0.0, 0.0, 1.0])
    tw = np.column_stack([t, np.zeros(t.shape[0])])
    m_pts = x.shape[0]
    a_w = np.zeros((6, m_pts))
    a_u = np.zeros((6, m_pts))
    a_w[2] = 1.0
    a_u[:2] = t.T
    a_w[3:] = np.cross(rel, z).T
    a_u[3:] = np.cross(rel, tw).T
    r2 = obs.rotation[:2, :2]
    acc = np.array([obs.acceleration[0], obs.acceleration[1], GRAVITY])
    # - m (r x acc) with r = (R c, com_z): linear in c, plus a constant from com_z
    a_c = np.zeros((6, 2))
    for k in range(2):
        e = np.array([*r2[:, k], 0.0])
        a_c[3:, k] = -mass * np.cross(e, acc)
    const_c = -mass * np.cross(np.array([0.0, 0.0, com_z]), acc)
    f = obs.force
    arm = obs.contact_point - obs.position
    b = np.zeros(6)
    b[:2] = mass * obs.acceleration[:2] - f[:2]
    b[2] = mass * GRAVITY - f[2]
    b[3:] = np.array([0.0, 0.0, izz * obs.alpha[2]]) - np.cross(arm, f) - const_c
    # first-order noise of each row: force noise, contact-point noise, kinematics noise
    cov_f = obs.force_cov + obs.force_model_cov  # noise and model error alike widen
    cov_p, cov_k = obs.contact_cov, obs.kinematics_cov + obs.kinematics_model_cov
    s_arm, s_f = skew(arm), skew(f)
    var = np.zeros(6)
    var[:3] = np.diag(cov_f) + mass**2 * np.diag(cov_k)[:3]
    var[3:] = np.diag(s_arm @ cov_f @ s_arm.T + s_f @ cov_p @ s_f.T)
    var[3:] += (mass * com_radius) ** 2 * np.diag(cov_k)[:3].sum()
    var[5] += izz**2 * cov_k[5, 5]
    tol = n_sigma * np.sqrt(var)
    tol[:3] += mass * com_radius * (abs(obs.alpha[2]) + obs.omega[2] ** 2)  # a_c vs a
    tol[3:] += mass * com_radius**2 * (abs(obs.alpha[2]) + obs.omega[2] ** 2)
    return a_c, a_w, a_u, b, tol


def com_box(
    observations: list[Observation],
    mass: float,
    mu: tuple[float, float],
    com_z: float,
    box: tuple[NDArray[np.float64], NDArray[np.float64]],
    izz: float = 0.0,
    n_sigma: float = 3.0,
    spacing: float = 2e-3,
) -> ComBox | None:
    """Bounds of the COM positions consistent with all ``observations`` for one friction cell.

    Parameters
    ----------
    observations : lifted observations (``poke_gym.logs.lift_push``), one object.
    mass : object mass, kg.
    mu : (mu_a, mu_b), friction cell, mu_a <= mu_b.
    com_z : COM height in the body frame, m.
    box : ((2,), (2,)) prior bounds of com_x, com_y in the body frame, m.
    izz : moment of inertia about the vertical axis through the COM, kg m^2.
    n_sigma : tolerance of every balance row in standard deviations.
    spacing : spacing of the footprint's boundary samples, m.

    Returns
    -------
    The COM box, or None if no COM in ``box`` is consistent.

    Raises
    ------
    ValueError
        If the inputs are out of range or there are no observations.
    """
    if not observations:
        raise ValueError("com_box: no observations")
    if not (mass > 0 and 0 <= mu[0] <= mu[1] and n_sigma > 0 and spacing > 0):
        raise ValueError("com_box: need mass > 0, 0 <= mu_a <= mu_b, n_sigma > 0, spacing > 0")
    lo_box, hi_box = (np.asarray(v, dtype=np.float64) for v in box)
    com_radius = float(np.linalg.norm(np.maximum(np.abs(lo_box), np.abs(hi_box))))
    blocks = []
    for obs in observations:
        blocks.append(_instant_rows(obs, spacing, mass, izz, com_z, n_sigma, com_radius))
    a_ub, b_ub, n_var = _program(blocks, mu, mass)
    scale = _LENGTH
    bounds = [(lo_box[0] / scale, hi_box[0] / scale), (lo_box[1] / scale, hi_box[1] / scale)]
    bounds += [(0, None)] * (n_var - 2)
    out = np.column_stack([lo_box, hi_box]).astype(np.float64)
    exact = True
    for k in range(2):
        for sgn, slot in ((1.0, 0), (-1.0, 1)):
            cost = np.zeros(n_var)
            cost[k] = sgn
            res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
            if res.status == 2:
                return None
            if res.status == 0:
                out[k, slot] = res.x[k] * scale
            else:  # solver undecided: keep the prior bound (a superset)
                exact = False
    return ComBox(mu=(float(mu[0]), float(mu[1])), lo=out[:, 0], hi=out[:, 1], exact=exact)


_LENGTH = 0.05
"""Length scale of the linear programs, m (COM in units of it, torques over m g times it)."""


def _program(blocks: list, mu: tuple[float, float], mass: float):
    """Stack the scaled inequality rows of all instants: (A_ub sparse, b_ub, n_var).

    Variables: COM / _LENGTH (2), then per instant pressures and friction magnitudes over
    m g (M each).
    """
    weight = mass * GRAVITY
    row_scale = np.array([weight] * 3 + [weight * _LENGTH] * 3)
    sizes = [blk[1].shape[1] for blk in blocks]
    n_var = 2 + 2 * sum(sizes)
    parts, rhs = [], []
    col = 2
    for (a_c, a_w, a_u, b, tol), m_pts in zip(blocks, sizes, strict=True):
        a = sparse.lil_matrix((6, n_var))
        a[:, :2] = a_c * _LENGTH / row_scale[:, None]
        a[:, col : col + m_pts] = a_w * weight / row_scale[:, None]
        a[:, col + m_pts : col + 2 * m_pts] = a_u * weight / row_scale[:, None]
        a = a.tocsr()
        parts += [a, -a]
        rhs += [(b + tol) / row_scale, -(b - tol) / row_scale]
        eye = sparse.identity(m_pts, format="csr")
        left = sparse.csr_matrix((m_pts, col))
        right = sparse.csr_matrix((m_pts, n_var - col - 2 * m_pts))
        # u_j <= mu_b w_j and mu_a w_j <= u_j
        parts.append(sparse.hstack([left, -mu[1] * eye, eye, right]))
        parts.append(sparse.hstack([left, mu[0] * eye, -eye, right]))
        rhs += [np.zeros(m_pts), np.zeros(m_pts)]
        col += 2 * m_pts
    return sparse.vstack(parts, format="csr"), np.concatenate(rhs), n_var


def consistent_region(
    observations: list[Observation],
    mass: float,
    com_z: float,
    box: tuple[NDArray[np.float64], NDArray[np.float64]],
    mu_grid: NDArray[np.float64],
    **kwargs: float,
) -> list[ComBox]:
    """COM boxes over consecutive friction cells of ``mu_grid``; empty if none fits.

    Parameters
    ----------
    observations, mass, com_z, box : as in ``com_box``.
    mu_grid : (k,) increasing friction values; cells are [mu_grid[i], mu_grid[i + 1]].
    **kwargs : passed to ``com_box``.

    Returns
    -------
    One ``ComBox`` per consistent friction cell.
    """
    g = np.asarray(mu_grid, dtype=np.float64)
    if g.ndim != 1 or g.size < 2 or np.any(np.diff(g) <= 0):
        raise ValueError("consistent_region: mu_grid must be increasing with >= 2 values")
    out = []
    for a, b in zip(g[:-1], g[1:], strict=True):
        cb = com_box(observations, mass, (float(a), float(b)), com_z, box, **kwargs)
        if cb is not None:
            out.append(cb)
    return out


def main(argv: list[str] | None = None) -> dict:
    """``python -m poke_gym.logs.consistency --outline F.npy --mass KG FILES``: per push the
    consistent friction cells and COM box, and their intersection over the pushes."""
    import argparse
    import json
    from pathlib import Path

    from poke_gym.logs.lift import LiftConfig, PlateSpec, observations_from_file
    from poke_gym.logs.mit_push import load_outline

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", type=Path)
    ap.add_argument("--outline", type=Path, required=True)
    ap.add_argument("--outline-yaw", type=float, default=0.0, help="degrees")
    ap.add_argument("--mass", type=float, required=True, help="kg")
    ap.add_argument("--izz", type=float, default=0.0, help="kg m^2 about the COM")
    ap.add_argument("--force-rel-std", type=float, default=0.05)
    ap.add_argument("--fz-rel-std", type=float, default=0.05)
    ap.add_argument("--n-sigma", type=float, default=3.0)
    ap.add_argument("--mu", type=float, nargs=3, default=(0.2, 0.9, 0.05),
                    metavar=("LO", "HI", "STEP"))
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    plate = PlateSpec(load_outline(args.outline, np.deg2rad(args.outline_yaw)))
    cfg = LiftConfig(force_rel_std=args.force_rel_std, fz_rel_std=args.fz_rel_std)
    box = (plate.outline.min(axis=0), plate.outline.max(axis=0))
    grid = np.arange(args.mu[0], args.mu[1] + 1e-9, args.mu[2])
    lo_all, hi_all = box[0].copy(), box[1].copy()
    rows = []
    for f in sorted(args.files):
        try:
            obs = observations_from_file(f, plate, cfg)
        except ValueError as err:
            rows.append({"file": f.name, "skipped": str(err)})
            continue
        if not obs:
            rows.append({"file": f.name, "skipped": "no sliding instant"})
            continue
        cells = consistent_region(obs, args.mass, plate.com_z, box, grid, izz=args.izz,
                                  n_sigma=args.n_sigma, spacing=4e-3)
        row: dict = {"file": f.name, "mu_cells": [list(c.mu) for c in cells]}
        if cells:
            lo = np.min([c.lo for c in cells], axis=0)
            hi = np.max([c.hi for c in cells], axis=0)
            lo_all, hi_all = np.maximum(lo_all, lo), np.minimum(hi_all, hi)
            row.update(com_lo=lo.tolist(), com_hi=hi.tolist(),
                       exact=all(c.exact for c in cells))
            print(f"{f.name}: mu {cells[0].mu[0]:.2f}-{cells[-1].mu[1]:.2f}, com_x "
                  f"[{lo[0] * 1e3:.1f}, {hi[0] * 1e3:.1f}] mm, com_y "
                  f"[{lo[1] * 1e3:.1f}, {hi[1] * 1e3:.1f}] mm")
        else:
            print(f"{f.name}: INCONSISTENT (no friction cell fits)")
        rows.append(row)
    out = {"pushes": rows, "com_lo": lo_all.tolist(), "com_hi": hi_all.tolist()}
    print(f"intersection: com_x [{lo_all[0] * 1e3:.1f}, {hi_all[0] * 1e3:.1f}] mm, "
          f"com_y [{lo_all[1] * 1e3:.1f}, {hi_all[1] * 1e3:.1f}] mm")
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
