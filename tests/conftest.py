"""Test-session settings: headless MuJoCo rendering (EGL) unless the caller chose a backend."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
