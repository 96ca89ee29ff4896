"""Run independent episodes on local processes or a Ray cluster, storing each as it finishes.

One runner serves every sweep (``training.evaluate``, ``benchmarks.env_coverage``, and any
study with the same shape): the caller gives a list of *episode specs* and a picklable
*episode function* that turns one spec into rows (a non-empty list of JSON-serialisable
dicts); :func:`run_episodes` runs the specs that are not stored yet, writes each finished
episode atomically to ``<store>/<spec.name>.json`` with the spec's key
(:func:`training.results_io.write_episode`), shows a progress bar, and returns every spec's
rows in the specs' order. A rerun with the same store skips every episode whose file holds an
equal key, so an interrupted sweep resumes where it stopped; the rows come back through the
same JSON round trip whether they were just computed or read from the store, so a resumed
sweep returns exactly what an uninterrupted one does.

Backends (:class:`Backend`):

- ``local``: ``workers`` processes of a ``ProcessPoolExecutor`` (spawn start method; each
  worker with one BLAS/OpenMP/numba thread unless the user set those variables); ``workers=1``
  runs inline, in order.
- ``ray``: every episode is one Ray task (``num_cpus=1``) on the cluster at ``address``, or on
  a local instance started for the sweep (``workers`` CPUs, or all cores) and shut down at its
  end; if Ray is already initialised (``ray.init`` by the caller) that instance is used and
  left running. Tasks return their rows to this process, which writes the store, so the
  workers need no shared file system. Needs the ``cluster`` extra
  (``pip install -e ".[cluster]"``); see ``docs/cluster.md``.

The episode function and the specs must be importable by the workers (module-level objects of
an installed package, or of a module on the driver's ``sys.path`` for local workers).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import os
import pathlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from tqdm import tqdm

from training import results_io

Row = dict[str, Any]
BACKENDS: tuple[str, ...] = ("local", "ray")
THREAD_VARS: tuple[str, ...] = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                                "NUMBA_NUM_THREADS")
"""Thread-count variables set to 1 for the workers (unless already set)."""


class EpisodeSpec(Protocol):
    """What :func:`run_episodes` needs of a spec (it must also be picklable)."""

    @property
    def name(self) -> str:
        """File stem of the stored episode, unique within a sweep (letters, digits, _.+-)."""
        ...

    def key(self) -> Mapping[str, Any]:
        """JSON-serialisable settings the episode's rows depend on (compared on resume)."""
        ...


S = TypeVar("S", bound=EpisodeSpec)
EpisodeFn = Callable[[S], list[Row]]


@dataclass(frozen=True)
class Backend:
    """Where the episodes run.

    Attributes
    ----------
    kind : ``"local"`` (processes on this machine) or ``"ray"`` (Ray tasks).
    workers : local: parallel processes (None = 1, inline); ray without ``address``: CPUs of
        the local instance (None = all cores); ignored with ``address``.
    address : ray only: the cluster to join (``"auto"``, ``"HEAD_IP:6379"``, ``"ray://..."``);
        None starts a local instance unless Ray is already initialised.
    """

    kind: str = "local"
    workers: int | None = None
    address: str | None = None

    def validate(self) -> None:
        """ValueError naming the first bad setting."""
        if self.kind not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.kind!r}")
        if self.workers is not None and int(self.workers) < 1:
            raise ValueError(f"workers must be at least 1, got {self.workers}")
        if self.address is not None and self.kind != "ray":
            raise ValueError(f"address {self.address!r} needs the ray backend")

    @classmethod
    def from_args(cls, ns: argparse.Namespace) -> Backend:
        """The backend of options added by :func:`add_backend_arguments`."""
        return cls(ns.backend, ns.workers, ns.address)


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """``--backend``, ``--workers`` and ``--address``: the options of every sweep command."""
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="where episodes run: local processes (default) or Ray tasks "
                             "(docs/cluster.md)")
    parser.add_argument("--workers", type=int, default=None,
                        help="local: parallel processes (default 1 = inline); ray without "
                             "--address: CPUs of the local Ray instance (default all cores)")
    parser.add_argument("--address", default=None,
                        help="ray: the cluster to join, e.g. auto or HEAD_IP:6379 (default: "
                             "start a local instance)")


class EpisodeFailed(RuntimeError):
    """An episode raised; the message names it (episodes already finished stay stored)."""


def _failed(spec: EpisodeSpec, exc: BaseException) -> EpisodeFailed:
    cause = getattr(exc, "cause", None) or exc  # a Ray task error wraps the worker's exception
    return EpisodeFailed(f"episode {spec.name} failed: {cause!r}")


def thread_env() -> dict[str, str]:
    """The workers' thread-count variables: the user's value, else ``"1"``."""
    return {k: os.environ.get(k, "1") for k in THREAD_VARS}


