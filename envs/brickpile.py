"""BrickPile-v0: clear a pile of toy bricks from a table with a simulated Kinova Jaco arm."""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from typing import Any, TypeVar, cast

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from brickpile.interface import (
    ACTION_FIELDS,
    ACTION_HIGH,
    ACTION_LOW,
    ACTION_SPACE_HIGH,
    ACTION_SPACE_LOW,
    FINGER_OPEN,
    FINGER_PRECLOSE,
    PRECLOSE_MAX,
    StepInfo,
    in_action_bounds,
)
from envs.camera import camera_dict
from envs.conditions import Palette, Physics, recolour, resolve_env_args, resolve_palette
from envs.grasp import GraspController, GraspResult
from envs.layouts import Layout, LayoutName, make_layout
from envs.objects import ObjectSet, ObjectSpec, make_object_set, slot_shapes
from envs.oracle import object_rotation
from envs.pile import settle
from envs.recording import FrameRecorder
from envs.rendering import Renderers, SensorFrame
from envs.scene import Scene, SceneSpec, apply_objects, build_scene
from envs.sensor import Sensor, SensorName, make_sensor

__all__ = [
    "ACTION_HIGH",
    "ACTION_LOW",
    "PRECLOSE_MAX",
    "BrickPileEnv",
    "in_action_bounds",
]

# After a grasp cycle the remaining pile may still move: settle at most this long, s.
_POST_SETTLE_MAX = 1.0
# An object is on the table while its centre is over the table top and below this height, m.
_ON_TABLE_MAX_Z = 0.30
# Objects out of play are parked here (below the floor, out of every camera's view) with
# collisions off and gravity compensated, so they cost nothing.
_STORAGE_Z = -3.0
# The object "at" a grasp: the one whose footprint (grown by this margin, m) holds the grasp
# centre, of those whose vertical extent holds it; see _object_at.
_AT_MARGIN = 0.003
_Result = TypeVar("_Result")


