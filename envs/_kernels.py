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
def _reflect(i: int, n: int) -> int:
    """Index ``i`` of a line of ``n`` samples extended by mirroring about its ends, the edge
    sample repeated (SciPy's ``mode="reflect"``: d c b a | a b c d | d c b a)."""
    period = 2 * n
    i %= period
    return i if i < n else period - 1 - i


@numba.njit(cache=True, error_model="numpy")
def _gaussian_blur(img: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter`` of a float32 image with the symmetric odd 1-D kernel
    ``weights`` (``mode="reflect"``), bit for bit: ``correlate1d`` along axis 0, float32 in
    between, then along axis 1, each in SciPy's order of operations (per pixel a float64 sum
    of the centre tap, then of the tap pairs from the outermost in, rounded to float32 once).
    Whole rows are combined at a time, so the inner loops vectorise."""
    h, w = img.shape
    r = (weights.size - 1) // 2
    middle = np.empty((h, w), np.float32)
    acc = np.empty(w, np.float64)
    for v in range(h):
        centre = img[v]
        for u in range(w):
            acc[u] = np.float64(centre[u]) * weights[r]
        for j in range(-r, 0):
            above, below, wj = img[_reflect(v + j, h)], img[_reflect(v - j, h)], weights[r + j]
            for u in range(w):
                acc[u] += (np.float64(above[u]) + np.float64(below[u])) * wj
        for u in range(w):
            middle[v, u] = np.float32(acc[u])
    # Along axis 1: each row of the intermediate image mirrored by r columns on either side.
    out = np.empty((h, w), np.float32)
    line = np.empty(w + 2 * r, np.float64)
    for v in range(h):
        for u in range(w):
            line[u + r] = middle[v, u]
        for k in range(r):
            line[k] = middle[v, _reflect(k - r, w)]
            line[w + r + k] = middle[v, _reflect(w + k, w)]
        for u in range(w):
            acc[u] = line[u + r] * weights[r]
        for j in range(-r, 0):
            wj = weights[r + j]
            for u in range(w):
                acc[u] += (line[u + r + j] + line[u + r - j]) * wj
        for u in range(w):
            out[v, u] = np.float32(acc[u])
    return out


@numba.njit(cache=True, error_model="numpy")
def _kinect_disparity(
    depth: np.ndarray, steps_per_metre: float, jump_steps: np.float32
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First stage of the Kinect model (``envs.sensor.kinect_depth``).

    Returns ``valid`` (depth > 0), the disparity in steps (float32, 0 where invalid), its
    range over each valid pixel's 3 x 3 window of valid pixels (float32, 0 at invalid
    pixels), ``source`` (valid and that range at most ``jump_steps``) as float32 0/1, and the
    disparity times ``source``.
    """
    h, w = depth.shape
    valid = np.empty((h, w), np.bool_)
    disp = np.zeros((h, w), np.float32)
    for v in range(h):
        for u in range(w):
            z = depth[v, u]
            ok = z > 0.0
            valid[v, u] = ok
            # Branch-free (the quotient of an invalid pixel is discarded), so the loop
            # vectorises; the error model "numpy" lets a division by 0 give inf.
            q = np.float32(steps_per_metre / z)
            disp[v, u] = q if ok else np.float32(0.0)
    # The window's max and min over valid pixels are separable: over three columns of each
    # row first (invalid pixels and the image's border count as -inf for the max, +inf for
    # the min), kept for the rows v - 1, v, v + 1 in a ring of three, then over the rows.
    line_hi = np.full(w + 2, -np.inf, np.float32)
    line_lo = np.full(w + 2, np.inf, np.float32)
    ring_hi = np.empty((3, w), np.float32)
    ring_lo = np.empty((3, w), np.float32)
    none_hi = np.full(w, -np.inf, np.float32)
    none_lo = np.full(w, np.inf, np.float32)
    spread = np.zeros((h, w), np.float32)
    source = np.zeros((h, w), np.float32)
    masked = np.zeros((h, w), np.float32)
    for row in range(-1, h):
        if row + 1 < h:  # the row below v = row + 0 enters the ring
            nxt = row + 1
            for u in range(w):
                ok = valid[nxt, u]
                line_hi[u + 1] = disp[nxt, u] if ok else -np.inf
                line_lo[u + 1] = disp[nxt, u] if ok else np.inf
            hi_row, lo_row = ring_hi[nxt % 3], ring_lo[nxt % 3]
            for u in range(w):
                hi_row[u] = max(max(line_hi[u], line_hi[u + 1]), line_hi[u + 2])
                lo_row[u] = min(min(line_lo[u], line_lo[u + 1]), line_lo[u + 2])
        v = row
        if v < 0:
            continue
        above_hi = ring_hi[(v - 1) % 3] if v > 0 else none_hi
        above_lo = ring_lo[(v - 1) % 3] if v > 0 else none_lo
        below_hi = ring_hi[(v + 1) % 3] if v + 1 < h else none_hi
        below_lo = ring_lo[(v + 1) % 3] if v + 1 < h else none_lo
        mid_hi, mid_lo = ring_hi[v % 3], ring_lo[v % 3]
        for u in range(w):
            if valid[v, u]:
                hi = max(max(above_hi[u], mid_hi[u]), below_hi[u])
                lo = min(min(above_lo[u], mid_lo[u]), below_lo[u])
                spread[v, u] = hi - lo
        for u in range(w):
            if valid[v, u] and not spread[v, u] > jump_steps:
                source[v, u] = 1.0
                masked[v, u] = disp[v, u]
    return valid, disp, spread, source, masked


