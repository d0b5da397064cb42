"""Private numba kernels of ``envs``; call them through the public functions in ``envs.camera``."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _projector_shadow(depth: np.ndarray, fb: float, tol: float) -> np.ndarray:
    """Mask of pixels the projector cannot light (projector displaced along camera +x).

    A point at column u and depth z lies at projector column u - fb / z on the same row
    (rectified pair, ``fb`` = focal length x baseline in pixel metres). Occluders of a pixel
    lie to its right in the image, so scanning each row from right to left a pixel is lit iff
    its projector column is left of every projector column seen so far (within ``tol`` px).
    Pixels with depth <= 0 neither occlude nor are marked.
    """
    h, w = depth.shape
    shadow = np.zeros((h, w), dtype=np.bool_)
    for v in range(h):
        lowest = np.inf
        for u in range(w - 1, -1, -1):
            z = depth[v, u]
            if z <= 0.0:
                continue
            up = u - fb / z
            if up > lowest + tol:
                shadow[v, u] = True
            elif up < lowest:
                lowest = up
    return shadow


@numba.njit(cache=True)
def _add_rgb_noise(
    rgb: np.ndarray, draws: np.ndarray, table: np.ndarray, sigma: float
) -> np.ndarray:
    """``clip(rint(rgb + sigma * table[draws]), 0, 255)`` as uint8, in one pass."""
    flat_in = rgb.ravel()
    flat_draws = draws.ravel()
    out = np.empty(flat_in.size, dtype=np.uint8)
    for k in range(flat_in.size):
        v = np.rint(flat_in[k] + sigma * table[flat_draws[k]])
        if v < 0.0:
            v = 0.0
        elif v > 255.0:
            v = 255.0
        out[k] = np.uint8(v)
    return out.reshape(rgb.shape)


@numba.njit(cache=True)
def _noisy_depth(
    depth: np.ndarray,
    shadow: np.ndarray,
    draws: np.ndarray,
    table: np.ndarray,
    edge_threshold: float,
    sigma_const: float,
    sigma_quad: float,
    sigma_z0: float,
    fb: float,
    subpixel: float,
    near: float,
    far: float,
) -> np.ndarray:
    """The Kinect noise model per pixel; 0 where invalid.

    A pixel is invalid if its clean depth is 0, it is in ``shadow``, or the second difference
    of clean depth along its row or column exceeds ``edge_threshold``. Otherwise axial noise
    ``sigma(z) * table[draws]`` is added, disparity ``fb / z`` is rounded to ``subpixel`` and the
    depth that leaves [near, far] becomes 0.
    """
    h, w = depth.shape
    out = np.zeros((h, w), dtype=np.float32)
    for v in range(h):
        for u in range(w):
            z = depth[v, u]
            if z <= 0.0 or shadow[v, u]:
                continue
            if 0 < u < w - 1 and abs(depth[v, u - 1] - 2.0 * z + depth[v, u + 1]) > edge_threshold:
                continue
            if 0 < v < h - 1 and abs(depth[v - 1, u] - 2.0 * z + depth[v + 1, u]) > edge_threshold:
                continue
            sigma = sigma_const + sigma_quad * (z - sigma_z0) ** 2
            zn = z + sigma * table[draws[v, u]]
            if zn <= 0.0:
                continue
            disparity = np.rint(fb / zn / subpixel) * subpixel
            if disparity <= 0.0:
                continue
            zq = fb / disparity
            if near <= zq <= far:
                out[v, u] = zq
    return out


@numba.njit(cache=True)
def _decode_ids(ids: np.ndarray, lookup: np.ndarray) -> np.ndarray:
    """Labels from a segmentation render, rows flipped to top-down.

    ``ids`` (H, W, 3) uint8 holds MuJoCo's segmentation colours (segid + 1 as 24-bit RGB, 0 for
    background); ``lookup[segid + 1]`` is the label (-1 for none).
    """
    h, w = ids.shape[0], ids.shape[1]
    labels = np.empty((h, w), dtype=np.int32)
    n = lookup.size
    for v in range(h):
        src = h - 1 - v
        for u in range(w):
            seg = (
                np.int64(ids[src, u, 0])
                + (np.int64(ids[src, u, 1]) << 8)
                + (np.int64(ids[src, u, 2]) << 16)
            )
            labels[v, u] = lookup[seg] if seg < n else -1
    return labels


@numba.njit(cache=True)
def _linear_depth(zbuf: np.ndarray, c_coef: float, d_coef: float) -> np.ndarray:
    """Metric depth ``d_coef / (zbuf + c_coef)`` of a reversed-Z buffer, rows flipped."""
    h, w = zbuf.shape
    depth = np.empty((h, w), dtype=np.float32)
    for v in range(h):
        src = h - 1 - v
        for u in range(w):
            depth[v, u] = np.float32(d_coef / (np.float64(zbuf[src, u]) + c_coef))
    return depth


@numba.njit(cache=True)
def _window_spread(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Max minus min of ``values`` over the valid pixels of each valid pixel's 3 x 3 window.

    0 at invalid pixels (and where a window holds one valid pixel).
    """
    h, w = values.shape
    out = np.zeros((h, w), dtype=values.dtype)
    for v in range(h):
        for u in range(w):
            if not valid[v, u]:
                continue
            lo = values[v, u]
            hi = lo
            for dv in range(-1, 2):
                vv = v + dv
                if vv < 0 or vv >= h:
                    continue
                for du in range(-1, 2):
                    uu = u + du
                    if uu < 0 or uu >= w or not valid[vv, uu]:
                        continue
                    x = values[vv, uu]
                    if x < lo:
                        lo = x
                    elif x > hi:
                        hi = x
            out[v, u] = hi - lo
    return out
