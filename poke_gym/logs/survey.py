"""Figures of a set of recorded pushes, as quoted in docs/real_data.md.

``python -m poke_gym.logs.survey --obj-dir OBJ [--json OUT] FILE.h5 [...]`` reads every file,
reports the refused ones and why, and per accepted push: the force-to-weight ratio at
near-translational instants (the friction coefficient such a push implies, given the
object's mass from the dataset paper), the tip centre's distance outside the outline with and
without the outline's rotation, the static preload, the frequency and amplitude of the
force oscillation, and, at nearly translating instants, where the force's line of action
passes the outline's centroid.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from poke_gym.belief.observation import GRAVITY
from poke_gym.logs.align import align_push
from poke_gym.logs.kinematics import PushKinematics, push_kinematics
from poke_gym.logs.lift import LiftConfig, PlateSpec, eligible_instants, motion_labels
from poke_gym.logs.mit_push import load_outline, read_push
from poke_gym.logs.planar import (
    nearest_boundary_point,
    polygon_area_centroid,
    signed_distance,
    to_body,
)

PAPER_MASS: dict[str, float] = {"rect1": 0.837, "hex": 0.983, "ellip1": 0.894, "ellip3": 1.334}
"""Masses of the MIT dataset's objects, kg (the dataset paper's table)."""

OUTLINE_YAW: dict[str, float] = {"rect1": 0.0, "hex": 90.0, "ellip1": 0.0, "ellip3": 90.0}
"""Rotation of each outline relative to the object_pose frame, degrees."""


def _tip_distance(kin: PushKinematics, idx: NDArray[np.int64],
                  outline: NDArray[np.float64]) -> float:
    """Median signed distance of the tip centre outside ``outline`` at instants ``idx``, m."""
    d = [signed_distance(to_body(kin.tip[i : i + 1], kin.pose[i]), outline)[0] for i in idx]
    return float(np.median(d))


def _oscillation(kin: PushKinematics, idx: NDArray[np.int64]) -> tuple[float, float]:
    """Dominant frequency (Hz) above 5 Hz of the force residual over ``idx``'s span, and its
    amplitude (N, the residual's RMS times sqrt 2)."""
    lo, hi = int(idx[0]), int(idx[-1]) + 1
    r = kin.force_residual[lo:hi] - kin.force_residual[lo:hi].mean(axis=0)
    dt = float(np.median(np.diff(kin.t)))
    freq = np.fft.rfftfreq(hi - lo, dt)
    power = (np.abs(np.fft.rfft(r, axis=0)) ** 2).sum(axis=1)
    band = freq > 5.0
    if not band.any():
        return float("nan"), float("nan")
    f_peak = float(freq[band][np.argmax(power[band])])
    return f_peak, float(np.sqrt(2.0 * (r**2).sum(axis=1).mean()))


def line_of_action(kin: PushKinematics, idx: NDArray[np.int64],
                   outline: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                          NDArray[np.float64]]:
    """The tip force's line of action at instants ``idx``, body frame.

    Parameters
    ----------
    kin : smoothed push.
    idx : instants.
    outline : (K, 2) outline in the body frame, m.

    Returns
    -------
    offset : (k,) signed distance of the outline's area centroid from the line through the
        contact (the outline point nearest the tip centre) along the force, m; positive when
        the centroid lies to the left of the force's direction.
    angle : (k,) direction of the force in the body frame, rad.
    """
    _, cen = polygon_area_centroid(outline)
    off, ang = np.empty(idx.size), np.empty(idx.size)
    for k, i in enumerate(idx):
        p = nearest_boundary_point(to_body(kin.tip[i : i + 1], kin.pose[i]), outline)[0]
        c, s = np.cos(kin.pose[i, 2]), np.sin(kin.pose[i, 2])
        f = np.array([c * kin.force[i, 0] + s * kin.force[i, 1],
                      -s * kin.force[i, 0] + c * kin.force[i, 1]])
        u = f / np.linalg.norm(f)
        d = cen - p
        off[k] = u[0] * d[1] - u[1] * d[0]
        ang[k] = np.arctan2(u[1], u[0])
    return off, ang


def survey_push(path: Path, obj_dir: Path, config: LiftConfig | None = None,
                near_translation: float = 0.15, line_translation: float = 0.1) -> dict:
    """Figures of one push file (``{"file", "status", ...}``; never raises on bad data).

    Instants count as near-translational when |omega| * R < ``near_translation`` * |v|
    (R the footprint radius), i.e. friction directions over the footprint differ by less
    than about ``near_translation`` rad. Where |omega| * R < ``line_translation`` * |v| at
    5 instants or more, the push also reports where the force's line of action passes the
    outline's centroid (``line_of_action``; in quasi-static translation with a uniform
    friction coefficient it passes the centre of pressure, within c_z |f| / N of the COM
    along the force).
    """
    cfg = config or LiftConfig()
    try:
        raw = read_push(path)
    except ValueError as err:
        return {"file": path.name, "status": "refused", "reason": str(err)}
    shape = raw.meta.shape
    kin = push_kinematics(align_push(raw), cfg.smoother)
    outline = load_outline(obj_dir / f"{shape}_ext.npy", np.deg2rad(OUTLINE_YAW.get(shape, 0)))
    plate = PlateSpec(outline)
    labels = motion_labels(kin, plate.radius, cfg)
    idx = eligible_instants(kin, labels, cfg)
    out: dict = {"file": path.name, "status": "ok", "shape": shape, "v_mm_s": raw.meta.v,
                 "angle_rad": raw.meta.t, "instants": int(idx.size)}
    moving = kin.tip_speed > cfg.tip_moving * kin.tip_speed.max()
    out["preload_N"] = float(np.median(kin.force_norm[: max(1, int(np.argmax(moving)))]))
    if idx.size == 0:
        out["status"] = "no sliding"
        return out
    if shape in PAPER_MASS:
        ratio = kin.force_norm / (PAPER_MASS[shape] * GRAVITY)
        spin = np.abs(kin.velocity[:, 2]) * plate.radius / np.maximum(kin.speed, 1e-12)
        near = idx[spin[idx] < near_translation]
        out["near_translational_instants"] = int(near.size)
        if near.size:
            out["force_weight_ratio"] = float(np.median(ratio[near]))
        # |tip force| <= mu N in quasi-static sliding: a lower bound on mu per push
        out["mu_lower_bound"] = float(ratio[idx].max())
        line = idx[spin[idx] < line_translation]
        if line.size >= 5:
            off, ang = line_of_action(kin, line, outline)
            out["line_instants"] = int(line.size)
            out["line_offset_mm"] = 1e3 * float(np.median(off))
            out["line_offset_range_mm"] = [1e3 * float(off.min()), 1e3 * float(off.max())]
            out["line_angle_deg"] = float(np.degrees(np.median(ang)))
    out["tip_outside_mm"] = 1e3 * _tip_distance(kin, idx, outline)
    out["tip_outside_unrotated_mm"] = 1e3 * _tip_distance(
        kin, idx, load_outline(obj_dir / f"{shape}_ext.npy", 0.0))
    out["oscillation_hz"], out["oscillation_amp_N"] = _oscillation(kin, idx)
    return out


def summarise(rows: list[dict]) -> dict[str, dict]:
    """Per-shape medians and ranges of the per-push figures."""
    out: dict[str, dict] = {}
    for shape in sorted({r["shape"] for r in rows if "shape" in r}):
        mine = [r for r in rows if r.get("shape") == shape and r["status"] == "ok"]
        s: dict = {"pushes_ok": len(mine)}
        for key in ("force_weight_ratio", "mu_lower_bound", "tip_outside_mm",
                    "tip_outside_unrotated_mm", "oscillation_hz", "oscillation_amp_N",
                    "preload_N"):
            vals = np.array([r[key] for r in mine if key in r and np.isfinite(r[key])])
            if vals.size:
                s[key] = {"n": int(vals.size), "median": float(np.median(vals)),
                          "min": float(vals.min()), "max": float(vals.max())}
        out[shape] = s
    return out


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", type=Path)
    ap.add_argument("--obj-dir", type=Path, required=True, help="folder of the *_ext.npy files")
    ap.add_argument("--json", type=Path, default=None, help="write all figures here")
    args = ap.parse_args(argv)
    rows = [survey_push(p, args.obj_dir) for p in sorted(args.files)]
    for r in rows:
        if r["status"] == "refused":
            print(f"REFUSED {r['reason']}")
        else:
            keys = ("v_mm_s", "angle_rad", "instants", "near_translational_instants",
                    "force_weight_ratio", "mu_lower_bound", "tip_outside_mm",
                    "tip_outside_unrotated_mm", "oscillation_hz", "oscillation_amp_N",
                    "preload_N", "line_offset_mm", "line_angle_deg")
            vals = " ".join(f"{k}={r[k]:.3g}" for k in keys if k in r)
            print(f"{r['status']:10s} {r['shape']:7s} {vals}")
    summary = summarise(rows)
    print(json.dumps(summary, indent=1))
    if args.json is not None:
        args.json.write_text(json.dumps({"pushes": rows, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()
