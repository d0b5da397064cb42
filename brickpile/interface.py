"""What crosses package boundaries: the grasp action, the finger range, the camera and info dicts.

``envs`` produces these and re-exports them; ``agents``, ``perception`` and ``sampler`` import
them from here, so that none of them loads MuJoCo, Gymnasium or OpenGL (ARCHITECTURE.md, "Data
types crossing package boundaries"). Only numpy is imported.

Grasp action of ``BrickPile-v0`` (table frame: origin at the centre of the table top, z up, x
away from the robot, y to its left), :data:`ACTION_FIELDS` in order:

====  ========  ==========================================================  ===========  ====
 #    name      meaning                                                     range        unit
====  ========  ==========================================================  ===========  ====
 0    x         grasp centre (the point between the fingertips)             -0.30, 0.30  m
 1    y         grasp centre                                                -0.30, 0.30  m
 2    z         grasp centre's height when the fingers close                 0.0, 0.20   m
 3    yaw       the fingers close along (cos yaw, sin yaw, 0)               -pi, pi      rad
 4    opening   pre-close finger angle the hand descends with               0.15, 1.0    rad
====  ========  ==========================================================  ===========  ====

The opening is optional: a 4-entry action uses the env's ``preclose`` argument.

Action of ``BrickPile-v1``, :data:`V1_ACTION_FIELDS` in order: a primitive entry, the grasp's
five entries, a push length (always seven entries; bounds :data:`V1_ACTION_LOW` ..
:data:`V1_ACTION_HIGH`):

====  =========  ========================================================  ===========  ====
 #    name       meaning                                                   range        unit
====  =========  ========================================================  ===========  ====
 0    primitive  below 0.5: grasp; 0.5 and above: push                     0, 1         -
 1-5  x .. open  a grasp: as BrickPile-v0's; a push: x, y where the travel  as above     -
                 starts, z the grasp centre's height during it, yaw the
                 direction of travel (cos yaw, sin yaw, 0); opening unused
 6    length     push travel (unused by a grasp)                           0, 0.10      m
====  =========  ========================================================  ===========  ====

:func:`grasp_v1` and :func:`push_v1` build them.
"""

from __future__ import annotations

from typing import Literal, TypedDict

import numpy as np

# --- The Jaco hand's fingers (dm_control's jaco_hand.xml: finger joints range 0.15 .. 1.35 rad).
FINGER_OPEN = 0.15
"""Finger joint angle fully open, rad (the joints' lower limit)."""
FINGER_CLOSED = 1.35
"""Finger joint angle fully closed, rad (the joints' upper limit)."""
FINGER_PRECLOSE = FINGER_OPEN
"""Default pre-close angle: the fingers descend at this angle and close from it."""
PRECLOSE_MAX = 1.0
"""Largest pre-close finger angle an action may ask for, rad: beyond it the fingertips of a
top-down hand pass below the grasp centre before they close (Jaco finger kinematics)."""

# --- The grasp action.
ACTION_FIELDS: tuple[str, ...] = ("x", "y", "z", "yaw", "opening")
"""Names of the action's entries, in order (the opening is optional)."""
# Reachable workspace of top-down grasps (grasp centre, table frame): x, y, z (m), yaw (rad),
# and the pre-close opening (rad). Inside these bounds some poses are still out of reach (near
# the base, far corners): those are failed moves with outcome "unreachable", not errors. The
# bounds are the float32 values of the nominal ones (the action space was float32 before the
# opening joined it), kept so that exactly the same actions are accepted as before.
ACTION_LOW = np.array([-0.30, -0.30, 0.0, -np.pi, FINGER_OPEN], np.float32).astype(np.float64)
"""(5,) float64 lower bounds of ``[x, y, z, yaw, opening]``."""
ACTION_HIGH = np.array([0.30, 0.30, 0.20, np.pi, PRECLOSE_MAX], np.float32).astype(np.float64)
"""(5,) float64 upper bounds of ``[x, y, z, yaw, opening]``."""


def action_tolerance(high: np.ndarray) -> np.ndarray:
    """Slack on either bound of each entry of an action whose upper bounds are ``high``: float32
    rounding (1e-6 relative, at least 1e-6), so that an action written in float32 from in-bound
    float64 values is still accepted."""
    return 1e-6 * np.maximum(1.0, np.abs(np.asarray(high, dtype=np.float64)))


ACTION_TOLERANCE = action_tolerance(ACTION_HIGH)
"""(5,) slack on either bound of each entry: float32 rounding (1e-6 relative, at least 1e-6),
so an action written in float32 from in-bound float64 values is still accepted."""
ACTION_SPACE_LOW = ACTION_LOW - ACTION_TOLERANCE
"""(5,) lowest accepted values: the action space's ``low``."""
ACTION_SPACE_HIGH = ACTION_HIGH + ACTION_TOLERANCE
"""(5,) highest accepted values: the action space's ``high``."""


