"""benchmarks.calibration through the shared runner: the tables, the store, the resume."""

from __future__ import annotations

import json

import pytest

from benchmarks import calibration


def test_calibration_runs_stores_and_resumes(tmp_path, monkeypatch) -> None:
    out = tmp_path / "cal.json"
    argv = ["--env-episodes", "1", "--env-seed", "3", "--experiments", "2", "--particles",
            "32", "--synthetic-seeds", "1", "--observations", "4", "--synthetic-particles",
            "64", "--levels", "0.5", "0.8", "0.95", "--json", str(out), "--no-progress"]
    first = calibration.main(argv)
    stored = sorted(p.name for p in (tmp_path / "cal.runs").iterdir())
    assert stored == ["env-s3.json", "synthetic-s10000.json"]
    for study in ("env", "synthetic"):
        cov = first[study]["marginal"]["coverage"]
        assert set(cov) == {"0.5", "0.8", "0.95"}
        for lv in cov:  # one run: coverage is 0 or 1 per parameter
            assert all(v in (0.0, 1.0) for v in cov[lv].values())
    assert json.loads(out.read_text())["levels"] == [0.5, 0.8, 0.95]

    def refuse(spec):  # a resumed sweep runs nothing
        raise AssertionError(f"{spec.name} ran again")

    monkeypatch.setattr(calibration, "calibration_run", refuse)
    again = calibration.main(argv)
    assert again["env"] == first["env"] and again["synthetic"] == first["synthetic"]


def test_calibration_refuses_levels_without_the_targets(tmp_path) -> None:
    with pytest.raises(SystemExit):
        calibration.main(["--levels", "0.5", "--json", str(tmp_path / "x.json")])


def test_glue_pairs_parse_and_an_infinite_value_stores_as_json():
    import json

    from benchmarks.calibration import CalibrationRun
    from benchmarks.coverage import parse_glue

    glue = parse_glue(["d2_cap=inf", "force_floor=0.05"])
    assert glue == {"d2_cap": float("inf"), "force_floor": 0.05}
    run = CalibrationRun("env", 0, 20, 128, (0.8, 0.95), tuple(sorted(glue.items())))
    key = json.loads(json.dumps(run.key(), allow_nan=False))  # the store's writer refuses NaN
    assert key["glue"] == {"d2_cap": "inf", "force_floor": 0.05}
    for bad in ("bogus", "=1", "d2_cap=big"):
        with pytest.raises(ValueError, match="KEY=NUMBER"):
            parse_glue([bad])
