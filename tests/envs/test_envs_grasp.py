"""The grasp cycle does what the action says: pose at closing, dtypes, legs, honest outcomes."""

import mujoco
import numpy as np
import pytest

from envs import BrickPileEnv
from envs.grasp import GraspPlan
from envs.jaco import FINGER_CLOSED
from envs.oracle import oracle_grasp

# The issue's acceptance bounds: the fingertips' meeting point (the grasp-centre site) when the
# fingers start closing is within 3 mm and 3 degrees of the action, every arm joint within
# 0.05 rad of the planned grasp pose.
_POS_TOL = 0.003
_YAW_TOL = np.radians(3.0)
_JOINT_TOL = 0.05


def yaw_error(a, b):
    return abs((a - b + np.pi) % (2 * np.pi) - np.pi)


@pytest.fixture(scope="module")
def lone():
    """One brick on the table, far from every grasp point below (seed 0: at (0.02, -0.11))."""
    env = BrickPileEnv(n_bricks=1, render_sensor=False, max_moves=1000)
    env.reset(seed=0, options={"layout": "scattered"})
    assert np.linalg.norm(env.ground_truth()["pos"][0, :2] - (0.023, -0.111)) < 0.002
    yield env
    env.close()


# Reachable grasps spread over the work area, yaws on both sides of the hand's turn, and heights
# including 0.05 and 0.11, where (z + 0.1) - z rounds above 0.1 in float64 (the old plan gave
# the descent an 11th point there and closed 1 cm high).
_GRID = [
    (x, y, z, yaw)
    for x, y in [(-0.15, 0.2), (0.15, 0.2), (-0.25, 0.1), (-0.2, -0.25)]
    for z, yaw in [(0.004, 2.9), (0.05, -0.4), (0.11, 1.2), (0.155, -2.6)]
]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_hand_closes_where_the_action_says_for_both_dtypes(lone, dtype):
    for point in _GRID:
        action = np.array(point, dtype=dtype)
        info = lone.step(action)[4]
        assert info["outcome"] == "missed" and info["touched"] == []
        pose = info["close_pose"]
        target = action.astype(np.float64)
        assert np.linalg.norm(pose[:3] - target[:3]) < _POS_TOL, (point, pose)
        assert yaw_error(pose[3], target[3]) < _YAW_TOL, (point, pose)
        assert info["close_error"] < _JOINT_TOL


def test_plan_is_named_legs_ending_exactly_at_the_action(lone):
    ctrl = lone.controller
    for z in (0.05, 0.11):  # float64 heights where (z + 0.1) - z > 0.1
        action = np.array([0.15, 0.2, z, 0.7])
        plan = ctrl.plan(action)
        assert isinstance(plan, GraspPlan)
        assert len(plan.descent) == 10 and len(plan.lift) == 15
        pos, rot = ctrl.ik.forward(plan.grasp)
        assert np.linalg.norm(pos - action[:3]) < 2e-4
        assert yaw_error(np.arctan2(rot[1, 0], rot[0, 0]), 0.7) < 2e-3
        top, _ = ctrl.ik.forward(plan.approach)
        assert top[2] == pytest.approx(z + 0.10, abs=2e-4)
    # yaw and yaw + pi are executed as given: finger 1 on opposite sides.
    a, b = ctrl.plan([0.2, 0.2, 0.05, 0.3]), ctrl.plan([0.2, 0.2, 0.05, 0.3 + np.pi])
    yaw_a = np.arctan2(*ctrl.ik.forward(a.grasp)[1][1::-1, 0])
    yaw_b = np.arctan2(*ctrl.ik.forward(b.grasp)[1][1::-1, 0])
    assert yaw_error(yaw_a, yaw_b) == pytest.approx(np.pi, abs=4e-3)