def in_action_bounds(action: np.ndarray) -> bool:
    """Whether a ``[x, y, z, yaw]`` or ``[x, y, z, yaw, opening]`` action lies inside
    :data:`ACTION_LOW` .. :data:`ACTION_HIGH` with :data:`ACTION_TOLERANCE` (exactly what
    ``BrickPile-v0`` executes; what the grasp planner checks before offering a grasp).

    Entries beyond the fifth are ignored; NaN is out of bounds.
    """
    act = np.asarray(action, dtype=np.float64).ravel()[:5]
    k = act.size
    return bool(np.all((act >= ACTION_SPACE_LOW[:k]) & (act <= ACTION_SPACE_HIGH[:k])))


# --- BrickPile-v1's action: a primitive entry, the grasp's five entries, a push length.
PRIMITIVES: tuple[str, ...] = ("grasp", "push")
"""BrickPile-v1's primitives: entry 0 below 0.5 is a grasp, 0.5 and above a push."""
PRIMITIVE_GRASP = 0.0
"""Entry 0 of a BrickPile-v1 grasp."""
PRIMITIVE_PUSH = 1.0
"""Entry 0 of a BrickPile-v1 push."""
PUSH_LENGTH_MAX = 0.10
"""Longest push travel, m."""
V1_ACTION_FIELDS: tuple[str, ...] = ("primitive", "x", "y", "z", "yaw", "opening", "length")
"""Names of BrickPile-v1's action entries, in order (all seven always)."""
V1_ACTION_LOW = np.concatenate([[0.0], ACTION_LOW, [0.0]])
"""(7,) float64 lower bounds of ``[primitive, x, y, z, yaw, opening, length]``."""
V1_ACTION_HIGH = np.concatenate([[1.0], ACTION_HIGH, [PUSH_LENGTH_MAX]])
"""(7,) float64 upper bounds of ``[primitive, x, y, z, yaw, opening, length]``."""
V1_ACTION_TOLERANCE = action_tolerance(V1_ACTION_HIGH) * (np.arange(7) > 0)
"""(7,) slack on either bound: float32 rounding as :data:`ACTION_TOLERANCE`, except none for
the primitive, whose bounds 0 and 1 are exact in float32 (and exact bounds keep Gymnasium's
``RescaleAction`` exact: its map of [-1, 1] onto [0, 1] rounds nothing)."""
V1_ACTION_SPACE_LOW = V1_ACTION_LOW - V1_ACTION_TOLERANCE
"""(7,) lowest accepted values: BrickPile-v1's action space's ``low``."""
V1_ACTION_SPACE_HIGH = V1_ACTION_HIGH + V1_ACTION_TOLERANCE
"""(7,) highest accepted values: BrickPile-v1's action space's ``high``."""


def grasp_v1(action: np.ndarray, opening: float = FINGER_PRECLOSE) -> np.ndarray:
    """A BrickPile-v0 grasp ``[x, y, z, yaw, opening]`` as BrickPile-v1's (7,) action
    ``[0, x, y, z, yaw, opening, 0]`` (float64; the length entry is unused by a grasp). A
    4-entry ``[x, y, z, yaw]`` gets ``opening`` (v0 would use its ``preclose`` argument).

    Raises:
        ValueError: Unless ``action`` has 4 or 5 entries.
    """
    act = np.asarray(action, dtype=np.float64).ravel()
    if act.shape == (4,):
        act = np.append(act, float(opening))
    if act.shape != (5,):
        raise ValueError(
            f"grasp_v1 takes a BrickPile-v0 grasp [x, y, z, yaw, opening] (5 entries, or 4 "
            f"without the opening), got shape {act.shape}"
        )
    return np.concatenate([[PRIMITIVE_GRASP], act, [0.0]])


def push_v1(x: float, y: float, z: float, yaw: float, length: float) -> np.ndarray:
    """BrickPile-v1's (7,) action for a push: ``[1, x, y, z, yaw, FINGER_PRECLOSE, length]``
    (the opening entry is unused by a push: the fingers are closed)."""
    return np.array([PRIMITIVE_PUSH, x, y, z, yaw, FINGER_PRECLOSE, length], dtype=np.float64)


def in_v1_action_bounds(action: np.ndarray) -> bool:
    """Whether a (7,) BrickPile-v1 action lies inside :data:`V1_ACTION_LOW` ..
    :data:`V1_ACTION_HIGH` with :data:`V1_ACTION_TOLERANCE` (NaN is out of bounds)."""
    act = np.asarray(action, dtype=np.float64).ravel()
    if act.shape != (7,):
        return False
    return bool(np.all((act >= V1_ACTION_SPACE_LOW) & (act <= V1_ACTION_SPACE_HIGH)))


# --- The camera dict: info["camera"] (ARCHITECTURE.md, "Camera dict").
class _CameraMatrices(TypedDict):
    intrinsics: np.ndarray
    cam_to_world: np.ndarray


