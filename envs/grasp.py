"""The grasp controller: executes a top-down grasp ``[x, y, z, yaw]`` in physics.

A grasp cycle, from the parked arm:

1. plan (:meth:`GraspController.plan`, a :class:`GraspPlan` of named legs): inverse kinematics
   for the via pose above the work area, the approach pose above the grasp, the descent line
   ending exactly at the grasp pose of the action, the lift line, and the pose above the
   drop-zone tray; if any fails to converge the grasp is *unreachable* and the arm does not move;
2. execute leg by leg: set the fingers to the pre-close opening, move to the via pose, turn the
   wrist over the grasp (the approach leg), descend straight down, wait until every arm joint
   has arrived, close the fingers until they stop (the "closed" rule below), lift straight up,
   hold, carry to above the tray, open the fingers, return to the parked pose.

``physics="fast"`` skips simulating the free-space legs named in ``FAST_LEGS`` (the return to
park; ``"via"``, the legs to the via and approach poses, is supported but not skipped: it
changes outcomes, see there) where that cannot change the outcome: the arm is placed at the
leg's end (joint angles, zero velocity) when the commanded joint-space path keeps every moving
arm and hand geom ``_PATH_MARGIN`` away from everything else, checked at poses ``_PATH_STEP``
apart on a private ``MjData``; then the world is simulated while an object still moves (the
pile's settle rule, at most as long as the leg would have lasted). A leg whose path is not
clear (a brick still between the fingers) is simulated as in ``"full"``. The legs that touch
objects (descent, closing, lift, carry, release) are always simulated.
``physics="sleep"`` simulates every leg with MuJoCo's sleeping enabled for the cycle
(``mjENBL_SLEEP``, the model's ``sleep_tolerance``): a tree of bodies (a brick) that has been
slower than the tolerance for ``mjMINAWAKE`` steps is not computed until a contact, or a
neighbour waking, wakes it; the arm never sleeps (it is actuated). Most of a pile rests
through most of a cycle, so the cycle costs far fewer operations; the laws of motion are
those of ``"full"``, but a resting brick is frozen instead of creeping, so outcomes differ
from ``"full"`` on the chaotic grasps where any perturbation changes them (BENCHMARKS.md).
Sleeping is switched off again at the end of the cycle, which wakes every body, so the state
between steps (and what ``snapshot`` records) is that of a simulation without sleep.
``"full"`` (default) simulates every leg.

Each leg is servo targets interpolated in joint space (minimum-jerk timing) and lasts at least
as long as its own largest joint travel needs (so the wrist, whose travel is all in the approach
leg, never saturates and swings). Straight lines are sampled with a fixed number of IK solutions
per leg, so a plan never depends on float rounding of the action. The position actuators and
contact physics do the rest: the brick is never attached to the hand; what is lifted and what
arrives in the tray is decided by contact physics alone.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import mujoco
import numpy as np

from brickpile.interface import OUTCOMES  # noqa: F401  (re-exported: envs.grasp.OUTCOMES)
from envs.conditions import Physics, check_physics
from envs.ik import ArmIK, top_down_rotation
from envs.jaco import FINGER_CLOSED, FINGER_OPEN
from envs.pile import settle
from envs.scene import Scene

# Physics steps per control update (servo targets change every 3 x 4 ms = 12 ms).
_CONTROL_STEPS = 3
# Via point above the work area (grasp centre, table frame) between the parked pose and grasps.
_VIA_POS = (-0.10, 0.0, 0.30)
# The hand approaches from and lifts to this height above the grasp point, m, sampled with a
# fixed number of IK solutions each (one per centimetre; fixed, so that float rounding of the
# action can never change the number of points of a leg).
_APPROACH_HEIGHT = 0.10
_LIFT_HEIGHT = 0.15
_DESCENT_POINTS = 10
_LIFT_POINTS = 15
# Nominal leg durations, simulated seconds (the grasp prototype measured before this project:
# pre-grasp 1.5, descend 1, lift 1.5, hold 1; shortened where the arm is free of contact). A
# leg lasts longer when its joint travel needs it (_ARM_ACCEL below).
_T_VIA = 0.6
_T_APPROACH = 0.6
_T_DESCEND = 1.0
_T_LIFT = 1.0
_T_HOLD = 0.3
_T_CARRY = 1.2
_T_RELEASE = 0.4
_T_RETURN = 1.0
# Wait (at most _ARRIVE_MAX s) until every arm joint is within _ARRIVE_TOL rad of its target and
# slower than _ARRIVE_SPEED: before descending, before closing (the descent's servo lag is ~7 mm
# at its end), after carrying and after returning (the small joints' 6.8 N m limit makes them lag).
# The joints' dry friction (the Jaco model's frictionloss, 2 / 1 N m) leaves a servo deadband of
# frictionloss / kp = 2-3 mrad, i.e. 2-3 mm at the grasp centre, which creeps away only slowly;
# while waiting, the servo target is pushed past the goal by up to that deadband, scaled by
# how far the joint still is (saturating at _DEADBAND_ERROR rad), so the joints arrive. Measured
# at grasp poses: _ARRIVE_TOL 0.01 rad left the grasp centre 4-8 mm off, 0.001 rad < 1 mm.
_DEADBAND_ERROR = 0.001
_ARRIVE_TOL = 0.001
_ARRIVE_SPEED = 0.05  # rad/s
_ARRIVE_MAX = 0.5
# Before closing wait longer: near the robot's base a descent drives the wrist joints into their
# force limit and they need up to ~0.8 s to arrive (measured at (-0.25, 0.1, 0.004)).
_GRASP_ARRIVE_MAX = 1.2
_PARK_MAX = 1.0
# Joint accelerations the servos can follow (rad/s^2): force limit / (armature + link inertia)
# with a margin (measured: a saturated small joint decelerates at ~4 rad/s^2). A leg lasts
# at least sqrt(5.77 travel / accel) per joint (5.77 = peak acceleration of a unit min-jerk
# profile), so saturated servos do not lag and overshoot.
_ARM_ACCEL = np.array([5.0, 5.0, 5.0, 3.0, 3.0, 3.0])
_MIN_JERK_PEAK_ACC = 5.77
# "Closed" rule (grasp prototype): every finger slower than 0.05 rad/s for 0.1 s (typically
# ~1.2 s), at least 0.2 s and at most 2 s after the close command.
_CLOSED_SPEED = 0.05
_CLOSED_HOLD = 0.1
_CLOSE_MIN = 0.2
_CLOSE_MAX = 2.0
# physics="fast": a free-space leg is skipped only if its commanded path keeps every moving arm
# and hand geom this far from every other geom, m. The servos leave the commanded joint-space
# path by at most 25 mm at any geom in these legs (measured over 12 oracle grasp cycles on
# 4 piles: via 9 mm, approach 25 mm, return 16 mm), plus 5 mm.
_PATH_MARGIN = 0.03
# Largest joint-angle change between two poses checked along a path, rad (0.02 rad moves a
# point of the hand at most ~2 cm at the arm's 1 m reach, less than _PATH_MARGIN).
_PATH_STEP = 0.02
# The legs physics="fast" skips. "via" (park -> via -> approach: about 3.2 of the cycle's
# 11.3 simulated s) is left out: skipping it too changed 22 of 324 grasp outcomes
# (93.2% agreement; bench_physics, 54 fresh piles), every one of the 9 examined through the
# via leg (skipping only the return leg reproduced all 9 full outcomes). The full simulation is
# that sensitive at those grasps: moving the parked arm by 1e-9 rad changed 2 of 72 outcomes.
FAST_LEGS: tuple[str, ...] = ("return",)
# physics="sleep": the enable bit of MuJoCo's sleeping, set for the grasp cycle only.
_SLEEP = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
# An object counts as lifted when it rose this much above its pre-grasp height, m.
_LIFTED_RISE = 0.03


@dataclass(frozen=True)
class GraspPlan:
    """Joint-space plan of one grasp cycle, leg by leg (each entry: (6,) arm joint angles).

    Attributes:
        action: (4,) ``[x, y, z, yaw]`` planned, float64.
        opening: Finger angle (rad) the hand descends with and closes from.
        via: Top-down pose above the work area.
        approach: Pose ``_APPROACH_HEIGHT`` above the grasp, turned to the grasp's yaw.
        descent: Poses along the straight line down; the last is exactly the grasp pose.
        lift: Poses along the straight line up from the grasp; the last is the lifted pose.
        drop: Pose above the drop-zone tray.
    """

    action: np.ndarray
    opening: float
    via: np.ndarray
    approach: np.ndarray
    descent: tuple[np.ndarray, ...]
    lift: tuple[np.ndarray, ...]
    drop: np.ndarray

    @property
    def grasp(self) -> np.ndarray:
        """The pose where the fingers close: the grasp centre at the action's point and yaw."""
        return self.descent[-1]

    @property
    def lifted(self) -> np.ndarray:
        """The pose at the top of the lift."""
        return self.lift[-1]


