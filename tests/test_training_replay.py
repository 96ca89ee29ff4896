"""training.replay: a playable video of an episode, the same episode training.evaluate runs,
nothing half-written, bad settings named."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from training.replay import EpisodeFilm, ReplayConfig, replay

pytest.importorskip("imageio_ffmpeg")


def _rendering_works() -> bool:
    import mujoco

    try:  # probe the OpenGL backend alone, so a rendering bug is not a skip
        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8).close()
    except Exception:  # no OpenGL on this machine
        return False
    return True


pytestmark = pytest.mark.skipif(not _rendering_works(), reason="no OpenGL rendering backend")

SMALL = {"particles": 16, "experiments": 2, "width": 128, "height": 96, "panel_width": 192,
         "fps": 10.0, "speed": 5.0, "hold": 0.2}


def _frames(path: Path) -> list[np.ndarray]:
    import imageio.v3 as iio

    return list(iio.imiter(path, plugin="pillow" if path.suffix == ".gif" else "FFMPEG"))


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_replay_writes_a_playable_video_of_the_evaluated_episode(tmp_path: Path,
                                                                 suffix: str) -> None:
    from training.evaluate import DEFAULT_ENV_FACTORY, EpisodeTask, make_poke_env, run_episode

    cfg = ReplayConfig("random", "box-0", 3, tmp_path / f"episode{suffix}", **SMALL)
    if suffix == ".gif":
        cfg = replace(cfg, experiments=1)
    res = replay(cfg)
    frames = _frames(cfg.out)
    if suffix == ".mp4":
        assert len(frames) == res["frames"] > 2 * cfg.experiments
    else:  # Pillow merges the identical frames of a hold into one longer frame
        assert 2 * cfg.experiments < len(frames) <= res["frames"]
    assert frames[0].shape == (96, 128 + 192, 3)
    assert np.std(frames[len(frames) // 2]) > 10  # a picture, not a blank
    assert sorted(p.name for p in tmp_path.iterdir()) == [cfg.out.name]  # no temporary left
    if suffix == ".gif":
        return
    # the filmed episode is the one training.evaluate runs (the film does not perturb it)
    task = EpisodeTask("random", "box-0", 0, 3, 2, 16, DEFAULT_ENV_FACTORY)
    last = run_episode(task)[-1]
    env = make_poke_env("box-0", n_particles=16, experiments=2)
    support = env.reset(seed=task.seeds()[0])[1]["support"]  # evaluate's normaliser
    env.close()
    for p, (lo, hi) in res["intervals"].items():
        width = last[f"width_{p}"]
        assert (hi - lo) == pytest.approx(width * (support[p][1] - support[p][0]),
                                          rel=1e-12, abs=0), p


def test_frames_follow_the_recorded_motion_and_draw_the_force() -> None:
    """The film's frames place the object where the experiment's streams say, leave the env
    as it was, and draw the force arrow above the threshold only."""
    from agents.preview import simulate_exact
    from training.evaluate import make_poke_env

    env = make_poke_env("box-0", n_particles=16, experiments=2)
    try:
        env.reset(seed=0)
        u = env.unwrapped
        cfg = ReplayConfig("random", "box-0", 0, Path("unused.mp4"),
                           **{**SMALL, "width": 256, "height": 192})
        film = EpisodeFilm(u, cfg)
        before = u.world.get_state()
        result, _ = simulate_exact(u, 1)
        panel = film.panel("test")
        frames = list(film.experiment(result, panel))
        np.testing.assert_array_equal(u.world.get_state(), before)  # the env is untouched
        stride = max(int(round(cfg.speed / (cfg.fps * 0.002))), 1)
        assert len(frames) == len(range(0, len(result.times), stride))
        a = u.world.index.obj_qpos
        np.testing.assert_array_equal(film.scratch.qpos[a:a + 3],
                                      result.true_marker_pos[(len(frames) - 1) * stride])
        assert all(f[:, 256:].tolist() == panel.tolist() for f in frames[:2])
        # the arrow: orange pixels with a 12 N force; below the 0.3 N threshold, no arrow
        pos, quat = u.world.marker_pose()
        from poke_gym.sim.shapes import quat_to_mat

        def picture(force: np.ndarray | None) -> np.ndarray:
            arrow = None if force is None else (pos + np.array([0.0, -0.08, 0.0]), force)
            return film.renderer.render(u.world.model, u.world.data, (quat_to_mat(quat), pos),
                                        u.geometry, None, None, None, force=arrow,
                                        panel=panel)[:, :256].astype(int)

        bare = picture(None)
        np.testing.assert_array_equal(picture(np.array([0.0, 0.2, 0.0])), bare)
        big = picture(np.array([0.0, 12.0, 0.0]))
        changed = np.any(big != bare, axis=2)
        assert changed.sum() > 10
        r, g, b = big[changed].mean(axis=0)
        assert r > g > b and r > 120  # orange
        film.close()
    finally:
        env.close()


def test_interrupted_replay_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                           ) -> None:
    out = tmp_path / "episode.mp4"
    calls = {"n": 0}
    original = EpisodeFilm.experiment

    def interrupted(self, result, panel):  # Ctrl-C after a few frames
        for frame in original(self, result, panel):
            calls["n"] += 1
            if calls["n"] == 3:
                raise KeyboardInterrupt
            yield frame

    monkeypatch.setattr(EpisodeFilm, "experiment", interrupted)
    with pytest.raises(KeyboardInterrupt):
        replay(ReplayConfig("random", "box-0", 0, out, **SMALL))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("change", "message"), [
    ({"out": Path("episode.avi")}, "--out must end in .mp4 or .gif"),
    ({"out": Path("/nonexistent/episode.mp4")}, "does not exist"),
    ({"width": 100}, "multiples of 16"),
    ({"fps": 0.0}, "--fps must be positive"),
    ({"agent": "nobody"}, "unknown agent 'nobody'"),
    ({"obj": "sphere-0"}, "unknown object 'sphere-0'"),
])
def test_bad_settings_refused(tmp_path: Path, change: dict, message: str) -> None:
    cfg = replace(ReplayConfig("random", "box-0", 0, tmp_path / "e.mp4", **SMALL), **change)
    with pytest.raises(ValueError, match=message):
        replay(cfg)
    assert not (tmp_path / "e.mp4").exists()
