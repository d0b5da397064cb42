"""BrickPile-v0 as Gymnasium users call it: make's kwargs, vector envs, copies, the config."""

import copy
import os
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers BrickPile-v0)
from envs import BrickPileEnv

_FAR = np.array([0.25, 0.28, 0.05, 0.0], np.float32)  # an empty corner: a quick missed grasp


def test_make_honours_max_moves_with_one_truncation_mechanism():
    env = gym.make("BrickPile-v0", n_bricks=1, max_moves=8, render_sensor=False)
    assert env.spec.max_episode_steps is None
    env.reset(seed=0, options={"layout": "scattered"})
    ends = [env.step(_FAR)[2:4] for _ in range(8)]
    assert ends == [(False, False)] * 7 + [(False, True)]
    env.close()


_ASYNC_AFTER_RENDER = """
import numpy as np, gymnasium as gym, envs
from envs import BrickPileEnv
parent = BrickPileEnv(n_bricks=3, image_size=(48, 64))
parent.reset(seed=0)  # the parent has an OpenGL context now: plain fork would deadlock
vec = gym.make_vec("BrickPile-v0", num_envs=2, vectorization_mode="async", n_bricks=3,
                   image_size=(48, 64))
obs, info = vec.reset(seed=[0, 1])
assert obs["depth"].shape == (2, 48, 64) and (obs["depth"] > 0).mean() > 0.5
assert not np.array_equal(info["objects"]["pos"][0], info["objects"]["pos"][1])
_, reward, terminated, truncated, _ = vec.step(np.array([%r, %r], np.float32))
assert reward.tolist() == [0.0, 0.0] and not terminated.any() and not truncated.any()
same = parent.reset(seed=1)[0]["depth"]
vec.close()
print("ok", np.array_equal(same, obs["depth"][1]))
"""


def test_async_make_vec_works_by_default_after_the_parent_rendered():
    # In a subprocess with a timeout, so that a deadlock fails the test instead of the suite.
    script = _ASYNC_AFTER_RENDER % (_FAR.tolist(), [0.25, -0.28, 0.05, 0.0])
    environ = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    run = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=environ
    )
    assert run.returncode == 0, run.stderr[-2000:]
    # Workers and parent agree bit for bit on the same seed.
    assert run.stdout.split()[-2:] == ["ok", "True"]


def test_copy_and_pickle_raise_a_clear_type_error():
    env = gym.make("BrickPile-v0", n_bricks=1, render_sensor=False)
    for attempt in (copy.deepcopy, pickle.dumps, lambda e: copy.copy(e.unwrapped)):
        with pytest.raises(TypeError, match="cannot be copied or pickled.*same seed"):
            attempt(env)
    env.close()


def test_config_rebuilds_the_same_environment():
    env = BrickPileEnv(n_bricks=2, max_moves=3, sensor="ideal", image_size=(60, 80))
    config = env.unwrapped.config
    assert config["n_bricks"] == 2 and config["max_moves"] == 3 and config["image_size"] == (60, 80)
    again = BrickPileEnv(**config)
    a, b = env.reset(seed=4)[0], again.reset(seed=4)[0]
    np.testing.assert_array_equal(a["depth"], b["depth"])
    config["n_bricks"] = 99
    assert env.config["n_bricks"] == 2  # a copy
    env.close()
    again.close()


def test_the_env_docstring_has_gymnasiums_sections_in_order_and_at_most_100_lines():
    import inspect

    doc = inspect.cleandoc(BrickPileEnv.__doc__)
    sections = ["Description", "Action Space", "Observation Space", "Rewards", "Starting State",
                "Episode End", "Arguments", "Version History"]  # fmt: skip
    found = [line.removeprefix("## ") for line in doc.splitlines() if line.startswith("## ")]
    assert [s.strip() for s in found] == sections
    assert len(doc.splitlines()) <= 100
