"""The env-step benchmark's bookkeeping (benchmarks.bench_env_step) on synthetic times: the
growth figure, the median over runs and the atomic JSON file (nothing is timed here)."""

from __future__ import annotations

import json
import math

import numpy as np

from benchmarks.bench_env_step import growth_of, median_of, write_json


def test_growth_is_late_mean_over_early_mean_on_the_chosen_clock():
    t = np.ones((60, 2))
    t[50:60, 1] = 3.0  # cpu column: experiments 51-60 take three times as long
    t[:10, 0] = 2.0  # wall column: the first ten take twice as long
    assert growth_of(t, 1) == 3.0 and growth_of(t, 0) == 0.5
    long = np.vstack([t, np.full((20, 2), 100.0)])  # experiments after 60 are not counted
    assert growth_of(long, 1) == 3.0
    short = np.ones((30, 2))
    short[-10:] = 1.5  # fewer than 60: the last ten over the first ten
    assert growth_of(short, 0) == 1.5
    assert math.isnan(growth_of(np.ones((19, 2)), 0))


def test_median_over_runs_ignores_nan_unless_all_are():
    runs = [{"64": {"ratio": r, "growth": g}} for r, g in ((3.0, float("nan")), (1.0, 2.0),
                                                            (2.0, 4.0))]
    assert median_of(runs) == {"64": {"ratio": 2.0, "growth": 3.0}}
    assert math.isnan(median_of(runs[:1])["64"]["growth"])


def test_json_is_written_whole_and_leaves_no_temporary_file(tmp_path):
    figures = {"64": {"ratio": 2.5, "steps_per_s": 8.0, "growth": 1.1}}
    out = tmp_path / "bench.json"
    out.write_text("old")
    write_json(str(out), figures)
    assert json.loads(out.read_text()) == figures
    assert [p.name for p in tmp_path.iterdir()] == ["bench.json"]
