"""brickpile envs: the BrickPile-v0 Gymnasium environment (MuJoCo, Kinova Jaco, Kinect-like camera).

Importing this package registers ``BrickPile-v0``; ``gymnasium.make("envs:BrickPile-v0")``
imports it first. It is registered without ``max_episode_steps``: the environment truncates
itself after its ``max_moves`` argument (default 6, the paper's six moves), so
``gymnasium.make("BrickPile-v0", max_moves=10)`` plays ten moves.
"""

import os

# Headless first: offscreen EGL rendering unless the user chose a backend before importing us.
os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register, registry  # noqa: E402

from envs.brickpile import BrickPileEnv  # noqa: E402

__all__ = ["BrickPileEnv"]

if "BrickPile-v0" not in registry:
    register(
        id="BrickPile-v0",
        entry_point="envs.brickpile:BrickPileEnv",
    )
