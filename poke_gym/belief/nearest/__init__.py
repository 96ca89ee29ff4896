"""Nearest-point solvers: the squared Mahalanobis distance from a point to a hull or a cone.

The public functions are :func:`hull_mahalanobis` and :func:`cone_mahalanobis`
(:mod:`~poke_gym.belief.nearest.distance`: validation, whitening, certified answers and their
fallbacks). Below them:

- :mod:`~poke_gym.belief.nearest.active_set`: the batched drivers and their tolerances;
- :mod:`~poke_gym.belief.nearest.simplex_jit`, :mod:`~poke_gym.belief.nearest.cone_jit`: the
  compiled Wolfe and Lawson-Hanson solvers (the cone one also holds the filter's fused kernel);
- :mod:`~poke_gym.belief.nearest.linalg_jit`: the compiled dense kernels they share;
- :mod:`~poke_gym.belief.nearest.history_jit`: the filter's moves scored against a whole
  stored history in one compiled call (it drives the cone solver's fused kernel);
- :mod:`~poke_gym.belief.nearest.qp_fallback`: piqp and scipy's NNLS for the cases the
  active sets do not certify.

numba caches a compiled function on disk and invalidates the cache only when the function's
own file changes, although the code of every kernel it calls from another file is compiled
into it (numba's documentation, "Notes on Caching"). :data:`_KERNEL_CALLS` lists which kernel
files call into which; on import a calling file older than a file it calls is given that
file's modification time, so its cache is rebuilt (make's rule; nothing happens where the
files cannot be changed, as in a read-only installation, whose files do not change either).
"""

from __future__ import annotations

import os
from pathlib import Path

_KERNEL_CALLS: dict[str, tuple[str, ...]] = {
    "simplex_jit.py": ("linalg_jit.py",),
    "cone_jit.py": ("linalg_jit.py",),
    "history_jit.py": ("linalg_jit.py", "cone_jit.py"),
}
"""Compiled-kernel file -> the kernel files whose functions it calls (tests check it)."""


def refresh_kernel_stamps(folder: Path, calls: dict[str, tuple[str, ...]]) -> list[str]:
    """Give every calling kernel file at least the modification time of the files it calls.

    Parameters
    ----------
    folder : the directory of the kernel files.
    calls : calling file -> called files (names in ``folder``).

    Returns
    -------
    The calling files whose modification time was moved forward (empty when the files cannot
    be changed).
    """
    touched = []
    for caller, callees in calls.items():
        try:
            newest = max(os.stat(folder / name).st_mtime_ns for name in callees)
            st = os.stat(folder / caller)
            if st.st_mtime_ns < newest:
                os.utime(folder / caller, ns=(st.st_atime_ns, newest))
                touched.append(caller)
        except OSError:
            continue
    return touched


refresh_kernel_stamps(Path(__file__).parent, _KERNEL_CALLS)

from poke_gym.belief.nearest.distance import cone_mahalanobis, hull_mahalanobis  # noqa: E402

__all__ = ["cone_mahalanobis", "hull_mahalanobis", "refresh_kernel_stamps"]
