"""Top-down grasp planning for an object hypothesis from its points.

After the paper's reference [24]: the grasp centre is the middle of the hypothesis' footprint on
the table, the hand rotates so that the fingers close across the footprint's minor axis, the
spread is the footprint's extent along the closing direction, and the height comes from the top
surface. The footprint is the minimum-area rectangle around the points projected on the table
(OpenCV's rotating calipers on the convex hull): for box-shaped bricks it gives the true sides,
where principal axes are undefined on square bricks. The paper labels a grasp valid when its
spread does not exceed 4 cm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

MAX_SPREAD = 0.04
"""The paper's validity rule: a grasp is valid when its spread does not exceed 4 cm."""

_TOP_PERCENTILE = 95.0
"""Top surface height = this percentile of the points' z (robust to depth noise spikes)."""

_BELOW_TOP = 0.015
"""Grasp centre this far below the top surface (metres): about 4 mm above the bottom of a 19.2 mm
brick. BrickPile-v0's action z is where the closed fingertips meet, and they sweep down while
closing, so aiming low pinches the brick across its lower half. Tuned on pile grasps at the
highest true bricks (0.004: 0/16 succeeded; 0.012 / 0.015 / 0.017: 21 / 23 / 24 of 32)."""

_MIN_GRASP_Z = 0.004
"""Lowest grasp-centre height above the table (metres), the same floor BrickPile-v0's own oracle
grasps use (the fingertips dip ~2 mm below the centre while closing)."""

_MIN_POINTS = 12
"""Fewer points than this cannot support a footprint estimate: such a grasp is invalid."""

_FINGERTIP_DIP = 0.002
"""The open fingertips reach this far below the grasp centre while descending (metres; the
environment's oracle notes a ~2 mm dip)."""

_SQUARE_TOLERANCE = 0.004
"""Footprints whose sides differ by less than this (metres) are treated as square: both closing
directions are planned and the less obstructed one is kept."""

_FINGER_ZONE = (0.022, 0.018)
"""Finger clearance zone beside the footprint: (depth along the closing direction beyond the
footprint, half-width across it), metres; roughly a Jaco fingertip pad plus margin."""


@dataclass(frozen=True)
class Grasp:
    """A planned top-down grasp.

    Attributes:
        action: (4,) float ``[x, y, z, yaw]`` in the table frame (see ARCHITECTURE.md).
        spread: Footprint extent along the closing direction (metres).
        length: Footprint extent across the closing direction (metres).
        top: Top-surface height above the table (metres).
        n_points: Number of points the plan used.
        obstruction: How far (metres) points of *other* segments rise above the fingertips' level
            in the zones where the fingers descend; 0 when the zones are clear.
        tilt: Angle (radians) between the hypothesis' mean surface normal and the vertical.
        valid: Whether the paper's rule holds (spread <= max spread) and the plan is well-posed.
    """

    action: np.ndarray
    spread: float
    length: float
    top: float
    n_points: int
    obstruction: float
    tilt: float
    valid: bool

    def features(self) -> np.ndarray:
        """Features for the grasp-success model, in :data:`FEATURE_NAMES` order."""
        return np.array(
            [
                self.spread,
                self.length,
                self.top,
                np.log1p(self.n_points),
                self.obstruction,
                self.tilt,
            ],
            dtype=np.float64,
        )


FEATURE_NAMES = ("spread", "length", "top", "log_points", "obstruction", "tilt")


