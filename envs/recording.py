"""Frames of the grasp cycle: the scene camera during a step, for videos.

With ``render_mode="rgb_array_list"`` BrickPile-v0 records the scene camera every
``1 / render_fps`` simulated seconds while the arm works (through the grasp controller's
per-control-step hook), plus the settled scene at the end of the step; ``render()`` returns
the frames since the last ``render()`` or ``reset()`` (Gymnasium's ``_list`` convention), so a
video at ``render_fps`` plays in real time.

Gymnasium's ``RecordVideo`` (1.x) keeps only the last frame of such a list (the rest go to its
``render()`` history), which is one frame per grasp; :class:`RecordGraspVideo` is
``RecordVideo`` keeping all of them::

    env = RecordGraspVideo(gym.make("BrickPile-v0", render_mode="rgb_array_list"), "videos")
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import mujoco
import numpy as np


class FrameRecorder:
    """Collects scene-camera frames every ``1 / fps`` simulated seconds while installed.

    Args:
        render: Renders the scene camera now, (H, W, 3) uint8.
        fps: Frames per simulated second.
    """

    def __init__(self, render: Callable[[], np.ndarray], fps: float) -> None:
        if not (np.isfinite(fps) and fps > 0):
            raise ValueError(f"render_fps={fps} must be a positive number")
        self._render = render
        self._period = 1.0 / float(fps)
        self._next = 0.0
        self.frames: list[np.ndarray] = []

    def start(self, now: float) -> None:
        """Record from simulated time ``now`` on (the first frame one period later)."""
        self._next = now + self._period

    def on_control_step(self, data: mujoco.MjData) -> None:
        """The grasp controller's hook: a frame whenever a period has passed."""
        while data.time >= self._next - 1e-9:
            self.frames.append(self._render())
            self._next += self._period

    def add(self) -> None:
        """One frame now (the scene after a reset or at the end of a step)."""
        self.frames.append(self._render())

    def take(self) -> list[np.ndarray]:
        """The frames so far, and forget them."""
        frames, self.frames = self.frames, []
        return frames


class RecordGraspVideo(gym.wrappers.RecordVideo):
    """``gymnasium.wrappers.RecordVideo`` that records every frame ``render()`` returns.

    For ``render_mode="rgb_array_list"`` environments (BrickPile-v0: every frame of the grasp
    cycle); arguments as ``RecordVideo``'s, whose ``fps`` defaults to the environment's
    ``render_fps``. Needs ``moviepy`` (``pip install moviepy``), as ``RecordVideo`` does.
    """

    def _capture_frame(self) -> None:
        assert self.recording, "Cannot capture a frame, recording wasn't started."
        frames = self.env.render()
        if not isinstance(frames, list):
            frames = [frames]
        for frame in frames:
            if not isinstance(frame, np.ndarray):
                self.stop_recording()
                raise TypeError(f"render() gave a {type(frame).__name__}, expected frames")
            self.recorded_frames.append(frame)
