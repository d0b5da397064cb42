"""The ``physics`` argument: "fast" skips free-space legs only where they are clear, "sleep"
lets resting objects sleep during a cycle, "full" is what BrickPile-v0 always did, bit for bit."""

import hashlib

import mujoco
import numpy as np
import pytest

from envs import BrickPileEnv
from envs.grasp import GraspController
from envs.oracle import oracle_grasp

# One step of BrickPile-v0 (4 bricks, 60 x 80 images, seed 7, the oracle grasp on the highest
# brick), digests computed on the code before the physics argument existed (commit b700bd8):
# the physics state after the step (qpos, qvel, the objects' ground truth) and the observation
# (RGB, depth, segmentation; rendered by Mesa's llvmpipe through EGL).
_FULL_PHYSICS_DIGEST = "c652f7b3e7b8f2a4"
_FULL_OBS_DIGEST = "bf26645eea89722e"


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def _highest(objects: dict) -> int:
    return int(np.argmax(np.where(objects["on_table"], objects["pos"][:, 2], -1)))


def test_full_physics_replays_the_stored_step_bit_for_bit():
    env = BrickPileEnv(n_bricks=4, image_size=(60, 80), physics="full")
    obs, info = env.reset(seed=7)
    action = oracle_grasp(info["objects"], _highest(info["objects"]))[0]
    obs, _, _, _, info = env.step(action)
    physics = _digest(env.data.qpos, env.data.qvel, *info["objects"].values())
    observation = _digest(obs["rgb"], obs["depth"], info["segmentation"])
    skipped = env.controller.skipped_legs
    env.close()
    assert info["outcome"] == "success" and skipped == ()
    assert physics == _FULL_PHYSICS_DIGEST
    assert observation == _FULL_OBS_DIGEST


def test_default_physics_is_full():
    assert BrickPileEnv.resolve_config()["physics"] == "full"
    assert BrickPileEnv.resolve_config(physics="fast")["physics"] == "fast"


@pytest.mark.parametrize("bad", ["quick", "FULL", "", None, 1])
def test_bad_physics_is_a_value_error_naming_it(bad):
    with pytest.raises(ValueError, match=r"physics=.* is not one of \('full', 'fast', 'sleep'\)"):
        BrickPileEnv.resolve_config(physics=bad)
    with pytest.raises(ValueError, match="physics="):
        BrickPileEnv(n_bricks=1, render_sensor=False, physics=bad)


def test_controller_checks_physics_too():
    env = BrickPileEnv(n_bricks=1, render_sensor=False)
    with pytest.raises(ValueError, match="physics='slow'"):
        GraspController(env.scene, env.data, physics="slow")
    env.close()


def _lone_grasp(physics: str, legs: tuple[str, ...] | None = None):
    """The oracle grasp of a lone brick (scattered layout, seed 0: at (0.02, -0.11))."""
    env = BrickPileEnv(n_bricks=1, render_sensor=False, physics=physics)
    if legs is not None:
        env.controller.fast_legs = legs
    _, info = env.reset(seed=0, options={"layout": "scattered"})
    info = env.step(oracle_grasp(info["objects"], 0)[0])[4]
    arm = env.data.qpos[env.scene.arm_qpos].copy()
    skipped = env.controller.skipped_legs
    env.close()
    return info, skipped, arm


def test_fast_physics_grasps_a_lone_brick_as_full_does():
    full, full_skipped, full_arm = _lone_grasp("full")
    fast, fast_skipped, fast_arm = _lone_grasp("fast")
    both, both_skipped, both_arm = _lone_grasp("fast", ("via", "return"))
    assert full_skipped == () and fast_skipped == ("return",)
    assert both_skipped == ("via", "return")
    for info in (full, fast, both):
        assert info["outcome"] == "success" and info["moved"] == [0] and info["touched"] == [0]
        # The brick ends in the tray, the arm parked (after a skipped return: exactly).
        assert info["objects"]["on_table"].tolist() == [False]
    for arm in (fast_arm, both_arm):
        np.testing.assert_allclose(arm, full_arm, atol=1e-3)
    # Up to the return, the default fast cycle is the full one bit for bit.
    np.testing.assert_array_equal(fast["close_pose"], full["close_pose"])
    # Skipping the via legs too changes where the hand starts the descent by its servo
    # residual (< 1 mrad): the fingertips close within 0.5 mm and 0.1 degree of full's.
    shift = both["close_pose"] - full["close_pose"]
    assert np.linalg.norm(shift[:3]) < 5e-4 and abs(shift[3]) < np.radians(0.1)
    # What was skipped: the return (1 s leg + up to 1 s arriving), and the via legs (~3 s).
    assert (
        0.8
        < full["sim_seconds"] - fast["sim_seconds"]
        < full["sim_seconds"] - both["sim_seconds"] - 2.0
    )


