"""Real RGB-D frames: images from files, and a camera pose from the table in the depth image.

A real sensor gives colour, depth (usually uint16 millimetres) and intrinsics, but no pose
relative to the table. :func:`camera_from_table` finds the table as the dominant plane of the
depth image and returns the camera dict of ``ARCHITECTURE.md`` with that plane as z = 0 (z up,
toward the camera), so :func:`perception.segment` runs on the frame unchanged::

    rgb, depth = load_rgbd("scene_rgb.png", "scene_depth.png")   # uint8 RGB, float32 metres
    camera = camera_from_table(depth, KINECT_INTRINSICS)
    graph = segment(rgb, depth, camera)
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from perception.cloud import check_depth_values, check_intrinsics, fit_support_plane

if TYPE_CHECKING:
    from brickpile.interface import CameraInfo

KINECT_INTRINSICS = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])
"""The Kinect v1 default intrinsics at 640x480 (fx = fy = 525 px, principal point at the image
centre), with which the OSD point clouds were made."""

TABLE_SEED = 0x7AB1E
"""Seed of the RANSAC generator of :func:`camera_from_table` (the fit is deterministic)."""

TABLE_TOLERANCE = 0.008
"""Inlier distance (m) of the table fit: a Kinect v1 quantises depth in steps of about
2.85e-3 z^2 m (z in m), 6 mm at 1.5 m, so tighter tolerances lose the far table."""

TABLE_MIN_SHARE = 0.05
"""Least share of the in-range pixels the table plane must hold. The table is told from other
planes by what it supports (:data:`TABLE_MAX_BELOW`), not by its
size: a table mostly covered by the objects to clear shows little of itself (a real Kinect
frame: 24.8%; a 6 cm box top over most of OSD learn0's table leaves it 10.5%). 5% asks only
that the plane be more than a patch: 15,000 pixels of a 640 x 480 frame with Kinect coverage.
The 85 OSD frames hold 77-93% (lowest test19, 0.769)."""

TABLE_MAX_BELOW = 0.01
"""Largest share of the in-range pixels that may lie more than :data:`TABLE_TOLERANCE` below
(behind) the table plane: a table supports what the camera sees, nothing real is under its
top. Measured on the 85 OSD frames: at most 0.24% (test12, quantisation noise at the far
edge), and none more than 3 cm below. The top of an object is not the support (the table
shows behind it), nor is a plane through uniformly random depth (about half the points lie
behind any plane through it)."""

TABLE_DESCENTS = 6
"""Times :func:`camera_from_table` goes down to the dominant plane of the points below its
current plane (the lowest large plane is the support) before giving up."""

TABLE_SAMPLE = 20_000
"""Points (an even stride over the valid pixels) the RANSAC hypotheses are scored on."""


def camera_from_table(
    depth: np.ndarray,
    intrinsics: Any,
    *,
    depth_range: tuple[float, float] = (0.4, 4.0),
    iterations: int = 300,
    seed: int = TABLE_SEED,
) -> CameraInfo:
    """The camera dict of a frame whose table is the dominant plane of its depth image.

    The plane is fitted by RANSAC (three-point hypotheses from a generator seeded with
    ``seed``, scored on an even subsample of the valid pixels) and refined by least squares
    on its inliers. The table is the support of what the camera sees: when points lie below
    the dominant plane (the top of an object covering most of the table), the fit goes down
    to the dominant plane of those points, to the lowest large plane; (almost) nothing may
    lie below it. The table frame: z along the plane normal toward the
    camera, so the table is z = 0 and objects on it have z > 0; x is the camera's x axis
    projected onto the plane (so images stay upright); the origin is the median of the table
    inliers projected onto the plane.

    Args:
        depth: (H, W) float depth in metres along the optical axis, 0 = invalid.
        intrinsics: (3, 3) pinhole matrix K in pixels.
        depth_range: (near, far) metres; pixels outside are ignored and the range is stored in
            the dict (``segment`` then ignores them too).
        iterations: RANSAC hypotheses.
        seed: Seed of the hypotheses' generator.

    Returns:
        ``{"intrinsics", "cam_to_world", "width", "height", "depth_range"}``.

    Raises:
        ValueError: On malformed depth (including depth that looks like millimetres or
            centimetres), bad intrinsics, fewer than 100 pixels in range, or no table: no
            plane that holds :data:`TABLE_MIN_SHARE` of the pixels in range with at most
            :data:`TABLE_MAX_BELOW` below it. A plane with nothing on it is a table: a bare
            table (the task done) is a valid frame, on which perception finds no patch and the
            agents stop. Seen head-on, a wall with nothing before it cannot be told from a bare
            table seen from above (a depth image has no gravity), so it is taken as one.
    """
    k = check_intrinsics(intrinsics)
    near, far = (float(x) for x in depth_range)
    if not 0 <= near < far:
        raise ValueError(f"depth_range={depth_range} must satisfy 0 <= near < far")
    d = check_depth_values(depth, far)
    h, w = d.shape
    v, u = np.nonzero((d >= near) & (d <= far) & (d > 0))
    if len(v) < 100:
        raise ValueError(f"only {len(v)} pixels have depth in {depth_range} m: no table to fit")
    z = d[v, u].astype(np.float64)
    pts = (np.column_stack([u, v, np.ones_like(u)]).astype(np.float64) @ np.linalg.inv(k).T) * z[
        :, None
    ]
    normal, offset = _support_plane(pts, np.random.default_rng(seed), iterations, depth_range)
    inl = np.abs(pts @ normal + offset) < TABLE_TOLERANCE
    centre = pts[inl].mean(axis=0)
    normal = np.linalg.svd(pts[inl] - centre, full_matrices=False)[2][2]
    if normal @ centre > 0:
        normal = -normal
    foot = np.median(pts[inl], axis=0)
    foot -= normal * float(normal @ (foot - centre))
    x_axis = np.array([1.0, 0.0, 0.0]) - normal * normal[0]
    if np.linalg.norm(x_axis) < 1e-6:  # camera x along the normal: use camera y instead
        x_axis = np.array([0.0, 1.0, 0.0]) - normal * normal[1]
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(normal, x_axis)
    world_to_cam_rot = np.column_stack([x_axis, y_axis, normal])  # table axes in camera frame
    cam_to_world = np.eye(4)
    cam_to_world[:3, :3] = world_to_cam_rot.T
    cam_to_world[:3, 3] = -world_to_cam_rot.T @ foot
    table = np.zeros((h, w), dtype=np.uint8)
    table[v[inl], u[inl]] = 1
    xy = (pts[inl] - foot) @ world_to_cam_rot[:, :2]
    return {
        "intrinsics": k.copy(),
        "cam_to_world": cam_to_world,
        "width": int(w),
        "height": int(h),
        "depth_range": (near, far),
        "table_hull": _table_hull(table, xy, v[inl], u[inl]),
    }


def _support_plane(
    pts: np.ndarray, rng: np.random.Generator, iterations: int, depth_range: tuple[float, float]
) -> tuple[np.ndarray, float]:
    """The table: the dominant plane of the cloud, or, when points lie below it (it is the
    top of an object covering much of the table), the dominant plane of those points, and so
    on down to the lowest large plane; then checked to be a support (nothing below it).

    Returns:
        (n, d) with ``n . p + d`` the signed distance, positive toward the camera.

    Raises:
        ValueError: Naming what the best support found lacks (share, points below).
    """
    m = len(pts)
    candidates = pts
    for _ in range(TABLE_DESCENTS):
        stride = max(1, len(candidates) // TABLE_SAMPLE)
        normal, offset = fit_support_plane(candidates[::stride], rng, iterations, TABLE_TOLERANCE)
        if offset < 0:  # orient toward the camera (the camera frame's origin: n . 0 + d > 0)
            normal, offset = -normal, -offset
        dist = pts @ normal + offset
        below = dist < -TABLE_TOLERANCE
        if below.mean() <= TABLE_MAX_BELOW or below.sum() < 3:
            break
        candidates = pts[below]
    share = float(np.mean(np.abs(dist) < TABLE_TOLERANCE))
    where = f"of the {m} pixels in {depth_range} m"
    if below.mean() > TABLE_MAX_BELOW:
        raise ValueError(
            f"no table in the depth image: {below.mean():.1%} {where} lie below its lowest "
            f"large plane (a table supports what is seen: at most {TABLE_MAX_BELOW:.0%})"
        )
    if share < TABLE_MIN_SHARE:
        raise ValueError(
            f"no table in the depth image: its best plane holds {share:.1%} {where}, less "
            f"than the {TABLE_MIN_SHARE:.0%} a table top needs, with at most "
            f"{TABLE_MAX_BELOW:.0%} below it"
        )
    return normal, offset


def _table_hull(table: np.ndarray, xy: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Convex hull (k, 2), counter-clockwise, in table-frame xy, of the largest connected
    region of table pixels (so that stray coplanar points elsewhere do not widen it)."""
    n, comp = cv2.connectedComponents(table, connectivity=8)
    sizes = np.bincount(comp[v, u], minlength=n)
    sizes[0] = 0
    keep = comp[v, u] == int(np.argmax(sizes))
    hull = cv2.convexHull(xy[keep].astype(np.float32)).reshape(-1, 2).astype(np.float64)
    area2 = np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    return hull if area2 > 0 else hull[::-1].copy()


def load_rgbd(
    rgb_path: str | Path, depth_path: str | Path, *, depth_scale: float = 0.001
) -> tuple[np.ndarray, np.ndarray]:
    """Reads a colour image and a 16-bit depth image (the usual format of real sensors).

    Args:
        rgb_path: 8-bit colour image (any format OpenCV reads; stored BGR, returned RGB).
        depth_path: single-channel 16-bit depth image, 0 = no reading.
        depth_scale: Metres per depth unit (0.001: millimetres, as Kinect and OSD files).

    Returns:
        (rgb (H, W, 3) uint8 RGB, depth (H, W) float32 metres, 0 where invalid).

    Raises:
        ValueError: If a file cannot be read, is not the expected kind, or the sizes differ.
    """
    if not depth_scale > 0:
        raise ValueError(f"depth_scale={depth_scale} must be positive")
    bgr = cv2.imread(str(rgb_path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"cannot read a colour image from {rgb_path}")
    raw = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise ValueError(f"cannot read a depth image from {depth_path}")
    if raw.ndim != 2 or raw.dtype != np.uint16:
        raise ValueError(
            f"{depth_path} holds a {raw.dtype} image of shape {raw.shape}; expected a "
            "single-channel 16-bit depth image"
        )
    if raw.shape != bgr.shape[:2]:
        raise ValueError(f"depth size {raw.shape} differs from colour size {bgr.shape[:2]}")
    rgb = np.ascontiguousarray(bgr[..., ::-1])
    return rgb, (raw.astype(np.float64) * depth_scale).astype(np.float32)


SAMPLE_FRAMES = ("test20", "learn37")
"""Real OSD frames shipped in ``perception/samples`` (credit in its README)."""


def sample_frame(name: str = "test20") -> tuple[Path, Path, Path]:
    """Paths (rgb, depth, labels) of a shipped sample frame (see ``perception/samples``).

    Raises:
        ValueError: For a name that is not one of :data:`SAMPLE_FRAMES`.
    """
    if name not in SAMPLE_FRAMES:
        raise ValueError(f"no sample frame {name!r}; shipped: {', '.join(SAMPLE_FRAMES)}")
    folder = Path(str(resources.files("perception") / "samples"))
    return tuple(folder / f"{name}_{kind}.png" for kind in ("rgb", "depth", "labels"))
