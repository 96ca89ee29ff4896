"""Fit the bounded particle filter to recorded pushes of one object (docs/real_data.md).

    python -m training.fit_log [FILE ...] [--bag BAG ...] --json OUT.json
        [--outline OUTLINE.npy [--outline-yaw DEG]] [--mass KG] [--thickness M]
        [--tip-height M] [--tip-radius M] [--table-z M]
        [--force-topic T --pose-topic P [--tip-topic Q]] [--world-frame W]
        [--object-frame O] [--tip-frame F] [--force-sign object|sensor] [--clock header|log]

FILEs are recordings in the recorded-push format (``.npz``, ``.csv``, ``.h5``; see
docs/recorded_push.md) or MIT pushing-dataset ``.h5`` files; BAGs are ROS 2 bags (sqlite3 or
MCAP) read with the topics given (docs/recorded_push.md, "ROS 2 bags"). Every push is read,
checked (refused pushes are listed, not fitted), aligned, smoothed and lifted to a few
observations (``poke_gym.logs``); one filter runs over all pushes and one more over each push
alone. The plate (outline, thickness, tip height and radius) is what is declared, else what
the recordings carry, else the MIT set-up's (``training.fit_log_inputs``). Printed and
written to OUT.json:

- ``"intervals"``: the marginal (profile-likelihood) 95% credal intervals of ``com_x``,
  ``com_y`` (m, object frame) and ``mu`` (with ``--mass``) or ``mu_m`` (mu times mass, kg,
  without it), plus the other parameters; ``"joint_intervals"``: the same for the joint
  credal set (its projections, wider);
- ``"pushes"``: per push its observations, its own intervals, or why it was skipped;
- ``"disagree"``: pairs of pushes whose friction (or COM) intervals do not overlap;
- ``"truth_proxy"``: the outline's area centroid (the COM of a uniform plate);
- ``"width_budget"``: per COM coordinate, the ranges of the Wilks region's particles, of the
  searched edge points and of the joint set's larger region, the marginal extent and the
  padding added outside it;
- ``"plate"``: the plate's thickness, tip height and radius, and where each value came from;
- two PNGs: ``--png`` (default OUT.png) of the outline, the pushes' contacts and the COM's
  credal region, and ``--intervals-png`` (default OUT_pushes.png) of each push's intervals
  beside the joint ones.

All outputs are written atomically, after the fits. Quasi-static pushes identify mu * m
rather than mu and m apart; the COM only through the tilt torques of the 6-D wrench balance
(see docs/real_data.md).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.path import Path as MplPath
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES
from poke_gym.atomic import atomic_write
from poke_gym.belief.filter import BoundedParticleFilter
from poke_gym.belief.observation import Observation
from poke_gym.belief.particles import Prior
from poke_gym.belief.rules.likelihood import LikelihoodRule, wilks_region
from poke_gym.logs import (
    LiftConfig,
    PlateSpec,
    PushKinematics,
    align_push,
    lift_push,
    push_kinematics,
)
from poke_gym.logs.bag import CLOCKS, FORCE_SIGNS
from poke_gym.logs.lift import eligible_instants, motion_labels
from poke_gym.logs.outline_offset import fit_outline_offset
from poke_gym.logs.planar import polygon_area_centroid, to_body
from training.fit_log_figures import outline_figure, push_intervals_figure
from training.fit_log_inputs import Source, plate_of, read_sources


@dataclass
class Push:
    """One push as fitted: its kinematics (None if refused) and observations."""

    path: Path
    kin: PushKinematics | None
    obs: list[Observation]
    reason: str = ""


def build_prior(plate: PlateSpec, mass: float | None) -> Prior:
    """Prior over the 11 parameters for a plate of known outline and thickness.

    The COM lies inside the outline (xy, body frame) and within the plate's thickness; the
    mass is known to 1 percent when given, else log-uniform on [0.05, 5] kg; mu uniform on
    [0.05, 1.5].
    """
    poly = MplPath(np.vstack([plate.outline, plate.outline[:1]]))
    lo = np.array([*plate.outline.min(axis=0), 0.0])
    hi = np.array([*plate.outline.max(axis=0), plate.thickness])

    def inside(points: NDArray[np.float64]) -> NDArray[np.bool_]:
        return poly.contains_points(points[:, :2], radius=1e-9)

    m_range = (0.99 * mass, 1.01 * mass) if mass is not None else (0.05, 5.0)
    return Prior(com_box=(lo, hi), mass=m_range, mu=(0.05, 1.5), com_inside=inside)


def load_pushes(sources: list[Source], plate: PlateSpec, config: LiftConfig) -> list[Push]:
    """Align, smooth and lift every recording; refused ones keep their reason and no
    observations. A push whose force opposes the object's motion at most of its observations
    is refused (the force is the one on the sensor, not on the object: a sign error)."""
    out = []
    for s in sources:
        if s.recording is None:
            out.append(Push(s.path, None, [], s.reason))
            continue
        try:
            kin = push_kinematics(align_push(s.recording), config.smoother)
        except ValueError as err:
            out.append(Push(s.path, None, [], f"refused: {err}"))
            continue
        obs = lift_push(kin, plate, config)
        against = sum(1 for o in obs if float(o.force @ o.velocity) < 0.0)
        if obs and 2 * against > len(obs):
            out.append(Push(s.path, None, [], f"refused: the force opposes the object's motion "
                            f"at {against} of {len(obs)} instants: it looks like the force on "
                            "the sensor, not on the object (--force-sign sensor for a bag)"))
            continue
        out.append(Push(s.path, kin, obs, "" if obs else "no sliding instant"))
    return out


def run_filter(
    obs: list[Observation], prior: Prior, n_particles: int, seed: int, verbose: bool = False,
    level: float = 0.95,
) -> tuple[BoundedParticleFilter, list[str]]:
    """Fold the observations into a fresh filter (its marginal intervals' edges searched at
    ``level``); returns it and any skipped-update notes."""
    filt = BoundedParticleFilter(prior, n_particles, rule="likelihood",
                                 rng=np.random.default_rng(seed), profile_levels=(level,))
    skipped = []
    start = time.perf_counter()
    for k, o in enumerate(obs):
        try:
            filt.update(o)
        except (ValueError, RuntimeError) as err:  # the belief is left as it was
            skipped.append(f"observation {k} (t={o.time:.2f} s) skipped: {err}")
        if verbose:
            d = filt.diagnostics()
            print(f"  update {k + 1}/{len(obs)} {o.motion:11s} "
                  f"{time.perf_counter() - start:7.1f} s, recoveries {d.get('recoveries', 0):.0f}",
                  flush=True)
    return filt, skipped


def summarise(filt: BoundedParticleFilter, mass_known: bool, level: float, joint: bool = False
              ) -> tuple[dict[str, list[float]], NDArray[np.float64]]:
    """Credal intervals as ``{name: [lo, hi]}`` (with ``mu_m`` when the mass is unknown):
    marginal (``joint`` False) or the joint credal set's projections; and the (k, 2) COM xy
    of the particles inside the likelihood-ratio region."""
    iv = {k: [float(a), float(b)] for k, (a, b) in filt.intervals(level, joint).items()}
    parts = filt.particles
    names = list(PARAMETER_NAMES)
    mu_m = parts[:, names.index("mu")] * parts[:, names.index("mass")]
    pr = filt.prior
    support = np.array([[pr.mu[0] * pr.mass[0], pr.mu[1] * pr.mass[1]]])  # the prior's range
    lo_hi = filt.belief().of(mu_m[:, None], support).interval_array(level, joint)[0]
    iv["mu_m"] = [float(lo_hi[0]), float(lo_hi[1])]
    if not mass_known:
        iv.pop("mu")
    region = wilks_region(filt.log_lik, level, 1)
    com = parts[region][:, [names.index("com_x"), names.index("com_y")]]
    return iv, com


def width_budget(filt: BoundedParticleFilter, iv: dict[str, list[float]],
                 level: float) -> dict[str, dict[str, list[float] | int]]:
    """What makes up each marginal COM interval ``iv`` (m): the range of the particles in
    the likelihood-ratio (Wilks, 1 degree of freedom) region, the range of the searched edge
    points of that region (:class:`~poke_gym.belief.profile.ProfileSearch`, where searched),
    the extent (the union of both, what the interval pads) and the padding the interval adds
    outside it (lower side, upper side; smaller where the prior's support clips); and, for the
    joint interval, the range of the rule's larger region (``region_dof`` degrees of freedom,
    with its minimum size and slack, as
    :class:`~poke_gym.belief.rules.likelihood.LikelihoodRule` builds it). ValueError for
    another update rule."""
    rule = filt.rule
    if not isinstance(rule, LikelihoodRule):
        raise ValueError(f"width_budget: needs the likelihood rule, not {type(rule).__name__}")
    names = list(PARAMETER_NAMES)
    belief = filt.belief()
    extent = rule.extent(belief, level)
    edges = belief.edges.get(float(level))
    masks = {"wilks": rule.region_mask(filt.log_lik, level, joint=False),
             "region": rule.region_mask(filt.log_lik, level, joint=True)}
    out: dict[str, dict[str, list[float] | int]] = {}
    for key in ("com_x", "com_y"):
        j = names.index(key)
        v = filt.particles[:, j]
        rec: dict[str, list[float] | int] = {}
        for tag, m in masks.items():
            rec[f"{tag}_range"] = [float(v[m].min()), float(v[m].max())]
            rec[f"{tag}_particles"] = int(m.sum())
        if edges is not None and not np.isnan(edges[0][j, 0]):
            rec["edge_range"] = [float(edges[0][j, 0]), float(edges[0][j, 1])]
        lo, hi = float(extent[j, 0]), float(extent[j, 1])
        rec["extent"] = [lo, hi]
        rec["padding"] = [float(lo - iv[key][0]), float(iv[key][1] - hi)]
        out[key] = rec
    return out


def outline_offset(pushes: list[Push], plate: PlateSpec, config: LiftConfig) -> dict:
    """The outline's shift in the object_pose frame measured from the tip contacts
    (``fit_outline_offset`` over the eligible instants of every fitted push), in m; None
    for a component the contacts' normals do not identify."""
    tips = []
    for p in pushes:
        if p.kin is None or not p.obs:
            continue
        idx = eligible_instants(p.kin, motion_labels(p.kin, plate.radius, config), config)
        tips += [to_body(p.kin.tip[i][None, :], p.kin.pose[i])[0] for i in idx]
    if len(tips) < 3:
        return {"shift": [None, None], "growth": None, "residual_std": None, "n_contacts": 0}
    fit = fit_outline_offset(np.array(tips), plate.outline, plate.tip_radius)

    def val(x: float) -> float | None:
        return None if np.isnan(x) else float(x)

    return {"shift": [val(v) for v in fit.shift], "growth": val(fit.growth),
            "residual_std": fit.residual_std, "n_contacts": fit.n_contacts}


