"""Test-wide settings: offscreen EGL rendering (Mesa llvmpipe on CPU) unless chosen otherwise."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