@numba.njit(cache=True, error_model="numpy")
def _kinect_smooth(
    disp: np.ndarray, source: np.ndarray, weight: np.ndarray, total: np.ndarray
) -> np.ndarray:
    """``disp`` with ``total / weight`` (float32) where ``source`` and ``weight > 1e-6``."""
    h, w = disp.shape
    out = disp.copy()
    tiny = np.float32(1e-6)
    for v in range(h):
        for u in range(w):
            if source[v, u] > 0 and weight[v, u] > tiny:
                out[v, u] = total[v, u] / weight[v, u]
    return out


@numba.njit(cache=True)
def _keep_runs(mask: np.ndarray, length: int) -> np.ndarray:
    """``mask`` with only its runs along rows of at least ``length`` pixels: the binary opening
    with a 1 x ``length`` row of ones (SciPy's ``binary_opening``, zero outside the image)."""
    h, w = mask.shape
    out = np.zeros((h, w), np.bool_)
    for v in range(h):
        u = 0
        while u < w:
            if not mask[v, u]:
                u += 1
                continue
            end = u
            while end < w and mask[v, end]:
                end += 1
            if end - u >= length:
                out[v, u:end] = True
            u = end
    return out


@numba.njit(cache=True, error_model="numpy")
def _kinect_finish(
    smooth: np.ndarray,
    noise: np.ndarray,
    scale: np.float32,
    valid: np.ndarray,
    drop: np.ndarray,
    steps_per_metre: np.float32,
    near: float,
    far: float,
) -> np.ndarray:
    """Last stage of the Kinect model: disparity plus scaled noise, rounded to whole steps,
    back to depth (float32 division, as NumPy does it), 0 where invalid, dropped, not positive
    or outside [near, far]."""
    h, w = smooth.shape
    out = np.zeros((h, w), np.float32)
    for v in range(h):
        for u in range(w):
            if not valid[v, u] or drop[v, u]:
                continue
            steps = np.rint(smooth[v, u] + noise[v, u] * scale)
            if not steps > 0:
                continue
            z = steps_per_metre / steps
            zd = np.float64(z)
            if near <= zd <= far:
                out[v, u] = z
    return out
