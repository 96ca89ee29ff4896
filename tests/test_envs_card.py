"""The env card agrees with the code: the observation table with the layout the vector is
assembled by (checked block by block on known inputs), the arguments table with the config."""

from __future__ import annotations

import dataclasses
import inspect
import pathlib

import numpy as np
import pytest

from poke_gym import PARAMETER_NAMES
from poke_gym.envs.card import arguments_table, observation_table
from poke_gym.envs.config import EnvConfig
from poke_gym.envs.poke_v0 import UnknownObjectPokeEnv
from poke_gym.envs.summary import LAYOUT, OBS_BOUND, OBS_SIZE, OBS_SLICES, Outcome, belief_vector
from poke_gym.geometry import GeometrySummary

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("where", ["env docstring", "docs/env.md"])
def test_tables_are_in_the_card_verbatim(where):
    text = (inspect.getdoc(UnknownObjectPokeEnv) if where == "env docstring"
            else (ROOT / "docs" / "env.md").read_text())
    assert observation_table() in text, f"{where}: run python -m poke_gym.envs.card"
    assert arguments_table() in text, f"{where}: run python -m poke_gym.envs.card"


def test_layout_covers_the_vector_once():
    starts = [OBS_SLICES[b.name].start for b in LAYOUT]
    stops = [OBS_SLICES[b.name].stop for b in LAYOUT]
    assert starts[0] == 0 and stops[-1] == OBS_SIZE == 60
    assert starts[1:] == stops[:-1]
    assert len({b.name for b in LAYOUT}) == len(LAYOUT)
    # the table's index column: one row per block, "a:b" or "a"
    rows = observation_table().splitlines()[2:]
    assert [r.split(" | ")[0].strip("| ") for r in rows] == [
        f"{a}:{b}" if b - a > 1 else f"{a}" for a, b in zip(starts, stops, strict=True)]


def test_arguments_table_lists_every_field():
    names = [f.name for f in dataclasses.fields(EnvConfig)]
    rows = arguments_table().splitlines()[2:]
    assert [r.split("`")[1] for r in rows] == names
    assert set(inspect.signature(EnvConfig).parameters) == set(names)


def test_each_block_holds_what_the_layout_says():
    """belief_vector on inputs whose every block is known, read back through OBS_SLICES."""
    rng = np.random.default_rng(0)
    n = len(PARAMETER_NAMES)
    sup = np.column_stack([rng.uniform(0, 1, n), rng.uniform(2, 3, n)])
    lo = sup[:, 0] + rng.uniform(0, 0.5, n)
    hi = sup[:, 1] - rng.uniform(0, 0.5, n)
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    extra = rng.normal(size=(4, 3))
    dirs = np.vstack([extra / np.linalg.norm(extra, axis=1, keepdims=True), axes])
    outer = rng.uniform(0.02, 0.2, len(dirs))
    inner = np.where(np.arange(len(dirs)) % 2 == 0, 0.01, -np.inf)
    geom = GeometrySummary(inner_volume=1e-4, outer_volume=4e-4, inner_offsets=inner,
                           outer_offsets=outer, com_box=(np.zeros(3), np.ones(3)),
                           inconsistencies=0)
    out = Outcome(n_observations=2, max_observations=3, motions=("stationary", "rotating"),
                  contact=True, displacement=0.012, rotation=0.3, action=4, recentred=True)
    vec = belief_vector(np.column_stack([lo, hi]), sup, geom, dirs, 8e-4, out, 47, 0.25, 0.5,
                        True, 256)
    width = sup[:, 1] - sup[:, 0]
    expect = {
        "width_ratios": (hi - lo) / width, "lower": (lo - sup[:, 0]) / width,
        "upper": (hi - sup[:, 0]) / width, "outer_offsets": 10 * outer[4:],
        "inner_offsets": 10 * np.where(np.isfinite(inner[4:]), inner[4:], 0.0),
        "inner_over_outer": 0.25, "outer_over_reset": 0.5, "observations": 2 / 3,
        "motions": [0.5, 0.0, 0.5], "contact": 1.0, "displacement": 0.12, "rotation": 0.3,
        "last_action": 5 / 47, "progress": 0.25, "ess": 0.5, "degenerate": 1.0,
        "recentred": 1.0, "particles": np.log10(256) / 4,
    }
    assert set(expect) == {b.name for b in LAYOUT}
    for b in LAYOUT:
        got = vec[OBS_SLICES[b.name]]
        want = np.clip(np.atleast_1d(np.asarray(expect[b.name], dtype=np.float64)),
                       -OBS_BOUND, OBS_BOUND)
        assert got.shape == (b.size,), b.name
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7, err_msg=b.name)
