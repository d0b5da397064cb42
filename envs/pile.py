"""Pile generation: empty a shaken box of objects onto the table and simulate until settled.

Objects get uniformly random orientations and random (x, y) centres over the box's footprint,
in random order; each is placed just above the table or just above the highest object already
placed whose world-aligned bounding box overlaps its own in (x, y) (a "drop" on bounding
boxes), so nothing interpenetrates at spawn and the pile is compact and stacked rather than
spread into a grid. Physics then lets it
collapse until every point of every object moves slower than a threshold.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from envs.objects import ObjectSpec
from envs.scene import BoxDropSpec, Scene

# Settled = every object's fastest point (|v| + |w| r) below this speed, m/s. Measured piles
# reach it within ~1 s simulated; the acceptance bound is 5 mm/s.
_SETTLE_SPEED = 0.002
# Minimum and maximum simulated time of the settling phase, s (20 box bricks dropped on a table
# settled in ~0.9 s simulated in a test before the project).
_SETTLE_MIN_TIME = 0.3
_SETTLE_MAX_TIME = 3.0
# Bound on the settling time inside the box, s (a heap in the box need not be perfectly still).
_BOX_SETTLE_MAX_TIME = 1.0
# Scattered layouts: centres over this (x, y) box, bounding circles at least this far apart, m.
_SCATTER_AREA = ((-0.20, -0.24), (0.15, 0.24))
_SCATTER_GAP = 0.04
# Pours of one pile at most (a pile that never comes to rest is poured again).
_MAX_DROPS = 4
# The settle test runs every this many physics steps.
_SETTLE_CHECK_EVERY = 10


@dataclass(frozen=True)
class SettleReport:
    """How settling went.

    Attributes:
        settled: Whether the speed threshold was reached within the time bound.
        sim_seconds: Simulated time spent.
        max_speed: Fastest object point speed at the end, m/s.
    """

    settled: bool
    sim_seconds: float
    max_speed: float


def spawn_poses(
    objects: tuple[ObjectSpec, ...], drop: BoxDropSpec, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Random non-overlapping spawn poses of ``objects`` above the table.

    Args:
        objects: The objects, one per slot.
        drop: Spawn volume.
        rng: Source of all randomness.

    Returns:
        ``pos`` (n, 3) centres and ``quat`` (n, 4) orientations (w, x, y, z), table frame.
    """
    n = len(objects)
    pos = np.zeros((n, 3))
    quat = _random_quaternions(n, rng)
    half_aabb = np.array([_rotated_half_extents(o, q) for o, q in zip(objects, quat, strict=True)])
    half = 0.5 * np.asarray(drop.footprint)
    placed: list[int] = []
    for i in rng.permutation(n):
        room = np.maximum(half - half_aabb[i, :2] - drop.clearance, 0.0)
        xy = np.asarray(drop.centre) + rng.uniform(-room, room)
        z = half_aabb[i, 2] + drop.clearance
        for j in placed:
            if np.all(np.abs(xy - pos[j, :2]) < half_aabb[i, :2] + half_aabb[j, :2]):
                z = max(z, pos[j, 2] + half_aabb[j, 2] + half_aabb[i, 2] + drop.clearance)
        pos[i] = (xy[0], xy[1], z)
        placed.append(int(i))
    return pos, quat


def object_speeds(scene: Scene, data: mujoco.MjData) -> np.ndarray:
    """Upper bound on the speed of any point of each object, m/s (|v| + |w| r)."""
    dof = scene.object_dof[:, None] + np.arange(6)
    qvel = data.qvel[dof]
    radius = scene.model.geom_rbound[scene.object_geom]
    return np.linalg.norm(qvel[:, :3], axis=1) + np.linalg.norm(qvel[:, 3:], axis=1) * radius


def settle(
    scene: Scene,
    data: mujoco.MjData,
    active: np.ndarray | None = None,
    max_time: float = _SETTLE_MAX_TIME,
    min_time: float = _SETTLE_MIN_TIME,
) -> SettleReport:
    """Step physics until the objects in play are still, or ``max_time`` has passed.

    Args:
        scene: The scene.
        data: Its state, advanced in place.
        active: (n,) bool, which objects count (default: all).
        max_time: Bound on simulated time, s.
        min_time: Simulate at least this long, s.
    """
    model = scene.model
    mask = np.ones(scene.n_objects, bool) if active is None else np.asarray(active, bool)
    t0 = data.time
    speed = 0.0
    while True:
        mujoco.mj_step(model, data, nstep=_SETTLE_CHECK_EVERY)
        elapsed = data.time - t0
        speeds = object_speeds(scene, data)[mask]
        speed = float(speeds.max()) if speeds.size else 0.0
        if elapsed >= min_time and speed < _SETTLE_SPEED:
            return SettleReport(True, elapsed, speed)
        if elapsed >= max_time:
            return SettleReport(False, elapsed, speed)