def test_wrist_does_not_swing_while_closing(lone):
    # A large wrist turn in the approach leg (yaw far from the via pose's 0): while the fingers
    # close (commanded closed, hand still at the grasp height) the hand's yaw stays within 3
    # degrees of the action.
    scene, action = lone.scene, np.array([0.15, 0.2, 0.02, 3.0])
    closing = []

    def record(data):
        pos = data.site_xpos[scene.grasp_site]
        if data.ctrl[scene.finger_act[0]] == FINGER_CLOSED and pos[2] < action[2] + 0.005:
            rot = data.site_xmat[scene.grasp_site].reshape(3, 3)
            closing.append(np.arctan2(rot[1, 0], rot[0, 0]))

    lone.controller.on_control_step = record
    try:
        info = lone.step(action)[4]
    finally:
        lone.controller.on_control_step = None
    assert info["close_error"] < _JOINT_TOL
    assert len(closing) >= 0.2 / 0.012  # the "closed" rule takes at least 0.2 s
    assert max(yaw_error(y, action[3]) for y in closing) < _YAW_TOL


def test_finger_on_a_neighbour_is_reported_as_obstructed():
    env = BrickPileEnv(n_bricks=2, render_sensor=False, max_moves=10)
    env.reset(seed=3, options={"layout": "scattered"})
    action, _ = oracle_grasp(env.ground_truth(), 0)
    # Put brick 1 flat where finger 1 comes down (it opens ~9 cm along +(cos yaw, sin yaw)).
    data, scene = env.data, env.scene
    close = np.array([np.cos(action[3]), np.sin(action[3])])
    adr = scene.object_qpos[1]
    data.qpos[adr : adr + 2] = action[:2] + 0.085 * close
    data.qpos[adr + 2] = env.ground_truth()["size"][1][2] / 2 + 0.02  # on a 2 cm shim: raised
    data.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
    model = scene.model
    model.body_gravcomp[scene.object_body[1]] = 1.0  # hold it there
    mujoco.mj_forward(model, data)
    info = env.step(action)[4]
    env.close()
    # The raised neighbour stops finger 1 above the target's side: nothing is lifted, and the
    # outcome names the neighbour as the cause rather than a plain miss.
    assert info["target"] == 0 and 1 in info["touched"]
    assert info["lifted"] == [] and info["outcome"] == "obstructed"


def test_pre_close_opening_is_a_fifth_action_entry(lone):
    scene, fingers = lone.scene, []

    def record(data):  # finger angles while the hand is low, before the close command
        if (
            data.ctrl[scene.finger_act[0]] != FINGER_CLOSED
            and data.site_xpos[scene.grasp_site][2] < 0.06
        ):
            fingers.append(data.qpos[scene.finger_qpos].copy())

    lone.controller.on_control_step = record
    try:
        info = lone.step(np.array([0.15, 0.2, 0.05, 0.3, 0.8]))[4]
    finally:
        lone.controller.on_control_step = None
    assert info["outcome"] == "missed"
    # The finger servos (kp 2, frictionloss 0.1 N m) stop within 0.05 rad short of the target.
    assert np.all((fingers[-1] > 0.8 - 0.05) & (fingers[-1] <= 0.8))
    with pytest.raises(ValueError, match=r"action\[4\] \(opening\) = 1.3 is outside \[0.15, 1\]"):
        lone.step(np.array([0.15, 0.2, 0.05, 0.3, 1.3]))
    with pytest.raises(ValueError, match="preclose=2"):
        BrickPileEnv(n_bricks=1, preclose=2.0)


def test_restore_then_step_repeats_the_step_exactly():
    env = BrickPileEnv(n_bricks=3, render_sensor=False, max_moves=4)
    env.reset(seed=4)
    snap = env.snapshot()
    action = oracle_grasp(env.ground_truth(), 0)[0]
    first = env.step(action)[4]
    env.restore(snap)
    again = env.step(action)[4]
    env.close()
    for key in ("outcome", "moved", "lifted", "touched", "sim_seconds"):
        assert first[key] == again[key]
    for key in ("pos", "quat", "on_table"):
        np.testing.assert_array_equal(first["objects"][key], again["objects"][key])
    np.testing.assert_array_equal(first["close_pose"], again["close_pose"])
