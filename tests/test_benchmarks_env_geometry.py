"""benchmarks.env_geometry: the env's outer bound against the true object's surface samples
(``poke_gym.sim.scene.object_points``, independent of the bound code).

Seeds 6 (a composite) and 24 (a prism) are episodes whose overhead views reach beyond the
40-degree frame: with the views' cone added regardless, their outer bounds cut the object by
86 and 2.3 mm within six random experiments (measured on the code before
``DepthImage.truncated``; CHANGELOG.md, "Geometry soundness").
"""

from __future__ import annotations

import json

import pytest

from benchmarks import env_geometry


@pytest.mark.parametrize("seed", [6, 24])
def test_the_outer_bound_holds_the_object_through_an_episode(seed):
    _, excess = env_geometry.worst_excess(seed, 6)
    assert excess <= 1e-4  # m: within the pose error's rounding, never a cut


def test_the_report_counts_cut_off_views_and_writes_its_json(tmp_path, capsys):
    out = tmp_path / "g.json"
    figures = env_geometry.main(["--resets", "5", "--episodes", "1", "--experiments", "1",
                                 "--seed", "0", "--json", str(out)])
    assert env_geometry.truncated_at_reset(4) == ("composite", True)
    assert sum(n for _, n in figures["truncated_at_reset"].values()) == 5
    assert json.loads(out.read_text()) == json.loads(json.dumps(figures))
    assert "episodes: outer bound beyond the object" in capsys.readouterr().out
