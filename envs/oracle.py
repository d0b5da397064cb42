"""Oracle top-down grasps from ground truth (``info["objects"]``), for tests, baselines and data.

The oracle closes the fingers across the narrower of an object's two most horizontal axes, at
its centre, with the grasp centre (between the fingertips) 30% of the object's vertical extent
below its centre: 3.8 mm above the table for a flat Duplo brick, so the finger pads close on the
brick's sides rather than on its top edge (measured on isolated bricks: 32/32 lifted, against
28/32 at 3 mm higher). It knows the true pose, so it is an upper bound on what a
perception-based planner can do.
"""

from __future__ import annotations

import mujoco
import numpy as np

# Lowest grasp-centre height, m: the fingertips dip ~2 mm below it while closing.
_MIN_Z = 0.004
# Objects on the table (lowest point below _ON_TABLE_BOTTOM, m) are grasped _DEPTH_FRACTION of
# their vertical extent below their centre; raised ones (on other objects) at _RAISED_FRACTION
# of it above their lowest point, so the fingertips, which sweep down ~25 mm while closing,
# stop above whatever they rest on.
_ON_TABLE_BOTTOM = 0.003
_DEPTH_FRACTION = 0.3
_RAISED_FRACTION = 0.35


def object_rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z)."""
    quat = np.asarray(quat, dtype=np.float64)
    if quat.shape != (4,) or not np.isclose(np.linalg.norm(quat), 1.0, atol=1e-6):
        raise ValueError(f"quat={quat} is not a unit quaternion (w, x, y, z)")
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    return rot.reshape(3, 3)


def oracle_grasp(objects: dict[str, np.ndarray], index: int) -> tuple[np.ndarray, float]:
    """The oracle grasp of object ``index`` and its spread (width across the fingers).

    Args:
        objects: The ``info["objects"]`` dict of BrickPile-v0.
        index: Object index.

    Returns:
        ``(action, spread)``: the action [x, y, z, yaw] (yaw in [-pi, pi]) and the object's
        extent along the closing direction in metres (the paper labels grasps valid when it is
        at most 4 cm).
    """
    n = len(objects["pos"])
    if not 0 <= index < n:
        raise ValueError(f"index={index} is outside [0, {n})")
    pos = np.asarray(objects["pos"][index], dtype=np.float64)
    size = np.asarray(objects["size"][index], dtype=np.float64)
    rot = object_rotation(objects["quat"][index])
    horizontal = np.argsort(np.abs(rot[2, :]))[:2]
    axis = horizontal[np.argmin(size[horizontal])]
    yaw = float(np.arctan2(rot[1, axis], rot[0, axis]))
    yaw = (yaw + np.pi) % (2.0 * np.pi) - np.pi
    height = float(np.abs(rot[2, :]) @ size)
    bottom = pos[2] - 0.5 * height
    if bottom < _ON_TABLE_BOTTOM:
        z = max(pos[2] - _DEPTH_FRACTION * height, _MIN_Z)
    else:
        z = bottom + _RAISED_FRACTION * height
    action = np.array([pos[0], pos[1], z, yaw])
    return action, float(size[axis])