def _as_points(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (m, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points contain NaN or inf; drop invalid pixels first")
    return pts


def _footprint(xy: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Minimum-area rectangle of 2-D points: centre, spread, length, closing yaw."""
    (cx, cy), (w, h), angle_deg = cv2.minAreaRect(xy.astype(np.float32))
    theta = np.deg2rad(angle_deg)  # direction of the side of length w
    if w <= h:
        spread, length, yaw = float(w), float(h), float(theta)
    else:
        spread, length, yaw = float(h), float(w), float(theta + np.pi / 2.0)
    yaw = (yaw + np.pi / 2.0) % np.pi - np.pi / 2.0  # yaw and yaw + pi are the same grasp
    return np.array([cx, cy], dtype=np.float64), spread, length, yaw


def _obstruction(
    centre: np.ndarray, yaw: float, spread: float, z: float, others: np.ndarray | None
) -> float:
    if others is None or len(others) == 0:
        return 0.0
    close = np.array([np.cos(yaw), np.sin(yaw)])
    across = np.array([-close[1], close[0]])
    rel = others[:, :2] - centre
    a = rel @ close
    b = rel @ across
    depth, half_width = _FINGER_ZONE
    in_zone = (np.abs(a) > spread / 2.0) & (np.abs(a) < spread / 2.0 + depth)
    in_zone &= np.abs(b) < half_width
    if not np.any(in_zone):
        return 0.0
    fingertip_level = z - _FINGERTIP_DIP
    return float(max(0.0, np.max(others[in_zone, 2]) - fingertip_level))


def plan_grasp(
    points: np.ndarray,
    *,
    normal: np.ndarray | None = None,
    others: np.ndarray | None = None,
    max_spread: float = MAX_SPREAD,
) -> Grasp:
    """Plan a top-down grasp on one object hypothesis.

    Args:
        points: (m, 3) table-frame points of the hypothesis (finite).
        normal: Optional mean unit surface normal of the hypothesis, for the tilt feature.
        others: Optional (k, 3) points of the rest of the scene, for the obstruction feature.
        max_spread: Validity threshold on the spread (metres); the paper's 4 cm by default.

    Returns:
        The planned :class:`Grasp`.

    Raises:
        ValueError: If the points are malformed or ``max_spread`` is not positive.
    """
    if not max_spread > 0:
        raise ValueError(f"max_spread must be positive, got {max_spread}")
    pts = _as_points(points)
    n = len(pts)
    if n < 3:
        action = np.zeros(4) if n == 0 else np.r_[pts.mean(axis=0), 0.0]
        return Grasp(action, np.inf, np.inf, float(action[2]), n, 0.0, 0.0, False)
    centre, spread, length, yaw = _footprint(pts[:, :2])
    top = float(np.percentile(pts[:, 2], _TOP_PERCENTILE))
    z = max(top - _BELOW_TOP, _MIN_GRASP_Z)
    tilt = 0.0
    if normal is not None:
        nz = float(np.clip(abs(np.asarray(normal, dtype=np.float64)[2]), 0.0, 1.0))
        tilt = float(np.arccos(nz))
    obstruction = _obstruction(centre, yaw, spread, z, others)
    if length - spread < _SQUARE_TOLERANCE and obstruction > 0.0:
        turned = (yaw + np.pi) % np.pi - np.pi / 2.0  # yaw + pi/2, wrapped to [-pi/2, pi/2)
        other = _obstruction(centre, turned, length, z, others)
        if other < obstruction:
            yaw, spread, length, obstruction = turned, length, spread, other
    action = np.array([centre[0], centre[1], z, yaw], dtype=np.float64)
    valid = bool(spread <= max_spread and n >= _MIN_POINTS)
    return Grasp(action, spread, length, top, n, obstruction, tilt, valid)


def plan_grasps(
    segment_points: Sequence[np.ndarray],
    hypotheses: Sequence[frozenset[int]],
    *,
    normals: np.ndarray | None = None,
    max_spread: float = MAX_SPREAD,
) -> list[Grasp]:
    """Plan one grasp per hypothesis, each a set of segment ids of one scene.

    Args:
        segment_points: Per-segment (m_i, 3) table-frame points.
        hypotheses: Object hypotheses as sets of segment ids.
        normals: Optional (n, 3) per-segment unit normals; a hypothesis' normal is their
            point-count-weighted mean.
        max_spread: Validity threshold on the spread (metres).

    Returns:
        The grasps, in the order of ``hypotheses``.
    """
    n_seg = len(segment_points)
    pts = [_as_points(p) for p in segment_points]
    sizes = np.array([len(p) for p in pts], dtype=np.int64)
    owner = np.repeat(np.arange(n_seg), sizes)
    everything = np.concatenate(pts) if n_seg else np.zeros((0, 3))
    grasps = []
    for hyp in hypotheses:
        ids = np.array(sorted(hyp), dtype=np.int64)
        if ids.size and (ids.min() < 0 or ids.max() >= n_seg):
            raise ValueError(f"hypothesis {sorted(hyp)} names a segment outside 0..{n_seg - 1}")
        mask = np.isin(owner, ids)
        normal = None
        if normals is not None and ids.size:
            weighted = (normals[ids] * sizes[ids, None]).sum(axis=0)
            norm = np.linalg.norm(weighted)
            normal = weighted / norm if norm > 0 else None
        grasps.append(
            plan_grasp(
                everything[mask], normal=normal, others=everything[~mask], max_spread=max_spread
            )
        )
    return grasps
