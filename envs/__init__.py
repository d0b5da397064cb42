"""brickpile envs: the BrickPile Gymnasium environments (MuJoCo, Kinova Jaco, Kinect-like camera).

Importing this package registers ``BrickPile-v0`` (grasps) and ``BrickPile-v1`` (grasps and
pushes, ``envs.brickpile_v1``); ``gymnasium.make("envs:BrickPile-v0")`` imports it first.
Both are registered without ``max_episode_steps``: the environment truncates
itself after its ``max_moves`` argument (default 6, the paper's six moves), so
``gymnasium.make("BrickPile-v1", max_moves=10)`` plays ten moves.
"""

import os
import warnings

# Headless first: offscreen EGL rendering unless the user chose a backend before importing us.
os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register, registry  # noqa: E402

# Gymnasium warns that an id is "out of date" whenever a higher version is registered. v0 is
# not superseded: it is the grasp-only environment every shipped result replays with, and v1
# (another action layout) is chosen on purpose. Only that one warning is silenced.
warnings.filterwarnings(
    "ignore", message=r".*The environment BrickPile-v0 is out of date", category=DeprecationWarning
)

from envs.brickpile import BrickPileEnv  # noqa: E402
from envs.brickpile_v1 import BrickPileV1Env  # noqa: E402

__all__ = ["ENV_CLASSES", "BrickPileEnv", "BrickPileV1Env"]

ENV_CLASSES: dict[str, type[BrickPileEnv]] = {
    "BrickPile-v0": BrickPileEnv,
    "BrickPile-v1": BrickPileV1Env,
}
"""The class of each registered id (e.g. for ``resolve_config`` without building a scene)."""

if "BrickPile-v0" not in registry:
    register(
        id="BrickPile-v0",
        entry_point="envs.brickpile:BrickPileEnv",
    )
if "BrickPile-v1" not in registry:
    register(
        id="BrickPile-v1",
        entry_point="envs.brickpile_v1:BrickPileV1Env",
    )
