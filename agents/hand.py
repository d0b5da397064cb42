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

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numba import njit
from scipy import ndimage
from scipy.spatial import ConvexHull

from brickpile.interface import FINGER_CLOSED, FINGER_OPEN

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
    _table: np.ndarray = field(init=False, repr=False, compare=False)
    """(2, nx + 2, ny + 2, nz + 2) float64: ``full`` and ``descent`` capped to
    +-CLEARANCE_CAP, framed by one cell of CLEARANCE_CAP, so that a lookup is a clipped index
    (points beyond the grid land on the frame) and one gather."""

    def __post_init__(self) -> None:
        if self.full.shape != self.descent.shape:
            raise ValueError(f"fields differ in shape: {self.full.shape} vs {self.descent.shape}")
        table = np.full((2, *(n + 2 for n in self.full.shape)), CLEARANCE_CAP)
        for k, sdf in enumerate((self.full, self.descent)):
            inner = np.clip(sdf.astype(np.float64), -CLEARANCE_CAP, CLEARANCE_CAP)
            table[k, 1:-1, 1:-1, 1:-1] = inner
        object.__setattr__(self, "_table", table)

    def _cells(self, local: np.ndarray) -> np.ndarray:
        """Flat indices into one framed field of (m, 3) grasp-frame points."""
        _, nx, ny, nz = self._table.shape
        idx = np.floor((np.asarray(local) - _GRID_LO) / _VOXEL).astype(np.int64) + 1
        np.clip(idx, 0, np.array([nx - 1, ny - 1, nz - 1]), out=idx)
        return (idx[:, 0] * ny + idx[:, 1]) * nz + idx[:, 2]

    def clearance(self, local: np.ndarray, descent_only: bool = False) -> np.ndarray:
        """Signed clearance (m, capped to +-CLEARANCE_CAP) of (m, 3) grasp-frame points."""
        return self._table[int(descent_only)].reshape(-1)[self._cells(local)]

    def min_clearance(
        self, points: np.ndarray, action: np.ndarray, spread: float | None = None
    ) -> float:
        """The smallest clearance of table-frame ``points`` (m, 3) from the fingers' path of a
        top-down ``action`` ``[x, y, z, yaw, ...]``: :data:`CLEARANCE_CAP` for no points.

        With ``spread`` (the object's extent along the closing line), points between the
        object's sides (|x| < spread / 2 in the grasp frame) are checked against the descent
        alone, since the closing fingers stop at the sides; without it, every point is checked
        against the descent alone. The same value as :func:`grasp_frame` then
        :meth:`clearance_where` / :meth:`clearance` and a minimum, without the temporaries
        (a numba kernel; the planner evaluates ~60 candidate poses per hypothesis).
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must have shape (m, 3), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points contain NaN or inf; drop invalid pixels first")
        a = np.asarray(action, dtype=np.float64)
        if a.ndim != 1 or len(a) < 4 or not np.all(np.isfinite(a[:4])):
            raise ValueError(f"action must be a finite [x, y, z, yaw, ...], got {a}")
        return self._min_clearance(pts, a, spread)

    def _min_clearance(self, pts: np.ndarray, a: np.ndarray, spread: float | None) -> float:
        """:meth:`min_clearance` on inputs already checked (the planner's, every candidate)."""
        half = np.inf if spread is None else float(spread) / 2.0
        return float(
            _min_clearance_kernel(
                np.ascontiguousarray(pts),
                a[0],
                a[1],
                a[2],
                np.cos(a[3]),
                np.sin(a[3]),
                half,
                self._table,
                _GRID_LO,
                _VOXEL,
                CLEARANCE_CAP,
            )
        )

    def clearance_where(self, local: np.ndarray, descent_only: np.ndarray) -> np.ndarray:
        """:meth:`clearance` per point, to the descent alone where ``descent_only`` (m,) is
        true and to the whole path elsewhere."""
        cells = self._cells(local)
        flat = self._table.reshape(2, -1)
        return np.where(descent_only, flat[1, cells], flat[0, cells])


@njit(cache=True)
def _min_clearance_kernel(pts, x, y, z, c, s, half, table, lo, voxel, cap):  # pragma: no cover
    """Kernel of :meth:`FingerSweep.min_clearance`: the grasp frame's arithmetic of
    :func:`grasp_frame`, the framed lookup of ``FingerSweep._cells`` (same operations, same
    order, so the same float64 values), the minimum over points."""
    nx, ny, nz = table.shape[1] - 1, table.shape[2] - 1, table.shape[3] - 1
    out = cap
    for k in range(pts.shape[0]):
        rx, ry, rz = pts[k, 0] - x, pts[k, 1] - y, pts[k, 2] - z
        lx = c * rx + s * ry
        ly = s * rx - c * ry
        lz = -rz
        i = min(max(int(np.floor((lx - lo[0]) / voxel)) + 1, 0), nx)
        j = min(max(int(np.floor((ly - lo[1]) / voxel)) + 1, 0), ny)
        m = min(max(int(np.floor((lz - lo[2]) / voxel)) + 1, 0), nz)
        v = table[1 if abs(lx) < half else 0, i, j, m]
        if v < out:
            out = v
    return out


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
    from envs.jaco import finger_hulls  # the hand model's kinematics: MuJoCo, only when building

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
