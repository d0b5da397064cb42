"""The Kinova Jaco arm and three-finger hand, loaded from the installed ``dm_control`` package.

The model files (``third_party/kinova/jaco_arm.xml``, ``jaco_hand.xml``; BSD-3-Clause, Copyright
(c) 2017 Kinova Robotics inc., modified (c) 2018 dm_control Authors) are read in place, never
copied. dm_control adds actuators in Python; here they are position servos with gravity
compensation, so the arm holds any pose without sagging.
"""

from __future__ import annotations

import functools
import importlib.resources

import mujoco
import numpy as np

from brickpile.interface import FINGER_CLOSED, FINGER_OPEN, FINGER_PRECLOSE

__all__ = [
    "ARM_JOINTS",
    "FINGER_CLOSED",
    "FINGER_JOINTS",
    "FINGER_OPEN",
    "FINGER_PRECLOSE",
    "add_jaco",
    "finger_hulls",
    "kinova_dir",
]

# --- Arm actuators: position servos, kp 1000 / 300 N m/rad and kv 150 / 30 on the large (1-3) /
# small (4-6) joints, the gains of the grasp prototype run before this project (MuJoCo 4.0.1,
# 2 ms steps; there the arm held its pose and lagged ~3 mm at grasp time); force limits are
# dm_control's torque limits +-30.5 / +-6.8 N m (kinova/jaco_arm.py). gravcomp = 1 on every
# Jaco body: no sag (dm_control's velocity actuators at ctrl 0 let joint 3 drift 0.06 rad in 19 s).
_ARM_KP = (1000.0, 1000.0, 1000.0, 300.0, 300.0, 300.0)
_ARM_KV = (150.0, 150.0, 150.0, 30.0, 30.0, 30.0)
_ARM_FORCE = (30.5, 30.5, 30.5, 6.8, 6.8, 6.8)
# Fingers: position servos kp 2, force +-1 N m; joints range FINGER_OPEN (0.15) .. FINGER_CLOSED
# (1.35 rad), defined in brickpile.interface with the default pre-close angle FINGER_PRECLOSE.
_FINGER_KP = 2.0
_FINGER_FORCE = 1.0
# Grasp centre: the point between the fingertips when they close on a 16-32 mm object, in the
# wrist-site frame with z along the approach direction. The pre-project prototype's site sat at
# (+2.6, 0, 178) mm, level with the top of the finger pads; measured on this model the
# fingertips end 23-24 mm deeper when closed on a 32 mm brick (and dip at most 1.7 mm lower
# while closing), so the grasp centre is 23 mm further along the approach axis.
_GRASP_SITE_POS = (0.0026, 0.0, 0.201)

ARM_JOINTS = tuple(f"jaco/joint_{i}" for i in range(1, 7))
FINGER_JOINTS = tuple(f"jaco/hand/finger_{i}" for i in range(1, 4))


def kinova_dir() -> str:
    """Directory of the Kinova Jaco model files shipped inside the installed ``dm_control``."""
    return str(importlib.resources.files("dm_control") / "third_party" / "kinova")


