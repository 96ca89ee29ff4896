"""Rendering of the env: the MuJoCo scene with the belief drawn into it, plus an interval panel.

The ``mujoco.Renderer`` (OpenGL; ``MUJOCO_GL=egl`` headless) is created on the first call
only and is never pickled (:class:`SceneRenderer` drops it in ``__getstate__``).
Overlays, in the marker frame placed by the *true* marker pose (a picture for humans):

- the COM bound (the axis-aligned box of the outer geometry bound) as a translucent box,
- the outer bound's vertices as small red spheres, the inner hull's as small green ones,
- optionally the tip force as an orange arrow whose head is at the tip centre (``force``);

and a panel on the right: per parameter a grey bar (the prior's range), a blue bar (the 95%
credal interval) and a black tick (the truth), or a panel the caller drew (``panel``, e.g.
:func:`poke_gym.envs.render_panel.labelled_panel` for videos).
"""

from __future__ import annotations

import copy
import os
import platform

import mujoco
import numpy as np
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES

_MAX_POINTS = 120
_HEAVY = (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
          mujoco.mjtRndFlag.mjRND_SKYBOX)
ARROW_SCALE = 0.01
"""Length of the force arrow per newton, m/N."""
_ARROW_MAX = 0.12  # longest arrow, m
_ARROW_MIN_FORCE = 0.3  # smaller forces (sensor noise) get no arrow, N


def _use_egl_when_headless() -> None:
    """Pick MuJoCo's EGL backend on a Linux machine without a display.

    MuJoCo chooses its OpenGL backend from ``MUJOCO_GL`` when it is first imported (GLFW by
    default, which needs a display); mujoco is usually imported long before a render. When
    the variable is unset and there is no ``DISPLAY``, the renderer's context class is
    switched to EGL; an explicit ``MUJOCO_GL`` is always respected.
    """
    if os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY") or platform.system() != "Linux":
        return
    try:
        from mujoco import egl
        from mujoco.rendering.classic import gl_context
    except ImportError:
        return
    gl_context.GLContext = egl.GLContext


def _add_geom(scene: mujoco.MjvScene, kind: int, size: NDArray[np.float64],
              pos: NDArray[np.float64], mat: NDArray[np.float64],
              rgba: NDArray[np.float32]) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], kind, size, pos, mat.ravel(), rgba)
    scene.ngeom += 1


def _add_arrow(scene: mujoco.MjvScene, tip: NDArray[np.float64],
               force: NDArray[np.float64]) -> None:
    """An arrow along ``force`` (world, N) of ARROW_SCALE m/N whose head is at ``tip`` (m):
    it ends where the tip pushes, outside the object."""
    norm = float(np.linalg.norm(force))
    if norm < _ARROW_MIN_FORCE or scene.ngeom >= scene.maxgeom:
        return
    length = min(ARROW_SCALE * norm, _ARROW_MAX)
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3),
                        np.eye(3).ravel(), np.array([1.0, 0.5, 0.0, 1.0], np.float32))
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.004, tip - force / norm * length,
                         tip)
    scene.ngeom += 1


