"""Atomic writes: a reader sees the old file or the new one, never half of one.

Everything is first written to a temporary name in the target's own directory (so the final
rename stays on one file system), flushed to disk, then renamed over the target with
``os.replace`` (atomic on POSIX). On any exception, ``KeyboardInterrupt`` included, the
temporary file or directory is removed and the target is left as it was.
"""

from __future__ import annotations

import os
import pathlib
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[pathlib.Path]:
    """A temporary file name to write ``path``'s new content to; renamed over ``path`` when
    the block ends without an exception (mode 0644), deleted otherwise.

    The name keeps ``path``'s suffix, so writers that choose a format by the suffix (imageio,
    matplotlib) pick the right one.

    Parameters
    ----------
    path : the target file; its directory must exist.

    Yields
    ------
    The temporary path (an empty file exists there).
    """
    target = pathlib.Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                               suffix=f".tmp{target.suffix}")
    os.close(fd)
    tmp_path = pathlib.Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as fh:  # what the writer closed goes to disk first
            os.fsync(fh.fileno())
        os.chmod(tmp_path, 0o644)  # mkstemp makes 0600; results are meant to be shared
        os.replace(tmp_path, target)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def atomic_write(path: str | os.PathLike[str], data: bytes | str) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`).

    Parameters
    ----------
    path : target file; its directory must exist.
    data : bytes, or text (written as UTF-8).
    """
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_path(path) as tmp:
        tmp.write_bytes(raw)


@contextmanager
def atomic_directory(path: str | os.PathLike[str]) -> Iterator[pathlib.Path]:
    """A directory name (not yet created) to build a new directory at; renamed to ``path``
    when the block ends without an exception, removed with its content otherwise.

    Parameters
    ----------
    path : the target directory; it must not exist (nothing is overwritten), its parent must.

    Yields
    ------
    The path to create the directory at (inside a temporary sibling of ``path``).

    Raises
    ------
    FileExistsError
        If ``path`` exists already.
    """
    target = pathlib.Path(path)
    if target.exists():
        raise FileExistsError(f"{target} exists already; not overwriting it")
    holder = pathlib.Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.",
                                           suffix=".tmp"))
    try:
        inner = holder / target.name
        yield inner
        os.replace(inner, target)
    finally:
        shutil.rmtree(holder, ignore_errors=True)
