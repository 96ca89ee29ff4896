"""Frame cost of the video renderer against the env's default one, in the same run.

    python -m benchmarks.bench_render [--object box-0] [--frames 30] [--size 480x352]

Renders the same scene (a built-in object after reset, its geometry bounds, a force arrow)
with :class:`poke_gym.envs.render.SceneRenderer` as ``env.render()`` uses it and with
``fast=True`` (what ``training.replay`` uses), and prints the milliseconds per frame of each
and their ratio. Headless: ``MUJOCO_GL=egl`` when unset.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def main(argv: list[str] | None = None) -> dict[str, float]:
    from poke_gym.envs.render import SceneRenderer
    from poke_gym.sim.shapes import quat_to_mat
    from training.evaluate import make_poke_env

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--object", default="box-0")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--size", default="480x352")
    a = ap.parse_args(argv)
    width, height = (int(v) for v in a.size.split("x"))
    env = make_poke_env(a.object, n_particles=16, experiments=1)
    env.reset(seed=0)
    u = env.unwrapped
    pos, quat = u.world.marker_pose()
    pose = (quat_to_mat(quat), pos)
    panel = np.zeros((height, 320, 3), np.uint8)
    force = (pos + np.array([0.0, -0.08, 0.0]), np.array([0.0, 5.0, 0.0]))
    out = {}
    for name, fast in (("default", False), ("fast", True)):
        r = SceneRenderer(width, height, fast=fast)
        r.render(u.world.model, u.world.data, pose, u.geometry, None, None, None, force, panel)
        t = time.perf_counter()
        for _ in range(a.frames):
            r.render(u.world.model, u.world.data, pose, u.geometry, None, None, None, force,
                     panel)
        out[name] = 1e3 * (time.perf_counter() - t) / a.frames
        r.close()
    env.close()
    print(f"{a.object} {width}x{height}: default {out['default']:.1f} ms/frame, fast "
          f"{out['fast']:.1f} ms/frame, ratio {out['default'] / out['fast']:.1f}x "
          f"(load average {os.getloadavg()[0]:.1f})")
    return out


if __name__ == "__main__":
    main()