def interval_panel(intervals: NDArray[np.float64], support: NDArray[np.float64],
                   truth: NDArray[np.float64], height: int, width: int = 160
                   ) -> NDArray[np.uint8]:
    """An image of the credal intervals against the prior's range and the truth.

    Parameters
    ----------
    intervals : (11, 2) credal intervals, physical units.
    support : (11, 2) prior ranges, same units.
    truth : (11,) true values, same units.
    height, width : image size, pixels.

    Returns
    -------
    (height, width, 3) uint8 image.
    """
    img = np.full((height, width, 3), 255, np.uint8)
    n = len(PARAMETER_NAMES)
    row = max(height // (n + 1), 4)
    span = np.maximum(support[:, 1] - support[:, 0], 1e-300)
    x0, x1 = 8, width - 8

    def col(v: float, i: int) -> int:
        u = np.clip((v - support[i, 0]) / span[i], 0.0, 1.0)
        return int(x0 + u * (x1 - x0))

    for i in range(n):
        y = (i + 1) * row
        img[y - 1:y + 2, x0:x1] = (200, 200, 200)
        a, b = col(intervals[i, 0], i), col(intervals[i, 1], i)
        img[y - 3:y + 4, a:max(b, a + 1)] = (40, 90, 220)
        t = col(truth[i], i)
        img[y - 5:y + 6, max(t - 1, 0):t + 1] = (0, 0, 0)
    return img


class SceneRenderer:
    """Lazily created renderer of a world with belief overlays.

    Parameters
    ----------
    width, height : image size of the scene part, pixels.
    fast : render without shadows, reflections, skybox and multisampling, with at most 16
        slices and 12 stacks per round geom (on a copy of the model; the world's model is not
        touched): for videos of many frames, several times cheaper on a software OpenGL
        (docs/replay.md).
    """

    def __init__(self, width: int = 480, height: int = 360, fast: bool = False) -> None:
        self.width, self.height = int(width), int(height)
        self.fast = bool(fast)
        self._renderer: mujoco.Renderer | None = None
        self._model: mujoco.MjModel | None = None

    def __getstate__(self) -> dict[str, object]:
        state = dict(self.__dict__)
        state["_renderer"] = None
        state["_model"] = None
        return state

    def render(self, model: mujoco.MjModel, data: mujoco.MjData, pose: tuple,
               geometry: object, intervals: NDArray[np.float64] | None,
               support: NDArray[np.float64] | None, truth: NDArray[np.float64] | None,
               force: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
               panel: NDArray[np.uint8] | None = None) -> NDArray[np.uint8]:
        """The scene with overlays and the interval panel.

        Parameters
        ----------
        model, data : the world's MuJoCo model and data.
        pose : (R (3, 3), p (3,)) world-from-marker pose used to place the overlays.
        geometry : a ``GeometryBounds`` (marker frame).
        intervals, support, truth : as in :func:`interval_panel` (unused, may be None, when
            ``panel`` is given).
        force : optional ((3,) tip centre, (3,) force on the object), world, m and N: drawn
            as an arrow of :data:`ARROW_SCALE` m/N along the force, its head at the tip (at
            most 12 cm; none below 0.3 N).
        panel : optional (height, w, 3) uint8 image used instead of :func:`interval_panel`.

        Returns
        -------
        (height, width + panel width, 3) uint8 image (the panel is 160 wide by default).
        """
        if self._renderer is None or self._model is not model:
            self.close()
            _use_egl_when_headless()
            drawn = model
            if self.fast:
                drawn = copy.copy(model)
                drawn.vis.quality.offsamples = 0
                drawn.vis.quality.numslices = min(int(drawn.vis.quality.numslices), 16)
                drawn.vis.quality.numstacks = min(int(drawn.vis.quality.numstacks), 12)
            self._renderer = mujoco.Renderer(drawn, self.height, self.width)
            self._model = model
        r = self._renderer
        r.update_scene(data, camera="overview")
        if self.fast:
            for flag in _HEAVY:
                r.scene.flags[flag] = False
        rot, pos = np.asarray(pose[0], float), np.asarray(pose[1], float)
        lo, hi = geometry.com_box()  # type: ignore[attr-defined]
        centre = rot @ (0.5 * (lo + hi)) + pos
        _add_geom(r.scene, mujoco.mjtGeom.mjGEOM_BOX, 0.5 * (hi - lo), centre, rot,
                  np.array([0.2, 0.4, 1.0, 0.25], np.float32))
        for verts, rgba in ((geometry.outer_vertices(), (1.0, 0.2, 0.2, 0.9)),  # type: ignore
                            (geometry.inner_vertices(), (0.1, 0.8, 0.2, 0.9))):  # type: ignore
            step = max(len(verts) // _MAX_POINTS, 1)
            for v in verts[::step]:
                _add_geom(r.scene, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, 2e-3),
                          rot @ v + pos, np.eye(3), np.array(rgba, np.float32))
        if force is not None:
            _add_arrow(r.scene, np.asarray(force[0], float), np.asarray(force[1], float))
        img = r.render()
        if panel is None:
            if intervals is None or support is None or truth is None:
                raise ValueError("SceneRenderer.render: intervals, support and truth are "
                                 "needed without a panel")
            panel = interval_panel(intervals, support, truth, self.height)
        elif panel.shape[0] != self.height:
            raise ValueError(f"SceneRenderer.render: the panel is {panel.shape[0]} pixels high, "
                             f"the scene {self.height}")
        return np.concatenate([img, panel], axis=1)

    def close(self) -> None:
        """Release the OpenGL renderer if one exists."""
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = None
        self._model = None