def drop_pile(
    scene: Scene, data: mujoco.MjData, objects: tuple[ObjectSpec, ...], rng: np.random.Generator
) -> SettleReport:
    """Pour ``objects`` into the drop box, let them settle, lift the box away, settle again.

    About 3% of piles never come to rest within the time bound: some brick keeps rocking on
    its neighbours (a numerical limit cycle of stiff box-box contacts, not physics). Such a
    pile is discarded and the objects are poured again, at most ``_MAX_DROPS`` times.

    Args:
        scene: The scene (objects already written into its slots).
        data: Its state: the arm must already be parked; objects are placed here.
        rng: Source of all randomness.

    Returns:
        The report of the final settling (its ``sim_seconds`` counts every phase and retry).
    """
    model = scene.model
    total = 0.0
    for _ in range(_MAX_DROPS):
        pos, quat = spawn_poses(objects, scene.spec.box_drop, rng)
        place_objects(scene, data, pos, quat)
        set_box(scene, True)
        mujoco.mj_forward(model, data)
        first = settle(scene, data, max_time=_BOX_SETTLE_MAX_TIME)
        set_box(scene, False)
        second = settle(scene, data)
        total += first.sim_seconds + second.sim_seconds
        if second.settled:
            break
    return SettleReport(second.settled, total, second.max_speed)


def scatter_objects(
    scene: Scene, data: mujoco.MjData, objects: tuple[ObjectSpec, ...], rng: np.random.Generator
) -> SettleReport:
    """Lay ``objects`` apart on the table, upright at random yaw, and let them settle.

    Centres are uniform over ``_SCATTER_AREA`` with at least ``_SCATTER_GAP`` between
    bounding circles (rejection sampling): isolated objects, e.g. for grasp tests or for the
    paper's "clearly separated objects" case.
    """
    n = len(objects)
    radius = np.array([np.linalg.norm(o.half_extents[:2]) for o in objects])
    lo, hi = np.asarray(_SCATTER_AREA[0]), np.asarray(_SCATTER_AREA[1])
    pos = np.zeros((n, 3))
    for i in range(n):
        for _ in range(1000):
            xy = rng.uniform(lo, hi)
            gaps = np.linalg.norm(pos[:i, :2] - xy, axis=1) - radius[:i] - radius[i]
            if np.all(gaps >= _SCATTER_GAP):
                break
        else:
            raise ValueError(f"{n} objects do not fit apart in the scatter area {_SCATTER_AREA}")
        pos[i] = (xy[0], xy[1], objects[i].half_extents[2] + 0.001)
    yaw = rng.uniform(-np.pi, np.pi, size=n)
    quat = np.stack([np.cos(yaw / 2), np.zeros(n), np.zeros(n), np.sin(yaw / 2)], axis=1)
    place_objects(scene, data, pos, quat)
    set_box(scene, False)
    mujoco.mj_forward(scene.model, data)
    return settle(scene, data)


def set_box(scene: Scene, present: bool) -> None:
    """Enable (``True``) or remove (``False``) the drop box's walls from collisions."""
    flag = 1 if present else 0
    scene.model.geom_contype[scene.box_geoms] = flag
    scene.model.geom_conaffinity[scene.box_geoms] = flag


def place_objects(scene: Scene, data: mujoco.MjData, pos: np.ndarray, quat: np.ndarray) -> None:
    """Set the objects' poses and zero their velocities."""
    for i in range(scene.n_objects):
        a, d = scene.object_qpos[i], scene.object_dof[i]
        data.qpos[a : a + 3] = pos[i]
        data.qpos[a + 3 : a + 7] = quat[i]
        data.qvel[d : d + 6] = 0.0


def _rotated_half_extents(obj: ObjectSpec, quat: np.ndarray) -> np.ndarray:
    """Half extents of the world-axis-aligned box around ``obj`` rotated by ``quat``."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    return np.abs(rot.reshape(3, 3)) @ obj.half_extents


def _random_quaternions(n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniformly random unit quaternions (w, x, y, z) with w >= 0 (Shoemake's method)."""
    u1, u2, u3 = rng.uniform(size=(3, n))
    a, b = np.sqrt(1.0 - u1), np.sqrt(u1)
    q = np.stack(
        [
            a * np.sin(2 * np.pi * u2),
            a * np.cos(2 * np.pi * u2),
            b * np.sin(2 * np.pi * u3),
            b * np.cos(2 * np.pi * u3),
        ],
        axis=1,
    )
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)
