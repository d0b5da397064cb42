"""The push controller: executes a top-down push ``start, yaw, length`` in physics (BrickPile-v1).

A push cycle, from the parked arm, with the grasp cycle's machinery (``envs.grasp``: IK along
straight lines sampled with a fixed number of points, minimum-jerk servo legs, waiting until
the joints arrive, the same collision rule, the same ``physics`` modes):

1. plan (:meth:`PushController.plan_push`, a :class:`PushPlan`): IK for the approach pose
   ``_APPROACH_HEIGHT`` above the start point, the straight descent to the start, the straight
   travel of ``length`` along ``(cos yaw, sin yaw, 0)`` at the start's height and the straight
   lift above its end; if any fails the push is *unreachable* and the arm does not move;
2. execute: close the fingers (they are closed from the first leg on), move to the via pose and
   the approach pose, descend, wait until the joints arrive, travel, lift, open the fingers and
   return to the parked pose (in one leg, as the grasp returns from the tray).

The hand is turned so that fingers 2 and 3 (side by side, 60 mm across the direction of travel
at their tips) lead and finger 1 trails: a two-point front that pushes a brick straight rather
than spinning it about one fingertip. Closed, the fingertips' lowest point is ~3 mm above the
grasp centre, and the closed fingers' front slants back up from it: it reaches 6 mm ahead of
the grasp centre 5 mm above it, 10 mm at 10 mm, 16 mm at 20 mm, 22 mm at 30 mm (measured on the
Jaco meshes), 25-30 mm across on either side. So the push's ``z`` (the grasp centre's height, as
in a grasp) is where the fingertips pass, and a flat brick (19.2 mm) pushed with z = 6 mm is met
by the front ~11-12 mm ahead of the grasp centre.

The travel is a guarded move: at the first bad contact (the collision rule of the grasp: the
palm or arm touching the table, the walls or an object, or a finger touching the table or the
walls) the hand stops where it is and lifts from there (outcome ``"collided"``). Objects are
moved by contact physics alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from brickpile.interface import ACTION_HIGH, ACTION_LOW
from envs.grasp import _APPROACH_HEIGHT, _ARRIVE_MAX, _T_RETURN, _T_VIA, GraspController
from envs.ik import top_down_rotation
from envs.jaco import FINGER_CLOSED, FINGER_OPEN

# Poses along the travel (fixed, so that float rounding of the action can never change the
# number of points of the leg: one per centimetre of the longest push).
_TRAVEL_POINTS = 10
# Nominal travel duration, s: at most 10 cm at a mean speed of 8 cm/s (peak 15 cm/s with
# minimum-jerk timing), slow enough that a pushed brick slides with the fingers rather than
# being struck away.
_T_TRAVEL = 1.25
_T_DESCEND = 0.8
_T_LIFT = 0.6
# Lift above the travel's end, m (as the approach: the hand leaves the way it came).
_LIFT_HEIGHT = _APPROACH_HEIGHT


def push_end(start_xy: np.ndarray, yaw: float, length: float) -> tuple[np.ndarray, float]:
    """The end of a push's travel and its length, shortened so that the end stays inside the
    action's x, y bounds (``brickpile.interface.ACTION_LOW`` .. ``ACTION_HIGH``, the table's
    work area; the start must lie inside them).

    Returns:
        ``(end_xy (2,), length)``: the length is the requested one when the end is inside the
        bounds, else the distance from the start to the bounds' edge along ``yaw``.
    """
    start = np.asarray(start_xy, dtype=np.float64)[:2]
    direction = np.array([np.cos(yaw), np.sin(yaw)])
    limit = float(length)
    for k in range(2):
        if direction[k] > 0:
            limit = min(limit, (ACTION_HIGH[k] - start[k]) / direction[k])
        elif direction[k] < 0:
            limit = min(limit, (ACTION_LOW[k] - start[k]) / direction[k])
    limit = max(0.0, limit)
    return start + limit * direction, limit


@dataclass(frozen=True)
class PushPlan:
    """Joint-space plan of one push cycle (each pose: (6,) arm joint angles).

    Attributes:
        start: (3,) grasp-centre position where the travel starts, table frame.
        end: (3,) where it ends (same height).
        yaw: Direction of travel, rad.
        approach: Pose ``_APPROACH_HEIGHT`` above the start.
        descent: Poses down to the start (the last is exactly the start pose).
        travel: Poses along the travel (the last is exactly the end pose).
        lift: Poses up from the end.
    """

    start: np.ndarray
    end: np.ndarray
    yaw: float
    approach: np.ndarray
    descent: tuple[np.ndarray, ...]
    travel: tuple[np.ndarray, ...]
    lift: tuple[np.ndarray, ...]


@dataclass(frozen=True)
class PushResult:
    """What happened during one push cycle.

    Attributes:
        reachable: Whether every pose had an IK solution (False: the arm did not move).
        collided: Whether, descending or travelling, the palm or arm touched the table, the
            walls or an object, or a finger the table or the walls (the travel stopped there).
        sim_seconds: Simulated time of the cycle.
        touched: Objects a finger touched descending or travelling.
        path: (2, 3) grasp-centre positions when the travel started and when it ended (NaN
            when unreachable).
        start_pose: (4,) ``[x, y, z, yaw]`` of the grasp centre when the travel started, yaw
            its direction of travel (NaN when unreachable).
        start_error: Largest arm-joint distance (rad) from the planned start pose then.
    """

    reachable: bool
    collided: bool
    sim_seconds: float
    touched: tuple[int, ...] = ()
    path: np.ndarray = field(default_factory=lambda: np.full((2, 3), np.nan))
    start_pose: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    start_error: float = float("nan")


class PushController(GraspController):
    """A :class:`envs.grasp.GraspController` that also pushes (BrickPile-v1's arm).

    Its grasps are the grasp controller's, unchanged (the same plan, legs and physics).
    """

    def plan_push(self, start: np.ndarray, yaw: float, end: np.ndarray) -> PushPlan | None:
        """IK for every leg of a push from ``start`` (3,) to ``end`` (3,) along ``yaw``; None
        if unreachable."""
        start = np.asarray(start, dtype=np.float64)
        end = np.asarray(end, dtype=np.float64)
        # Fingers 2 and 3 lead: the grasp frame's closing axis points against the travel.
        rot = top_down_rotation(float(yaw) + np.pi)
        sol = self.ik.solve(start + (0.0, 0.0, _APPROACH_HEIGHT), rot, self.via_qpos)
        if not sol.converged:
            return None
        down = self._line(start, _APPROACH_HEIGHT, 10, rot, sol.qpos, toward=True)
        if down is None:
            return None
        travel, q = [], down[-1]
        for k in range(1, _TRAVEL_POINTS + 1):
            step = self.ik.solve(start + (end - start) * (k / _TRAVEL_POINTS), rot, q)
            if not step.converged:
                return None
            q = step.qpos
            travel.append(q)
        up = self._line(end, _LIFT_HEIGHT, 10, rot, q, toward=False)
        if up is None:
            return None
        return PushPlan(start.copy(), end.copy(), float(yaw), sol.qpos, down, tuple(travel), up)

    def execute_push(self, start: np.ndarray, yaw: float, end: np.ndarray) -> PushResult:
        """Run one push cycle (validated and clipped by the caller: :func:`push_end`)."""
        self.skipped_legs = ()
        plan = self.plan_push(start, yaw, end)
        if plan is None:
            return PushResult(False, False, 0.0)
        with self.cycle_physics():
            return self._push_cycle(plan)

    def _push_cycle(self, plan: PushPlan) -> PushResult:
        data, scene = self._data, self._scene
        t0 = data.time
        touched: set[int] = set()
        self._set_fingers(FINGER_CLOSED)
        legs = [
            ([self._arm_target(), self.via_qpos], _T_VIA),
            ([self.via_qpos, plan.approach], _T_VIA),
        ]
        if not self._skip("via", legs, FINGER_CLOSED):
            for waypoints, duration in legs:
                self._move(waypoints, duration, watch=False)
        self._reach(plan.approach, _ARRIVE_MAX)
        collided = self._move([plan.approach, *plan.descent], _T_DESCEND, touched=touched)
        collided |= self._reach(plan.descent[-1], _ARRIVE_MAX, touched=touched)
        begin = data.site_xpos[scene.grasp_site].copy()
        start_pose = self._site_pose()
        start_pose[3] = np.arctan2(-np.sin(start_pose[3]), -np.cos(start_pose[3]))  # travel
        start_error = float(np.abs(data.qpos[scene.arm_qpos] - plan.descent[-1]).max())
        stopped = collided
        if not stopped:
            for target in self.leg_targets([plan.descent[-1], *plan.travel], _T_TRAVEL):
                data.ctrl[scene.arm_act] = target
                self._tick()
                if self._watch(touched):
                    stopped = True
                    break
            if not stopped:
                stopped = self._reach(plan.travel[-1], _ARRIVE_MAX, touched=touched)
        collided |= stopped
        finish = data.site_xpos[scene.grasp_site].copy()
        lift = plan.lift if not stopped else self._lift_from_here(plan)
        here = data.qpos[scene.arm_qpos].copy()
        self._move([here, *lift], _T_LIFT, watch=False)
        self._set_fingers(FINGER_OPEN)
        legs = [([lift[-1], self._park], _T_RETURN)]
        if not self._skip("return", legs, FINGER_OPEN):
            self._move(*legs[0], watch=False)
        self._reach(self._park, _ARRIVE_MAX)
        return PushResult(
            True,
            collided,
            data.time - t0,
            tuple(sorted(touched)),
            np.stack([begin, finish]),
            start_pose,
            start_error,
        )

    def _lift_from_here(self, plan: PushPlan) -> tuple[np.ndarray, ...]:
        """The straight lift from where a stopped travel left the grasp centre (the planned
        approach pose, above the start, if that line has no IK solution)."""
        data, scene = self._data, self._scene
        here = data.site_xpos[scene.grasp_site].copy()
        rot = top_down_rotation(plan.yaw + np.pi)
        q = data.qpos[scene.arm_qpos].copy()
        up = self._line(here, _LIFT_HEIGHT, 10, rot, q, toward=False)
        return up if up is not None else (plan.approach,)
