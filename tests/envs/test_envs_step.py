"""BrickPile-v0 steps: the Gymnasium contract, bad input, outcomes and grasp physics."""

import os
import subprocess
import sys
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers BrickPile-v0)
from envs import BrickPileEnv
from envs.ik import top_down_rotation
from envs.oracle import object_rotation, oracle_grasp

_KNOWN_CHECKER_WARNINGS = ("we recommend using a symmetric and normalized space",)


def test_check_env_passes_with_only_the_known_warning():
    env = gym.make("BrickPile-v0", render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    unknown = [
        str(w.message)
        for w in caught
        if not any(k in str(w.message) for k in _KNOWN_CHECKER_WARNINGS)
    ]
    assert unknown == []
    env.close()


_RUN = """
import hashlib, sys, numpy as np, envs
from envs import BrickPileEnv
from envs.ik import top_down_rotation
from envs.oracle import object_rotation, oracle_grasp
env = BrickPileEnv()
obs, info = env.reset(seed=int(sys.argv[1]))
h = hashlib.sha256()
for step in range(2):
    o = info["objects"]
    i = int(np.argmax(np.where(o["on_table"], o["pos"][:, 2], -1)))
    for arr in (obs["rgb"], obs["depth"], info["segmentation"], *o.values()):
        h.update(np.ascontiguousarray(arr).tobytes())
    obs, reward, term, trunc, info = env.step(oracle_grasp(o, i)[0])
    h.update(repr((reward, term, trunc, info["outcome"], info["moved"], info["lifted"],
                   info["sim_seconds"])).encode())
for arr in (obs["rgb"], obs["depth"], info["segmentation"], *info["objects"].values()):
    h.update(np.ascontiguousarray(arr).tobytes())
env.close()
print(h.hexdigest())
"""


def test_same_seed_same_episode_bit_for_bit_in_two_processes():
    # Seeds 11, 11, 12: the third run shows the digest covers the episode's data (a digest that
    # ignored it would make the first two agree vacuously).
    environ = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    runs = [
        subprocess.Popen(
            [sys.executable, "-c", _RUN, str(seed)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=environ,
        )
        for seed in (11, 11, 12)
    ]
    digests = []
    for run in runs:
        out, err = run.communicate(timeout=300)
        assert run.returncode == 0, err
        digests.append(out.strip().splitlines()[-1])
    assert len(digests[0]) == 64 and digests[0] == digests[1] != digests[2]


@pytest.fixture(scope="module")
def blind():
    env = BrickPileEnv(render_sensor=False, max_moves=100)
    yield env
    env.close()


@pytest.mark.parametrize(
    "action, message",
    [
        ([np.nan, 0.0, 0.05, 0.0], r"action\[0\] \(x\) = nan is not finite"),
        ([0.0, np.inf, 0.05, 0.0], r"action\[1\] \(y\) = inf is not finite"),
        ([0.0, 0.0, 0.5, 0.0], r"action\[2\] \(z\) = 0.5 is outside \[0, 0.2\]"),
        ([0.0, 0.0, 0.05, 4.0], r"action\[3\] \(yaw\) = 4 is outside"),
        ([0.0, 0.0, 0.05], r"shape \(3,\)"),
    ],
)
def test_bad_actions_raise_value_error_naming_the_entry(blind, action, message):
    blind.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        blind.step(np.array(action))


def test_unreachable_grasp_is_a_failed_move_and_leaves_the_world_untouched(blind):
    blind.reset(seed=0)
    before = blind.ground_truth()
    _, reward, terminated, truncated, info = blind.step(np.array([-0.30, 0.0, 0.0, 0.0]))
    assert (reward, terminated, truncated) == (0.0, False, False)
    assert info["outcome"] == "unreachable" and info["sim_seconds"] == 0.0
    np.testing.assert_array_equal(info["objects"]["pos"], before["pos"])


def test_empty_spot_is_missed(blind):
    blind.reset(seed=0)
    _, reward, _, _, info = blind.step(np.array([0.2, 0.2, 0.01, 0.3]))
    assert reward == 0.0 and info["outcome"] == "missed" and not info["collided"]
    assert info["lifted"] == [] and info["moved"] == [] and info["sim_seconds"] > 5.0


def test_collision_detector_flags_palm_and_table_contacts_only():
    env = BrickPileEnv(n_bricks=1, render_sensor=False)
    env.reset(seed=0, options={"layout": "scattered"})
    scene, data, ctrl = env.scene, env.data, env.controller
    grasp = ctrl.ik.solve([0.0, 0.0, 0.05], top_down_rotation(0.0), ctrl.via_qpos)
    assert grasp.converged
    data.qpos[scene.arm_qpos] = grasp.qpos
    adr = scene.object_qpos[0]

    def put_brick_at(point):
        data.qpos[adr : adr + 3] = point
        data.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(scene.model, data)
        return ctrl.collision()

    assert not put_brick_at([0.0, 0.0, 0.05])  # between the open fingers: no bad contact
    palm = data.xpos[mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, "jaco/hand/hand")]
    assert put_brick_at(palm)  # inside the palm
    assert not put_brick_at([0.3, 0.2, 0.0096])  # back on the table, away from the hand
    low = ctrl.ik.solve([0.1, 0.0, -0.03], top_down_rotation(0.0), grasp.qpos)
    data.qpos[scene.arm_qpos] = low.qpos
    data.qpos[scene.finger_qpos] = 1.3
    mujoco.mj_forward(scene.model, data)
    assert ctrl.collision()  # fingertips pressed into the table
    env.close()


def test_truncation_after_max_moves_and_no_step_after_the_end():
    env = BrickPileEnv(render_sensor=False, max_moves=2)
    env.reset(seed=0)
    far = np.array([0.2, 0.25, 0.05, 0.0])
    assert env.step(far)[3] is False
    _, _, terminated, truncated, _ = env.step(far)
    assert (terminated, truncated) == (False, True)
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step(far)
    env.close()


def test_step_before_reset_says_so():
    env = BrickPileEnv(render_sensor=False)
    with pytest.raises(RuntimeError, match=r"step\(\) called before reset\(\): call reset"):
        env.step(np.array([0.2, 0.25, 0.05, 0.0]))
    env.close()


def test_clearing_the_table_terminates_with_reward_and_the_arm_parked():
    env = BrickPileEnv(n_bricks=1)
    _, info = env.reset(seed=2, options={"layout": "scattered"})
    obs, reward, terminated, truncated, info = env.step(oracle_grasp(info["objects"], 0)[0])
    assert info["outcome"] == "success" and info["moved"] == [0] and info["lifted"] == [0]
    assert (reward, terminated, truncated) == (1.0, True, False)
    assert not info["objects"]["on_table"][0]
    assert env.scene.spec.drop_zone.contains(info["objects"]["pos"][:1])[0]
    assert not (info["segmentation"] >= 0).any()  # nothing left in view
    park = env.scene.spec.arm.park_qpos
    np.testing.assert_allclose(env.data.qpos[env.scene.arm_qpos], park, atol=0.05)
    env.close()


def test_oracle_grasps_on_isolated_bricks_succeed_at_least_90_percent():
    # 8 scattered layouts x 4 bricks (one of each Duplo type); measured 32/32.
    env = BrickPileEnv(n_bricks=4, render_sensor=False, max_moves=100)
    results = []
    for seed in range(8):
        env.reset(seed=100 + seed, options={"layout": "scattered"})
        for i in range(4):
            action, spread = oracle_grasp(env.ground_truth(), i)
            assert spread <= 0.04
            results.append(i in env.step(action)[4]["moved"])
    env.close()
    assert len(results) == 32 and np.mean(results) >= 0.90


def test_oracle_grasps_in_piles_succeed_in_most_trials(blind):
    # The highest flat (tilt < 15 deg) brick of a 12-brick pile whose closing width is <= 4 cm
    # (the highest graspable one if none is flat); measured 23/40 and 27/40 on two seed sets.
    results = []
    for seed in range(30):
        _, info = blind.reset(seed=100 + seed)
        o = info["objects"]
        graspable = [i for i in range(len(o["pos"])) if oracle_grasp(o, i)[1] <= 0.04]
        flat = [
            i
            for i in graspable
            if np.abs(object_rotation(o["quat"][i])[2]).max() > np.cos(np.radians(15))
        ]
        i = max(flat or graspable, key=lambda k: o["pos"][k, 2])
        results.append(i in blind.step(oracle_grasp(o, i)[0])[4]["moved"])
    assert np.mean(results) > 0.5


def test_grasps_come_from_friction_not_from_a_scripted_attachment():
    env = BrickPileEnv(n_bricks=4, render_sensor=False, max_moves=100)
    model = env.scene.model
    assert model.neq == 0 and model.nmocap == 0  # no welds, no kinematic bodies
    model.geom_friction[env.scene.object_geom, 0] = 0.02
    model.geom_friction[env.scene.finger_geoms, 0] = 0.02
    outcomes = []
    for seed in range(3):
        env.reset(seed=100 + seed, options={"layout": "scattered"})
        outcomes.append(env.step(oracle_grasp(env.ground_truth(), 0)[0])[4]["outcome"])
    assert "success" not in outcomes
    env.close()


def test_render_modes_show_the_scene_camera():
    env = BrickPileEnv(render_mode="rgb_array", sensor="ideal")
    obs, _ = env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert not np.array_equal(frame, obs["rgb"])
    env.close()
    env = BrickPileEnv(render_mode="depth_array", render_sensor=False)
    env.reset(seed=0)
    depth = env.render()
    assert depth.shape == (480, 640) and depth.dtype == np.float32 and depth.min() > 0
    env.close()
    assert BrickPileEnv(render_sensor=False).render() is None
