"""brickpile envs: the BrickPile-v0 Gymnasium environment (MuJoCo, Kinova Jaco, Kinect-like camera).

Importing this package registers ``BrickPile-v0``; ``gymnasium.make("envs:BrickPile-v0")``
imports it first.
"""

from gymnasium.envs.registration import register, registry

from envs.brickpile import BrickPileEnv

__all__ = ["BrickPileEnv"]

if "BrickPile-v0" not in registry:
    register(
        id="BrickPile-v0",
        entry_point="envs.brickpile:BrickPileEnv",
        max_episode_steps=6,
    )
