"""Stage 1: RGB-D frame -> validated table-frame point cloud, table removed, normals.

The camera dict is the one of ``ARCHITECTURE.md``: ``K`` maps OpenCV camera coordinates to
pixels, ``cam_to_world`` maps camera coordinates to the table frame (table top: z = 0). A
pixel (u, v) of depth d back-projects to ``d * K^-1 [u, v, 1]`` in the camera frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from perception import _kernels
from perception.config import DEFAULT_CONFIG, MAX_PIXEL_RADIUS, SegmentConfig

if TYPE_CHECKING:  # the camera dict's type; envs is not imported at run time
    from brickpile.interface import CameraInfo


def check_intrinsics(intrinsics: Any, name: str = "intrinsics") -> np.ndarray:
    """Validates a pinhole matrix K; returns it as a (3, 3) float64 array."""
    k = np.asarray(intrinsics, dtype=np.float64)
    if k.shape != (3, 3):
        raise ValueError(f"{name} has shape {k.shape}, expected (3, 3)")
    if not np.isfinite(k).all():
        raise ValueError(f"{name} contains NaN or inf")
    if k[0, 0] <= 0 or k[1, 1] <= 0 or k[2, 2] != 1 or k[1, 0] != 0 or k[2, 0] != 0 or k[2, 1] != 0:
        raise ValueError(f"{name} is not a pinhole matrix K: {k.tolist()}")
    return k


def _camera_arrays(camera: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Returns (K, cam_to_world) as float64 arrays after checking them."""
    if not isinstance(camera, Mapping):
        raise ValueError(f"camera must be a mapping (the camera dict), got {type(camera)}")
    for key in ("intrinsics", "cam_to_world"):
        if key not in camera:
            raise ValueError(f"camera dict has no {key!r} entry")
    k = check_intrinsics(camera["intrinsics"], "camera['intrinsics']")
    t = np.asarray(camera["cam_to_world"], dtype=np.float64)
    if t.shape != (4, 4):
        raise ValueError(f"camera['cam_to_world'] has shape {t.shape}, expected (4, 4)")
    if not np.isfinite(t).all():
        raise ValueError("camera['cam_to_world'] contains NaN or inf")
    rot = t[:3, :3]
    if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or not np.allclose(t[3], [0, 0, 0, 1]):
        raise ValueError("camera['cam_to_world'] is not a rigid transform")
    return k, t


PLAUSIBLE_DEPTH_M = (0.1, 10.0)
"""Median depths (m) of real and simulated table-top frames lie well inside this range; a
median outside it, but inside it after dividing by 1000 or 100, means the image is in mm or cm."""


def _unit_hint(depth: np.ndarray) -> str:
    """'' or a sentence naming the unit the positive values of ``depth`` look like."""
    pos = depth[depth > 0]
    if not len(pos):
        return ""
    med = float(np.median(pos))
    lo, hi = PLAUSIBLE_DEPTH_M
    if lo <= med <= hi:
        return ""
    for unit, factor in (("millimetres", 1000.0), ("centimetres", 100.0)):
        if lo <= med / factor <= hi:
            return (
                f"depth looks like {unit} (median valid value {med:g}): convert to metres "
                f"(depth / {factor:g}; perception.load_rgbd reads uint16 mm images)"
            )
    return f"median valid depth {med:g} is not a plausible distance in metres"