@contextlib.contextmanager
def single_threaded_children() -> Iterator[None]:
    """Processes spawned inside start with :func:`thread_env` (W workers on W cores, not
    W x cores threads); the parent's environment is restored on exit."""
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    os.environ.update(thread_env())
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _checked(spec: EpisodeSpec, rows: Any) -> list[Row]:
    """The rows after a JSON round trip (what a reader of the store gets)."""
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise EpisodeFailed(f"episode {spec.name}: the episode function must return a "
                            f"non-empty list of dicts, got {type(rows).__name__}")
    try:
        return json.loads(json.dumps(rows, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise EpisodeFailed(f"episode {spec.name}: rows are not finite JSON: {exc}") from exc


def run_episodes(fn: EpisodeFn, specs: Sequence[S], store: str | os.PathLike[str] | None,
                 backend: Backend | None = None, *, progress: bool = True,
                 desc: str = "episodes",
                 on_result: Callable[[S, list[Row]], None] | None = None) -> list[list[Row]]:
    """Run (or resume) a sweep of independent episodes.

    Parameters
    ----------
    fn : picklable ``fn(spec) -> rows``; rows a non-empty list of dicts of JSON scalars
        (finite floats, ints, strings, bools, None) or nested lists/dicts of them.
    specs : the episodes, each with a unique ``name`` and a ``key()`` (:class:`EpisodeSpec`).
    store : directory of the episode files (created), or None for no store (no resume).
    backend : :class:`Backend` (default: local, inline).
    progress : show a tqdm bar over all specs (stored ones count as done).
    desc : the bar's label.
    on_result : called in this process as ``on_result(spec, rows)`` for each episode run now,
        in the order they finish.

    Returns
    -------
    list of rows per spec, in the order of ``specs``.

    Raises
    ------
    ValueError
        For repeated or unsafe names and bad backend settings.
    EpisodeFailed
        When an episode raises or returns bad rows (the others already finished are stored).
    ImportError
        For the ray backend without Ray installed.
    """
    backend = backend or Backend()
    backend.validate()
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError("episode names must be unique within a sweep")
    files = {n: results_io.episode_file(store, n) for n in names} if store is not None else {}
    if store is not None:
        pathlib.Path(store).mkdir(parents=True, exist_ok=True)
    results: dict[str, list[Row]] = {}
    for s in specs:
        stored = results_io.read_episode(files[s.name], s.key()) if files else None
        if stored is not None:
            results[s.name] = stored
    pending = [s for s in specs if s.name not in results]

    def finished(spec: S, rows: Any) -> None:
        rows = _checked(spec, rows)
        if files:
            results_io.write_episode(files[spec.name], spec.key(), rows)
        results[spec.name] = rows
        if on_result is not None:
            on_result(spec, rows)

    bar = tqdm(total=len(specs), initial=len(specs) - len(pending), unit="episode", desc=desc,
               disable=not progress)
    try:
        if backend.kind == "ray":
            _run_ray(fn, pending, backend, finished, bar)
        else:
            _run_local(fn, pending, backend.workers or 1, finished, bar)
    finally:
        bar.close()
    return [results[n] for n in names]


Done = Callable[[Any, Any], None]


def _run_local(fn: EpisodeFn, pending: Sequence[Any], workers: int, finished: Done,
               bar: tqdm) -> None:
    if workers == 1 or len(pending) <= 1:
        for spec in pending:
            try:
                rows = fn(spec)
            except Exception as exc:
                raise _failed(spec, exc) from exc
            finished(spec, rows)
            bar.update()
        return
    ctx = multiprocessing.get_context("spawn")
    with single_threaded_children(), ProcessPoolExecutor(
            max_workers=min(workers, len(pending)), mp_context=ctx) as pool:
        futures = {pool.submit(fn, s): s for s in pending}
        remaining = set(futures)
        try:
            while remaining:
                done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                for f in done:
                    exc = f.exception()
                    if exc is not None:
                        raise _failed(futures[f], exc) from exc
                    finished(futures[f], f.result())
                    bar.update()
        finally:
            for f in remaining:
                f.cancel()


def _call(fn: EpisodeFn, spec: Any) -> list[Row]:
    """The Ray task: one episode."""
    return fn(spec)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise ImportError("the ray backend needs Ray: pip install -e \".[cluster]\" "
                          "(see docs/cluster.md)") from exc
    return ray


def _run_ray(fn: EpisodeFn, pending: Sequence[Any], backend: Backend, finished: Done,
             bar: tqdm) -> None:
    if not pending:
        return
    ray = _import_ray()
    started = not ray.is_initialized()
    if started:
        kw: dict[str, Any] = {"include_dashboard": False,
                              "runtime_env": {"env_vars": thread_env()}}
        kw["address"] = backend.address or "local"  # "local": a new instance, never a
        if backend.address is None and backend.workers is not None:  # cluster started here
            kw["num_cpus"] = int(backend.workers)
        ray.init(**kw)
    remaining: list[Any] = []
    try:
        task = ray.remote(num_cpus=1)(_call)
        fn_ref = ray.put(fn)
        refs = {task.remote(fn_ref, s): s for s in pending}
        remaining = list(refs)
        while remaining:
            done, remaining = ray.wait(remaining, num_returns=1)
            for ref in done:
                try:
                    rows = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    raise _failed(refs[ref], exc) from exc
                finished(refs[ref], rows)
                bar.update()
    finally:
        if started:
            ray.shutdown()
        else:
            for ref in remaining:
                with contextlib.suppress(Exception):
                    ray.cancel(ref)
