"""training.runner: the sweep runner behind training.evaluate and benchmarks.env_coverage.

Oracles: the episode function called directly (rows, order), byte comparison of the stored
files and of results.csv between an uninterrupted local run, a run interrupted by SIGINT and
resumed, and the Ray backend; the progress bar read from the command's stderr.
"""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import time
from dataclasses import dataclass

import pytest
import test_training_evaluate

from training import evaluate as ev
from training import results_io
from training.runner import Backend, EpisodeFailed, run_episodes

TESTS = pathlib.Path(__file__).resolve().parent
ROOT = TESTS.parent
SLOW = "test_training_runner:make_slow_env"
STEP_SECONDS_VAR = "POKE_TEST_STEP_SECONDS"
"""Seconds each step of the slow env sleeps (0 when unset). The interrupted command line sets
1 s: a 4-step episode then takes 4 s of wall time, whatever the load, and the run cannot end
before the interrupt; the in-process runs (reference, resume) leave it unset and run fast."""


def make_slow_env(object_name: str, *, n_particles: int, experiments: int):
    """The fake env of test_training_evaluate, each step sleeping ``$POKE_TEST_STEP_SECONDS``
    (time to interrupt)."""
    env = test_training_evaluate.FakePokeEnv(object_name, experiments)
    step = env.step
    seconds = float(os.environ.get(STEP_SECONDS_VAR, "0"))

    def slow_step(action):
        time.sleep(seconds)
        return step(action)

    env.step = slow_step
    return env


@dataclass(frozen=True)
class Square:
    """A minimal spec: rows of one integer's powers."""

    x: int
    fail: bool = False

    @property
    def name(self) -> str:
        return f"sq{self.x}"

    def key(self) -> dict:
        return {"x": self.x}


def square_rows(spec: Square) -> list[dict]:
    if spec.fail:
        raise RuntimeError(f"no square for {spec.x}")
    return [{"x": spec.x, "power": p, "value": float(spec.x) ** p / 3.0} for p in range(3)]


def bad_rows(spec: Square) -> object:
    return {"x": spec.x}


def test_rows_come_back_in_spec_order_and_equal_the_function(tmp_path) -> None:
    specs = [Square(x) for x in (5, 2, 9, 1)]
    seen: list[str] = []
    got = run_episodes(square_rows, specs, tmp_path, Backend("local", 1), progress=False,
                       on_result=lambda s, rows: seen.append(s.name))
    assert got == [square_rows(s) for s in specs]
    assert seen == [s.name for s in specs]  # inline: in order (the pool: test below)
    for s in specs:
        doc = json.loads((tmp_path / f"{s.name}.json").read_text())
        assert doc["key"] == {"x": s.x} and doc["rows"] == square_rows(s)
    # a rerun reads the store: nothing runs, the same rows come back
    seen.clear()
    again = run_episodes(square_rows, specs, tmp_path, progress=False,
                         on_result=lambda s, rows: seen.append(s.name))
    assert again == got and seen == []


def test_without_a_store_nothing_is_written(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert run_episodes(square_rows, [Square(3)], None, progress=False) == [square_rows(
        Square(3))]
    assert list(tmp_path.iterdir()) == []


def test_failures_and_bad_input_are_named(tmp_path) -> None:
    with pytest.raises(EpisodeFailed, match=r"sq7 failed.*no square for 7"):
        run_episodes(square_rows, [Square(1), Square(7, fail=True), Square(2)], tmp_path,
                     progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sq1.json"]  # inline, in order
    with pytest.raises(EpisodeFailed, match="sq4.*non-empty list of dicts"):
        run_episodes(bad_rows, [Square(4)], tmp_path, progress=False)
    with pytest.raises(ValueError, match="unique"):
        run_episodes(square_rows, [Square(1), Square(1)], tmp_path, progress=False)
    for backend, match in ((Backend("slurm"), "backend"), (Backend("local", 0), "workers"),
                           (Backend("local", 2, "auto"), "ray backend")):
        with pytest.raises(ValueError, match=match):
            run_episodes(square_rows, [Square(1)], tmp_path, backend, progress=False)


def _slow_cfg(out: pathlib.Path, **kw) -> ev.EvalConfig:
    return test_training_evaluate._cfg(out, env_factory=SLOW, **kw)


def _stored(out: pathlib.Path) -> list[pathlib.Path]:
    """The stored episode files (not a temporary file being written, ``.<name>...``)."""
    return sorted(p for p in (out / "episodes").glob("*.json") if not p.name.startswith("."))


def _interrupt_cli(out: pathlib.Path, backend: str, after: int) -> str:
    """Run the command line in a subprocess, SIGINT it once ``after`` episodes are stored;
    returns its stderr."""
    cfg = _slow_cfg(out)
    cmd = [sys.executable, "-m", "training.evaluate", "--agents", ",".join(cfg.agents),
           "--objects", ",".join(cfg.objects), "--episodes", str(cfg.episodes),
           "--experiments", str(cfg.experiments), "--seed", str(cfg.seed),
           "--n-particles", str(cfg.n_particles), "--n-boot", str(cfg.n_boot),
           "--env-factory", SLOW, "--out", str(out), "--no-plots", "--backend", backend,
           "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(ROOT)]),
           STEP_SECONDS_VAR: "1.0"}
    # a job started in the background of a shell inherits SIGINT ignored: the child restores
    # the default handler, so the interrupt below reaches the run
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while len(_stored(out)) < after:
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        assert time.monotonic() < deadline, "the run stored no episodes in 180 s"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0, "the run finished before it was interrupted"
    return err


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_interrupted_run_resumes_to_the_same_results_csv(tmp_path, backend, monkeypatch
                                                         ) -> None:
    """Local and Ray: interrupted after some episodes, rerun, byte-identical results.csv
    (the Ray case's reference is the local run, so this also compares the backends)."""
    ref = tmp_path / "reference"
    ev.evaluate(_slow_cfg(ref))  # local, inline
    n_total = len(_slow_cfg(ref).tasks())
    out = tmp_path / backend
    err = _interrupt_cli(out, backend, after=3)
    stored = _stored(out)
    assert 3 <= len(stored) < n_total
    assert not (out / "results.csv").exists()
    assert [p for p in out.rglob("*") if p.name.startswith(".")] == []  # no temporary files
    assert "evaluate:" in err and "episode" in err  # the progress bar
    for p in stored:  # what was stored before the interruption is the reference's episode
        assert p.read_bytes() == (ref / "episodes" / p.name).read_bytes()
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(TESTS), str(ROOT)]))  # ray workers
    ev.evaluate(_slow_cfg(out, backend=backend, workers=2 if backend == "ray" else 1))
    assert (out / "results.csv").read_bytes() == (ref / "results.csv").read_bytes()
    assert (out / "summary.md").read_bytes() == (ref / "summary.md").read_bytes()
    assert len(_stored(out)) == n_total
    assert results_io.read_episode(stored[0], {}) is None  # keys are checked on resume
