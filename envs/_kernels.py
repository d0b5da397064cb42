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