def disagreements(per_push: dict[str, dict[str, list[float]]], friction: str) -> list[dict]:
    """Pairs of pushes whose intervals of ``friction`` (``"mu"`` or ``"mu_m"``), com_x or
    com_y do not overlap."""
    out = []
    names = sorted(per_push)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            for key in (friction, "com_x", "com_y"):
                if key in per_push[a] and key in per_push[b]:
                    (lo1, hi1), (lo2, hi2) = per_push[a][key], per_push[b][key]
                    if hi1 < lo2 or hi2 < lo1:
                        out.append({"parameter": key, "pushes": [a, b],
                                    "intervals": [[lo1, hi1], [lo2, hi2]]})
    return out


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*", type=Path,
                    help="recordings of one object: recorded-push .npz/.csv/.h5 or MIT .h5")
    ap.add_argument("--bag", type=Path, action="append", default=None,
                    help="a ROS 2 bag (directory, .db3 or .mcap) holding one push; repeatable")
    ap.add_argument("--outline", type=Path, default=None,
                    help="(K, 2) outline .npy, m (default: the one the recordings carry)")
    ap.add_argument("--outline-yaw", type=float, default=0.0,
                    help="rotation of --outline into the object frame, degrees")
    ap.add_argument("--mass", type=float, default=None, help="known mass, kg")
    ap.add_argument("--thickness", type=float, default=None,
                    help="plate thickness, m (default: the recordings', else 13 mm)")
    ap.add_argument("--tip-height", type=float, default=None,
                    help="tip contact height above the table, m (default: measured from a "
                         "recorded tip z and table height, else half the thickness)")
    ap.add_argument("--tip-radius", type=float, default=None,
                    help="tip radius, m (default: the recordings', else 4.76 mm)")
    ap.add_argument("--table-z", type=float, default=None,
                    help="height of the table in the world frame, m (for the tip height)")
    ros = ap.add_argument_group("ROS 2 bags")
    ros.add_argument("--force-topic", help="geometry_msgs/WrenchStamped topic of the tip force")
    ros.add_argument("--pose-topic", help="PoseStamped, TransformStamped or TFMessage topic "
                                          "of the tracked object point")
    ros.add_argument("--tip-topic", help="topic of the tip centre (default: the pose topic, "
                                         "when that is a TF topic)")
    ros.add_argument("--world-frame", default=None,
                     help="frame the streams must be expressed in (bags: default 'world'; "
                          "files: checked when they record it)")
    ros.add_argument("--object-frame", default=None, help="the tracked point's frame")
    ros.add_argument("--tip-frame", default=None, help="the tip's frame (TF topics)")
    ros.add_argument("--force-sign", choices=FORCE_SIGNS, default="object",
                     help="the wrench is the force on the object, or on the sensor (minus it)")
    ros.add_argument("--clock", choices=CLOCKS, default="header",
                     help="time stamps: the messages' headers, or the bag's log times")
    ap.add_argument("--json", type=Path, required=True, help="output JSON")
    ap.add_argument("--png", type=Path, default=None,
                    help="outline figure (default OUT.png)")
    ap.add_argument("--intervals-png", type=Path, default=None,
                    help="per-push intervals figure (default OUT_pushes.png)")
    ap.add_argument("--particles", type=int, default=512)
    ap.add_argument("--instants", type=int, default=5, help="observations per push")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--level", type=float, default=0.95)
    ap.add_argument("--no-per-push", action="store_true", help="skip the per-push fits")
    ap.add_argument("--per-push-particles", type=int, default=None,
                    help="particles of each per-push fit (default: --particles)")
    ap.add_argument("--contact-model", choices=("normal", "force"), default="normal",
                    help="contact point: outline point nearest the tip (normal) or the tip "
                         "centre moved by the tip radius along the force (force)")
    ap.add_argument("--force-rel-std", type=float, default=LiftConfig.force_rel_std,
                    help="relative force error for friction varying within and between "
                         "pushes (one mu is fitted for all of them), along the force")
    ap.add_argument("--force-perp-rel-std", type=float, default=None,
                    help="relative force error across the force's direction (default: the "
                         "same as --force-rel-std, an isotropic error)")
    ap.add_argument("--verbose", action="store_true", help="print every joint update")
    args = ap.parse_args(argv)
    if not args.files and not args.bag:
        ap.error("give recordings (FILE ...) or --bag BAG")
    return args