class CameraInfo(_CameraMatrices, total=False):
    """The camera dict, ``info["camera"]`` of BrickPile-v0 (ARCHITECTURE.md, "Camera dict").

    Produced by ``envs.camera.camera_dict``; consumed by ``perception`` (back-projection) and
    ``agents``. Hand-built dicts need only the two matrices (the required keys); perception
    checks the others when present.

    Keys:
        intrinsics: (3, 3) float64 pinhole matrix K (OpenCV axes, pixels).
        cam_to_world: (4, 4) float64 rigid transform, OpenCV camera axes -> table frame.
        width, height: Image size in pixels.
        depth_range: (near, far) valid depth, metres; depths outside it are invalid.
        table_hull: (k, 2) convex polygon of the table top in the table frame; only real
            frames have it (``perception.realdata.camera_from_table``), and perception then
            keeps only points above it.
    """

    width: int
    height: int
    depth_range: tuple[float, float]
    table_hull: np.ndarray


# --- The info dicts of reset and step.
Outcome = Literal[
    "success", "unreachable", "missed", "slipped", "collided", "dropped", "obstructed"
]
OUTCOMES: tuple[str, ...] = (
    "success",
    "unreachable",
    "missed",
    "slipped",
    "collided",
    "dropped",
    "obstructed",
)
"""Every value of ``info["outcome"]`` (BrickPile-v0's docstring says what each means)."""
PUSH_OUTCOMES: tuple[str, ...] = ("pushed", "collided", "unreachable")
"""Every value of ``info["outcome"]`` after a BrickPile-v1 push (its docstring says what each
means); after a v1 grasp it is one of :data:`OUTCOMES`."""


class ObjectsInfo(TypedDict):
    """``info["objects"]``: the objects' ground truth, one row per object slot.

    Keys:
        pos: (n, 3) centres, table frame, m (out of play: where they left the table).
        quat: (n, 4) orientations, wxyz.
        size: (n, 3) full extents, m (the bounding box for cylinders).
        on_table: (n,) bool, still in play.
        color: (n, 3) RGB in [0, 1].
    """

    pos: np.ndarray
    quat: np.ndarray
    size: np.ndarray
    on_table: np.ndarray
    color: np.ndarray


class FixturesInfo(TypedDict):
    """``info["fixtures"]``: known static obstacles on the table as boxes (k of them).

    Keys:
        centre: (k, 3) box centres, table frame, m.
        size: (k, 3) full extents, m.
        yaw: (k,) rotation about z, rad.
    """

    centre: np.ndarray
    size: np.ndarray
    yaw: np.ndarray


class _ResetInfoRequired(TypedDict):
    camera: CameraInfo
    objects: ObjectsInfo
    fixtures: FixturesInfo
    sim_seconds: float


class ResetInfo(_ResetInfoRequired, total=False):
    """The ``info`` of ``reset``: camera, ground truth, fixtures, simulated seconds, and the
    clean render's ``segmentation`` ((H, W) int32 object index, -1 elsewhere; absent with
    ``render_sensor=False``)."""

    segmentation: np.ndarray


class _StepOnly(TypedDict):
    outcome: Outcome
    moved: list[int]
    fell: list[int]
    lifted: list[int]
    collided: bool
    touched: list[int]
    target: int
    close_pose: np.ndarray
    close_error: float


class StepInfo(ResetInfo, _StepOnly):
    """The ``info`` of ``step``: :class:`ResetInfo`'s keys (``sim_seconds`` of this step) and

    Keys:
        outcome: One of :data:`OUTCOMES`.
        moved: Objects that reached the tray this step.
        fell: Objects that left the table elsewhere this step.
        lifted: Objects lifted 3 cm or more.
        collided: Whether the palm or arm touched the table, the walls or an object, or a finger
            the table or the walls, while descending or closing.
        touched: Objects a finger touched on the way down or while closing.
        target: The object whose footprint and height span hold the grasp centre, -1 if none.
        close_pose: (4,) ``[x, y, z, yaw]`` of the grasp centre when the close command was given.
        close_error: Largest arm-joint distance (rad) from the planned grasp pose at that moment.
    """


class _V1StepOnly(TypedDict):
    primitive: Literal["grasp", "push"]
    displacement: np.ndarray
    rotation: np.ndarray
    pushed: list[int]


class V1StepInfo(StepInfo, _V1StepOnly, total=False):
    """The ``info`` of ``BrickPile-v1``'s ``step``: :class:`StepInfo`'s keys (after a push:
    ``lifted`` empty, ``target`` -1, ``close_pose`` the grasp centre's ``[x, y, z, yaw]`` when
    the travel started, yaw its direction, ``close_error`` the joints' distance from the
    planned start pose then; ``outcome`` one of :data:`PUSH_OUTCOMES`) and

    Keys:
        primitive: ``"grasp"`` or ``"push"``, what the step executed.
        displacement: (n, 3) each object's change of position over the step, m (0 for objects
            out of play before it; ground truth, for analysis only).
        rotation: (n,) angle of each object's change of orientation over the step, rad.
        pushed: Objects in play that moved more than 5 mm or turned more than 5 degrees.
        push_path: After a push only: (2, 3) the grasp centre where the travel started and
            where it ended (NaN when unreachable).
        push_length: After a push only: the travel commanded, m, after shortening at the work
            area's edge.
    """

    push_path: np.ndarray
    push_length: float
