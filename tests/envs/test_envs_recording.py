"""Frames of the grasp cycle for videos: render_mode="rgb_array_list" and RecordGraspVideo."""

import cv2
import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers BrickPile-v0)
from envs.oracle import oracle_grasp
from envs.recording import RecordGraspVideo

_FPS = 4.0


def _make():
    return gym.make(
        "BrickPile-v0",
        n_bricks=1,
        render_mode="rgb_array_list",
        image_size=(48, 64),
        render_fps=_FPS,
    )


def test_a_step_renders_the_grasp_cycle_at_render_fps():
    env = _make()
    _, info = env.reset(seed=2, options={"layout": "scattered"})
    assert [f.shape for f in env.render()] == [(48, 64, 3)]  # the settled scene
    seen = []
    env.unwrapped.controller.on_control_step = lambda data: seen.append(data.time)
    _, reward, _, _, info = env.step(oracle_grasp(info["objects"], 0)[0])
    frames = env.render()
    assert env.render() == []  # frames since the last render()
    cycle = info["sim_seconds"]
    # One frame per 1/fps simulated seconds of the cycle (the post-grasp settling is not
    # filmed), plus the settled scene; the user's own hook still ran at every control step.
    assert cycle * _FPS - 6 <= len(frames) - 1 <= cycle * _FPS + 1
    assert len(seen) > 10 * len(frames)
    change = [np.abs(b.astype(int) - a).mean() for a, b in zip(frames, frames[1:], strict=False)]
    assert np.mean(np.array(change) > 0.05) > 0.7  # the arm moves in most frames
    assert reward == 1.0 and env.unwrapped.metadata["render_fps"] == _FPS
    env.close()


def test_record_grasp_video_keeps_every_frame(tmp_path):
    folder = tmp_path / "videos"
    env = RecordGraspVideo(_make(), str(folder), episode_trigger=lambda e: True)
    _, info = env.reset(seed=2, options={"layout": "scattered"})
    _, _, terminated, _, info = env.step(oracle_grasp(info["objects"], 0)[0])
    assert terminated
    n = len(env.recorded_frames)
    env.close()
    (video,) = folder.glob("*.mp4")
    capture = cv2.VideoCapture(str(video))
    count = 0
    while capture.read()[0]:
        count += 1
    capture.release()
    assert n > 30 and count == n  # not one frame per grasp


def test_render_fps_must_be_positive():
    with pytest.raises(ValueError, match="render_fps=0"):
        gym.make("BrickPile-v0", render_fps=0)
