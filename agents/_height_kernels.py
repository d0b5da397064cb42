"""Private numba kernels of ``agents.detector``'s height map.

Callers validate every input; each kernel does what the NumPy/SciPy expression named in its
docstring does, with the same float64 operations, so the same values bit for bit (tested
against those expressions in ``tests/agents/test_agents_detector.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def highest_per_cell(points, origin, cell, n, z_above):  # pragma: no cover
    """(n * n,) float64: the highest z of the (m, 3) points (float32 or float64) per cell of
    an n x n grid (flat index ``ix * n + iy``), -inf where none; points whose z is not finite
    or not above ``z_above`` are left out. ``np.maximum.at(top, flat, z)`` over
    ``np.floor((xy - origin) / cell)`` in float64, the points taken in order."""
    top = np.full(n * n, -np.inf)
    for k in range(points.shape[0]):
        z = np.float64(points[k, 2])
        if not (np.isfinite(z) and z > z_above):
            continue
        fi = np.floor((np.float64(points[k, 0]) - origin[0]) / cell)
        fj = np.floor((np.float64(points[k, 1]) - origin[1]) / cell)
        if not (0.0 <= fi < n and 0.0 <= fj < n):
            continue
        f = int(fi) * n + int(fj)
        if z > top[f]:
            top[f] = z
    return top


@njit(cache=True, inline="always")
def _med3(x, y, z):  # pragma: no cover
    return max(min(x, y), min(max(x, y), z))


@njit(cache=True)
def median3x3(a):  # pragma: no cover
    """The 3 x 3 median of a 2-D float64 array, its edges extended by their own cells:
    ``scipy.ndimage.median_filter(a, size=3)`` (mode ``"reflect"``, which repeats the edge
    cell at a width of one). Each window's median is that of the largest of its columns'
    minima, the median of their medians and the smallest of their maxima (the network of
    ``opt_med9``), each column's three values sorted once for the three windows that share
    it; the median is one of the nine values, chosen by comparisons."""
    n0, n1 = a.shape
    out = np.empty((n0, n1))
    lo, mid, hi = np.empty(n1), np.empty(n1), np.empty(n1)
    for i in range(n0):
        up, down = max(i - 1, 0), min(i + 1, n0 - 1)
        for j in range(n1):
            x, y, z = a[up, j], a[i, j], a[down, j]
            lo[j] = min(min(x, y), z)
            hi[j] = max(max(x, y), z)
            mid[j] = _med3(x, y, z)
        for j in range(n1):
            left, right = max(j - 1, 0), min(j + 1, n1 - 1)
            low = max(max(lo[left], lo[j]), lo[right])
            high = min(min(hi[left], hi[j]), hi[right])
            out[i, j] = _med3(low, _med3(mid[left], mid[j], mid[right]), high)
    return out