def _check_outputs(args: argparse.Namespace) -> tuple[Path, Path]:
    """The two PNG paths; ValueError (before any fit) for an output that cannot be written."""
    png = args.png or args.json.with_suffix(".png")
    pushes_png = args.intervals_png or args.json.with_name(args.json.stem + "_pushes.png")
    for p in (args.json, png, pushes_png):
        if not p.parent.is_dir():
            raise ValueError(f"fit_log: the folder of {p} does not exist")
    if len({args.json.resolve(), png.resolve(), pushes_png.resolve()}) < 3:
        raise ValueError("fit_log: --json, --png and --intervals-png must be three files")
    return png, pushes_png


def main(argv: list[str] | None = None) -> dict:
    """Run the fit; returns what it writes to the JSON file."""
    args = parse_args(argv)
    if args.mass is not None and not args.mass > 0:
        raise ValueError(f"--mass must be positive, got {args.mass}")
    png, pushes_png = _check_outputs(args)
    sources = read_sources(args)
    if all(s.recording is None for s in sources):
        raise ValueError("fit_log: no push could be read: " +
                         "; ".join(f"{s.path.name}: {s.reason}" for s in sources))
    plate, plate_record = plate_of(args, sources)
    cfg = LiftConfig(n_instants=args.instants, contact_model=args.contact_model,
                     force_rel_std=args.force_rel_std,
                     force_perp_rel_std=args.force_perp_rel_std)
    prior = build_prior(plate, args.mass)
    pushes = load_pushes(sources, plate, cfg)
    all_obs = [o for p in pushes for o in p.obs]
    if not all_obs:
        raise ValueError("fit_log: no push gave an observation: " +
                         "; ".join(f"{p.path.name}: {p.reason}" for p in pushes))
    print(f"joint fit: {len(all_obs)} observations, {args.particles} particles", flush=True)
    filt, skipped = run_filter(all_obs, prior, args.particles, args.seed, args.verbose,
                               args.level)
    iv, com = summarise(filt, args.mass is not None, args.level)
    joint_iv, _ = summarise(filt, args.mass is not None, args.level, joint=True)
    _, centroid = polygon_area_centroid(plate.outline)

    per_push: dict[str, dict[str, list[float]]] = {}
    records = []
    for k, p in enumerate(pushes):
        rec: dict = {"file": p.path.name, "observations": len(p.obs)}
        if p.reason:
            rec["skipped"] = p.reason
        elif not args.no_per_push:
            print(f"per-push fit {k + 1}/{len(pushes)}: {p.path.name}", flush=True)
            f1, sk = run_filter(p.obs, prior, args.per_push_particles or args.particles,
                                args.seed + 1 + k, level=args.level)
            per_push[p.path.name], _ = summarise(f1, args.mass is not None, args.level)
            rec["intervals"] = per_push[p.path.name]
            if sk:
                rec["skipped_updates"] = sk
        records.append(rec)

    fric = "mu" if args.mass is not None else "mu_m"
    out = {
        "friction_key": fric,
        "intervals": iv,
        "joint_intervals": joint_iv,
        "level": args.level,
        "truth_proxy": {"centroid": centroid.tolist(), "com_z": plate.com_z},
        "outline_offset": outline_offset(pushes, plate, cfg),
        "width_budget": width_budget(filt, iv, args.level),
        "pushes": records,
        "disagree": disagreements(per_push, fric),
        "skipped_updates": skipped,
        "diagnostics": filt.diagnostics(),
        "n_observations": len(all_obs),
        "plate": plate_record,
    }
    text = json.dumps(out, indent=1, default=float)
    fitted = [(p.path.name, p.obs) for p in pushes if p.obs]
    outline_figure(png, plate.outline, fitted, com, iv, centroid)
    push_intervals_figure(pushes_png, [n for n, _ in fitted], per_push, iv, fric, centroid)
    atomic_write(args.json, text)

    print(f"{len(all_obs)} observations from "
          f"{sum(1 for p in pushes if p.obs)} of {len(pushes)} pushes")
    for key in ("com_x", "com_y", fric):
        lo, hi = iv[key]
        scale, unit = (1e3, "mm") if key.startswith("com") else (1.0, "")
        print(f"  {key:6s} [{lo * scale:8.3f}, {hi * scale:8.3f}] {unit}")
    print(f"  outline centroid ({centroid[0] * 1e3:.2f}, {centroid[1] * 1e3:.2f}) mm")
    for rec in records:
        if "skipped" in rec:
            print(f"  skipped {rec['file']}: {rec['skipped']}")
    for d in out["disagree"]:
        print(f"  disagree on {d['parameter']}: {d['pushes'][0]} vs {d['pushes'][1]}")
    print(f"wrote {args.json}, {png} and {pushes_png}")
    return out


if __name__ == "__main__":
    main()
