"""Convert recordings into the recorded-push format, or into ROS 2 bags.

    python -m poke_gym.logs.convert --to {npz,csv,h5,sqlite3,mcap} --out-dir DIR FILE [FILE ...]

Each FILE (an MIT ``.h5`` file or a recorded-push ``.npz``/``.csv``/``.h5``) is read and written
to ``DIR/<stem>.<to>`` (a bag directory ``DIR/<stem>`` for ``sqlite3`` and ``mcap``, with the
force on ``/tip/wrench``, the object on ``/object/pose`` and the tip on ``/tip/pose``, all
``PoseStamped`` or ``WrenchStamped`` in frame ``world``). Files that cannot be read are
reported and skipped; every output is written atomically, and an existing output is never
overwritten.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from poke_gym.logs.recording_io import read_recording, write_recording

FORMATS: tuple[str, ...] = ("npz", "csv", "h5", "sqlite3", "mcap")
BAG_TOPICS = {"force": "/tip/wrench", "pose": "/object/pose", "tip": "/tip/pose"}
"""The topics :func:`main` writes bags with."""


def convert(path: Path, to: str, out_dir: Path) -> Path:
    """Convert one file; returns the output path.

    Raises
    ------
    ValueError
        If the input cannot be read, the format is unknown, or the output exists.
    """
    if to not in FORMATS:
        raise ValueError(f"convert: unknown format {to!r} (choose from {', '.join(FORMATS)})")
    rec = read_recording(path)
    stem = Path(path).stem
    if to in ("sqlite3", "mcap"):
        from poke_gym.logs.bag import BagTopics
        from poke_gym.logs.bag_write import write_bag

        target = out_dir / stem
        if target.exists():
            raise ValueError(f"convert: {target} exists already; not overwriting it")
        topics = BagTopics(**BAG_TOPICS, world_frame=rec.world_frame or "world")
        return write_bag(rec, target, topics, storage=to)
    target = out_dir / f"{stem}.{to}"
    if target.exists():
        raise ValueError(f"convert: {target} exists already; not overwriting it")
    return write_recording(rec, target)


def main(argv: list[str] | None = None) -> list[Path]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", type=Path)
    ap.add_argument("--to", choices=FORMATS, required=True)
    ap.add_argument("--out-dir", type=Path, required=True)
    args = ap.parse_args(argv)
    if not args.out_dir.is_dir():
        ap.error(f"--out-dir {args.out_dir} is not a folder")
    written = []
    for f in args.files:
        try:
            written.append(convert(f, args.to, args.out_dir))
            print(f"wrote {written[-1]}")
        except ValueError as err:
            print(f"skipped {f.name}: {err}")
    return written


if __name__ == "__main__":
    main()
