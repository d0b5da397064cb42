"""The grasp controller: executes a top-down grasp ``[x, y, z, yaw]`` in physics.

A grasp cycle, from the parked arm:

1. plan: inverse kinematics for every waypoint (above the work area, above the grasp, the grasp
   itself, lifted, above the drop zone); if any fails to converge the grasp is *unreachable* and
   the arm does not move;
2. move above the work area, then above the grasp point, descend straight down with open
   fingers, close the fingers until they stop (the "closed" rule below), lift straight up, hold,
   carry to above the drop-zone tray, open the fingers, return to the parked pose.

Arm motions are servo targets interpolated in joint space between IK solutions (a straight
line is sampled every centimetre); the position actuators and contact physics do the rest. The
brick is never attached to the hand: what is lifted and what arrives in the tray is decided by
contact physics alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from envs.ik import ArmIK, top_down_rotation
from envs.jaco import FINGER_CLOSED, FINGER_OPEN
from envs.scene import Scene

# Physics steps per control update (servo targets change every 3 x 4 ms = 12 ms).
_CONTROL_STEPS = 3
# Via point above the work area (grasp centre, table frame) between the parked pose and grasps.
_VIA_POS = (-0.10, 0.0, 0.30)
# The hand approaches from and lifts to this height above the grasp point, m.
_APPROACH_HEIGHT = 0.10
_LIFT_HEIGHT = 0.15
# Straight-line moves are sampled with one IK solution per this distance, m.
_LINE_STEP = 0.01
# Phase durations, simulated seconds (FACTS.md prototype: pre-grasp 1.5, descend 1, lift 1.5,
# hold 1; shortened where the arm is free of contact).
_T_APPROACH = 1.2  # parked -> via -> pre-grasp, one move without stopping at the via point
_T_DESCEND = 1.0
# Dwell at the bottom before closing, so the servos catch up (lag ~7 mm at the end of descent).
_T_DWELL = 0.25
_T_LIFT = 1.0
_T_HOLD = 0.3
_T_CARRY = 1.2
_T_RELEASE = 0.4
_T_RETURN = 1.0
# After carrying and after returning, wait (at most this long, s) until every arm joint is
# within _ARRIVE_TOL rad of its target and slower than _ARRIVE_SPEED: the small joints'
# 6.8 N m limit makes them lag and overshoot.
_ARRIVE_TOL = 0.02
_ARRIVE_SPEED = 0.05  # rad/s
_ARRIVE_MAX = 0.5
_PARK_MAX = 1.0
# Joint accelerations the servos can follow (rad/s^2): force limit / (armature + link inertia)
# with a margin (measured: a saturated small joint decelerates at ~4 rad/s^2). A move lasts
# at least sqrt(5.77 travel / accel) per joint (5.77 = peak acceleration of a unit min-jerk
# profile), so saturated servos do not lag and overshoot.
_ARM_ACCEL = np.array([5.0, 5.0, 5.0, 3.0, 3.0, 3.0])
_MIN_JERK_PEAK_ACC = 5.77
# "Closed" rule (FACTS.md): every finger slower than 0.05 rad/s for 0.1 s (typically ~1.2 s),
# at least 0.2 s and at most 2 s after the close command.
_CLOSED_SPEED = 0.05
_CLOSED_HOLD = 0.1
_CLOSE_MIN = 0.2
_CLOSE_MAX = 2.0
# An object counts as lifted when it rose this much above its pre-grasp height, m.
_LIFTED_RISE = 0.03

OUTCOMES = ("success", "unreachable", "missed", "slipped", "collided", "dropped")


@dataclass(frozen=True)
class GraspResult:
    """What happened during one grasp cycle.

    Attributes:
        reachable: Whether every waypoint had an IK solution (False: the arm did not move).
        collided: Whether, on the way down or while closing, a non-finger part of the arm or
            hand touched the table or an object, or a finger touched the table.
        lifted: Indices of objects that rose at least 3 cm above their starting height by the
            end of the lift.
        sim_seconds: Simulated time of the cycle.
    """

    reachable: bool
    collided: bool
    lifted: tuple[int, ...]
    sim_seconds: float


class GraspController:
    """Runs grasp cycles on a scene's ``MjData``.

    Args:
        scene: The compiled scene.
        data: The simulation state (advanced in place by :meth:`execute`).
    """

    def __init__(self, scene: Scene, data: mujoco.MjData) -> None:
        self._scene = scene
        self._data = data
        model = scene.model
        joints = model.dof_jntid[scene.arm_dof]
        self.ik = ArmIK(model, scene.grasp_site, scene.arm_qpos, scene.arm_dof, joints)
        self._park = np.asarray(scene.spec.arm.park_qpos, float)
        self._seed = np.asarray(scene.spec.arm.seed_qpos, float)
        robot = np.zeros(model.ngeom, bool)
        robot[scene.robot_geoms] = True
        finger = np.zeros(model.ngeom, bool)
        finger[scene.finger_geoms] = True
        self._palm = robot & ~finger
        self._finger = finger
        self._table = np.zeros(model.ngeom, bool)
        self._table[scene.table_geom] = True
        self._object = np.zeros(model.ngeom, bool)
        self._object[scene.object_geom] = True
        self._via = self._solve_via()

    @property
    def park_qpos(self) -> np.ndarray:
        """Joint angles of the parked arm."""
        return self._park.copy()

    @property
    def via_qpos(self) -> np.ndarray:
        """Joint angles of the top-down via pose above the work area (a good IK seed)."""
        return self._via.copy()

    def plan(self, action: np.ndarray) -> list[np.ndarray] | None:
        """IK for every waypoint of the grasp ``action``; None if any is unreachable.

        Returns:
            Joint-angle waypoints: via, pre-grasp, the descent line (ending at the grasp),
            the lift line (ending lifted), and above the drop zone.
        """
        x, y, z, yaw = (float(v) for v in action)
        best: list[np.ndarray] | None = None
        best_cost = np.inf
        for candidate in (yaw, yaw + np.pi):
            rot = top_down_rotation(candidate)
            path = self._plan_yaw(np.array([x, y, z]), rot)
            if path is None:
                continue
            cost = float(np.abs(path[1] - self._via).max())
            if cost < best_cost:
                best, best_cost = path, cost
        return best

    def _plan_yaw(self, grasp: np.ndarray, rot: np.ndarray) -> list[np.ndarray] | None:
        pre = grasp + (0.0, 0.0, _APPROACH_HEIGHT)
        top = grasp + (0.0, 0.0, _LIFT_HEIGHT)
        sol = self.ik.solve(pre, rot, self._via)
        if not sol.converged:
            return None
        path = [self._via, sol.qpos]
        down = self._line(pre, grasp, rot, sol.qpos)
        if down is None:
            return None
        up = self._line(grasp, top, rot, down[-1])
        if up is None:
            return None
        zone = self._scene.spec.drop_zone
        drop_pos = (*zone.centre, zone.release_height)
        drop = self.ik.solve(drop_pos, rot, up[-1])
        if not drop.converged:
            drop = self.ik.solve(drop_pos, top_down_rotation(0.0), self._seed)
            if not drop.converged:
                return None
        return [*path, *down, *up, drop.qpos]

    def _line(
        self, start: np.ndarray, end: np.ndarray, rot: np.ndarray, q0: np.ndarray
    ) -> list[np.ndarray] | None:
        n = max(1, int(np.ceil(np.linalg.norm(end - start) / _LINE_STEP)))
        out, q = [], q0
        for k in range(1, n + 1):
            sol = self.ik.solve(start + (end - start) * k / n, rot, q)
            if not sol.converged:
                return None
            q = sol.qpos
            out.append(q)
        return out

    def execute(self, action: np.ndarray) -> GraspResult:
        """Run one grasp cycle for ``action`` = [x, y, z, yaw] (validated by the caller)."""
        t0 = self._data.time
        plan = self.plan(np.asarray(action, float))
        if plan is None:
            return GraspResult(False, False, (), 0.0)
        n_down = int(np.ceil(_APPROACH_HEIGHT / _LINE_STEP))
        n_up = int(np.ceil((_LIFT_HEIGHT - 0.0) / _LINE_STEP))
        via, pre = plan[0], plan[1]
        down = plan[2 : 2 + n_down]
        up = plan[2 + n_down : 2 + n_down + n_up]
        drop = plan[-1]
        start_z = self._object_z()
        collided = False
        self._set_fingers(FINGER_OPEN)
        collided |= self._move([self._arm_target(), via, pre], _T_APPROACH)
        collided |= self._move([pre, *down], _T_DESCEND)
        collided |= self._move([down[-1]], _T_DWELL)
        collided |= self._close()
        self._move([down[-1], *up], _T_LIFT, watch=False)
        self._hold(_T_HOLD)
        rise = self._object_z() - start_z
        lifted = tuple(int(i) for i in np.flatnonzero(rise > _LIFTED_RISE))
        self._move([up[-1], drop], _T_CARRY, watch=False)
        self._reach(drop, _ARRIVE_MAX)
        self._set_fingers(FINGER_OPEN)
        self._hold(_T_RELEASE)
        self._move([drop, self._park], _T_RETURN, watch=False)
        self._reach(self._park, _PARK_MAX)
        return GraspResult(True, collided, lifted, self._data.time - t0)

    def _solve_via(self) -> np.ndarray:
        sol = self.ik.solve(np.asarray(_VIA_POS), top_down_rotation(0.0), self._seed)
        if not sol.converged:
            raise RuntimeError(f"the via point {_VIA_POS} has no IK solution")
        return sol.qpos

    def _arm_target(self) -> np.ndarray:
        return self._data.ctrl[self._scene.arm_act].copy()

    def _set_fingers(self, target: float) -> None:
        self._data.ctrl[self._scene.finger_act] = target

    def _object_z(self) -> np.ndarray:
        return self._data.qpos[self._scene.object_qpos + 2].copy()

    def _move(self, waypoints: list[np.ndarray], duration: float, watch: bool = True) -> bool:
        """Servo along joint-space waypoints (minimum-jerk timing); True if a contact was bad."""
        model, data = self._scene.model, self._data
        pts = np.asarray(waypoints)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = cum[-1]
        dt = model.opt.timestep * _CONTROL_STEPS
        travel = np.abs(np.diff(pts, axis=0)).sum(axis=0) if len(pts) > 1 else np.zeros(6)
        duration = max(duration, float(np.sqrt(_MIN_JERK_PEAK_ACC * travel / _ARM_ACCEL).max()))
        n = max(1, int(round(duration / dt)))
        s = np.arange(1, n + 1) / n
        s = s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
        if total > 0:
            targets = np.stack([np.interp(s * total, cum, pts[:, j]) for j in range(6)], axis=1)
        else:
            targets = np.repeat(pts[-1:], n, axis=0)
        bad = False
        for target in targets:
            data.ctrl[self._scene.arm_act] = target
            mujoco.mj_step(model, data, nstep=_CONTROL_STEPS)
            if watch and not bad:
                bad = self.collision()
        return bad

    def _hold(self, duration: float) -> None:
        n = max(1, int(round(duration / (self._scene.model.opt.timestep * _CONTROL_STEPS))))
        mujoco.mj_step(self._scene.model, self._data, nstep=n * _CONTROL_STEPS)

    def _close(self) -> bool:
        """Close until the "closed" rule holds; True if a bad contact happened meanwhile."""
        model, data = self._scene.model, self._data
        self._set_fingers(FINGER_CLOSED)
        dt = model.opt.timestep * _CONTROL_STEPS
        still, t, bad = 0.0, 0.0, False
        dof = self._scene.finger_dof
        while t < _CLOSE_MAX:
            mujoco.mj_step(model, data, nstep=_CONTROL_STEPS)
            t += dt
            bad = bad or self.collision()
            if np.all(np.abs(data.qvel[dof]) < _CLOSED_SPEED):
                still += dt
            else:
                still = 0.0
            if t >= _CLOSE_MIN and still >= _CLOSED_HOLD:
                break
        return bad

    def _reach(self, target: np.ndarray, max_time: float) -> None:
        """Hold the servo target until every arm joint is within _ARRIVE_TOL of it, and slow."""
        model, data = self._scene.model, self._data
        data.ctrl[self._scene.arm_act] = target
        n = int(round(max_time / (model.opt.timestep * _CONTROL_STEPS)))
        for _ in range(n):
            error = np.abs(data.qpos[self._scene.arm_qpos] - target).max()
            if error < _ARRIVE_TOL and np.abs(data.qvel[self._scene.arm_dof]).max() < _ARRIVE_SPEED:
                return
            mujoco.mj_step(model, data, nstep=_CONTROL_STEPS)

    def collision(self) -> bool:
        """Whether the palm or arm touches the table or an object, or a finger the table, now.

        Reads the contacts of the last ``mj_forward`` / ``mj_step``.
        """
        data = self._data
        if data.ncon == 0:
            return False
        g = data.contact.geom[: data.ncon]
        g1, g2 = g[:, 0], g[:, 1]
        env1 = self._table[g1] | self._object[g1]
        env2 = self._table[g2] | self._object[g2]
        palm = (self._palm[g1] & env2) | (self._palm[g2] & env1)
        finger_table = (self._finger[g1] & self._table[g2]) | (self._finger[g2] & self._table[g1])
        return bool(np.any(palm | finger_table))
