"""The Kinect-like camera: pinhole geometry, the camera dict, depth clipping, the projector's
shadow and colour noise (the depth models are in ``envs.sensor``).

Conventions (ARCHITECTURE.md): OpenCV camera axes (x right, y down, z forward), depth = z in the
camera frame in metres, 0 for an invalid pixel. MuJoCo cameras look along -z with +y up, so the
OpenCV rotation is MuJoCo's with its y and z axes negated. MuJoCo renders with a symmetric
frustum and pixel centres at half-integers, so for integer OpenCV pixel indices the principal
point is ((W - 1) / 2, (H - 1) / 2).

RGB noise: Gaussian, per channel, drawn by table look-up (:func:`noisy_rgb`).
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtri

from brickpile.interface import CameraInfo
from envs._kernels import _add_rgb_noise, _linear_depth, _projector_shadow
from envs.scene import CameraSpec

# Standard normal draws by table look-up: the 65536 quantiles (k + 1/2) / 65536 of N(0, 1),
# indexed by uniform 16-bit integers (5-10x cheaper than Generator.standard_normal here; tails
# are cut at +-4.3 sigma).
NORMAL_TABLE = ndtri((np.arange(65536) + 0.5) / 65536.0)


# MuJoCo camera axes (x right, y up, z backward) -> OpenCV axes (x right, y down, z forward).
_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])


def intrinsics(cam: CameraSpec, width: int, height: int) -> np.ndarray:
    """The (3, 3) pinhole matrix K of ``cam`` rendered at ``width`` x ``height`` pixels.

    The vertical field of view is fixed by the spec (``fy`` at ``ref_height`` rows); pixels are
    square.
    """
    _check_size(width, height)
    f = cam.fy * height / cam.ref_height
    return np.array([[f, 0.0, 0.5 * (width - 1)], [0.0, f, 0.5 * (height - 1)], [0.0, 0.0, 1.0]])


def cam_to_world(cam: CameraSpec) -> np.ndarray:
    """The (4, 4) camera-to-table transform of ``cam`` in OpenCV camera axes."""
    t = np.eye(4)
    t[:3, :3] = cam.rotation() @ _MJ_TO_CV
    t[:3, 3] = cam.pos
    return t


def camera_dict(cam: CameraSpec, width: int, height: int) -> CameraInfo:
    """The camera dict of ARCHITECTURE.md for ``cam`` at ``width`` x ``height`` pixels."""
    return CameraInfo(
        intrinsics=intrinsics(cam, width, height),
        cam_to_world=cam_to_world(cam),
        width=int(width),
        height=int(height),
        depth_range=(float(cam.depth_range[0]), float(cam.depth_range[1])),
    )


def clip_depth(raw: np.ndarray, depth_range: tuple[float, float]) -> np.ndarray:
    """Depth in metres with every pixel outside the sensor's range set to 0.

    MuJoCo's depth buffer already holds the camera-frame z; background pixels come back at the
    far clip plane (large values) and are removed here with everything else out of range.

    Args:
        raw: (H, W) depth from ``mujoco.Renderer``, metres.
        depth_range: (near, far) valid range, metres.

    Returns:
        (H, W) float32, 0 where ``raw`` is not finite or outside [near, far].
    """
    near, far = depth_range
    if not 0.0 < near < far:
        raise ValueError(f"depth_range={depth_range} must satisfy 0 < near < far")
    raw = np.asarray(raw)
    if raw.ndim != 2:
        raise ValueError(f"depth has shape {raw.shape}, expected (H, W)")
    valid = np.isfinite(raw) & (raw >= near) & (raw <= far)
    return np.where(valid, raw, 0.0).astype(np.float32)


def depth_from_zbuffer(zbuf: np.ndarray, znear: float, zfar: float) -> np.ndarray:
    """Camera-frame z (metres) from MuJoCo's reversed-Z depth buffer, rows flipped top-down.

    MuJoCo renders with ``readDepthMap = mjDEPTH_ZEROFAR`` (1 at the near clip plane, 0 at the
    far one); OpenGL reads rows bottom-up. Undoing the perspective projection gives
    ``z = d / (b + c)`` with ``c = (zfar + znear) / (2 (zfar - znear)) - 1/2`` and
    ``d = zfar znear / (zfar - znear)``. Pass the result to :func:`clip_depth`.

    Args:
        zbuf: (H, W) float32 depth buffer as read by ``mjr_readPixels``.
        znear: Near clip distance in metres (``model.vis.map.znear * model.stat.extent``).
        zfar: Far clip distance in metres.

    Returns:
        (H, W) float32 depth in metres.
    """
    zbuf = np.ascontiguousarray(zbuf, dtype=np.float32)
    if zbuf.ndim != 2:
        raise ValueError(f"zbuf has shape {zbuf.shape}, expected (H, W)")
    if not 0.0 < znear < zfar:
        raise ValueError(f"znear={znear}, zfar={zfar} must satisfy 0 < znear < zfar")
    c_coef = 0.5 * (zfar + znear) / (zfar - znear) - 0.5
    d_coef = zfar * znear / (zfar - znear)
    return _linear_depth(zbuf, c_coef, d_coef)


def projector_shadow(depth: np.ndarray, fx: float, baseline: float) -> np.ndarray:
    """Pixels that the Kinect's projector, ``baseline`` metres along camera +x, cannot light.

    Args:
        depth: (H, W) depth, metres, 0 where invalid (invalid pixels neither occlude nor are
            marked).
        fx: Horizontal focal length, pixels.
        baseline: Projector offset along the camera's x axis, metres (> 0).

    Returns:
        (H, W) bool mask, True in shadow (a pixel whose projector column is hidden by a nearer
        surface by more than half a pixel).
    """
    depth = np.ascontiguousarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth has shape {depth.shape}, expected (H, W)")
    if not fx > 0 or not baseline > 0:
        raise ValueError(f"fx={fx} and baseline={baseline} must be positive")
    if not np.all(np.isfinite(depth)):
        raise ValueError("depth has non-finite values: clip it with clip_depth first")
    return _projector_shadow(depth, float(fx * baseline), 0.5)


def noisy_rgb(rgb: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Add Gaussian colour noise of ``sigma`` grey levels to an (H, W, 3) uint8 image."""
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb is {rgb.dtype} {rgb.shape}, expected uint8 (H, W, 3)")
    if sigma <= 0:
        return rgb.copy()
    draws = rng.integers(0, NORMAL_TABLE.size, size=rgb.shape, dtype=np.uint16)
    return _add_rgb_noise(np.ascontiguousarray(rgb), draws, NORMAL_TABLE, float(sigma))


def _check_size(width: int, height: int) -> None:
    if int(width) != width or int(height) != height or width < 2 or height < 2:
        raise ValueError(f"image size {height}x{width} must be integers of at least 2")
