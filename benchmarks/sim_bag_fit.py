"""A simulated push, recorded as a ROS 2 bag and fitted back: the bag reader's check on truth.

    python -m benchmarks.sim_bag_fit --out runs/sim_bag [--storage sqlite3 mcap]
        [--particles 128] [--per-push-particles 48] [--seed 0]

A two-part object (two 6 x 8 x 4 cm boxes side by side, 0.4 kg and 1.0 kg, mu 0.45; its COM
33 mm from the tracked marker on top of the lighter box) is pushed by four constant-speed
slides of :class:`~poke_gym.sim.PokeWorld` (``slide_accel = 0``, 8 cm at 5 cm/s, through the
centre at 0, 60, 120 and 180 degrees). Each push's noisy streams become a recording
(:func:`poke_gym.sim.export.recording_from_result`) and a bag per storage (sqlite3 with
``PoseStamped`` object and tip, MCAP with both on one ``tf2_msgs/TFMessage`` topic), which
``training.fit_log --bag`` fits with the mass known and the outline, thickness and table
height declared (a bag carries no shape). Printed: the 95% intervals of com_x, com_y and mu
against the truth, per storage. ``tests/test_logs_bag.py`` runs the same pushes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from poke_gym.logs.bag import POSE_TYPES, BagTopics
from poke_gym.logs.recording import RecordedPush

PUSHES = (1, 4, 7, 10)
"""Slides of the behaviour library at 0, 60, 120 and 180 degrees, through the centre."""
STORAGES = {
    "sqlite3": (BagTopics(force="/tip/wrench", pose="/object/pose", tip="/tip/pose",
                          object_frame="marker"), POSE_TYPES[0]),
    "mcap": (BagTopics(force="/tip/wrench", pose="/tf", object_frame="marker",
                       tip_frame="tip"), POSE_TYPES[2]),
}
"""Per storage the topics and the message type of the object (and tip) poses."""
THICKNESS = 0.04
"""The object's height, m."""


def simulated_pushes(seed: int = 0) -> tuple[list[RecordedPush], dict[str, float]]:
    """The four pushes as recordings, and the object's truth (``PokeWorld.truth``)."""
    from poke_gym.sim import Motion, PokeWorld
    from poke_gym.sim.export import recording_from_result
    from poke_gym.sim.parts import ObjectSpec, Part

    q = np.array([1.0, 0.0, 0.0, 0.0])
    half = np.array([0.03, 0.04, THICKNESS / 2])
    obj = ObjectSpec((Part("box", half, np.array([-0.01, 0.0, -THICKNESS / 2]), q, 0.4),
                      Part("box", half, np.array([0.05, 0.0, -THICKNESS / 2]), q, 1.0)),
                     mu=0.45, name="two_boxes")
    world = PokeWorld(obj, np.random.default_rng(seed),
                      motion=Motion(slide_accel=0.0, push_distance=0.08))
    recs = [recording_from_result(world.run_behaviour(a), obj, source=f"push{a}")
            for a in PUSHES]
    return recs, world.truth()


def fit_args(topics: BagTopics, bags: list[Path], outline: Path, mass: float,
             json_path: Path, particles: int = 128, per_push: int = 48) -> list[str]:
    """The ``training.fit_log`` command line of a set of bags."""
    args = ["--force-topic", topics.force, "--pose-topic", topics.pose,
            "--object-frame", topics.object_frame or "", "--mass", repr(mass),
            "--outline", str(outline), "--thickness", repr(THICKNESS), "--table-z", "0",
            "--particles", str(particles), "--per-push-particles", str(per_push),
            "--json", str(json_path)]
    if topics.tip:
        args += ["--tip-topic", topics.tip]
    if topics.tip_frame:
        args += ["--tip-frame", topics.tip_frame]
    for b in bags:
        args += ["--bag", str(b)]
    return args


def write_bags(recs: list[RecordedPush], folder: Path, storage: str) -> list[Path]:
    """One bag per push under ``folder`` (which must not hold them yet)."""
    from poke_gym.logs.bag_write import write_bag

    topics, kind = STORAGES[storage]
    return [write_bag(r, folder / f"{r.source}_{storage}", topics, pose_type=kind,
                      storage=storage) for r in recs]


def main(argv: list[str] | None = None) -> dict[str, dict]:
    from training.fit_log import main as fit_log

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for the bags and fits")
    ap.add_argument("--storage", nargs="+", choices=tuple(STORAGES), default=list(STORAGES))
    ap.add_argument("--particles", type=int, default=128)
    ap.add_argument("--per-push-particles", type=int, default=48)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    recs, truth = simulated_pushes(args.seed)
    outline = args.out / "outline.npy"
    np.save(outline, recs[0].object_outline())
    results = {}
    for storage in args.storage:
        bags = write_bags(recs, args.out, storage)
        out = fit_log(fit_args(STORAGES[storage][0], bags, outline, truth["mass"],
                               args.out / f"fit_{storage}.json", args.particles,
                               args.per_push_particles))
        results[storage] = out
        for key in ("com_x", "com_y", "mu"):
            lo, hi = out["intervals"][key]
            inside = "inside" if lo <= truth[key] <= hi else "OUTSIDE"
            print(f"{storage:7s} {key:5s} [{lo:.4f}, {hi:.4f}] truth {truth[key]:.4f} {inside}")
    return results


if __name__ == "__main__":
    main()