class BrickPileEnv(gym.Env):
    """## Description

    A pile of toy bricks lies on a table; a Kinect-like RGB-D camera looks at it from above and
    in front, and a 6-DOF Kinova Jaco arm with a three-finger hand tries to move one brick per
    step off the table into a tray beside it (Pajarinen & Kyrki, section IV). The pile is made
    by emptying a box of bricks onto the table and simulating until it is still. Grasps succeed
    or fail by MuJoCo contact and friction alone.

    ## Action Space

    A top-down grasp, `Box(5,)` float64, in the table frame (origin at the centre of the table
    top, z up, x away from the robot; bounds in `brickpile.interface`, widened by 1e-6 relative
    so that float32 values of them are inside):

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | x of the grasp centre (the point between the fingertips) | -0.30 | 0.30 | m |
    | 1 | y of the grasp centre | -0.30 | 0.30 | m |
    | 2 | z of the grasp centre when the fingers close | 0.0 | 0.20 | m |
    | 3 | yaw: the fingers close along (cos yaw, sin yaw, 0) | -pi | pi | rad |
    | 4 | opening: the pre-close finger angle the hand descends with | 0.15 | 1.0 | rad |

    A 4-entry action `[x, y, z, yaw]` gets the `preclose` argument as its opening. A step runs a
    whole grasp cycle: approach, descend, close until the fingers stop, lift, carry to the tray,
    release, return to the parked pose. A pose the arm cannot reach is a failed move (outcome
    `"unreachable"`); NaN/inf or out-of-bounds actions raise `ValueError`.

    ## Observation Space

    `Dict(rgb=Box(0, 255, (H, W, 3), uint8), depth=Box(0, far, (H, W), float32))`, default
    H x W = 480 x 640, fx = fy = 525 px, rendered with the arm parked out of view. Depth is the z
    coordinate in the camera frame (OpenCV axes), metres, 0 where invalid; the `sensor` argument
    chooses its model (`envs.sensor`): `"kinect"` (default, fitted to real Kinect v1 frames:
    quantised disparity, correlated noise, invalid pixels at jumps and in the projector's
    shadow), `"nguyen"` (Nguyen et al., 3DIMPVT 2012) or `"ideal"` (exact).

    `info` of reset and step (`brickpile.interface.ResetInfo`, `StepInfo`; ARCHITECTURE.md):
    `"camera"`, `"segmentation"` ((H, W) int32 object index, -1 elsewhere), `"objects"` (`pos`,
    `quat`, `size`, `on_table`, `color`), `"fixtures"` (the bin's walls as boxes) and
    `"sim_seconds"`; a step adds `"outcome"`, `"moved"` (objects that reached the tray),
    `"lifted"`, `"fell"`, `"collided"`, `"touched"`, `"target"`, `"close_pose"` and
    `"close_error"`. Outcomes (`envs.grasp.OUTCOMES`): `"success"` (an object reached the
    tray), `"unreachable"`, `"dropped"` (lifted, ended off the table), `"slipped"` (lifted, fell
    back), `"collided"` (palm or arm touched something, or a finger the table or a wall),
    `"obstructed"` (a finger touched another object), `"missed"`.

    ## Rewards

    1.0 if at least one object reached the tray during the step, else 0.0. Objects that leave
    the table elsewhere are removed from play without reward.

    ## Starting State

    The arm parked, fingers open; `n_bricks` objects poured at random orientations into a
    bottomless 10 x 10 cm box on the table, settled, the box lifted away, and the pile simulated
    until every point moves slower than 2 mm/s. The `layout` argument (or
    `reset(options={"layout": ...})`) chooses the scene: `"pile"` (this), `"bin"` (the same
    pour inside a 20 x 20 cm bin whose 4 cm walls stay; the walls are `info["fixtures"]`) or
    `"scattered"` (objects apart, upright). All randomness comes from the reset seed.

    ## Episode End

    Terminated when no object is left on the table; truncated after `max_moves` steps (the
    environment truncates itself; the id is registered without `max_episode_steps`). `step`
    before `reset` or after the end raises `RuntimeError`.

    ## Arguments

    `n_bricks=12` objects poured; `max_moves=6` steps before truncation (the paper's six moves);
    `image_size=(480, 640)` the sensor image (intrinsics scale with it); `render_mode=None`:
    `"rgb_array"` or `"depth_array"` (a scene camera, now) or `"rgb_array_list"` (its frames of
    the last grasp cycle at `render_fps=30`; `envs.recording.RecordGraspVideo`);
    `objects="bricks"` (the Duplo-like set) or `"training"` (fresh boxes, tiles and cylinders at
    every reset); `render_sensor=True` (False: blank observations, no segmentation, for bulk
    grasp runs); `preclose` the opening of 4-entry actions (`envs.jaco.FINGER_PRECLOSE`);
    `palette=None` (the set's colours; 1-4 of the brick colours, 1: all alike; or RGB triples;
    `envs.conditions`); `layout="pile"` (`"bin"`, `"scattered"`, a registered name or an
    `envs.layouts.Layout`); `sensor="kinect"` (`"nguyen"`, `"ideal"`, a registered name or an
    `envs.sensor.Sensor`); `physics="full"` (`"sleep"`: MuJoCo's sleeping, ~2x faster cycles;
    `"fast"`: the return to park skipped where clear); `depth_noise=None` (a record of whether
    the sensor adds noise; False with a noisy sensor is a `ValueError`).

    Unknown values raise `ValueError` naming the argument. `env.unwrapped.config` holds the
    resolved arguments (`BrickPileEnv(**config)` rebuilds the environment; the experiments write
    it to each run's `env.json`).

    ## Version History

    * v0: this environment.
    * v1: `BrickPile-v1` (`envs.brickpile_v1.BrickPileV1Env`) adds a push primitive and a
      7-entry action; v0 is unchanged by it.
    """

    metadata = {"render_modes": ["rgb_array", "depth_array", "rgb_array_list"], "render_fps": 30}
    # The arm's controller (BrickPile-v1's also pushes).
    controller_class: type[GraspController] = GraspController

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
        physics: Physics = "full",
        depth_noise: bool | None = None,
    ) -> None:
        # First statement: locals() holds exactly the constructor's arguments here.
        self._config = self._resolve(
            {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        )
        self._preclose = self._config["preclose"]
        colours = resolve_palette(palette)
        self.metadata = {**type(self).metadata, "render_fps": float(render_fps)}
        self._recorder = FrameRecorder(self._video_frame, render_fps)
        self._colours = colours
        self._n = int(n_bricks)
        self._max_moves = int(max_moves)
        self._sensor: Sensor = make_sensor(self._config["sensor"])
        self._size = self._config["image_size"]
        self._objects_kind: ObjectSet = objects
        self._render_sensor = bool(render_sensor)
        self.render_mode = render_mode
        self._scene = build_scene(SceneSpec(slot_shapes=slot_shapes(self._n, objects)))
        self._data = mujoco.MjData(self._scene.model)
        self._controller = self.controller_class(self._scene, self._data, self._config["physics"])
        self._renderers = Renderers(self._scene)
        model = self._scene.model
        self._contype = model.geom_contype[self._scene.object_geom].copy()
        self._conaffinity = model.geom_conaffinity[self._scene.object_geom].copy()
        h, w = self._size
        far = self._scene.spec.camera.depth_range[1]
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (h, w, 3), np.uint8),
                "depth": spaces.Box(0.0, far, (h, w), np.float32),
            }
        )
        # float64, so that the agents' float64 commands are inside it as they are executed.
        self.action_space = spaces.Box(ACTION_SPACE_LOW, ACTION_SPACE_HIGH, dtype=np.float64)
        self._specs: tuple[ObjectSpec, ...] = ()
        self._in_play = np.zeros(self._n, bool)
        self._final_pos = np.zeros((self._n, 3))
        self._final_quat = np.zeros((self._n, 4))
        self._moves = 0
        self._done = True
        self._layout: Layout = make_layout(self._config["layout"])
        # Public: wall seconds the last reset/step spent rendering the sensor observation, for
        # timing breakdowns (kept out of ``info`` so that ``info`` stays deterministic).
        self.last_render_seconds = 0.0

    @property
    def scene(self) -> Scene:
        """The compiled :class:`envs.scene.Scene` (model and indices)."""
        return self._scene

    @classmethod
    def resolve_config(cls, **kwargs: Any) -> dict[str, Any]:
        """What ``BrickPileEnv(**kwargs).config`` would be, checked, without building the scene.

        Raises:
            TypeError: For an argument the constructor does not take.
            ValueError: For a bad value, naming the argument (as the constructor does).
        """
        bound = inspect.signature(cls.__init__).bind(None, **kwargs)
        bound.apply_defaults()
        return cls._resolve({k: v for k, v in bound.arguments.items() if k != "self"})

    @classmethod
    def _resolve(cls, args: dict[str, Any]) -> dict[str, Any]:
        return resolve_env_args(
            args,
            render_modes=tuple(cls.metadata["render_modes"]),
            preclose_range=(FINGER_OPEN, PRECLOSE_MAX),
        )

    @property
    def config(self) -> dict[str, Any]:
        """The resolved constructor arguments (a copy): ``BrickPileEnv(**env.config)`` rebuilds
        this environment; record it with every result."""
        return dict(self._config)

    @property
    def renderers(self) -> Renderers:
        """The env's offscreen renderers (sensor captures and scene views, one GL context each)."""
        return self._renderers

    @property
    def controller(self) -> GraspController:
        """The grasp controller (IK solver, collision test) driving the arm."""
        return self._controller

    @property
    def data(self) -> mujoco.MjData:
        """The live simulation state."""
        return self._data

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        scene, model, data = self._scene, self._scene.model, self._data
        layout = make_layout(
            (options or {}).get("layout", self._config["layout"]), "options['layout']"
        )
        specs = make_object_set(self._objects_kind, self._n, self.np_random)
        self._specs = recolour(specs, self._colours)
        apply_objects(scene, self._specs)
        model.geom_contype[scene.object_geom] = self._contype
        model.geom_conaffinity[scene.object_geom] = self._conaffinity
        model.body_gravcomp[scene.object_body] = 0.0
        mujoco.mj_resetData(model, data)
        mujoco.mj_setConst(model, data)
        park = self._controller.park_qpos
        data.qpos[scene.arm_qpos] = park
        data.ctrl[scene.arm_act] = park
        data.qpos[scene.finger_qpos] = FINGER_OPEN
        data.ctrl[scene.finger_act] = FINGER_OPEN
        self._layout = layout
        layout.setup(scene)
        report = layout.place(scene, data, self._specs, self.np_random)
        self._in_play = np.ones(self._n, bool)
        self._moves = 0
        self._done = False
        obs, info = self._observe()
        info["sim_seconds"] = report.sim_seconds
        if self.render_mode == "rgb_array_list":
            self._recorder.take()
            self._recorder.add()
        return obs, info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, StepInfo]:
        self._check_running()
        return self._grasp_step(self._validate(action))

    def _check_running(self) -> None:
        if self._done:
            when = "after the episode ended" if self._specs else "before reset()"
            raise RuntimeError(f"step() called {when}: call reset() first")

    def _grasp_step(
        self, act: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, StepInfo]:
        """One grasp cycle for a validated ``[x, y, z, yaw(, opening)]``."""
        opening = float(act[4]) if len(act) == 5 else self._preclose
        before = self._in_play.copy()
        target = self._object_at(act[:3])
        result = self._execute(act[:4], opening)
        sim = result.sim_seconds
        if result.reachable:
            sim += settle(self._scene, self._data, before, _POST_SETTLE_MAX, 0.0).sim_seconds
        obs, info, moved, fell, terminated, truncated = self._end_move(before)
        info.update(
            outcome=_outcome(result, moved, fell, target),
            moved=moved,
            fell=fell,
            lifted=list(result.lifted),
            collided=result.collided,
            touched=list(result.touched),
            target=target,
            close_pose=result.close_pose,
            close_error=result.close_error,
            sim_seconds=sim,
        )
        return obs, (1.0 if moved else 0.0), terminated, truncated, cast(StepInfo, info)

    def _end_move(
        self, before: np.ndarray
    ) -> tuple[dict[str, np.ndarray], dict[str, Any], list[int], list[int], bool, bool]:
        """After a move's physics: take objects in the tray or off the table out of play, count
        the move, observe. Returns ``(obs, info, moved, fell, terminated, truncated)``."""
        pos = self._positions()
        in_zone = self._scene.spec.drop_zone.contains(pos) & before
        left = before & ~self._on_table(pos) & ~in_zone
        self._remove(in_zone | left)
        moved = [int(i) for i in np.flatnonzero(in_zone)]
        fell = [int(i) for i in np.flatnonzero(left)]
        self._moves += 1
        terminated = not self._in_play.any()
        truncated = not terminated and self._moves >= self._max_moves
        self._done = terminated or truncated
        obs, info = self._observe()
        if self.render_mode == "rgb_array_list":
            self._recorder.add()
        return obs, info, moved, fell, terminated, truncated

    def render(self) -> np.ndarray | list[np.ndarray] | None:
        if self.render_mode is None:
            return None
        if self.render_mode == "rgb_array_list":
            return self._recorder.take()
        if self.render_mode == "rgb_array":
            return self._scene_view()
        return self._renderers.view(
            self._data, self._scene.spec.scene_camera, self._size, depth=True
        )

    def _scene_view(self) -> np.ndarray:
        return self._renderers.view(self._data, self._scene.spec.scene_camera, self._size)

    def _video_frame(self) -> np.ndarray:
        cam = self._scene.spec.scene_camera
        return self._renderers.view(self._data, cam, self._size, shadows=False)

    def _execute(self, action: np.ndarray, opening: float) -> GraspResult:
        """The grasp cycle; with ``rgb_array_list`` its frames are recorded meanwhile."""
        return self._recorded(lambda: self._controller.execute(action, opening))

    def _recorded(self, cycle: Callable[[], _Result]) -> _Result:
        """Run ``cycle()`` (a grasp or push cycle); with ``rgb_array_list`` its frames are
        recorded meanwhile."""
        if self.render_mode != "rgb_array_list":
            return cycle()
        controller, before = self._controller, self._controller.on_control_step
        self._recorder.start(self._data.time)
        record = self._recorder.on_control_step

        def hook(data: mujoco.MjData) -> None:
            record(data)
            if before is not None:
                before(data)

        controller.on_control_step = hook
        try:
            return cycle()
        finally:
            controller.on_control_step = before

    def close(self) -> None:
        self._renderers.close()

    def __reduce_ex__(self, protocol: object) -> Any:
        raise TypeError(
            "BrickPileEnv cannot be copied or pickled: it owns OpenGL contexts and a live MuJoCo "
            "simulation. Make a new one with the same arguments "
            "(BrickPileEnv(**env.unwrapped.config) or gymnasium.make(env.spec)) and reset it "
            "with the same seed: episodes are deterministic given the seed and the actions."
        )

    def ground_truth(self) -> dict[str, np.ndarray]:
        """The objects' ground truth now (the ``info["objects"]`` dict), without rendering."""
        pos = self._positions()
        quat = self._data.qpos[self._scene.object_qpos[:, None] + np.arange(3, 7)].copy()
        pos[~self._in_play] = self._final_pos[~self._in_play]
        quat[~self._in_play] = self._final_quat[~self._in_play]
        return {
            "pos": pos,
            "quat": quat,
            "size": np.array([s.size for s in self._specs], dtype=np.float64),
            "on_table": self._in_play.copy(),
            "color": np.array([s.color for s in self._specs], dtype=np.float64),
        }

    def snapshot(self) -> dict[str, Any]:
        """The episode's full state now, for :meth:`restore` (e.g. to try several grasps on
        one pile: restore, then step again gives exactly what stepping from here gives)."""
        model, scene = self._scene.model, self._scene
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, self._data, state, spec)
        return {
            "physics": state,
            "contype": model.geom_contype[scene.object_geom].copy(),
            "conaffinity": model.geom_conaffinity[scene.object_geom].copy(),
            "gravcomp": model.body_gravcomp[scene.object_body].copy(),
            "in_play": self._in_play.copy(),
            "final_pos": self._final_pos.copy(),
            "final_quat": self._final_quat.copy(),
            "moves": self._moves,
            "done": self._done,
            "rng": self.np_random.bit_generator.state,
            "specs": self._specs,
        }

    def restore(self, snap: dict[str, Any]) -> None:
        """Return to a state taken by :meth:`snapshot` in this episode."""
        if snap["specs"] != self._specs:
            raise ValueError("the snapshot belongs to another episode (its objects differ)")
        model, scene = self._scene.model, self._scene
        mujoco.mj_setState(model, self._data, snap["physics"], mujoco.mjtState.mjSTATE_INTEGRATION)
        model.geom_contype[scene.object_geom] = snap["contype"]
        model.geom_conaffinity[scene.object_geom] = snap["conaffinity"]
        model.body_gravcomp[scene.object_body] = snap["gravcomp"]
        self._in_play = snap["in_play"].copy()
        self._final_pos = snap["final_pos"].copy()
        self._final_quat = snap["final_quat"].copy()
        self._moves, self._done = snap["moves"], snap["done"]
        self.np_random.bit_generator.state = snap["rng"]
        mujoco.mj_forward(model, self._data)

    def _validate(self, action: np.ndarray) -> np.ndarray:
        act = np.asarray(action, dtype=np.float64)
        if act.shape not in ((4,), (5,)):
            hint = (
                " (a (7,) action is BrickPile-v1's layout [primitive, x, y, z, yaw, opening, "
                "length], brickpile.interface.V1_ACTION_FIELDS: make BrickPile-v1 to push)"
                if act.shape == (7,)
                else ""
            )
            raise ValueError(
                f"action has shape {act.shape}, expected (5,) = [x, y, z, yaw, pre-close "
                f"finger angle] or (4,) = [x, y, z, yaw] (the env's preclose applies){hint}"
            )
        check_entries(
            act, ACTION_FIELDS, ACTION_LOW, ACTION_HIGH, ACTION_SPACE_LOW, ACTION_SPACE_HIGH
        )
        return act

    def _object_at(self, point: np.ndarray) -> int:
        """The object in play whose footprint (grown by _AT_MARGIN) holds ``point`` in x, y and
        whose vertical extent holds its z (the nearest in z if none does); -1 if none."""
        truth = self.ground_truth()
        best, best_gap = -1, np.inf
        for i in np.flatnonzero(self._in_play):
            rot = object_rotation(truth["quat"][i])
            half = 0.5 * truth["size"][i]
            local = rot.T @ (np.asarray(point) - truth["pos"][i])
            vertical = int(np.argmax(np.abs(rot[2, :])))
            across = [k for k in range(3) if k != vertical]
            if np.any(np.abs(local[across]) > half[across] + _AT_MARGIN):
                continue
            extent = float(np.abs(rot[2, :]) @ truth["size"][i]) / 2.0
            gap = max(0.0, abs(point[2] - truth["pos"][i][2]) - extent)
            if gap < best_gap:
                best, best_gap = int(i), gap
        return best

    def _positions(self) -> np.ndarray:
        return self._data.qpos[self._scene.object_qpos[:, None] + np.arange(3)].copy()

    def _on_table(self, pos: np.ndarray) -> np.ndarray:
        half = 0.5 * np.asarray(self._scene.spec.table.size)
        over = np.all(np.abs(pos[:, :2]) <= half, axis=1)
        return over & (pos[:, 2] > 0.0) & (pos[:, 2] < _ON_TABLE_MAX_Z)

    def _remove(self, mask: np.ndarray) -> None:
        scene, model, data = self._scene, self._scene.model, self._data
        for i in np.flatnonzero(mask):
            a, d = scene.object_qpos[i], scene.object_dof[i]
            self._final_pos[i] = data.qpos[a : a + 3]
            self._final_quat[i] = data.qpos[a + 3 : a + 7]
            data.qpos[a : a + 3] = (0.0, 0.2 * i, _STORAGE_Z)
            data.qvel[d : d + 6] = 0.0
            model.geom_contype[scene.object_geom[i]] = 0
            model.geom_conaffinity[scene.object_geom[i]] = 0
            model.body_gravcomp[scene.object_body[i]] = 1.0
        self._in_play &= ~mask
        mujoco.mj_forward(model, data)

    def _observe(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        cam = self._scene.spec.camera
        h, w = self._size
        info: dict[str, Any] = {
            "camera": camera_dict(cam, w, h),
            "objects": self.ground_truth(),
            "fixtures": self._layout.fixtures(self._scene),
        }
        self.last_render_seconds = 0.0
        if not self._render_sensor:
            obs = {"rgb": np.zeros((h, w, 3), np.uint8), "depth": np.zeros((h, w), np.float32)}
            return obs, info
        t0 = time.perf_counter()
        frame: SensorFrame = self._renderers.sensor(
            self._data, cam, self._size, self._sensor, self.np_random
        )
        self.last_render_seconds = time.perf_counter() - t0
        info["segmentation"] = frame.segmentation
        return {"rgb": frame.rgb, "depth": frame.depth}, info


def check_entries(
    act: np.ndarray,
    fields: tuple[str, ...],
    low: np.ndarray,
    high: np.ndarray,
    space_low: np.ndarray,
    space_high: np.ndarray,
) -> None:
    """``ValueError`` naming the first entry of ``act`` that is not finite or lies outside
    ``space_low`` .. ``space_high`` (the nominal ``low`` .. ``high`` with float32 slack; the
    message names the nominal bounds)."""
    for k in range(len(act)):
        if not np.isfinite(act[k]):
            raise ValueError(f"action[{k}] ({fields[k]}) = {act[k]} is not finite")
        if not space_low[k] <= act[k] <= space_high[k]:
            raise ValueError(
                f"action[{k}] ({fields[k]}) = {act[k]:.6g} is outside [{low[k]:.6g}, {high[k]:.6g}]"
            )


def _outcome(result: GraspResult, moved: list[int], fell: list[int], target: int) -> str:
    if moved:
        return "success"
    if not result.reachable:
        return "unreachable"
    if result.lifted:
        return "dropped" if set(result.lifted) & set(fell) else "slipped"
    if result.collided:
        return "collided"
    return "obstructed" if set(result.touched) - {target} else "missed"