@dataclass(frozen=True)
class GraspResult:
    """What happened during one grasp cycle.

    Attributes:
        reachable: Whether every waypoint had an IK solution (False: the arm did not move).
        collided: Whether, on the way down or while closing, a non-finger part of the arm or
            hand touched the table (or the bin's walls) or an object, or a finger touched them.
        lifted: Indices of objects that rose at least 3 cm above their starting height by the
            end of the lift.
        sim_seconds: Simulated time of the cycle.
        touched: Indices of the objects a finger touched on the way down or while closing.
        close_pose: (4,) ``[x, y, z, yaw]`` of the grasp centre (where the fingertips meet)
            when the close command was given; NaN when unreachable.
        close_error: Largest arm-joint distance (rad) from the planned grasp pose at that
            moment; NaN when unreachable.
    """

    reachable: bool
    collided: bool
    lifted: tuple[int, ...]
    sim_seconds: float
    touched: tuple[int, ...] = ()
    close_pose: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    close_error: float = float("nan")


class GraspController:
    """Runs grasp cycles on a scene's ``MjData``.

    Args:
        scene: The compiled scene.
        data: The simulation state (advanced in place by :meth:`execute`).
        physics: ``"full"`` simulates every leg; ``"fast"`` skips the free-space legs where
            that cannot change the outcome; ``"sleep"`` simulates every leg with resting
            objects asleep (module docstring).

    Attributes:
        on_control_step: Optional callable run with the ``MjData`` after every control update
            of a grasp cycle (every ``_CONTROL_STEPS`` physics steps), e.g. to record frames;
            once after a skipped leg.
        skipped_legs: Names of the legs the last cycle skipped (``"via"``: to the via and
            approach poses, ``"return"``: back to park); always empty with ``"full"``.
        fast_legs: The legs ``"fast"`` may skip (default :data:`FAST_LEGS`; set
            ``("via", "return")`` to skip both, as measured in BENCHMARKS.md).

    Raises:
        ValueError: For a ``physics`` other than ``"full"``, ``"fast"`` or ``"sleep"``.
    """

    def __init__(self, scene: Scene, data: mujoco.MjData, physics: Physics = "full") -> None:
        self.physics = check_physics(physics)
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
        # The bin's walls count as the table: any arm, hand or finger contact is a collision
        # (they never touch anything while the bin is away).
        self._table[scene.bin_geoms] = True
        self._object = np.zeros(model.ngeom, bool)
        self._object[scene.object_geom] = True
        self._geom_object = np.full(model.ngeom, -1, np.int64)
        self._geom_object[scene.object_geom] = np.arange(len(scene.object_geom))
        gain = model.actuator_gainprm[scene.arm_act, 0]
        self._deadband = model.dof_frictionloss[scene.arm_dof] / gain
        self._via = self._solve_via()
        self.on_control_step: Callable[[mujoco.MjData], None] | None = None
        self.skipped_legs: tuple[str, ...] = ()
        self.fast_legs: tuple[str, ...] = FAST_LEGS
        # For physics="fast": the geoms that move with the arm (the base does not), everything
        # they may not come near, and a private MjData to check paths on.
        base = model.geom_bodyid[scene.robot_geoms] == model.body("jaco/b_base").id
        self._moving = scene.robot_geoms[~base]
        self._moving_mask = np.zeros(model.ngeom, bool)
        self._moving_mask[self._moving] = True
        self._others = np.ones(model.ngeom, bool)
        self._others[scene.robot_geoms] = False
        self._probe: mujoco.MjData | None = None  # made on the first path check

    @property
    def park_qpos(self) -> np.ndarray:
        """Joint angles of the parked arm."""
        return self._park.copy()

    @property
    def via_qpos(self) -> np.ndarray:
        """Joint angles of the top-down via pose above the work area (a good IK seed)."""
        return self._via.copy()

    def plan(self, action: np.ndarray, opening: float = FINGER_OPEN) -> GraspPlan | None:
        """IK for every leg of the grasp ``action`` = [x, y, z, yaw]; None if unreachable.

        The hand takes the action's yaw exactly: finger 1 closes from the +(cos yaw, sin yaw)
        side, fingers 2 and 3 from the other (yaw and yaw + pi close along the same line with
        the fingers' sides swapped).
        """
        act = np.asarray(action, dtype=np.float64)
        grasp = act[:3].copy()
        rot = top_down_rotation(float(act[3]))
        sol = self.ik.solve(grasp + (0.0, 0.0, _APPROACH_HEIGHT), rot, self._via)
        if not sol.converged:
            return None
        down = self._line(grasp, _APPROACH_HEIGHT, _DESCENT_POINTS, rot, sol.qpos, toward=True)
        if down is None:
            return None
        up = self._line(grasp, _LIFT_HEIGHT, _LIFT_POINTS, rot, down[-1], toward=False)
        if up is None:
            return None
        zone = self._scene.spec.drop_zone
        drop_pos = (*zone.centre, zone.release_height)
        drop = self.ik.solve(drop_pos, rot, up[-1])
        if not drop.converged:
            drop = self.ik.solve(drop_pos, top_down_rotation(0.0), self._seed)
            if not drop.converged:
                return None
        return GraspPlan(act.copy(), float(opening), self._via, sol.qpos, down, up, drop.qpos)

    def _line(
        self,
        grasp: np.ndarray,
        height: float,
        n: int,
        rot: np.ndarray,
        q0: np.ndarray,
        toward: bool,
    ) -> tuple[np.ndarray, ...] | None:
        """IK along the vertical line between ``grasp`` and ``height`` above it, n points.

        ``toward``: from above down to the grasp (the last point is exactly ``grasp``), else
        from the grasp up (the first point is one step above it, the last ``height`` above).
        """
        out, q = [], q0
        for k in range(1, n + 1):
            frac = (n - k) / n if toward else k / n
            sol = self.ik.solve(grasp + (0.0, 0.0, height * frac), rot, q)
            if not sol.converged:
                return None
            q = sol.qpos
            out.append(q)
        return tuple(out)

    def execute(self, action: np.ndarray, opening: float = FINGER_OPEN) -> GraspResult:
        """Run one grasp cycle for ``action`` = [x, y, z, yaw] (validated by the caller).

        Args:
            action: The grasp, table frame.
            opening: Pre-close finger angle (rad, ``FINGER_OPEN`` .. ``FINGER_CLOSED``): the
                fingers descend at this angle and close from it.
        """
        self.skipped_legs = ()
        plan = self.plan(action, opening)
        if plan is None:
            return GraspResult(False, False, (), 0.0)
        with self.cycle_physics():
            return self._cycle(plan)

    @contextmanager
    def cycle_physics(self) -> Iterator[None]:
        """The physics mode for one cycle: with ``"sleep"``, MuJoCo's sleeping is on inside the
        block and off after it (``mj_forward`` then wakes every body); otherwise nothing."""
        if self.physics != "sleep":
            yield
            return
        model = self._scene.model
        model.opt.enableflags |= _SLEEP
        try:
            yield
        finally:
            model.opt.enableflags &= ~_SLEEP
            mujoco.mj_forward(model, self._data)  # every body awake again

    def _cycle(self, plan: GraspPlan) -> GraspResult:
        """Execute a reachable grasp's plan, leg by leg (the module docstring)."""
        t0 = self._data.time
        start_z = self._object_z()
        touched: set[int] = set()
        self._set_fingers(plan.opening)
        legs = [([self._arm_target(), plan.via], _T_VIA), ([plan.via, plan.approach], _T_APPROACH)]
        if not self._skip("via", legs, plan.opening):
            for waypoints, duration in legs:
                self._move(waypoints, duration, watch=False)
        self._reach(plan.approach, _ARRIVE_MAX)
        collided = self._move([plan.approach, *plan.descent], _T_DESCEND, touched=touched)
        collided |= self._reach(plan.grasp, _GRASP_ARRIVE_MAX, touched=touched)
        close_pose = self._site_pose()
        close_error = float(np.abs(self._data.qpos[self._scene.arm_qpos] - plan.grasp).max())
        collided |= self._close(touched)
        self._move([plan.grasp, *plan.lift], _T_LIFT, watch=False)
        self._hold(_T_HOLD)
        rise = self._object_z() - start_z
        lifted = tuple(int(i) for i in np.flatnonzero(rise > _LIFTED_RISE))
        self._move([plan.lifted, plan.drop], _T_CARRY, watch=False)
        self._reach(plan.drop, _ARRIVE_MAX)
        self._set_fingers(FINGER_OPEN)
        self._hold(_T_RELEASE)
        legs = [([plan.drop, self._park], _T_RETURN)]
        if not self._skip("return", legs, FINGER_OPEN):
            self._move(*legs[0], watch=False)
        self._reach(self._park, _PARK_MAX)
        return GraspResult(
            True,
            collided,
            lifted,
            self._data.time - t0,
            tuple(sorted(touched)),
            close_pose,
            close_error,
        )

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

    def _site_pose(self) -> np.ndarray:
        """[x, y, z, yaw] of the grasp centre now (yaw of the site's closing axis)."""
        site = self._scene.grasp_site
        rot = self._data.site_xmat[site].reshape(3, 3)
        pos = self._data.site_xpos[site]
        return np.array([pos[0], pos[1], pos[2], np.arctan2(rot[1, 0], rot[0, 0])])

    def _tick(self) -> None:
        """One control update: ``_CONTROL_STEPS`` physics steps, then the per-step hook."""
        mujoco.mj_step(self._scene.model, self._data, nstep=_CONTROL_STEPS)
        if self.on_control_step is not None:
            self.on_control_step(self._data)

    def _control_dt(self) -> float:
        return float(self._scene.model.opt.timestep * _CONTROL_STEPS)

    def _move(
        self,
        waypoints: list[np.ndarray],
        duration: float,
        watch: bool = True,
        touched: set[int] | None = None,
    ) -> bool:
        """Servo along joint-space waypoints (minimum-jerk timing); True if a contact was bad.

        The leg lasts at least ``duration`` and at least what each joint's own travel over it
        needs at that joint's acceleration.
        """
        bad = False
        for target in self.leg_targets(waypoints, duration):
            self._data.ctrl[self._scene.arm_act] = target
            self._tick()
            if watch:
                bad |= self._watch(touched)
        return bad

    def leg_targets(self, waypoints: list[np.ndarray], duration: float) -> np.ndarray:
        """(n, 6) servo targets, one per control update, along joint-space ``waypoints`` with
        minimum-jerk timing; the leg lasts at least ``duration`` and at least what each joint's
        own travel over it needs at that joint's acceleration."""
        pts = np.asarray(waypoints)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = cum[-1]
        n = self._leg_updates(pts, duration)
        s = np.arange(1, n + 1) / n
        s = s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
        if total > 0:
            return np.stack([np.interp(s * total, cum, pts[:, j]) for j in range(6)], axis=1)
        return np.repeat(pts[-1:], n, axis=0)

    def _leg_updates(self, pts: np.ndarray, duration: float) -> int:
        """Control updates of a leg along ``pts``: at least ``duration``, and at least what
        each joint's travel needs at its acceleration."""
        travel = np.abs(np.diff(pts, axis=0)).sum(axis=0) if len(pts) > 1 else np.zeros(6)
        duration = max(duration, float(np.sqrt(_MIN_JERK_PEAK_ACC * travel / _ARM_ACCEL).max()))
        return max(1, int(round(duration / self._control_dt())))

    def _skip(self, name: str, legs: list[tuple[list[np.ndarray], float]], fingers: float) -> bool:
        """With ``physics="fast"``, skip the free-space ``legs`` if their path is clear.

        Places the arm at the last leg's end and the fingers at ``fingers`` (at rest, servo
        targets there), then simulates while an object still moves (at most the legs' own
        duration). Returns False, having changed nothing, unless ``"fast"``, or when the path from
        the arm's present pose through the legs' waypoints comes within ``_PATH_MARGIN`` of a
        geom that is not the robot's.
        """
        if self.physics != "fast" or name not in self.fast_legs:
            return False
        data, scene = self._data, self._scene
        path = [data.qpos[scene.arm_qpos].copy()] + [w for ws, _ in legs for w in ws[1:]]
        if not self._path_clear(np.asarray(path), fingers):
            return False
        updates = sum(self._leg_updates(np.asarray(ws), t) for ws, t in legs)
        goal = path[-1]
        data.qpos[scene.arm_qpos] = goal
        data.qvel[scene.arm_dof] = 0.0
        data.ctrl[scene.arm_act] = goal
        data.qpos[scene.finger_qpos] = fingers
        data.qvel[scene.finger_dof] = 0.0
        self._set_fingers(fingers)
        mujoco.mj_forward(scene.model, data)
        settle(scene, data, max_time=updates * self._control_dt(), min_time=0.0)
        if self.on_control_step is not None:
            self.on_control_step(data)
        self.skipped_legs = (*self.skipped_legs, name)
        return True

    def _path_clear(self, path: np.ndarray, fingers: float) -> bool:
        """Whether the arm's moving geoms stay ``_PATH_MARGIN`` from every other geom along the
        joint-space polyline ``path`` (the first pose with the present finger angles, the rest with
        ``fingers``), the other bodies where they are now."""
        model, scene = self._scene.model, self._scene
        if self._probe is None:
            self._probe = mujoco.MjData(model)
        probe = self._probe
        probe.qpos[:] = self._data.qpos
        margin = model.geom_margin[self._moving].copy()
        model.geom_margin[self._moving] = _PATH_MARGIN
        try:
            for leg, (a, b) in enumerate(zip(path[:-1], path[1:], strict=True)):
                k = max(1, int(np.ceil(np.abs(b - a).max() / _PATH_STEP)))
                for frac in np.arange(0 if leg == 0 else 1, k + 1) / k:
                    probe.qpos[scene.arm_qpos] = a + frac * (b - a)
                    mujoco.mj_kinematics(model, probe)
                    mujoco.mj_collision(model, probe)
                    if self._near(probe):
                        return False
                    probe.qpos[scene.finger_qpos] = fingers
        finally:
            model.geom_margin[self._moving] = margin
        return True

    def _near(self, probe: mujoco.MjData) -> bool:
        """Whether a contact of ``probe`` (within the path margin) pairs a moving arm or hand
        geom with a geom that is not the robot's."""
        if probe.ncon == 0:
            return False
        g1, g2 = probe.contact.geom[: probe.ncon].T
        moving, others = self._moving_mask, self._others
        return bool(np.any((moving[g1] & others[g2]) | (moving[g2] & others[g1])))

    def _hold(self, duration: float) -> None:
        for _ in range(max(1, int(round(duration / self._control_dt())))):
            self._tick()

    def _close(self, touched: set[int]) -> bool:
        """Close until the "closed" rule holds; True if a bad contact happened meanwhile."""
        data = self._data
        self._set_fingers(FINGER_CLOSED)
        dt = self._control_dt()
        still, t, bad = 0.0, 0.0, False
        dof = self._scene.finger_dof
        while t < _CLOSE_MAX:
            self._tick()
            t += dt
            bad |= self._watch(touched)
            if np.all(np.abs(data.qvel[dof]) < _CLOSED_SPEED):
                still += dt
            else:
                still = 0.0
            if t >= _CLOSE_MIN and still >= _CLOSED_HOLD:
                break
        return bad

    def _reach(self, target: np.ndarray, max_time: float, touched: set[int] | None = None) -> bool:
        """Hold the servo target until every arm joint is within _ARRIVE_TOL of it, and slow.

        Returns whether a bad contact happened meanwhile (watched when ``touched`` is given).
        """
        data = self._data
        bad = False
        for _ in range(int(round(max_time / self._control_dt()))):
            error = target - data.qpos[self._scene.arm_qpos]
            slow = np.abs(data.qvel[self._scene.arm_dof]).max() < _ARRIVE_SPEED
            if np.abs(error).max() < _ARRIVE_TOL and slow:
                break
            push = np.clip(error / _DEADBAND_ERROR, -1.0, 1.0) * self._deadband
            data.ctrl[self._scene.arm_act] = target + push
            self._tick()
            if touched is not None:
                bad |= self._watch(touched)
        data.ctrl[self._scene.arm_act] = target
        return bad

    def _watch(self, touched: set[int] | None) -> bool:
        """Record objects the fingers touch now (into ``touched``); True if a contact is bad."""
        if touched is not None:
            touched.update(self.finger_contacts())
        return self.collision()

    def finger_contacts(self) -> list[int]:
        """Indices of the objects a finger touches now (contacts of the last step)."""
        data = self._data
        if data.ncon == 0:
            return []
        g = data.contact.geom[: data.ncon]
        g1, g2 = g[:, 0], g[:, 1]
        objs = np.concatenate(
            [self._geom_object[g2[self._finger[g1]]], self._geom_object[g1[self._finger[g2]]]]
        )
        return sorted({int(o) for o in objs if o >= 0})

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
