"""BrickPile-v1: BrickPile-v0 with a push primitive beside the grasp."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from gymnasium import spaces

from brickpile.interface import (
    FINGER_PRECLOSE,
    V1_ACTION_FIELDS,
    V1_ACTION_HIGH,
    V1_ACTION_LOW,
    V1_ACTION_SPACE_HIGH,
    V1_ACTION_SPACE_LOW,
    V1StepInfo,
)
from envs.brickpile import _POST_SETTLE_MAX, BrickPileEnv, check_entries
from envs.conditions import Palette, Physics
from envs.layouts import Layout, LayoutName
from envs.objects import ObjectSet
from envs.oracle import object_rotation
from envs.pile import settle
from envs.push import PushController, push_end
from envs.sensor import Sensor, SensorName

# An object counts as pushed when it moved more than this (m) or turned more than _PUSHED_TURN.
_PUSHED_SHIFT = 0.005
_PUSHED_TURN = np.radians(5.0)

_LAYOUT = (
    "[primitive, x, y, z, yaw, opening, length] (brickpile.interface.V1_ACTION_FIELDS; "
    "brickpile.interface.grasp_v1 / push_v1 build them)"
)


class BrickPileV1Env(BrickPileEnv):
    """## Description

    `BrickPile-v0` (its docstring holds everything not said here: scene, observations,
    layouts, sensors, the grasp cycle, rewards, episode end) with a second primitive: a
    top-down **push** with closed fingers. A push moves bricks apart or out of the way without
    taking any, so that what the camera sees afterwards (which patches moved together) says
    which patches belong to one brick.

    ## What changed from v0

    * The action has 7 entries, `[primitive, x, y, z, yaw, opening, length]` (below); v0's
      5- or 4-entry grasps are refused with a `ValueError` naming this layout
      (`brickpile.interface.grasp_v1` turns a v0 grasp into a v1 one).
    * `physics` defaults to `"sleep"` (v0: `"full"`). A v1 grasp with the same `physics` is
      v0's grasp bit for bit.
    * Step info adds `"primitive"`, `"displacement"`, `"rotation"` and `"pushed"`, and after a
      push `"push_path"` and `"push_length"` (`brickpile.interface.V1StepInfo`).
    * Pushes count as moves (`max_moves` counts every step).

    ## Action Space

    `Box(7,)` float64 (`brickpile.interface.V1_ACTION_LOW` / `V1_ACTION_HIGH`, widened by
    float32 slack as v0's: exactly what `step` accepts):

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | primitive: below 0.5 a grasp, 0.5 and above a push | 0 | 1 | - |
    | 1 | x: grasp centre (grasp), start of the travel (push) | -0.30 | 0.30 | m |
    | 2 | y: likewise | -0.30 | 0.30 | m |
    | 3 | z: grasp centre's height when closing (grasp), during the travel (push) | 0.0 | 0.20 | m |
    | 4 | yaw: closing direction (grasp), travel along (cos yaw, sin yaw) (push) | -pi | pi | rad |
    | 5 | opening: pre-close finger angle (grasp; unused by a push) | 0.15 | 1.0 | rad |
    | 6 | length: travel (push; unused by a grasp) | 0.0 | 0.10 | m |

    A grasp (entry 0 < 0.5) is v0's grasp cycle with entries 1-5. A push (entry 0 >= 0.5):
    the fingers close, the hand goes to above the start point, straight down to it (z is the
    grasp centre's height; the closed fingertips' lowest point is ~3 mm above it, so z = 0
    clears the table), travels `length` in a straight line along yaw at that height with
    fingers 2 and 3 leading (a 60 mm wide front), lifts 10 cm, opens the fingers and returns
    to the parked pose (`envs.push`). The travel is guarded: at the first bad contact (the
    grasp's collision rule: palm or arm against the table, walls or an object; a finger
    against the table or walls) the hand stops and lifts from there.

    Bad input, as for v0's entries: NaN/inf or an entry outside its bounds (the primitive
    and the length included) raise `ValueError` naming the entry; a push whose end would
    leave the work area (x, y bounds, inside the table) is shortened to end at its edge
    (`info["push_length"]` says the length travelled as commanded); a push the arm cannot
    reach (start, travel or lift) is a failed move with outcome `"unreachable"`, the arm not
    moved.

    ## Rewards

    A grasp: v0's. A push: 0 (an object pushed off the table leaves play without reward, as
    in v0).

    ## Step info

    v0's keys; after a push `"lifted"` is empty, `"target"` -1, `"close_pose"` the grasp
    centre's `[x, y, z, yaw]` when the travel started (yaw: the direction of travel; NaN when
    unreachable), `"close_error"` the largest arm-joint distance from the planned start pose
    then, `"touched"` the objects a finger touched descending or travelling, and `"outcome"`
    one of `brickpile.interface.PUSH_OUTCOMES`:

    * `"pushed"`: the push ran its course without a bad contact (it may have moved nothing);
    * `"collided"`: a bad contact descending or travelling; the travel stopped there;
    * `"unreachable"`: no IK solution for a pose of the push; the arm did not move.

    Both primitives add `"primitive"`, `"displacement"` ((n, 3) change of each object's
    position over the step), `"rotation"` ((n,) angle of its change of orientation) and
    `"pushed"` (objects that moved more than 5 mm or turned more than 5 degrees); a push adds
    `"push_path"` ((2, 3) grasp centre at the start and end of the travel, NaN when
    unreachable) and `"push_length"` (the travel commanded after shortening at the work
    area's edge). These are ground truth, for analysis: agents never read them.

    ## Arguments

    v0's, with `physics="sleep"` by default (`"full"`, `"fast"` as in v0; a push with `"fast"`
    skips its return leg where the path is clear, as a grasp does).

    ## Version History

    * v1: the push primitive, the 7-entry action, `physics="sleep"` by default.
    """

    controller_class = PushController

    def __init__(
        self,
        n_bricks: int = 12,
        max_moves: int = 6,
        image_size: tuple[int, int] = (480, 640),
        render_mode: str | None = None,
        objects: ObjectSet = "bricks",
        render_sensor: bool = True,
        preclose: float = FINGER_PRECLOSE,
        palette: Palette = None,
        layout: LayoutName | Layout = "pile",
        sensor: SensorName | Sensor = "kinect",
        render_fps: float = 30.0,
        physics: Physics = "sleep",
        depth_noise: bool | None = None,
    ) -> None:
        super().__init__(
            n_bricks=n_bricks,
            max_moves=max_moves,
            image_size=image_size,
            render_mode=render_mode,
            objects=objects,
            render_sensor=render_sensor,
            preclose=preclose,
            palette=palette,
            layout=layout,
            sensor=sensor,
            render_fps=render_fps,
            physics=physics,
            depth_noise=depth_noise,
        )
        self.action_space = spaces.Box(V1_ACTION_SPACE_LOW, V1_ACTION_SPACE_HIGH, dtype=np.float64)

    @property
    def controller(self) -> PushController:
        """The arm's controller (grasps and pushes)."""
        return cast(PushController, self._controller)

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, V1StepInfo]:
        self._check_running()
        act = self._validate(action)
        truth = self.ground_truth()
        if act[0] < 0.5:
            obs, reward, terminated, truncated, info = self._grasp_step(act[1:6])
            primitive = "grasp"
        else:
            obs, reward, terminated, truncated, info = self._push_step(act)
            primitive = "push"
        info = cast(dict[str, Any], info)
        info["primitive"] = primitive
        info.update(_motion(truth, info["objects"]))
        return obs, reward, terminated, truncated, cast(V1StepInfo, info)

    def _push_step(self, act: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, Any]:
        start = act[1:4]
        yaw = float(act[4])
        end_xy, length = push_end(start[:2], yaw, float(act[6]))
        end = np.array([end_xy[0], end_xy[1], start[2]])
        before = self._in_play.copy()
        pusher = self.controller
        result = self._recorded(lambda: pusher.execute_push(start, yaw, end))
        sim = result.sim_seconds
        if result.reachable:
            sim += settle(self._scene, self._data, before, _POST_SETTLE_MAX, 0.0).sim_seconds
        obs, info, moved, fell, terminated, truncated = self._end_move(before)
        if not result.reachable:
            outcome = "unreachable"
        else:
            outcome = "collided" if result.collided else "pushed"
        info.update(
            outcome=outcome,
            moved=moved,
            fell=fell,
            lifted=[],
            collided=result.collided,
            touched=list(result.touched),
            target=-1,
            close_pose=result.start_pose,
            close_error=result.start_error,
            sim_seconds=sim,
            push_path=result.path,
            push_length=length,
        )
        return obs, (1.0 if moved else 0.0), terminated, truncated, info

    def _validate(self, action: np.ndarray) -> np.ndarray:
        act = np.asarray(action, dtype=np.float64)
        if act.shape != (7,):
            hint = (
                f"; a {act.shape[0]}-entry action is BrickPile-v0's grasp [x, y, z, yaw(, "
                "opening)]: brickpile.interface.grasp_v1 turns a 5-entry one into BrickPile-v1's"
                if act.shape in ((4,), (5,))
                else ""
            )
            raise ValueError(
                f"action has shape {act.shape}, BrickPile-v1 takes (7,) = {_LAYOUT}{hint}"
            )
        check_entries(
            act,
            V1_ACTION_FIELDS,
            V1_ACTION_LOW,
            V1_ACTION_HIGH,
            V1_ACTION_SPACE_LOW,
            V1_ACTION_SPACE_HIGH,
        )
        return act


def _motion(before: dict[str, np.ndarray], after: dict[str, np.ndarray]) -> dict[str, Any]:
    """Each object's displacement (n, 3) and turn angle (n,) between two ground truths, and
    the objects in play before that moved more than _PUSHED_SHIFT or turned more than
    _PUSHED_TURN (0 for objects already out of play)."""
    in_play = before["on_table"]
    shift = np.where(in_play[:, None], after["pos"] - before["pos"], 0.0)
    turn = np.zeros(len(in_play))
    for i in np.flatnonzero(in_play):
        rel = object_rotation(before["quat"][i]).T @ object_rotation(after["quat"][i])
        turn[i] = float(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)))
    moved = (np.linalg.norm(shift, axis=1) > _PUSHED_SHIFT) | (turn > _PUSHED_TURN)
    return {
        "displacement": shift,
        "rotation": turn,
        "pushed": [int(i) for i in np.flatnonzero(moved & in_play)],
    }
