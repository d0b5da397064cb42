"""What crosses packages (brickpile.interface) and BrickPile-v0's action space."""

import json
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import build_belief, make_agent
from brickpile import interface
from envs import BrickPileEnv

_LOADED = """
import json, os, sys
import {modules}
print(json.dumps({{"loaded": [m for m in ("mujoco", "gymnasium", "OpenGL") if m in sys.modules],
                  "MUJOCO_GL": os.environ.get("MUJOCO_GL")}}))
"""


def _import_report(modules: str) -> dict:
    environ = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    run = subprocess.run(
        [sys.executable, "-c", _LOADED.format(modules=modules)],
        capture_output=True,
        text=True,
        timeout=600,
        env=environ,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.splitlines()[-1])


def test_agents_perception_and_sampler_import_without_the_simulator():
    assert _import_report("agents, perception, sampler") == {"loaded": [], "MUJOCO_GL": None}
    # The check sees the simulator when it is there: envs loads all three and sets MUJOCO_GL.
    report = _import_report("envs")
    assert set(report["loaded"]) >= {"mujoco", "gymnasium"} and report["MUJOCO_GL"] == "egl"


def test_interface_bounds_are_the_documented_ones_and_shared():
    assert interface.ACTION_FIELDS == ("x", "y", "z", "yaw", "opening")
    np.testing.assert_allclose(interface.ACTION_LOW, [-0.3, -0.3, 0.0, -np.pi, 0.15], rtol=1e-7)
    np.testing.assert_allclose(interface.ACTION_HIGH, [0.3, 0.3, 0.2, np.pi, 1.0], rtol=1e-7)
    # envs re-exports the same objects, no second definition.
    from envs import brickpile, jaco

    assert brickpile.in_action_bounds is interface.in_action_bounds
    assert brickpile.ACTION_LOW is interface.ACTION_LOW and jaco.FINGER_OPEN == 0.15
    assert envs.camera.CameraInfo is interface.CameraInfo
    # The opening's range is the hand's: fully open up to PRECLOSE_MAX, inside the joint range.
    assert interface.ACTION_LOW[4] == np.float32(interface.FINGER_OPEN)
    assert interface.FINGER_OPEN < interface.PRECLOSE_MAX < interface.FINGER_CLOSED


@pytest.mark.parametrize(
    "action, inside",
    [
        ([0.0, 0.0, 0.01, 0.0], True),
        ([0.0, 0.0, 0.01, 0.0, 0.8], True),
        ([0.3, -0.3, 0.2, np.pi, 1.0], True),  # every upper/lower bound at once
        ([0.3 + 5e-7, 0.0, 0.0, -np.pi - 2e-6, 0.15 - 5e-7], True),  # within the slack
        ([0.3 + 2e-6, 0.0, 0.0, 0.0], False),  # x beyond 0.30 + 1e-6
        ([0.0, 0.0, -2e-6, 0.0], False),
        ([0.0, 0.0, 0.01, 0.0, 1.01], False),  # opening beyond the hand's 1.0 rad
        ([0.0, 0.0, 0.01, 0.0, 0.1], False),  # opening below fully open
        ([0.0, np.nan, 0.01, 0.0], False),
    ],
)
def test_in_action_bounds_is_exactly_what_step_accepts(action, inside):
    assert interface.in_action_bounds(np.array(action)) is inside
    if len(action) == 5:
        space = gym.spaces.Box(
            interface.ACTION_SPACE_LOW, interface.ACTION_SPACE_HIGH, dtype=np.float64
        )
        assert space.contains(np.array(action)) is inside


@pytest.fixture(scope="module")
def scene():
    env = BrickPileEnv(n_bricks=6)
    obs, info = env.reset(seed=3)
    yield env, obs, info
    env.close()


def test_every_agents_action_is_inside_the_action_space(scene):
    env, obs, info = scene
    belief = build_belief(obs, info, seed=0)
    space = env.action_space
    assert space.shape == (5,) and space.dtype == np.float64
    names = ("best-object", "best-composition", "random", "oracle")
    for name in names:
        decision = make_agent(name, seed=1).decide(belief)
        assert decision.action is not None, name
        assert decision.action.dtype == np.float64 and space.contains(decision.action), name
        # As float32 (a replay buffer's dtype) it is still accepted by step and the space.
        assert space.contains(decision.action.astype(np.float32).astype(np.float64)), name


def _step_digest(env, action):
    _, reward, _, _, info = env.step(action)
    return reward, info["outcome"], info["close_pose"].tobytes(), info["objects"]["pos"].tobytes()


def test_clip_and_rescale_wrappers_execute_agent_actions(scene):
    env, obs, info = scene
    action = make_agent("best-object", seed=1).decide(build_belief(obs, info, seed=0)).action
    plain = BrickPileEnv(n_bricks=6, render_sensor=False)
    plain.reset(seed=3)
    expected = _step_digest(plain, action)
    # ClipAction passes an in-bounds action through unchanged: the same grasp, bit for bit.
    clipped = gym.wrappers.ClipAction(BrickPileEnv(n_bricks=6, render_sensor=False))
    clipped.reset(seed=3)
    assert _step_digest(clipped, action) == expected
    # RescaleAction maps [-1, 1]^5 onto the bounds; the agent's action, normalised, comes back.
    rescaled = gym.wrappers.RescaleAction(
        BrickPileEnv(n_bricks=6, render_sensor=False), min_action=-1.0, max_action=1.0
    )
    low, high = rescaled.env.action_space.low, rescaled.env.action_space.high
    normalised = 2.0 * (action - low) / (high - low) - 1.0
    assert rescaled.action_space.contains(normalised)
    np.testing.assert_allclose(rescaled.action(normalised), action, rtol=0, atol=1e-12)
    rescaled.reset(seed=3)
    _, _, _, _, step_info = rescaled.step(normalised)
    # The grasp executed is the agent's up to rounding: the hand closes where it did.
    close_pose = np.frombuffer(expected[2])
    np.testing.assert_allclose(step_info["close_pose"], close_pose, atol=1e-3)
    for e in (plain, clipped, rescaled):
        e.close()