def add_jaco(mj: mujoco.MjSpec, base_pos: tuple[float, float, float], floor_depth: float) -> None:
    """Add the Jaco arm and hand, on a pedestal from the floor, with actuators, to ``mj``.

    Loads ``jaco_arm.xml`` and ``jaco_hand.xml`` from dm_control (never copied), adds the
    grasp-centre site at the wrist, attaches the hand at the arm's ``wristsite``, turns on
    gravity compensation for every Jaco body, attaches the arm at ``base_pos`` under the prefix
    ``"jaco/"`` and adds six arm and three finger position servos named after their joints.

    Args:
        mj: The scene spec to extend.
        base_pos: Position of the arm's base, table frame.
        floor_depth: Height of the table top above the floor (the pedestal's length below
            the table top).
    """
    kinova = kinova_dir()
    arm_spec = mujoco.MjSpec.from_file(f"{kinova}/jaco_arm.xml")
    hand_spec = mujoco.MjSpec.from_file(f"{kinova}/jaco_hand.xml")
    wrist = arm_spec.site("wristsite")
    _add_grasp_site(wrist)
    arm_spec.attach(hand_spec, prefix="hand/", site=wrist)
    for body in arm_spec.bodies:
        body.gravcomp = 1.0
    frame = mj.worldbody.add_frame(pos=base_pos)
    frame.attach_body(arm_spec.body("b_base"), "jaco/", "")
    _add_pedestal(mj, base_pos, floor_depth)
    for name, kp, kv, force in zip(ARM_JOINTS, _ARM_KP, _ARM_KV, _ARM_FORCE, strict=True):
        act = mj.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=kp, kv=kv)
        act.forcelimited = True
        act.forcerange = (-force, force)
    for name in FINGER_JOINTS:
        act = mj.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=_FINGER_KP)
        act.ctrllimited = True
        act.ctrlrange = (FINGER_OPEN, FINGER_CLOSED)
        act.forcelimited = True
        act.forcerange = (-_FINGER_FORCE, _FINGER_FORCE)


def _add_grasp_site(wrist: mujoco.MjsSite) -> None:
    # _GRASP_SITE_POS is given in the wrist-site frame: compose it with the wrist site's pose.
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(wrist.quat, float))
    pos = np.asarray(wrist.pos, float) + rot.reshape(3, 3) @ np.asarray(_GRASP_SITE_POS)
    wrist.parent.add_site(
        name="grasp_centre", pos=pos, quat=wrist.quat, size=(0.005, 0.0, 0.0), group=4
    )


def _add_pedestal(mj: mujoco.MjSpec, base_pos: tuple[float, float, float], depth: float) -> None:
    x, y, z = base_pos
    mj.worldbody.add_geom(
        name="pedestal",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=(0.06, 0.5 * (z + depth), 0.0),
        pos=(x, y, 0.5 * (z - depth)),
        rgba=(0.3, 0.3, 0.32, 1.0),
        contype=0,
        conaffinity=0,
    )


def finger_hulls(angle: float) -> list[np.ndarray]:
    """Vertices of each finger geom (knuckle and tip links of fingers 1-3) in the grasp-site frame.

    Computed by forward kinematics of dm_control's ``jaco_hand.xml`` with every finger joint at
    ``angle`` (rad). The hand is attached at the arm's wrist site and the grasp site is that
    frame moved by ``_GRASP_SITE_POS`` without rotation, so the hand model's own frame minus
    ``_GRASP_SITE_POS`` is the grasp-site frame: x the closing direction (finger 1 on +x),
    z the approach direction (down for a top-down grasp). MuJoCo collides meshes as their
    convex hulls, so these point sets are what contacts see.

    Raises:
        ValueError: If ``angle`` is outside the finger joints' range.
    """
    if not FINGER_OPEN <= angle <= FINGER_CLOSED:
        raise ValueError(f"angle={angle} is outside [{FINGER_OPEN}, {FINGER_CLOSED}] rad")
    model, data = _hand_model()
    data.qpos[:] = angle
    mujoco.mj_kinematics(model, data)
    out = []
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if "finger" not in name:
            continue
        mesh = model.geom_dataid[g]
        start = model.mesh_vertadr[mesh]
        vert = model.mesh_vert[start : start + model.mesh_vertnum[mesh]].astype(np.float64)
        world = data.geom_xpos[g] + vert @ data.geom_xmat[g].reshape(3, 3).T
        out.append(world - np.asarray(_GRASP_SITE_POS))
    return out


@functools.lru_cache(maxsize=1)
def _hand_model() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjSpec.from_file(f"{kinova_dir()}/jaco_hand.xml").compile()
    return model, mujoco.MjData(model)
