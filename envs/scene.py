"""The MuJoCo scene of BrickPile-v0, built in memory with ``mujoco.MjSpec`` from typed specs.

Frames follow ARCHITECTURE.md: the world frame is the table frame (table top is z = 0 at its
centre, x away from the robot, y to the robot's left). The scene holds

* a table (:class:`TableSpec`) and a floor below it,
* a tray beside the table, the drop zone (:class:`DropZoneSpec`),
* a bin of four walls standing on the table (:class:`BinSpec`), present only in the ``"bin"``
  layout (otherwise without collisions and hidden from every camera: :func:`set_bin`),
* ``n`` object slots, free bodies with one box or cylinder geom each (shapes from
  ``envs.objects.slot_shapes``; sizes, masses and colours written in place by
  :func:`apply_objects`),
* the Kinova Jaco arm and three-finger hand from the installed ``dm_control`` package, attached
  with ``MjSpec.attach``, with position actuators and gravity compensation (:class:`ArmSpec`,
  ``envs.jaco``),
* the Kinect-like sensor camera and a scene camera for videos (:class:`CameraSpec`).

The specs live in ``envs.scene_specs`` and are re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from envs.jaco import ARM_JOINTS, FINGER_JOINTS, add_jaco
from envs.objects import ObjectShape, ObjectSpec
from envs.scene_specs import (
    ArmSpec,
    BinSpec,
    BoxDropSpec,
    CameraSpec,
    DropZoneSpec,
    SceneSpec,
    TableSpec,
)

__all__ = [
    "BOX_GROUP",
    "ArmSpec",
    "BinSpec",
    "BoxDropSpec",
    "CameraSpec",
    "DropZoneSpec",
    "Scene",
    "SceneSpec",
    "TableSpec",
    "apply_objects",
    "build_scene",
    "fixtures",
    "set_bin",
]

# --- Solver settings, from a top-down grasp prototype with the Jaco hand (MuJoCo 4.0.1, run
# before this project): the elliptic cone and impratio 10 made grasps hold (a pyramidal cone at
# friction 0.2 lifted 0 of 40 bricks); implicitfast integration.
# 4 ms: the prototype still grasped at 5 ms steps, ~2.5x cheaper than at 2 ms; 4 ms keeps a margin.
_TIMESTEP = 0.004  # s
_INTEGRATOR = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
_CONE = mujoco.mjtCone.mjCONE_ELLIPTIC
_IMPRATIO = 10.0
# Contacts of objects and table: the Jaco's own (dm_control kinova/common.xml) values; MuJoCo's
# defaults gave 1.5-4.6 mm penetration and failed tight grasps in the prototype.
_CONTACT_SOLREF = (0.01, 1.0)
_CONTACT_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
# condim 4 (torsional friction) on fingers and objects, as in the prototype whose grasps held.
_OBJECT_CONDIM = 4
# Sliding, torsional, rolling friction of ABS plastic; the Jaco's finger pads use MuJoCo's
# default sliding friction 1, so finger-brick contacts get 1 (MuJoCo takes the maximum).
_OBJECT_FRICTION = (0.5, 0.005, 0.0001)
_TABLE_FRICTION = (0.5, 0.005, 0.0001)


@dataclass(frozen=True)
class Scene:
    """A compiled scene and the indices into it that the rest of ``envs`` uses.

    Attributes:
        spec: The spec it was built from.
        model: The compiled model.
        object_body: Body id per object slot.
        object_geom: Geom id per object slot.
        object_qpos: qpos address of each slot's free joint (7 values: pos, quat wxyz).
        object_dof: dof address of each slot's free joint (6 values).
        arm_qpos: qpos addresses of the six arm joints.
        arm_dof: dof addresses of the six arm joints.
        finger_qpos: qpos addresses of the three finger joints.
        finger_dof: dof addresses of the three finger joints.
        arm_act: Actuator ids of the six arm servos.
        finger_act: Actuator ids of the three finger servos.
        grasp_site: Site id of the grasp centre.
        table_geom: Geom id of the table top.
        box_geoms: Geom ids of the drop box's walls.
        bin_geoms: Geom ids of the bin's walls (order of :meth:`BinSpec.walls`).
        robot_geoms: Geom ids of the arm and hand.
        finger_geoms: Geom ids of the finger links.
        geom_to_object: (ngeom,) object slot per geom, -1 for the rest.
    """

    spec: SceneSpec
    model: mujoco.MjModel
    object_body: np.ndarray
    object_geom: np.ndarray
    object_qpos: np.ndarray
    object_dof: np.ndarray
    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    finger_qpos: np.ndarray
    finger_dof: np.ndarray
    arm_act: np.ndarray
    finger_act: np.ndarray
    grasp_site: int
    table_geom: int
    box_geoms: np.ndarray
    bin_geoms: np.ndarray
    robot_geoms: np.ndarray
    finger_geoms: np.ndarray
    geom_to_object: np.ndarray

    @property
    def n_objects(self) -> int:
        """Number of object slots."""
        return len(self.object_body)


def build_scene(spec: SceneSpec) -> Scene:
    """Build and compile the BrickPile scene.

    Args:
        spec: What to build.

    Returns:
        The compiled :class:`Scene`. Object slots hold placeholder sizes until
        :func:`apply_objects` writes real ones.
    """
    if len(spec.slot_shapes) < 1:
        raise ValueError("spec.slot_shapes is empty: the scene needs at least one object")
    mj = mujoco.MjSpec()
    mj.modelname = "brickpile"
    _set_options(mj)
    _add_visual(mj)
    _add_table(mj, spec.table)
    _add_drop_zone(mj, spec.drop_zone)
    _add_drop_box(mj, spec.box_drop)
    _add_bin(mj, spec.bin)
    for i, shape in enumerate(spec.slot_shapes):
        _add_object_slot(mj, i, shape)
    add_jaco(mj, spec.arm.base_pos, spec.table.floor_depth)
    for cam in (spec.camera, spec.scene_camera):
        _add_camera(mj, cam)
    model = mj.compile()
    scene = _index(spec, model)
    # Compiled colliding (MuJoCo's mid-phase only tests geoms that collide at compile time),
    # then taken away until a "bin" layout puts it on the table.
    set_bin(scene, False)
    return scene


def apply_objects(scene: Scene, objects: tuple[ObjectSpec, ...]) -> None:
    """Write object specs into the scene's slots in place (size, mass, inertia, colour).

    Also updates the geoms' bounding volumes used by collision detection; call
    ``mujoco.mj_setConst`` afterwards (``BrickPileEnv.reset`` does) so that derived constants
    follow the new masses.

    Args:
        scene: The scene to edit.
        objects: One spec per slot, with the slot's shape.
    """
    if len(objects) != scene.n_objects:
        raise ValueError(f"{len(objects)} object specs for {scene.n_objects} slots")
    m = scene.model
    for i, obj in enumerate(objects):
        if obj.shape != scene.spec.slot_shapes[i]:
            raise ValueError(
                f"object {i} is a {obj.shape} but slot {i} is a {scene.spec.slot_shapes[i]}"
            )
        g, b = scene.object_geom[i], scene.object_body[i]
        half = obj.half_extents
        if obj.shape == "box":
            m.geom_size[g] = half
            m.geom_aabb[g] = (0.0, 0.0, 0.0, *half)
        else:
            m.geom_size[g] = (half[0], half[2], 0.0)
            m.geom_aabb[g] = (0.0, 0.0, 0.0, half[0], half[0], half[2])
        m.geom_rbound[g] = obj.bounding_radius
        m.geom_rgba[g] = (*obj.color, 1.0)
        m.body_mass[b] = obj.mass
        m.body_inertia[b] = obj.inertia()


def _set_options(mj: mujoco.MjSpec) -> None:
    mj.option.timestep = _TIMESTEP
    mj.option.integrator = _INTEGRATOR
    mj.option.cone = _CONE
    mj.option.impratio = _IMPRATIO
    # dm_control's kinova/common.xml disables native CCD; that flag is lost when attaching.
    mj.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_NATIVECCD
    mj.compiler.autolimits = True
    mj.stat.center = (0.0, 0.0, 0.1)
    mj.stat.extent = 1.2


def _add_visual(mj: mujoco.MjSpec) -> None:
    mj.visual.headlight.ambient = (0.35, 0.35, 0.35)
    mj.visual.headlight.diffuse = (0.5, 0.5, 0.5)
    mj.visual.map.znear = 0.01
    mj.visual.map.zfar = 10.0
    mj.visual.quality.shadowsize = 2048
    mj.worldbody.add_light(
        name="top",
        pos=(0.0, 0.0, 1.5),
        dir=(0.0, 0.0, -1.0),
        diffuse=(0.5, 0.5, 0.5),
        castshadow=True,
    )


def _add_table(mj: mujoco.MjSpec, table: TableSpec) -> None:
    world = mj.worldbody
    half = (0.5 * table.size[0], 0.5 * table.size[1], 0.5 * table.thickness)
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=half,
        pos=(0.0, 0.0, -half[2]),
        rgba=table.rgba,
        friction=_TABLE_FRICTION,
        condim=_OBJECT_CONDIM,
        solref=_CONTACT_SOLREF,
        solimp=_CONTACT_SOLIMP,
    )
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=(3.0, 3.0, 0.1),
        pos=(0.0, 0.0, -table.floor_depth),
        rgba=(0.35, 0.36, 0.38, 1.0),
    )


def _add_drop_zone(mj: mujoco.MjSpec, zone: DropZoneSpec) -> None:
    body = mj.worldbody.add_body(name="drop_zone", pos=(*zone.centre, zone.floor_z))
    hx, hy, wall, t = 0.5 * zone.size[0], 0.5 * zone.size[1], zone.wall_height, 0.01
    rgba = (0.25, 0.25, 0.3, 1.0)
    box = mujoco.mjtGeom.mjGEOM_BOX
    body.add_geom(name="tray_bottom", type=box, size=(hx + t, hy + t, t), pos=(0, 0, -t), rgba=rgba)
    for name, size, pos in (
        ("tray_px", (t, hy + t, 0.5 * wall), (hx + t, 0.0, 0.5 * wall)),
        ("tray_nx", (t, hy + t, 0.5 * wall), (-hx - t, 0.0, 0.5 * wall)),
        ("tray_py", (hx + t, t, 0.5 * wall), (0.0, hy + t, 0.5 * wall)),
        ("tray_ny", (hx + t, t, 0.5 * wall), (0.0, -hy - t, 0.5 * wall)),
    ):
        body.add_geom(name=name, type=box, size=size, pos=pos, rgba=rgba)


# Geom group of the drop box's walls; renderers hide this group.
BOX_GROUP = 5


def _add_drop_box(mj: mujoco.MjSpec, drop: BoxDropSpec) -> None:
    hx, hy, hz, t = 0.5 * drop.footprint[0], 0.5 * drop.footprint[1], 0.5 * drop.wall_height, 0.005
    cx, cy = drop.centre
    for k, (size, pos) in enumerate(
        (
            ((t, hy + 2 * t, hz), (cx + hx + t, cy, hz)),
            ((t, hy + 2 * t, hz), (cx - hx - t, cy, hz)),
            ((hx, t, hz), (cx, cy + hy + t, hz)),
            ((hx, t, hz), (cx, cy - hy - t, hz)),
        )
    ):
        mj.worldbody.add_geom(
            name=f"drop_box_{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=size,
            pos=pos,
            group=BOX_GROUP,
            rgba=(0.6, 0.6, 0.6, 0.3),
            friction=(0.2, 0.005, 0.0001),
            condim=3,
            solref=_CONTACT_SOLREF,
            solimp=_CONTACT_SOLIMP,
        )


def _add_bin(mj: mujoco.MjSpec, spec: BinSpec) -> None:
    for k, (centre, size) in enumerate(zip(*spec.walls(), strict=True)):
        mj.worldbody.add_geom(
            name=f"bin_wall_{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=0.5 * size,
            pos=centre,
            group=BOX_GROUP,
            rgba=spec.rgba,
            friction=_TABLE_FRICTION,
            condim=_OBJECT_CONDIM,
            solref=_CONTACT_SOLREF,
            solimp=_CONTACT_SOLIMP,
        )


def set_bin(scene: Scene, present: bool) -> None:
    """Put the bin on the table (walls collide and are seen) or take it away (neither)."""
    flag = 1 if present else 0
    model = scene.model
    model.geom_contype[scene.bin_geoms] = flag
    model.geom_conaffinity[scene.bin_geoms] = flag
    model.geom_group[scene.bin_geoms] = 0 if present else BOX_GROUP


def fixtures(scene: Scene, present: bool) -> dict[str, np.ndarray]:
    """The static obstacles on the table: ``info["fixtures"]``, the bin's walls if present.

    Returns:
        ``centre`` (k, 3) and ``size`` (k, 3) full extents of boxes, table frame, and their
        ``yaw`` (k,) about z; k = 0 without the bin.
    """
    if not present:
        return {"centre": np.zeros((0, 3)), "size": np.zeros((0, 3)), "yaw": np.zeros(0)}
    centre, size = scene.spec.bin.walls()
    return {"centre": centre, "size": size, "yaw": np.zeros(len(centre))}


def _add_object_slot(mj: mujoco.MjSpec, i: int, shape: ObjectShape) -> None:
    body = mj.worldbody.add_body(name=f"object_{i}", pos=(0.0, 0.0, 1.0 + 0.1 * i))
    body.add_freejoint(name=f"object_{i}")
    geom_type = mujoco.mjtGeom.mjGEOM_BOX if shape == "box" else mujoco.mjtGeom.mjGEOM_CYLINDER
    size = (0.01, 0.01, 0.01) if shape == "box" else (0.01, 0.01, 0.0)
    body.add_geom(
        name=f"object_{i}",
        type=geom_type,
        size=size,
        mass=0.01,
        friction=_OBJECT_FRICTION,
        condim=_OBJECT_CONDIM,
        solref=_CONTACT_SOLREF,
        solimp=_CONTACT_SOLIMP,
    )


def _add_camera(mj: mujoco.MjSpec, cam: CameraSpec) -> None:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, cam.rotation().ravel())
    mj.worldbody.add_camera(name=cam.name, pos=cam.pos, quat=quat, fovy=cam.fovy_deg)


def _index(spec: SceneSpec, model: mujoco.MjModel) -> Scene:
    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def aid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

    n = len(spec.slot_shapes)
    body = np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"object_{i}") for i in range(n)]
    )
    geom = np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"object_{i}") for i in range(n)]
    )
    obj_j = [jid(f"object_{i}") for i in range(n)]
    arm_j = [jid(name) for name in ARM_JOINTS]
    fin_j = [jid(name) for name in FINGER_JOINTS]
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "jaco/b_base")
    robot_bodies = {b for b in range(model.nbody) if _is_descendant(model, b, base)}
    robot_geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in robot_bodies])
    finger_geoms = np.array(
        [
            g
            for g in robot_geoms
            if "finger" in (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "")
        ]
    )
    geom_to_object = np.full(model.ngeom, -1, dtype=np.int32)
    geom_to_object[geom] = np.arange(n, dtype=np.int32)
    return Scene(
        spec=spec,
        model=model,
        object_body=body,
        object_geom=geom,
        object_qpos=model.jnt_qposadr[obj_j].copy(),
        object_dof=model.jnt_dofadr[obj_j].copy(),
        arm_qpos=model.jnt_qposadr[arm_j].copy(),
        arm_dof=model.jnt_dofadr[arm_j].copy(),
        finger_qpos=model.jnt_qposadr[fin_j].copy(),
        finger_dof=model.jnt_dofadr[fin_j].copy(),
        arm_act=np.array([aid(name) for name in ARM_JOINTS]),
        finger_act=np.array([aid(name) for name in FINGER_JOINTS]),
        grasp_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "jaco/grasp_centre"),
        table_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table"),
        box_geoms=np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"drop_box_{k}") for k in range(4)]
        ),
        bin_geoms=np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"bin_wall_{k}") for k in range(4)]
        ),
        robot_geoms=robot_geoms,
        finger_geoms=finger_geoms,
        geom_to_object=geom_to_object,
    )


def _is_descendant(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = model.body_parentid[body]
    return False
