"""Watch an episode: render a planner's episode of ``UnknownObjectPoke-v0`` to a video.

    python -m training.replay --agent NAME --object NAME --seed S --out episode.mp4
        [--episode I] [--particles 128] [--experiments 20] [--fps 15] [--speed 2.5]
        [--hold 0.6] [--size 480x352]

The episode is the one ``training.evaluate`` runs for the same agent, object (a built-in
name, e.g. ``box-0``), ``--seed`` and episode index ``--episode`` (the same reset and agent
seeds, ``EpisodeTask.seeds``). Before each experiment the planner's choice is run on a copy
of the world (:func:`agents.preview.simulate_exact`, as ``env.step`` runs it, without
touching the env), and its true motion is drawn frame by frame: the MuJoCo scene with the
outer geometry bound (red vertices, the COM box) and the inner one (green vertices) placed by
the object's pose, the measured tip force as an orange arrow, and beside it the credal
intervals as they stand (:func:`poke_gym.envs.render_panel.labelled_panel`). Then the env
runs the experiment and the last frame is held for ``--hold`` s with the updated bounds and
intervals. The copy's observations are checked against the env's, so the video shows what the
env ran. Playback runs ``--speed`` times faster than the simulation.

``.mp4`` (H.264, imageio's ffmpeg) or ``.gif`` (Pillow). The file is written under a
temporary name and renamed at the end: an interrupted or failed run leaves no partial video.
Rendering is headless: ``MUJOCO_GL`` is set to ``egl`` when unset.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is first imported: headless

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from contextlib import contextmanager  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402
from tqdm import tqdm  # noqa: E402

from poke_gym import PARAMETER_NAMES  # noqa: E402
from poke_gym.atomic import atomic_path  # noqa: E402

SUFFIXES = (".mp4", ".gif")


@dataclass(frozen=True)
class ReplayConfig:
    """Settings of a replay (see the command-line help of each)."""

    agent: str
    obj: str
    seed: int
    out: Path
    episode: int = 0
    particles: int = 128
    experiments: int = 20
    fps: float = 15.0
    speed: float = 2.5
    hold: float = 0.6
    width: int = 480
    height: int = 352
    panel_width: int = 320

    def validate(self) -> None:
        """ValueError naming the first bad setting (before anything runs)."""
        if self.out.suffix.lower() not in SUFFIXES:
            raise ValueError(f"--out must end in {' or '.join(SUFFIXES)}, got {self.out.name}")
        if not self.out.parent.is_dir():
            raise ValueError(f"--out: the folder {self.out.parent} does not exist")
        for name in ("fps", "speed"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"--{name} must be positive, got {v}")
        if not (np.isfinite(self.hold) and self.hold >= 0):
            raise ValueError(f"--hold must be >= 0, got {self.hold}")
        if self.experiments < 1 or self.particles < 16 or self.seed < 0 or self.episode < 0:
            raise ValueError("--experiments >= 1, --particles >= 16, --seed >= 0 and "
                             "--episode >= 0 are required")
        if self.width % 16 or self.height % 16 or self.width < 64 or self.height < 64:
            raise ValueError(f"--size: width and height must be multiples of 16 (>= 64), got "
                             f"{self.width}x{self.height}")


@contextmanager
def video_writer(path: Path, fps: float) -> Iterator[Any]:
    """A writer with ``append(frame)`` for an ``.mp4`` (H.264) or ``.gif`` file at ``path``."""
    if path.suffix.lower() == ".gif":
        import imageio.v3 as iio

        with iio.imopen(path, "w", plugin="pillow") as f:
            yield lambda frame: f.write(frame, duration=1000.0 / fps, loop=0, is_batch=False)
        return
    import imageio

    w = imageio.get_writer(path, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                           macro_block_size=16, pixelformat="yuv420p",
                           output_params=["-preset", "veryfast"])
    try:
        yield w.append_data
    finally:
        w.close()


class EpisodeFilm:
    """Draws an env's experiments (see the module docstring).

    Parameters
    ----------
    env : the unwrapped ``UnknownObjectPokeEnv``, after ``reset``.
    cfg : the settings.
    """

    def __init__(self, env: Any, cfg: ReplayConfig) -> None:
        import mujoco

        from poke_gym.envs.render import SceneRenderer
        from poke_gym.envs.render_panel import LabelledPanel

        self.env, self.cfg = env, cfg
        self.renderer = SceneRenderer(cfg.width, cfg.height, fast=True)
        self.scratch = mujoco.MjData(env.world.model)
        truth = np.array([env.world.truth()[n] for n in PARAMETER_NAMES])
        self._panel = LabelledPanel(env._support, truth, cfg.height, cfg.panel_width)
        self.widths = [float(env.filter.total_width())]

    def panel(self, title: str, previous: NDArray[np.float64] | None = None) -> NDArray:
        """The interval panel of the env's current belief."""
        return self._panel.draw(self.env.filter.interval_array(), self.widths, title, previous)

    def experiment(self, result: Any, panel: NDArray[np.uint8]) -> Iterator[NDArray[np.uint8]]:
        """Frames of one behaviour's true motion (every ``speed / fps`` s of it)."""
        import mujoco

        from poke_gym.sim.shapes import quat_to_mat

        e, d, ix = self.env, self.scratch, self.env.world.index
        model = e.world.model
        dt = float(result.times[1] - result.times[0])
        stride = max(int(round(self.cfg.speed / (self.cfg.fps * dt))), 1)
        a = ix.obj_qpos
        for i in range(0, len(result.times), stride):
            d.qpos[a:a + 3] = result.true_marker_pos[i]
            d.qpos[a + 3:a + 7] = result.true_marker_quat[i]
            d.qpos[ix.tip_qpos] = result.true_tip_pos[i]
            mujoco.mj_kinematics(model, d)
            mujoco.mj_camlight(model, d)  # the cameras and lights follow the bodies
            pose = (quat_to_mat(result.true_marker_quat[i]), result.true_marker_pos[i])
            yield self.renderer.render(model, d, pose, e.geometry, None, None, None,
                                       force=(result.true_tip_pos[i], result.tip_force[i]),
                                       panel=panel)

    def still(self, panel: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """The env's current state with its current bounds."""
        from poke_gym.sim.shapes import quat_to_mat

        w = self.env.world
        pos, quat = w.marker_pose()
        return self.renderer.render(w.model, w.data, (quat_to_mat(quat), pos), self.env.geometry,
                                    None, None, None, panel=panel)

    def close(self) -> None:
        self.renderer.close()


def _title(cfg: ReplayConfig, k: int, name: str) -> str:
    return f"{cfg.agent} on {cfg.obj}, experiment {k}/{cfg.experiments}: {name}"


def replay(cfg: ReplayConfig) -> dict[str, Any]:
    """Run and film the episode; returns what was measured (frames, times, the prior's and
    the final intervals).

    Raises
    ------
    ValueError
        For a bad setting, an unknown agent or object.
    RuntimeError
        If the experiment run on the copy did not give the observations the env's did.
    """
    from agents.preview import simulate_exact
    from agents.registry import make_agent
    from training.evaluate import DEFAULT_ENV_FACTORY, EpisodeTask, make_poke_env

    cfg.validate()
    start = time.perf_counter()
    task = EpisodeTask(cfg.agent, cfg.obj, cfg.episode, cfg.seed, cfg.experiments,
                       cfg.particles, DEFAULT_ENV_FACTORY)
    env_seed, agent_seed = task.seeds()
    agent = make_agent(cfg.agent)
    env = make_poke_env(cfg.obj, n_particles=cfg.particles, experiments=cfg.experiments)
    frames, render_s = 0, 0.0
    try:
        obs, info = env.reset(seed=env_seed)
        prior = {p: list(v) for p, v in info["intervals"].items()}
        agent.reset(env, seed=agent_seed)
        u = env.unwrapped
        film = EpisodeFilm(u, cfg)
        hold = int(round(cfg.hold * cfg.fps))
        with atomic_path(cfg.out) as tmp, video_writer(tmp, cfg.fps) as append, \
                tqdm(total=cfg.experiments, unit="experiment", desc="replay") as bar:
            for k in range(1, cfg.experiments + 1):
                agent.observe(info)
                action = int(agent.act(obs, info))
                name = u.world.behaviours[action].name
                result, predicted = simulate_exact(u, action)
                before = u.filter.interval_array()
                t0 = time.perf_counter()
                panel = film.panel(_title(cfg, k, name))
                for frame in film.experiment(result, panel):
                    append(frame)
                    frames += 1
                render_s += time.perf_counter() - t0
                n_before = int(info["n_observations"])
                obs, _, terminated, truncated, info = env.step(action)
                if int(info["n_observations"]) - n_before != len(predicted) \
                        and not info["simulation_unstable"]:
                    raise RuntimeError(f"replay: experiment {k} gave {len(predicted)} "
                                       f"observations on the copy, the env "
                                       f"{int(info['n_observations']) - n_before}")
                film.widths.append(float(u.filter.total_width()))
                t0 = time.perf_counter()
                still = film.still(film.panel(_title(cfg, k, name) + " (done)", before))
                for _ in range(max(hold, 1)):
                    append(still)
                    frames += 1
                render_s += time.perf_counter() - t0
                bar.set_postfix(width=f"{film.widths[-1]:.2f}")
                bar.update(1)
                if terminated or truncated:
                    break
        film.close()
    finally:
        env.close()
    return {"out": str(cfg.out), "frames": frames, "experiments": k,
            "seconds": time.perf_counter() - start, "render_seconds": render_s,
            "video_seconds": frames / cfg.fps, "widths": film.widths,
            "prior": prior, "intervals": {p: list(v) for p, v in info["intervals"].items()}}


def parse_args(argv: list[str] | None = None) -> ReplayConfig:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agent", required=True, help="a name of agents/registry.py")
    ap.add_argument("--object", required=True, dest="obj",
                    help="a built-in object, <family>-<index> (e.g. box-0)")
    ap.add_argument("--seed", type=int, required=True, help="base seed, as training.evaluate's")
    ap.add_argument("--out", type=Path, required=True, help="episode.mp4 or episode.gif")
    ap.add_argument("--episode", type=int, default=0, help="episode index (training.evaluate's)")
    ap.add_argument("--particles", type=int, default=128)
    ap.add_argument("--experiments", type=int, default=20)
    ap.add_argument("--fps", type=float, default=15.0, help="frames per second of the video")
    ap.add_argument("--speed", type=float, default=2.5,
                    help="simulated seconds per second of video")
    ap.add_argument("--hold", type=float, default=0.6,
                    help="seconds the result of each experiment is held")
    ap.add_argument("--size", default="480x352",
                    help="scene size WxH in pixels, multiples of 16 (the panel adds 320)")
    a = ap.parse_args(argv)
    try:
        width, height = (int(v) for v in a.size.lower().split("x"))
    except ValueError:
        ap.error(f"--size must be WxH, got {a.size!r}")
    return ReplayConfig(a.agent, a.obj, a.seed, a.out, a.episode, a.particles, a.experiments,
                        a.fps, a.speed, a.hold, width, height)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Command line; prints and returns what was measured."""
    res = replay(parse_args(argv))
    print(f"wrote {res['out']}: {res['frames']} frames ({res['video_seconds']:.1f} s of video), "
          f"{res['experiments']} experiments in {res['seconds']:.1f} s "
          f"(rendering and encoding {res['render_seconds']:.1f} s)")
    return res


if __name__ == "__main__":
    main()
