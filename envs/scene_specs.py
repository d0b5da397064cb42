"""Typed, frozen specs of the BrickPile-v0 scene's parts: what ``envs.scene.build_scene`` builds.

Frames follow ARCHITECTURE.md (the world frame is the table frame, z = 0 on the table top).
Each spec's numbers say where they come from; :class:`SceneSpec` gathers one of each.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from envs.objects import ObjectShape


@dataclass(frozen=True)
class TableSpec:
    """The table: a box whose top surface is the plane z = 0, centred at the origin.

    Attributes:
        size: (x, y) extents of the top in metres (about 0.8 x 0.6 m).
        thickness: Thickness of the top in metres.
        floor_depth: Height of the table top above the floor in metres.
        rgba: Colour of the top.
    """

    size: tuple[float, float] = (0.8, 0.6)
    thickness: float = 0.04
    floor_depth: float = 0.75
    rgba: tuple[float, float, float, float] = (0.72, 0.68, 0.62, 1.0)


@dataclass(frozen=True)
class DropZoneSpec:
    """The tray beside the table into which moved objects are released.

    Attributes:
        centre: (x, y) of the tray's centre, table frame.
        size: (x, y) inner extents of the tray.
        floor_z: Height of the tray's bottom (below the table top).
        wall_height: Height of the tray's walls above its bottom.
        release_height: Height above the table top at which the hand opens over the tray.
    """

    centre: tuple[float, float] = (-0.15, -0.46)
    size: tuple[float, float] = (0.30, 0.22)
    floor_z: float = -0.20
    wall_height: float = 0.12
    release_height: float = 0.12

    def contains(self, pos: np.ndarray) -> np.ndarray:
        """Whether points (n, 3) lie inside the tray's volume (up to the table top)."""
        pos = np.atleast_2d(pos)
        half = 0.5 * np.asarray(self.size)
        inside_xy = np.all(np.abs(pos[:, :2] - np.asarray(self.centre)) <= half, axis=1)
        return inside_xy & (pos[:, 2] >= self.floor_z - 0.01) & (pos[:, 2] <= 0.0)


@dataclass(frozen=True)
class BoxDropSpec:
    """The bottomless box the objects are poured into and that is then lifted away.

    The box's four walls stand on the table while the objects are spawned and settle inside
    it; then the walls vanish (collisions off, never rendered) and the heap slumps into a pile.

    Attributes:
        centre: (x, y) of the box's centre.
        footprint: (x, y) inner extents of the box.
        wall_height: Height of the walls, m.
        clearance: Gap in metres between an object's lowest point and the table (or the object
            below) at spawn.
    """

    centre: tuple[float, float] = (-0.02, 0.0)
    footprint: tuple[float, float] = (0.10, 0.10)
    wall_height: float = 0.25
    clearance: float = 0.004


