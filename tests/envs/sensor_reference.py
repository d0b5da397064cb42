"""The Kinect model as it was written first (NumPy and SciPy filters), kept as the naive
reference that ``envs.sensor.kinect_depth`` (numba kernels) must reproduce bit for bit."""

import numpy as np
from scipy import ndimage

from envs.camera import projector_shadow
from envs.sensor import KinectSensor, _filtered_std


def window_spread(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Max minus min of ``values`` over the valid pixels of each valid pixel's 3 x 3 window."""
    h, w = values.shape
    hi = np.full((h + 2, w + 2), -np.inf, np.float32)
    lo = np.full((h + 2, w + 2), np.inf, np.float32)
    hi[1:-1, 1:-1] = np.where(valid, values, -np.inf)
    lo[1:-1, 1:-1] = np.where(valid, values, np.inf)
    top = np.max([hi[dv : dv + h, du : du + w] for dv in range(3) for du in range(3)], axis=0)
    bottom = np.min([lo[dv : dv + h, du : du + w] for dv in range(3) for du in range(3)], axis=0)
    return np.where(valid, top - bottom, np.float32(0.0)).astype(values.dtype)


def kinect_depth(
    depth: np.ndarray,
    fx: float,
    depth_range: tuple[float, float],
    params: KinectSensor,
    rng: np.random.Generator,
) -> np.ndarray:
    """The fitted Kinect model, step by step with whole-image NumPy and SciPy operations."""
    depth = np.asarray(depth, dtype=np.float64)
    valid = depth > 0
    disp = np.zeros(depth.shape, np.float32)
    np.divide(params.steps_per_metre, depth, out=disp, where=valid)
    spread = window_spread(disp, valid)
    jump = spread > params.jump_steps
    source = valid & ~jump
    weight = ndimage.gaussian_filter(source.astype(np.float32), params.smooth_px, truncate=3.0)
    total = ndimage.gaussian_filter(np.where(source, disp, 0), params.smooth_px, truncate=3.0)
    smooth = disp.copy()
    use = source & (weight > 1e-6)
    np.divide(total, weight, out=smooth, where=use)
    p_invalid = params.invalid_max * -np.expm1(-spread / np.float32(params.invalid_scale_steps))
    p_invalid[spread <= params.invalid_min_steps] = 0.0
    drop = valid & (rng.random(depth.shape, dtype=np.float32) < p_invalid)
    if params.baseline > 0:
        shadow = projector_shadow(depth, fx, params.baseline)
        if params.shadow_min_px > 1:
            row = np.ones((1, int(params.shadow_min_px)), bool)
            shadow = ndimage.binary_opening(shadow, structure=row)
        drop |= shadow
    noise = ndimage.gaussian_filter(
        rng.standard_normal(depth.shape, dtype=np.float32), params.noise_corr_px
    )
    noise *= np.float32(params.noise_steps / _filtered_std(params.noise_corr_px))
    steps = np.rint(smooth + noise)
    keep = valid & ~drop & (steps > 0)
    out = np.zeros(depth.shape, np.float64)
    np.divide(params.steps_per_metre, steps, out=out, where=keep)
    near, far = depth_range
    out[(out < near) | (out > far)] = 0.0
    return out.astype(np.float32)
