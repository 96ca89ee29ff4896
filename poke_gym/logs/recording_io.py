"""Recorded pushes in files: NPZ, CSV and HDF5 (read and written), MIT HDF5 (read).

Every file holds one :class:`~poke_gym.logs.recording.RecordedPush`, laid out as follows
(docs/recorded_push.md has the full description):

- **NPZ**: arrays ``tip``, ``force``, ``pose`` (the streams, with the columns of
  :data:`~poke_gym.logs.recording.COLUMNS`), optional ``outline`` and ``mesh``, and ``meta``,
  a JSON string with ``format``, ``version`` and the optional scalars and frame names.
- **HDF5**: datasets of the same names; ``format``, ``version`` and the scalars as attributes
  of the root. A file holding ``tip_pose``, ``object_pose`` and ``ft_wrench`` instead is an
  MIT pushing-dataset file and is read by :func:`poke_gym.logs.mit_push.read_push`.
- **CSV**: one table on one time column ``t``, plus ``tip_x, tip_y [, tip_z]``,
  ``force_x, force_y [, force_z]`` and ``pose_x, pose_y, pose_yaw`` or
  ``pose_x, pose_y, pose_z, pose_qw, pose_qx, pose_qy, pose_qz``. A row holds the samples of
  the streams stamped at its ``t``; a stream's cells are empty in rows where it has no
  sample (streams at different rates share one file). Lines before the header starting with
  ``#`` hold the format's name and version, then the metadata as one JSON object (outline
  and mesh as lists of points).

Floats are written in their shortest exact form, so a file read back gives the same bits.
Writes are atomic (:mod:`poke_gym.atomic`).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from poke_gym.atomic import atomic_path, atomic_write
from poke_gym.logs.recording import COLUMNS, FORMAT_VERSION, STREAM_NAMES, RecordedPush

FORMAT_NAME = "poke-gym recorded push"
SUFFIXES: tuple[str, ...] = (".npz", ".csv", ".h5", ".hdf5")
_SCALARS = ("world_frame", "object_frame", "table_z", "tip_radius", "thickness")
_ARRAYS = ("outline", "mesh")
_MIT_STREAMS = ("tip_pose", "object_pose", "ft_wrench")
_CSV_PREFIX = {"tip": "tip_", "force": "force_", "pose": "pose_"}


def _meta(rec: RecordedPush) -> dict[str, Any]:
    out: dict[str, Any] = {"format": FORMAT_NAME, "version": FORMAT_VERSION}
    for k in _SCALARS:
        v = getattr(rec, k)
        if v not in (None, ""):
            out[k] = v
    return out


def _from_meta(source: str, meta: dict[str, Any], arrays: dict[str, Any]) -> RecordedPush:
    """A recording from its metadata and arrays; ValueError for unknown or missing keys."""
    if meta.get("format") != FORMAT_NAME:
        raise ValueError(f"{source}: not a {FORMAT_NAME} file (format {meta.get('format')!r})")
    if meta.get("version") != FORMAT_VERSION:
        raise ValueError(f"{source}: format version {meta.get('version')!r} is not supported "
                         f"(this reader reads version {FORMAT_VERSION})")
    unknown = sorted(set(meta) - {"format", "version", *_SCALARS, *_ARRAYS})
    if unknown:
        raise ValueError(f"{source}: unknown metadata {', '.join(unknown)} (known: "
                         f"{', '.join(_SCALARS + _ARRAYS)})")
    missing = [k for k in STREAM_NAMES if arrays.get(k) is None]
    if missing:
        raise ValueError(f"{source}: stream(s) {', '.join(missing)} missing")
    kwargs = {k: meta[k] for k in _SCALARS if k in meta}
    for k in _ARRAYS:
        v = arrays.get(k, meta.get(k))
        if v is not None:
            kwargs[k] = v
    return RecordedPush(source=source, **{k: arrays[k] for k in STREAM_NAMES}, **kwargs)


# --------------------------------------------------------------------------------------- NPZ
def _write_npz(rec: RecordedPush, path: Path) -> None:
    arrays: dict[str, NDArray[Any]] = {k: getattr(rec, k) for k in STREAM_NAMES}
    arrays.update({k: getattr(rec, k) for k in _ARRAYS if getattr(rec, k) is not None})
    arrays["meta"] = np.array(json.dumps(_meta(rec)))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write(path, buf.getvalue())


def _read_npz(path: Path) -> RecordedPush:
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as err:
        raise ValueError(f"{path.name}: cannot be read as NPZ ({err})") from None
    known = {"meta", *STREAM_NAMES, *_ARRAYS}
    unknown = sorted(set(arrays) - known)
    if unknown:
        raise ValueError(f"{path.name}: unknown array(s) {', '.join(unknown)} (known: "
                         f"{', '.join(sorted(known))})")
    if "meta" not in arrays:
        raise ValueError(f"{path.name}: no 'meta' array: not a {FORMAT_NAME} file")
    return _from_meta(path.name, _json(path.name, str(arrays.pop("meta"))), arrays)


def _json(source: str, text: str) -> dict[str, Any]:
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{source}: metadata is not valid JSON ({err})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{source}: metadata must be a JSON object")
    return meta


# -------------------------------------------------------------------------------------- HDF5
def _write_h5(rec: RecordedPush, path: Path) -> None:
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        for k in (*STREAM_NAMES, *_ARRAYS):
            if getattr(rec, k) is not None:
                f[k] = getattr(rec, k)
        for k, v in _meta(rec).items():
            f.attrs[k] = v


def _read_h5(path: Path) -> RecordedPush:
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise ValueError(f"{path.name}: cannot be opened as HDF5 ({err})") from None
    with f:
        if any(k in f for k in _MIT_STREAMS):
            mit = True
        else:
            mit = False
            arrays = {k: f[k][()] for k in f}
            meta = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
            meta = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in meta.items()}
    if mit:
        from poke_gym.logs.mit_push import read_push

        return read_push(path).to_recording()
    unknown = sorted(set(arrays) - {*STREAM_NAMES, *_ARRAYS})
    if unknown:
        raise ValueError(f"{path.name}: unknown dataset(s) {', '.join(unknown)}")
    return _from_meta(path.name, meta, arrays)


# --------------------------------------------------------------------------------------- CSV
def csv_columns(stream: str, width: int) -> list[str]:
    """The CSV column names of a stream with ``width`` columns (``t`` excluded)."""
    names = COLUMNS[stream][width][1:]
    return [_CSV_PREFIX[stream] + n.lstrip("f") if stream == "force" else _CSV_PREFIX[stream] + n
            for n in names]


def _write_csv(rec: RecordedPush, path: Path) -> None:
    cols = {k: csv_columns(k, getattr(rec, k).shape[1]) for k in STREAM_NAMES}
    header = ["t"] + [c for k in STREAM_NAMES for c in cols[k]]
    rows: dict[float, list[dict[str, str]]] = {}
    for k in STREAM_NAMES:
        for sample in getattr(rec, k):
            slots = rows.setdefault(float(sample[0]), [])
            row = next((r for r in slots if cols[k][0] not in r), None)
            if row is None:
                row = {}
                slots.append(row)
            row.update({c: repr(float(v)) for c, v in zip(cols[k], sample[1:], strict=True)})
    meta = _meta(rec)
    meta.pop("format")
    meta.pop("version")
    for k in _ARRAYS:
        if getattr(rec, k) is not None:
            meta[k] = [[float(v) for v in p] for p in getattr(rec, k)]
    out = io.StringIO()
    out.write(f"# {FORMAT_NAME}, version {FORMAT_VERSION}\n# {json.dumps(meta)}\n")
    w = csv.writer(out, lineterminator="\n")
    w.writerow(header)
    for t in sorted(rows):
        for r in rows[t]:
            w.writerow([repr(t)] + [r.get(c, "") for c in header[1:]])
    atomic_write(path, out.getvalue())


def _csv_layout(source: str, header: list[str]) -> dict[str, list[str]]:
    """The columns of each stream found in a CSV header."""
    if not header or header[0] != "t":
        raise ValueError(f"{source}: the CSV header must start with 't', got {header[:3]}")
    layout: dict[str, list[str]] = {}
    used = {"t"}
    for k in STREAM_NAMES:
        for width in sorted(COLUMNS[k], reverse=True):
            names = csv_columns(k, width)
            if all(n in header for n in names):
                layout[k] = names
                used.update(names)
                break
        else:
            options = " or ".join(", ".join(csv_columns(k, w)) for w in sorted(COLUMNS[k]))
            raise ValueError(f"{source}: stream {k!r}: the CSV header lacks its columns "
                             f"({options})")
    unknown = [c for c in header if c not in used]
    if unknown:
        raise ValueError(f"{source}: unknown CSV column(s) {', '.join(unknown)}")
    return layout


def _read_csv(path: Path) -> RecordedPush:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{path.name}: cannot be read as text ({err})") from None
    lines = text.splitlines()
    comments = []
    while lines and lines[0].startswith("#"):
        comments.append(lines.pop(0)[1:].strip())
    if not comments or not comments[0].startswith(FORMAT_NAME):
        raise ValueError(f"{path.name}: the first line must be '# {FORMAT_NAME}, version "
                         f"{FORMAT_VERSION}'")
    try:
        version = int(comments[0].rsplit("version", 1)[1])
    except (IndexError, ValueError):
        raise ValueError(f"{path.name}: no version in the first line {comments[0]!r}") from None
    meta = _json(path.name, comments[1]) if len(comments) > 1 else {}
    meta.update(format=FORMAT_NAME, version=version)
    reader = csv.reader(lines)
    header = next(reader, [])
    layout = _csv_layout(path.name, header)
    where = {c: j for j, c in enumerate(header)}
    data: dict[str, list[list[float]]] = {k: [] for k in STREAM_NAMES}
    for n, row in enumerate(reader, start=len(comments) + 2):
        if len(row) != len(header):
            raise ValueError(f"{path.name}: line {n} has {len(row)} cells, the header "
                             f"{len(header)}")
        t = _cell(path.name, n, "t", row[0])
        for k, names in layout.items():
            cells = [row[where[c]].strip() for c in names]
            filled = [c != "" for c in cells]
            if not any(filled):
                continue
            if not all(filled):
                empty = [c for c, f in zip(names, filled, strict=True) if not f]
                raise ValueError(f"{path.name}: line {n}: stream {k!r} has empty cell(s) "
                                 f"{', '.join(empty)} beside filled ones")
            data[k].append([t] + [_cell(path.name, n, c, v) for c, v in
                                  zip(names, cells, strict=True)])
    arrays = {k: np.array(v, dtype=np.float64).reshape(-1, len(layout[k]) + 1)
              for k, v in data.items()}
    return _from_meta(path.name, meta, arrays)


def _cell(source: str, line: int, column: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{source}: line {line}, column {column}: {text!r} is not a "
                         f"number") from None


# ------------------------------------------------------------------------------------ public
def write_recording(rec: RecordedPush, path: str | Path) -> Path:
    """Write a recording to ``path`` (``.npz``, ``.csv``, ``.h5`` or ``.hdf5``), atomically.

    Returns
    -------
    The path written.

    Raises
    ------
    ValueError
        For another suffix.
    """
    p = Path(path)
    writers = {".npz": _write_npz, ".csv": _write_csv, ".h5": _write_h5, ".hdf5": _write_h5}
    if p.suffix.lower() not in writers:
        raise ValueError(f"{p.name}: a recording is written as {', '.join(SUFFIXES)}")
    writers[p.suffix.lower()](rec, p)
    return p


def read_recording(path: str | Path) -> RecordedPush:
    """Read one recorded push from a file of :data:`SUFFIXES` (an MIT ``.h5`` file too).

    Raises
    ------
    ValueError
        Naming the file and the problem: an unknown suffix, a file that does not parse, a
        missing stream or column, an unknown key, a stream of the wrong shape (the streams'
        values are checked by :func:`poke_gym.logs.recording.planar_streams`).
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such file")
    readers = {".npz": _read_npz, ".csv": _read_csv, ".h5": _read_h5, ".hdf5": _read_h5}
    if p.suffix.lower() not in readers:
        raise ValueError(f"{p.name}: unknown recording type (expected {', '.join(SUFFIXES)})")
    return readers[p.suffix.lower()](p)
