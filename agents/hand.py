"""Where the Jaco's fingers go during a top-down grasp: swept volumes in the grasp-site frame.

A grasp cycle of ``BrickPile-v0`` brings the fingers down, held at the pre-close angle, from
10 cm above the grasp, then closes them to the fully closed angle. The volume they sweep is
computed from the hand model's kinematics (:func:`envs.jaco.finger_hulls`: forward kinematics of
dm_control's ``jaco_hand.xml``): the convex hulls of every finger link at consecutive joint
angles, rasterised on a voxel grid in the grasp-site frame (x the closing direction with finger 1
on +x, y across, z down along the approach). The descent part is the pre-close fingers extruded
upwards; the closing part the union over the closing angles. A signed distance field (metres,
negative inside) then gives the clearance of any point to the fingers' path.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull

from envs.jaco import FINGER_CLOSED, FINGER_OPEN, finger_hulls

_VOXEL = 0.002
"""Grid resolution, metres."""

_GRID_LO = np.array([-0.14, -0.08, -0.115])
_GRID_HI = np.array([0.14, 0.08, 0.02])
"""Grid bounds in the grasp-site frame (metres): the open fingers reach 97 mm beside and 28 mm
above the grasp centre, the descent starts 100 mm above it; the margins keep clearances up to
:data:`CLEARANCE_CAP` exact inside the grid."""

CLEARANCE_CAP = 0.03
"""Clearances are reported up to this many metres (and down to minus it)."""

_SERVO_SHORT = 0.05
"""The finger servos stop up to this far (rad) short of an opening target: frictionloss 0.1 N m
over kp 2 N m/rad in the environment's finger actuators. The descent volume covers it."""

_ANGLE_STEP = 0.05
"""Closing angles are sampled this far apart (rad); consecutive samples are joined by the convex
hull of both, which contains the arc between them up to a chord error below 0.1 mm."""


@dataclass(frozen=True)
class FingerSweep:
    """Signed distance fields of the fingers' path for one pre-close opening.

    Attributes:
        opening: The pre-close finger angle (rad).
        full: (nx, ny, nz) float32 signed distance (m) to the whole path, descent and closing.
        descent: The same for the descent alone (pre-close fingers coming down from above).
    """

    opening: float
    full: np.ndarray
    descent: np.ndarray

    def clearance(self, local: np.ndarray, descent_only: bool = False) -> np.ndarray:
        """Signed clearance (m, capped to +-CLEARANCE_CAP) of (m, 3) grasp-frame points."""
        field = self.descent if descent_only else self.full
        idx = np.floor((np.asarray(local) - _GRID_LO) / _VOXEL).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < np.array(field.shape)), axis=1)
        out = np.full(len(idx), CLEARANCE_CAP)
        ii = idx[inside]
        out[inside] = field[ii[:, 0], ii[:, 1], ii[:, 2]]
        return np.clip(out, -CLEARANCE_CAP, CLEARANCE_CAP)


def grasp_frame(points: np.ndarray, action: np.ndarray) -> np.ndarray:
    """Table-frame points (m, 3) in the grasp-site frame of a top-down ``[x, y, z, yaw]``.

    The site's axes in the table frame are x = (cos yaw, sin yaw, 0), y = (sin yaw, -cos yaw, 0),
    z = (0, 0, -1) (``envs.ik.top_down_rotation``).
    """
    c, s = np.cos(action[3]), np.sin(action[3])
    rel = np.asarray(points, dtype=np.float64) - np.asarray(action[:3], dtype=np.float64)
    return np.c_[c * rel[:, 0] + s * rel[:, 1], s * rel[:, 0] - c * rel[:, 1], -rel[:, 2]]


@lru_cache(maxsize=8)
def finger_sweep(opening: float) -> FingerSweep:
    """The fingers' path for a pre-close ``opening`` (rad), computed once per opening.

    Raises:
        ValueError: If ``opening`` is outside [FINGER_OPEN, FINGER_CLOSED).
    """
    if not FINGER_OPEN <= opening < FINGER_CLOSED:
        raise ValueError(f"opening={opening} is outside [{FINGER_OPEN}, {FINGER_CLOSED}) rad")
    shape = tuple(np.round((_GRID_HI - _GRID_LO) / _VOXEL).astype(int))
    centres = [_GRID_LO[k] + _VOXEL * (np.arange(shape[k]) + 0.5) for k in range(3)]
    low = max(FINGER_OPEN, opening - _SERVO_SHORT)
    pre = np.zeros(shape, bool)
    _fill_between(pre, centres, low, opening)
    # Descent: every cell above a pre-close finger cell (smaller z in the site frame) is swept.
    descent = np.flip(np.maximum.accumulate(np.flip(pre, axis=2), axis=2), axis=2)
    full = descent.copy()
    n = int(np.ceil((FINGER_CLOSED - low) / _ANGLE_STEP))
    angles = np.linspace(low, FINGER_CLOSED, n + 1)
    for a, b in zip(angles[:-1], angles[1:], strict=True):
        _fill_between(full, centres, float(a), float(b))
    return FingerSweep(float(opening), _signed_distance(full), _signed_distance(descent))


def _fill_between(grid: np.ndarray, centres: list[np.ndarray], a: float, b: float) -> None:
    """Mark the cells inside each finger link's hull spanning angles a and b."""
    for va, vb in zip(finger_hulls(a), finger_hulls(b), strict=True):
        pts = np.concatenate([va, vb])
        hull = ConvexHull(pts)
        lo = (
            np.searchsorted(centres[0], pts[:, 0].min()),
            np.searchsorted(centres[1], pts[:, 1].min()),
            np.searchsorted(centres[2], pts[:, 2].min()),
        )
        hi = (
            np.searchsorted(centres[0], pts[:, 0].max()),
            np.searchsorted(centres[1], pts[:, 1].max()),
            np.searchsorted(centres[2], pts[:, 2].max()),
        )
        if any(h <= lo_ for lo_, h in zip(lo, hi, strict=True)):
            continue
        gx, gy, gz = np.meshgrid(
            centres[0][lo[0] : hi[0]],
            centres[1][lo[1] : hi[1]],
            centres[2][lo[2] : hi[2]],
            indexing="ij",
        )
        cells = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
        inside = np.all(cells @ hull.equations[:, :3].T + hull.equations[:, 3] <= 0.0, axis=1)
        block = grid[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
        block |= inside.reshape(block.shape)


def _signed_distance(occupied: np.ndarray) -> np.ndarray:
    outside = ndimage.distance_transform_edt(~occupied) * _VOXEL
    inside = ndimage.distance_transform_edt(occupied) * _VOXEL
    return np.where(occupied, -inside, outside).astype(np.float32)