@dataclass(frozen=True)
class BinSpec:
    """The bin of the ``"bin"`` layout: four walls standing on the table, no floor.

    The objects are poured into the drop box at the bin's centre; when the box is lifted they
    slump against the walls instead of spreading (bin picking). The walls are real: they stop
    objects and collide with the arm and hand.

    Attributes:
        centre: (x, y) of the bin's centre, table frame (the drop box's centre).
        footprint: (x, y) inner extents, m (twice the drop box: a 12-brick pile spreads over
            ~180 cm^2 on the open table, about half of the 400 cm^2 inside).
        wall_height: Height of the walls above the table, m (two brick layers; the open hand's
            fingertips hang 28 mm above the grasp centre).
        wall_thickness: Thickness of the walls, m.
        rgba: Colour of the walls.
    """

    centre: tuple[float, float] = (-0.02, 0.0)
    footprint: tuple[float, float] = (0.20, 0.20)
    wall_height: float = 0.04
    wall_thickness: float = 0.01
    rgba: tuple[float, float, float, float] = (0.30, 0.42, 0.55, 1.0)

    def walls(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (4, 3) and full extents (4, 3) of the walls, table frame: +x, -x, +y, -y."""
        cx, cy = self.centre
        hx, hy = 0.5 * self.footprint[0], 0.5 * self.footprint[1]
        t, h = self.wall_thickness, self.wall_height
        centre = np.array(
            [
                (cx + hx + 0.5 * t, cy, 0.5 * h),
                (cx - hx - 0.5 * t, cy, 0.5 * h),
                (cx, cy + hy + 0.5 * t, 0.5 * h),
                (cx, cy - hy - 0.5 * t, 0.5 * h),
            ]
        )
        size = np.array(
            [
                (t, 2 * hy + 2 * t, h),
                (t, 2 * hy + 2 * t, h),
                (2 * hx, t, h),
                (2 * hx, t, h),
            ]
        )
        return centre, size


@dataclass(frozen=True)
class ArmSpec:
    """The Jaco arm's placement and poses.

    Attributes:
        base_pos: Position of the arm's base (table frame): on a pedestal just off the table's
            near edge, base at table height (the grasp prototype's pedestal pose).
        park_qpos: Joint angles of the parked arm: raised over the table's near corner, above
            the sensor camera's field of view and 0.4 m above the pile, with wrist angles
            close to the grasp and drop poses (the small joints' 6.8 N m limit makes long
            wrist motions slow).
        seed_qpos: Top-down pose used to seed inverse kinematics (in the prototype IK
            converged from here every time; q5 ~ +-0.94 are two wrist branches).
    """

    base_pos: tuple[float, float, float] = (-0.45, 0.0, 0.0)
    park_qpos: tuple[float, ...] = (4.0, 3.0, 1.3, 5.9, 1.2, -2.1)
    seed_qpos: tuple[float, ...] = (2.99, 3.64, 1.30, 6.03, 0.94, 0.0)


@dataclass(frozen=True)
class CameraSpec:
    """A pinhole camera looking at a target point, Kinect-like by default.

    Attributes:
        name: MuJoCo camera name.
        pos: Optical centre, table frame.
        target: Point the optical axis passes through.
        fy: Vertical focal length in pixels at ``ref_height`` (Kinect: 525 px at 480 rows);
            other image sizes keep the field of view.
        ref_height: Image height that ``fy`` refers to.
        depth_range: (near, far) valid sensor range in metres.
    """

    name: str = "kinect"
    pos: tuple[float, float, float] = (0.30, 0.0, 0.90)
    target: tuple[float, float, float] = (0.10, 0.0, 0.0)
    fy: float = 525.0
    ref_height: int = 480
    depth_range: tuple[float, float] = (0.5, 4.0)

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view in degrees."""
        return float(np.degrees(2.0 * np.arctan(0.5 * self.ref_height / self.fy)))

    def rotation(self) -> np.ndarray:
        """Camera-to-world rotation (3, 3) in MuJoCo axes (x right, y up, looking along -z)."""
        forward = np.asarray(self.target, float) - np.asarray(self.pos, float)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        if np.linalg.norm(right) < 1e-9:
            right = np.array([0.0, -1.0, 0.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        return np.stack([right, up, -forward], axis=1)


_SCENE_CAMERA = CameraSpec(
    name="scene", pos=(0.55, 0.95, 0.75), target=(-0.15, -0.05, 0.05), fy=415.0
)


@dataclass(frozen=True)
class SceneSpec:
    """Everything needed to build the BrickPile model.

    Attributes:
        slot_shapes: Geom shape of each object slot.
        table, drop_zone, box_drop, bin, arm, camera, scene_camera: Component specs.
    """

    slot_shapes: tuple[ObjectShape, ...]
    table: TableSpec = field(default_factory=TableSpec)
    drop_zone: DropZoneSpec = field(default_factory=DropZoneSpec)
    box_drop: BoxDropSpec = field(default_factory=BoxDropSpec)
    bin: BinSpec = field(default_factory=BinSpec)
    arm: ArmSpec = field(default_factory=ArmSpec)
    camera: CameraSpec = field(default_factory=CameraSpec)
    scene_camera: CameraSpec = _SCENE_CAMERA