def check_depth_values(depth: Any, far: float = np.inf) -> np.ndarray:
    """Validates a depth image in metres; returns it as a C-contiguous float32 array.

    Accepts any array-like of floats (a nested list too).

    Raises:
        ValueError: On a wrong shape, an integer dtype (sensor units), NaN, negative or
            infinite values, or values that look like millimetres or centimetres.
    """
    if not isinstance(depth, np.ndarray):
        try:
            depth = np.asarray(depth)
        except ValueError as exc:
            raise ValueError(f"depth must be an (H, W) array of metres: {exc}") from None
    if depth.ndim != 2:
        raise ValueError(f"depth must be a 2-D array (H, W), got shape {depth.shape}")
    if np.issubdtype(depth.dtype, np.integer):
        hint = _unit_hint(depth)
        raise ValueError(
            f"depth has integer dtype {depth.dtype}; expected float metres"
            + (f" ({hint})" if hint else " (sensor images are usually uint16 millimetres)")
        )
    if depth.dtype not in (np.float32, np.float64):
        raise ValueError(f"depth must be float32 or float64 metres, got dtype {depth.dtype}")
    if np.isnan(depth).any():
        nan = np.argwhere(np.isnan(depth))[0]
        raise ValueError(f"depth[{nan[0]},{nan[1]}] is NaN (mark invalid pixels with 0)")
    if (depth < 0).any() or np.isinf(depth).any():
        bad = np.argwhere((depth < 0) | np.isinf(depth))[0]
        raise ValueError(f"depth[{bad[0]},{bad[1]}]={depth[bad[0], bad[1]]} is not a distance")
    hint = _unit_hint(depth)
    if hint:
        raise ValueError(hint)
    return np.ascontiguousarray(depth, dtype=np.float32)


def _check_depth(depth: Any, camera: Mapping[str, Any]) -> np.ndarray:
    d = check_depth_values(depth)
    h, w = d.shape
    for key, size in (("height", h), ("width", w)):
        if key in camera and int(camera[key]) != size:
            raise ValueError(f"camera {key} {camera[key]} does not match the image's {size}")
    return d


def backproject(depth: np.ndarray, camera: CameraInfo) -> np.ndarray:
    """Back-projects a depth image into table-frame points.

    Args:
        depth: (H, W) float depth in metres along the optical axis; 0 marks invalid pixels.
            Depths outside the camera's ``depth_range`` (when given) are treated as invalid.
        camera: Camera dict with ``intrinsics`` (3, 3) and ``cam_to_world`` (4, 4).

    Returns:
        (H, W, 3) float32 points in the table frame, NaN where the depth is invalid.

    Raises:
        ValueError: On a malformed depth image or camera dict, or a size mismatch.
    """
    k, t = _camera_arrays(camera)
    d = _check_depth(depth, camera)
    near, far = 0.0, np.inf
    if "depth_range" in camera:
        near, far = (float(x) for x in camera["depth_range"])
        near = max(near, 0.0) - 1e-9  # a depth exactly at the near limit is valid
    return _kernels._backproject(d, np.linalg.inv(k), t[:3, :3].copy(), t[:3, 3].copy(), near, far)


