"""training.fit_log's inputs: the plate read from recordings or declared, every bad input
named before any fit runs (and nothing written)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from poke_gym.logs.recording_io import write_recording
from tests.test_logs_recording import synthetic
from training.fit_log import main, parse_args
from training.fit_log_inputs import plate_of, read_sources


def _args(tmp_path: Path, *extra: str) -> list[str]:
    return ["--json", str(tmp_path / "fit.json"), *extra]


def test_plate_read_from_the_recordings_unless_declared(tmp_path: Path) -> None:
    rec = synthetic()
    f = write_recording(rec, tmp_path / "a.npz")
    args = parse_args(_args(tmp_path, str(f)))
    plate, record = plate_of(args, read_sources(args))
    assert plate.thickness == pytest.approx(0.02) and plate.tip_radius == 0.008
    assert plate.tip_height == pytest.approx(0.011, abs=1e-4)  # measured: tip z - table z
    assert record["from"] == {"outline": "recorded", "thickness": "recorded",
                              "tip_radius": "recorded", "tip_height": "measured"}
    np.testing.assert_allclose(np.sort(plate.outline, axis=0),
                               np.sort(rec.object_outline(), axis=0))
    args = parse_args(_args(tmp_path, str(f), "--thickness", "0.03", "--tip-height", "0.01",
                            "--table-z", "0.001"))
    plate, record = plate_of(args, read_sources(args))
    assert (plate.thickness, plate.tip_height) == (0.03, 0.01)
    args = parse_args(_args(tmp_path, str(f), "--table-z", "0.001"))
    assert plate_of(args, read_sources(args))[0].tip_height == pytest.approx(0.010, abs=1e-4)


def test_bad_inputs_named_before_any_fit(tmp_path: Path) -> None:
    rec = synthetic()
    a = write_recording(rec, tmp_path / "a.npz")
    b = write_recording(replace(rec, mesh=rec.mesh * 1.1), tmp_path / "b.npz")
    bare = write_recording(replace(rec, mesh=None), tmp_path / "bare.npz")
    with pytest.raises(ValueError, match="different outlines; declare one"):
        main(_args(tmp_path, str(a), str(b)))
    with pytest.raises(ValueError, match="no outline: give --outline"):
        main(_args(tmp_path, str(bare)))
    with pytest.raises(ValueError, match="--bag needs --force-topic and --pose-topic"):
        main(_args(tmp_path, "--bag", str(tmp_path)))
    with pytest.raises(ValueError, match="does not exist"):
        main(["--json", str(tmp_path / "no" / "fit.json"), str(a)])
    with pytest.raises(ValueError, match="--mass must be positive"):
        main(_args(tmp_path, str(a), "--mass", "-1"))
    with pytest.raises(SystemExit):  # argparse: nothing to fit
        parse_args(_args(tmp_path))
    with pytest.raises(ValueError, match="no push could be read.*a.npz: refused: its "
                                         "world frame is 'world', but 'map' was declared"):
        main(_args(tmp_path, str(a), "--world-frame", "map"))
    assert not (tmp_path / "fit.json").exists() and not (tmp_path / "fit.png").exists()
