"""BrickPile-v1: the push primitive beside v0's grasp (layout, bad input, push physics, replay)."""

import hashlib
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import ClipAction, RescaleAction

import envs  # noqa: F401  (registers BrickPile-v0 and BrickPile-v1)
from brickpile.interface import (
    V1_ACTION_HIGH,
    V1_ACTION_LOW,
    V1_ACTION_SPACE_HIGH,
    V1_ACTION_SPACE_LOW,
    grasp_v1,
    in_v1_action_bounds,
    push_v1,
)
from envs import BrickPileEnv, BrickPileV1Env
from envs.oracle import oracle_grasp
from envs.push import push_end

# A 2x4 brick (63.6 x 31.8 x 19.2 mm) turned so that its long side faces a push along +x:
# its face toward -x is half its short side, 15.9 mm, behind its centre.
_FACE = 0.0159
# The closed fingertips reach ~11 mm ahead of the grasp centre along the travel (Jaco mesh,
# envs.push); a push started _GAP behind the face meets the brick after _GAP - 11 mm.
_GAP = 0.025
_REACH = 0.011
# v0's stored step (tests/envs/test_envs_physics.py: 4 bricks, 60 x 80, seed 7, the oracle
# grasp on the highest brick, physics="full"), which a v1 grasp must reproduce.
_V0_PHYSICS_DIGEST = "c652f7b3e7b8f2a4"
_V0_OBS_DIGEST = "bf26645eea89722e"


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


@pytest.fixture(scope="module")
def blind():
    env = BrickPileV1Env(n_bricks=1, render_sensor=False, max_moves=100)
    yield env
    env.close()