def check_rgb(rgb: Any, shape: tuple[int, int]) -> np.ndarray:
    """Validates an (H, W, 3) uint8 image of the given size; returns it as float32 in [0, 1].

    An integer array-like (e.g. a nested list) with values in 0..255 is accepted as uint8.
    """
    if not isinstance(rgb, np.ndarray):
        try:
            rgb = np.asarray(rgb)
        except ValueError as exc:
            raise ValueError(f"rgb must be an (H, W, 3) uint8 array: {exc}") from None
        if np.issubdtype(rgb.dtype, np.integer) and rgb.size and 0 <= rgb.min() <= rgb.max() <= 255:
            rgb = rgb.astype(np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb must be an (H, W, 3) array, got shape {rgb.shape}")
    if rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be uint8, got dtype {rgb.dtype}")
    if rgb.shape[:2] != shape:
        raise ValueError(f"rgb size {rgb.shape[:2]} does not match depth size {shape}")
    return rgb.astype(np.float32) / np.float32(255.0)


def fit_support_plane(
    points: np.ndarray, rng: np.random.Generator, iterations: int = 200, tolerance: float = 0.003
) -> tuple[np.ndarray, float]:
    """RANSAC fit of the dominant plane ``n . p + d = 0`` of a point set, refined by least squares.

    Args:
        points: (m, 3) finite points, m >= 3.
        rng: Source of the random hypotheses.
        iterations: Number of three-point hypotheses.
        tolerance: Inlier distance (m).

    Returns:
        (n, d) with n a unit normal oriented so that n_z >= 0.

    Raises:
        ValueError: With fewer than three points, or when every hypothesis is degenerate.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
        raise ValueError(f"need an (m, 3) array with m >= 3 points, got shape {pts.shape}")
    sample = rng.integers(0, len(pts), size=(iterations, 3))
    p0, p1, p2 = pts[sample[:, 0]], pts[sample[:, 1]], pts[sample[:, 2]]
    normals = np.cross(p1 - p0, p2 - p0)
    norm = np.linalg.norm(normals, axis=1)
    ok = norm > 1e-12
    if not ok.any():
        raise ValueError("every RANSAC hypothesis was degenerate (collinear points)")
    normals = normals[ok] / norm[ok, None]
    offsets = -np.einsum("ij,ij->i", normals, p0[ok])
    counts = np.zeros(len(normals), dtype=np.int64)
    for start in range(0, len(pts), 4096):  # (chunk, hypotheses) distances, bounded memory
        chunk = pts[start : start + 4096]
        counts += (np.abs(chunk @ normals.T + offsets) < tolerance).sum(axis=0)
    best = int(np.argmax(counts))  # the first of equal counts, as a sequential scan
    n, d = normals[best], float(offsets[best])
    inliers = pts[np.abs(pts @ n + d) < tolerance]
    centre = inliers.mean(axis=0)
    n = np.linalg.svd(inliers - centre, full_matrices=False)[2][2]
    if n[2] < 0:
        n = -n
    return n, -float(n @ centre)


@dataclass(frozen=True)
class Cloud:
    """The cropped, table-free cloud the patch stage works on.

    Attributes:
        box: (v0, v1, u0, u1) crop of the full image that holds every kept pixel.
        points: (h, w, 3) float32 table-frame points of the crop (NaN where invalid).
        depth: (h, w) float32 depth of the crop.
        rgb: (h, w, 3) float32 colours in [0, 1].
        valid: (h, w) bool, pixels with valid depth above the table.
        normals: (h, w, 3) float32 unit normals facing the camera (NaN where none).
        curvature: (h, w) float32 normal spread, 0 on a perfect plane.
        chroma: (h, w, 3) float32 chromaticity ``rgb / max(sum(rgb), 0.15)``.
        cam_pos: (3,) camera position in the table frame.
        focal: (fx, fy) focal lengths (px) of the camera, for the metric settings.
    """

    box: tuple[int, int, int, int]
    points: np.ndarray
    depth: np.ndarray
    rgb: np.ndarray
    valid: np.ndarray
    normals: np.ndarray
    curvature: np.ndarray
    chroma: np.ndarray
    cam_pos: np.ndarray
    focal: tuple[float, float] = (1.0, 1.0)

    def pixel_areas(self) -> np.ndarray:
        """(h, w) float64 footprint (m^2) of each pixel at its depth (:func:`pixel_areas`)."""
        return pixel_areas(self.depth, self.focal)


def pixel_areas(depth: np.ndarray, focal: tuple[float, float]) -> np.ndarray:
    """The area (m^2) each pixel covers on a surface facing the camera at its depth.

    A pixel at depth z spans z / fx metres across and z / fy metres down, so it covers
    (z / fx)(z / fy) m^2; 0 where the depth is 0.

    Args:
        depth: (h, w) depth in metres.
        focal: (fx, fy) in pixels.
    """
    z = np.asarray(depth, dtype=np.float64)
    return z * z / (float(focal[0]) * float(focal[1]))


def pixel_radii(length: float, depth: np.ndarray, f: float) -> np.ndarray:
    """(h, w) int64 number of pixels spanning ``length`` metres at each pixel's depth.

    ``round(length * f / z)``, at least 1 and at most :data:`MAX_PIXEL_RADIUS` (also where the
    depth is 0).
    """
    z = np.asarray(depth, dtype=np.float64)
    with np.errstate(divide="ignore"):
        px = np.where(z > 0, length * float(f) / np.where(z > 0, z, 1.0), 1.0)
    return np.clip(np.rint(px), 1, MAX_PIXEL_RADIUS).astype(np.int64)


def normal_radii(
    depth: np.ndarray, focal: tuple[float, float], config: SegmentConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(h, w) int64 finite-difference offsets along rows (u) and columns (v) for the normals:
    ``config.normal_radius`` everywhere, or ``config.normal_offset`` at each pixel's depth."""
    if config.normal_offset is None:
        r = np.full(np.shape(depth), config.normal_radius, dtype=np.int64)
        return r, r
    return (
        pixel_radii(config.normal_offset, depth, focal[0]),
        pixel_radii(config.normal_offset, depth, focal[1]),
    )


def above_table(points: np.ndarray, config: SegmentConfig = DEFAULT_CONFIG) -> np.ndarray:
    """Boolean mask of finite points more than ``config.table_margin`` above the support plane."""
    finite = np.isfinite(points[..., 2])
    if config.table_mode == "known":
        height = points[..., 2]
    else:
        flat = points[finite]
        if len(flat) < 3:
            return np.zeros(points.shape[:2], dtype=bool)
        rng = np.random.default_rng(config.ransac_seed)
        stride = max(1, len(flat) // 20000)
        n, d = fit_support_plane(flat[::stride], rng, config.ransac_iterations)
        height = points @ n.astype(np.float32) + np.float32(d)
    with np.errstate(invalid="ignore"):
        return finite & (height > config.table_margin)


def over_polygon(points: np.ndarray, polygon: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``mask`` restricted to points whose table-frame (x, y) lies inside a convex polygon.

    Args:
        points: (H, W, 3) table-frame points.
        polygon: (k, 2) convex polygon, counter-clockwise (``camera["table_hull"]``).
        mask: (H, W) bool, the points to test (others stay False).
    """
    if polygon.ndim != 2 or polygon.shape[1] != 2 or len(polygon) < 3:
        raise ValueError(f"camera['table_hull'] must be a (k >= 3, 2) polygon, got {polygon.shape}")
    return _kernels._inside_convex(points, mask, np.ascontiguousarray(polygon))


def build_cloud(
    rgb: np.ndarray,
    depth: np.ndarray,
    camera: CameraInfo,
    config: SegmentConfig = DEFAULT_CONFIG,
) -> Cloud | None:
    """Validates a frame and builds the cropped cloud; ``None`` when nothing is above the table.

    Raises:
        ValueError: On malformed input, a size mismatch, or an all-invalid depth image.
    """
    depth = _check_depth(depth, camera)
    points = backproject(depth, camera)
    colour = check_rgb(rgb, depth.shape)
    if not np.isfinite(points[..., 2]).any():
        rng = camera.get("depth_range", "unbounded")
        raise ValueError(
            f"depth is invalid (0 or outside the camera's depth_range {rng} m) at every pixel"
        )
    mask = above_table(points, config)
    if "table_hull" in camera:
        mask = over_polygon(points, np.asarray(camera["table_hull"], dtype=np.float64), mask)
    # Sensor noise lifts isolated table pixels over the margin: keep pixels with at least
    # four of their 3x3 neighbourhood (themselves included: a box corner) above the table.
    support = cv2.boxFilter(mask.astype(np.uint8), cv2.CV_16U, (3, 3), normalize=False)
    mask &= support >= 4
    if not mask.any():
        return None
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    m = config.crop_margin
    h, w = mask.shape
    v0, v1 = max(rows[0] - m, 0), min(rows[-1] + m + 1, h)
    u0, u1 = max(cols[0] - m, 0), min(cols[-1] + m + 1, w)
    crop = (slice(v0, v1), slice(u0, u1))
    pts = np.ascontiguousarray(points[crop])
    valid = np.ascontiguousarray(mask[crop])
    dep = np.ascontiguousarray(depth[crop], dtype=np.float32)
    col = np.ascontiguousarray(colour[crop])
    cam_pos = np.asarray(camera["cam_to_world"], dtype=np.float64)[:3, 3].copy()
    k = np.asarray(camera["intrinsics"], dtype=np.float64)
    focal = (float(k[0, 0]), float(k[1, 1]))
    radius_u, radius_v = normal_radii(dep, focal, config)
    normals, curvature = _kernels._normals(
        pts, dep, valid, cam_pos, radius_u, radius_v, config.normal_jump
    )
    chroma = col / np.maximum(col.sum(axis=2, keepdims=True), np.float32(0.15))
    return Cloud(
        (int(v0), int(v1), int(u0), int(u1)),
        pts,
        dep,
        col,
        valid,
        normals,
        curvature,
        np.ascontiguousarray(chroma, dtype=np.float32),
        cam_pos,
        focal,
    )