def _floating_brick(physics: str, legs: tuple[str, ...] | None = None):
    """A lone-brick grasp (scattered layout, seed 0) with a second brick floating at rest at
    the via point (gravity compensated), which the hand must meet on its way. Returns how far
    the floating brick moved, the legs skipped, and whether it was ever asleep meanwhile."""
    env = BrickPileEnv(n_bricks=2, render_sensor=False, physics=physics)
    if legs is not None:
        env.controller.fast_legs = legs
    _, info = env.reset(seed=0, options={"layout": "scattered"})
    scene, data = env.scene, env.data
    a = scene.object_qpos[1]
    data.qpos[a : a + 3] = (-0.10, 0.0, 0.30)  # envs.grasp's via point
    data.qvel[scene.object_dof[1] : scene.object_dof[1] + 6] = 0.0
    scene.model.body_gravcomp[scene.object_body[1]] = 1.0
    mujoco.mj_forward(scene.model, data)
    start = data.qpos[a : a + 3].copy()
    body = scene.object_body[1]
    awake: list[int] = []
    env.controller.on_control_step = lambda d: awake.append(int(d.body_awake[body]))
    env.step(oracle_grasp(info["objects"], 0)[0])
    moved = float(np.linalg.norm(env.ground_truth()["pos"][1] - start))
    skipped = env.controller.skipped_legs
    env.close()
    return moved, skipped, min(awake) == 0


def test_fast_physics_simulates_a_leg_whose_path_is_blocked():
    """The floating brick blocks the via leg: fast must simulate it and push the brick."""
    for physics in ("full", "fast"):
        moved, skipped, _ = _floating_brick(physics, ("via", "return"))
        assert "via" not in skipped
        assert moved > 0.02


def test_sleep_physics_grasps_a_lone_brick_and_wakes_everything_after():
    full, _, full_arm = _lone_grasp("full")
    env = BrickPileEnv(n_bricks=1, render_sensor=False, physics="sleep")
    _, info = env.reset(seed=0, options={"layout": "scattered"})
    model, data = env.scene.model, env.data
    awake: list[int] = []
    env.controller.on_control_step = lambda d: awake.append(int(d.ntree_awake))
    info = env.step(oracle_grasp(info["objects"], 0)[0])[4]
    assert info["outcome"] == "success" and info["moved"] == [0] and info["touched"] == [0]
    assert info["objects"]["on_table"].tolist() == [False]
    # Every leg is simulated (nothing skipped), as long as in full, and the arm parks as there.
    assert env.controller.skipped_legs == ()
    assert info["sim_seconds"] == pytest.approx(full["sim_seconds"], abs=0.3)
    np.testing.assert_allclose(data.qpos[env.scene.arm_qpos], full_arm, atol=1e-3)
    # The resting brick slept during the cycle (fewer trees awake than the model has), and
    # the step ends with sleeping off and every tree awake.
    assert min(awake) < model.ntree and max(awake) == model.ntree
    assert not model.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    assert data.ntree_awake == model.ntree
    env.close()


def test_sleep_physics_wakes_a_resting_brick_the_hand_meets():
    """The floating brick falls asleep before the hand arrives (it never does in full); the
    contact must wake it and push it away, as in full physics."""
    full_moved, _, full_slept = _floating_brick("full")
    moved, _, slept = _floating_brick("sleep")
    assert not full_slept and slept
    assert full_moved > 0.02 and moved > 0.02


def test_sleep_physics_changes_no_reset_and_replays_from_a_snapshot():
    env = {p: BrickPileEnv(n_bricks=4, image_size=(60, 80), physics=p) for p in ("full", "sleep")}
    obs = {p: e.reset(seed=7)[0] for p, e in env.items()}
    # Sleeping is on only inside grasp cycles: the same seed pours the same pile.
    assert _digest(*obs["full"].values()) == _digest(*obs["sleep"].values())
    sleep = env["sleep"]
    objects = sleep.ground_truth()
    action = oracle_grasp(objects, _highest(objects))[0]
    snap = sleep.snapshot()
    digests = []
    for _ in range(2):
        sleep.restore(snap)
        obs_after = sleep.step(action)[0]
        digests.append(_digest(sleep.data.qpos, sleep.data.qvel, *obs_after.values()))
    assert digests[0] == digests[1]
    for e in env.values():
        e.close()


def test_physics_modes_parse_a_comma_list_and_refuse_unknown_modes():
    from envs.conditions import physics_modes

    assert physics_modes("full, sleep") == ["full", "sleep"]
    assert physics_modes("fast") == ["fast"]
    for bad in ("", " , ", "full,slow"):
        with pytest.raises(ValueError, match=r"--physics .*each mode must be one of full, fast"):
            physics_modes(bad)