def _place(env: BrickPileV1Env, x: float, y: float, yaw: float, seed: int = 0) -> None:
    """Reset with one brick, then put it at rest at (x, y) on the table, turned by yaw."""
    env.reset(seed=seed, options={"layout": "scattered"})
    scene, data = env.scene, env.data
    a = scene.object_qpos[0]
    data.qpos[a : a + 3] = (x, y, 0.0096)
    data.qpos[a + 3 : a + 7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    data.qvel[:] = 0.0
    mujoco.mj_forward(scene.model, data)


def test_v1_is_registered_with_sleep_physics_and_a_7_entry_box():
    assert BrickPileV1Env.resolve_config()["physics"] == "sleep"
    assert BrickPileEnv.resolve_config()["physics"] == "full"
    env = gym.make("BrickPile-v1", n_bricks=1, render_sensor=False)
    space = env.action_space
    assert space.shape == (7,) and space.dtype == np.float64
    np.testing.assert_array_equal(space.low, V1_ACTION_SPACE_LOW)
    np.testing.assert_array_equal(space.high, V1_ACTION_SPACE_HIGH)
    # float32 slack on every entry but the primitive's, whose bounds are exact.
    assert (space.low[0], space.high[0]) == (0.0, 1.0)
    slack = V1_ACTION_HIGH[1:] - V1_ACTION_LOW[1:] - (space.high[1:] - space.low[1:])
    assert np.all(slack < 0) and np.all(slack > -1e-5)
    assert V1_ACTION_HIGH[6] == 0.10
    env.close()


def test_check_env_passes_with_only_the_known_warning():
    env = gym.make("BrickPile-v1", n_bricks=2, image_size=(60, 80), render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    known = "we recommend using a symmetric and normalized space"
    assert [str(w.message) for w in caught if known not in str(w.message)] == []
    env.close()


def test_clip_and_rescale_wrappers_give_actions_step_accepts(blind):
    clip = ClipAction(blind)
    wild = np.array([3.0, -1.0, 1.0, 0.5, -9.0, 2.0, 0.5])
    clipped = clip.action(wild)
    assert in_v1_action_bounds(clipped)
    np.testing.assert_array_equal(clipped[[0, 6]], blind.action_space.high[[0, 6]])
    np.testing.assert_array_equal(clipped[[1, 4]], blind.action_space.low[[1, 4]])
    rescale = RescaleAction(blind, -1.0, 1.0)
    for unit in (-np.ones(7), np.zeros(7), np.ones(7)):
        act = rescale.action(unit)
        assert in_v1_action_bounds(act)
        blind._validate(act)  # accepted
    centre = rescale.action(np.zeros(7))
    assert centre[0] == pytest.approx(0.5) and centre[6] == pytest.approx(0.05)


@pytest.mark.parametrize(
    "action, message",
    [
        ([np.nan, 0, 0, 0.05, 0, 0.15, 0.05], r"action\[0\] \(primitive\) = nan is not finite"),
        ([1, 0, 0, 0.05, 0, 0.15, np.nan], r"action\[6\] \(length\) = nan is not finite"),
        ([1.5, 0, 0, 0.05, 0, 0.15, 0.05], r"action\[0\] \(primitive\) = 1.5 is outside \[0, 1\]"),
        ([-0.1, 0, 0, 0.05, 0, 0.15, 0.05], r"action\[0\] \(primitive\) = -0.1 is outside"),
        ([1, 0, 0, 0.05, 0, 0.15, 0.11], r"action\[6\] \(length\) = 0.11 is outside \[0, 0.1\]"),
        ([1, 0, 0, 0.05, 0, 0.15, -0.01], r"action\[6\] \(length\) = -0.01 is outside"),
        ([1, 0.4, 0, 0.05, 0, 0.15, 0.05], r"action\[1\] \(x\) = 0.4 is outside \[-0.3, 0.3\]"),
        ([0, 0, 0, 0.05, 0, 0.15], r"shape \(6,\), BrickPile-v1 takes \(7,\) = \[primitive, x"),
        ([0, 0, 0.05, 0, 0.15], r"5-entry action is BrickPile-v0's grasp .*grasp_v1"),
        ([0, 0, 0.05, 0], r"4-entry action is BrickPile-v0's grasp"),
    ],
)
def test_bad_v1_actions_raise_value_error_naming_the_entry_or_layout(blind, action, message):
    blind.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        blind.step(np.array(action, dtype=np.float64))


def test_a_v1_action_sent_to_v0_names_the_v1_layout():
    env = BrickPileEnv(n_bricks=1, render_sensor=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(7,\).*BrickPile-v1's layout \[primitive, x"):
        env.step(push_v1(0.0, 0.0, 0.01, 0.0, 0.05))
    env.close()


def test_grasp_v1_and_push_v1_build_the_layout():
    np.testing.assert_array_equal(
        grasp_v1([0.1, -0.2, 0.01, 0.5, 0.3]), [0.0, 0.1, -0.2, 0.01, 0.5, 0.3, 0.0]
    )
    np.testing.assert_array_equal(grasp_v1([0.1, -0.2, 0.01, 0.5])[5], 0.15)
    np.testing.assert_array_equal(
        push_v1(0.1, -0.2, 0.01, 0.5, 0.07), [1.0, 0.1, -0.2, 0.01, 0.5, 0.15, 0.07]
    )
    with pytest.raises(ValueError, match=r"grasp_v1 takes .*got shape \(7,\)"):
        grasp_v1(np.zeros(7))
    assert not in_v1_action_bounds(np.zeros(5))
    assert not in_v1_action_bounds(push_v1(0.0, 0.0, 0.01, np.nan, 0.05))


@pytest.mark.parametrize(
    "start, yaw, length, end, kept",
    [
        ((0.0, 0.0), 0.0, 0.08, (0.08, 0.0), 0.08),  # inside: unchanged
        ((0.28, 0.1), 0.0, 0.10, (0.30, 0.1), 0.02),  # +x edge
        ((0.0, 0.25), np.pi / 2, 0.10, (0.0, 0.30), 0.05),  # +y edge
        ((-0.26, -0.2), np.pi, 0.10, (-0.30, -0.2), 0.04),  # -x edge
        ((0.25, 0.0), np.pi / 4, 0.10, (0.30, 0.05), 0.05 * np.sqrt(2)),  # diagonal
        ((0.30, 0.0), 0.0, 0.05, (0.30, 0.0), 0.0),  # on the edge, pushing out: nothing left
    ],
)
def test_push_end_shortens_a_push_at_the_work_area_edge(start, yaw, length, end, kept):
    # The bounds are float32 values of +-0.30 (brickpile.interface): 1.2e-8 off.
    got_end, got_length = push_end(np.array(start), yaw, length)
    np.testing.assert_allclose(got_end, end, atol=1e-7)
    assert got_length == pytest.approx(kept, abs=1e-7)


def test_unreachable_push_is_a_failed_move_and_leaves_the_world_untouched(blind):
    blind.reset(seed=0)
    before = blind.ground_truth()
    _, reward, terminated, truncated, info = blind.step(push_v1(-0.30, 0.0, 0.0, np.pi, 0.05))
    assert (reward, terminated, truncated) == (0.0, False, False)
    assert info["outcome"] == "unreachable" and info["primitive"] == "push"
    assert info["sim_seconds"] == 0.0 and np.isnan(info["push_path"]).all()
    np.testing.assert_array_equal(info["objects"]["pos"], before["pos"])
    assert info["pushed"] == [] and not info["displacement"].any()


@pytest.mark.parametrize("physics", ["sleep", "full"])
def test_a_push_along_x_moves_a_lone_brick_its_length_less_the_gap(physics):
    env = BrickPileV1Env(n_bricks=1, render_sensor=False, physics=physics)
    _place(env, 0.0, -0.05, np.pi / 2)
    length = 0.08
    start_x = 0.0 - _FACE - _GAP
    _, reward, _, _, info = env.step(push_v1(start_x, -0.05, 0.006, 0.0, length))
    env.close()
    assert info["outcome"] == "pushed" and reward == 0.0 and not info["collided"]
    assert info["touched"] == [0] and info["pushed"] == [0] and info["moved"] == []
    dx, dy, dz = info["displacement"][0]
    # The fingers meet the face after _GAP - _REACH = 14 mm and carry the brick the rest of the
    # way; +-3 mm for the fingertips' servo lag and contact compliance (measured: 66.8 mm).
    expected = length - (_GAP - _REACH)
    assert abs(dx - expected) < 0.003
    assert abs(dy) < 0.003 and abs(dz) < 0.001  # straight, still flat on the table
    assert info["rotation"][0] < np.radians(5.0)
    # The grasp centre travelled the commanded length at the commanded height and direction.
    assert info["close_pose"][3] == pytest.approx(0.0, abs=0.01) and info["close_error"] < 0.01
    path = info["push_path"]
    assert path[1, 0] - path[0, 0] == pytest.approx(length, abs=0.003)
    assert np.abs(path[:, 2] - 0.006).max() < 0.002
    assert info["push_length"] == length


def test_a_push_above_a_brick_passes_over_it():
    env = BrickPileV1Env(n_bricks=1, render_sensor=False)
    _place(env, 0.0, -0.05, np.pi / 2)
    # The closed fingertips' lowest point 3 mm above z = 0.03: 14 mm above the brick's top
    # (19.2 mm), travelling from beside it to past its far face.
    info = env.step(push_v1(-0.05, -0.05, 0.03, 0.0, 0.10))[4]
    env.close()
    assert info["outcome"] == "pushed" and info["touched"] == [] and info["pushed"] == []
    assert np.abs(info["displacement"][0]).max() < 1e-4


def test_a_push_into_the_bin_wall_collides_and_stops_there():
    env = BrickPileV1Env(n_bricks=1, render_sensor=False)
    env.reset(seed=0, options={"layout": "bin"})
    scene, data = env.scene, env.data
    a = scene.object_qpos[0]
    data.qpos[a : a + 7] = (0.25, 0.25, 0.0096, 1.0, 0.0, 0.0, 0.0)  # out of the way
    mujoco.mj_forward(scene.model, data)
    inner = scene.spec.bin.centre[0] + 0.5 * scene.spec.bin.footprint[0]  # +x wall, x = 0.08
    info = env.step(push_v1(inner - 0.05, 0.0, 0.01, 0.0, 0.10))[4]
    env.close()
    assert info["outcome"] == "collided" and info["collided"]
    # The travel stopped at the wall: the closed fingers' front against its face, which at the
    # wall's top (30 mm above the grasp centre) reaches 22 mm ahead (envs.push; measured 25 mm).
    end_x = info["push_path"][1, 0]
    assert inner - 0.03 < end_x < inner - 0.018
    assert info["close_pose"][:3] == pytest.approx(info["push_path"][0], abs=1e-12)


def _push_digest(env, action) -> str:
    obs, reward, term, trunc, info = env.step(action)
    return _digest(
        env.data.qpos,
        env.data.qvel,
        info["displacement"],
        info["push_path"],
        np.array([reward, term, trunc, info["sim_seconds"]]),
        np.frombuffer(info["outcome"].encode(), np.uint8),
    )


def test_pushes_replay_bit_for_bit_from_the_seed_and_from_a_snapshot():
    a = BrickPileV1Env(n_bricks=4, render_sensor=False)
    b = BrickPileV1Env(n_bricks=4, render_sensor=False)
    truth = a.reset(seed=3)[1]["objects"]
    b.reset(seed=3)
    x, y = truth["pos"][0, :2]
    push = push_v1(x - 0.06, y, 0.006, 0.0, 0.08)
    snap = a.snapshot()
    first = _push_digest(a, push)
    a.restore(snap)
    again = _push_digest(a, push)
    other = _push_digest(b, push)
    a.restore(snap)
    shorter = _push_digest(a, push_v1(x - 0.06, y, 0.006, 0.0, 0.07))
    a.close()
    b.close()
    assert first == again == other != shorter


def test_a_v1_grasp_is_v0_s_grasp_bit_for_bit():
    env = BrickPileV1Env(n_bricks=4, image_size=(60, 80), physics="full")
    obs, info = env.reset(seed=7)
    o = info["objects"]
    highest = int(np.argmax(np.where(o["on_table"], o["pos"][:, 2], -1)))
    obs, _, _, _, info = env.step(grasp_v1(oracle_grasp(o, highest)[0]))
    physics = _digest(env.data.qpos, env.data.qvel, *info["objects"].values())
    observation = _digest(obs["rgb"], obs["depth"], info["segmentation"])
    env.close()
    assert info["outcome"] == "success" and info["primitive"] == "grasp"
    assert "push_path" not in info and "push_length" not in info
    assert info["moved"] == [highest] and info["pushed"] == [highest]
    assert physics == _V0_PHYSICS_DIGEST and observation == _V0_OBS_DIGEST
