"""The render-time report used by the experiments' timing breakdown."""

import gymnasium as gym
import numpy as np

import envs  # noqa: F401


def test_last_render_seconds_reports_the_sensor_render_only_when_rendering():
    env = gym.make("BrickPile-v0", n_bricks=3)
    try:
        obs, info = env.reset(seed=1)
        assert env.unwrapped.last_render_seconds > 0.0
        assert "last_render_seconds" not in info and obs["rgb"].any()
    finally:
        env.close()
    blind = gym.make("BrickPile-v0", n_bricks=3, render_sensor=False)
    try:
        obs, _ = blind.reset(seed=1)
        assert blind.unwrapped.last_render_seconds == 0.0
        assert not np.any(obs["rgb"])
    finally:
        blind.close()
