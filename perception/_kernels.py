"""Private numba kernels of the perception pipeline.

Callers validate every input; these functions assume C-contiguous arrays of the documented
dtypes and shapes and do no checking of their own. Images are indexed ``[v, u]`` (row, column).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_DV4 = np.array([0, 0, 1, -1], dtype=np.int64)
_DU4 = np.array([1, -1, 0, 0], dtype=np.int64)


@njit(cache=True)
def _backproject(depth, kinv, rot, trans, near, far):
    """Depth (H, W) -> (H, W, 3) float32 table-frame points, NaN outside (near, far]."""
    h, w = depth.shape
    out = np.empty((h, w, 3), dtype=np.float32)
    for v in range(h):
        for u in range(w):
            d = depth[v, u]
            if not (d > near and d <= far):
                out[v, u, 0] = np.nan
                out[v, u, 1] = np.nan
                out[v, u, 2] = np.nan
                continue
            x = d * (kinv[0, 0] * u + kinv[0, 1] * v + kinv[0, 2])
            y = d * (kinv[1, 0] * u + kinv[1, 1] * v + kinv[1, 2])
            z = d * (kinv[2, 0] * u + kinv[2, 1] * v + kinv[2, 2])
            for k in range(3):
                out[v, u, k] = rot[k, 0] * x + rot[k, 1] * y + rot[k, 2] * z + trans[k]
    return out


@njit(cache=True)
def _tangent(pts, depth, valid, v, u, dv, du, r, jump, out):
    """Writes a tangent along (dv, du) at (v, u) into out; returns False if none exists."""
    h, w = depth.shape
    d0 = depth[v, u]
    for rr in range(r, 0, -1):
        v1, u1 = v + dv * rr, u + du * rr
        v0, u0 = v - dv * rr, u - du * rr
        ok1 = 0 <= v1 < h and 0 <= u1 < w and valid[v1, u1] and abs(depth[v1, u1] - d0) < jump * rr
        ok0 = 0 <= v0 < h and 0 <= u0 < w and valid[v0, u0] and abs(depth[v0, u0] - d0) < jump * rr
        if ok1 and ok0:
            for k in range(3):
                out[k] = pts[v1, u1, k] - pts[v0, u0, k]
            return True
        if ok1:
            for k in range(3):
                out[k] = pts[v1, u1, k] - pts[v, u, k]
            return True
        if ok0:
            for k in range(3):
                out[k] = pts[v, u, k] - pts[v0, u0, k]
            return True
    return False


@njit(cache=True)
def _normals(pts, depth, valid, cam_pos, radius_u, radius_v, jump):
    """Per-pixel unit normals facing the camera, lightly smoothed, and a curvature score.

    The tangents are finite differences over ``radius_u[v, u]`` pixels along the row and
    ``radius_v[v, u]`` along the column (int64 (H, W)), shortened where the far pixel is missing.

    Returns (normals (H, W, 3) float32, NaN where none; curvature (H, W) float32 in [0, 1],
    1 where no normal exists).
    """
    h, w = depth.shape
    raw = np.full((h, w, 3), np.nan, dtype=np.float32)
    tu = np.empty(3, dtype=np.float64)
    tv = np.empty(3, dtype=np.float64)
    for v in range(h):
        for u in range(w):
            if not valid[v, u]:
                continue
            if not _tangent(pts, depth, valid, v, u, 0, 1, radius_u[v, u], jump, tu):
                continue
            if not _tangent(pts, depth, valid, v, u, 1, 0, radius_v[v, u], jump, tv):
                continue
            nx = tu[1] * tv[2] - tu[2] * tv[1]
            ny = tu[2] * tv[0] - tu[0] * tv[2]
            nz = tu[0] * tv[1] - tu[1] * tv[0]
            norm = np.sqrt(nx * nx + ny * ny + nz * nz)
            if norm == 0.0:
                continue
            view = (
                (cam_pos[0] - pts[v, u, 0]) * nx
                + (cam_pos[1] - pts[v, u, 1]) * ny
                + (cam_pos[2] - pts[v, u, 2]) * nz
            )
            if view < 0:
                norm = -norm
            raw[v, u, 0] = nx / norm
            raw[v, u, 1] = ny / norm
            raw[v, u, 2] = nz / norm
    out = np.full((h, w, 3), np.nan, dtype=np.float32)
    curv = np.ones((h, w), dtype=np.float32)
    for v in range(h):
        for u in range(w):
            if not raw[v, u, 0] == raw[v, u, 0]:
                continue
            sx = 0.0
            sy = 0.0
            sz = 0.0
            cnt = 0
            d0 = depth[v, u]
            for qv in range(max(v - 1, 0), min(v + 2, h)):
                for qu in range(max(u - 1, 0), min(u + 2, w)):
                    if not raw[qv, qu, 0] == raw[qv, qu, 0]:
                        continue
                    if abs(depth[qv, qu] - d0) >= jump:
                        continue
                    dot = (
                        raw[qv, qu, 0] * raw[v, u, 0]
                        + raw[qv, qu, 1] * raw[v, u, 1]
                        + raw[qv, qu, 2] * raw[v, u, 2]
                    )
                    if dot < 0.5:
                        continue
                    sx += raw[qv, qu, 0]
                    sy += raw[qv, qu, 1]
                    sz += raw[qv, qu, 2]
                    cnt += 1
            norm = np.sqrt(sx * sx + sy * sy + sz * sz)
            out[v, u, 0] = sx / norm
            out[v, u, 1] = sy / norm
            out[v, u, 2] = sz / norm
            curv[v, u] = 1.0 - norm / cnt
    return out, curv


@njit(cache=True)
def _grow(
    pts, nrm, chroma, depth, valid, order, cos_angle, plane_tol, jump, chroma_lim, weight, min_total
):
    """Region growing over the 4-neighbourhood against each patch's running mean.

    Seeds are taken in ``order``. Patches whose summed pixel ``weight`` ((H, W) float64: 1 per
    pixel, or each pixel's area) is under ``min_total`` are dissolved: their pixels get label
    -2 (never a seed again, but still absorbable by later patches).
    Returns (labels (H, W) int32 with -1 invalid / -2 leftover, number of patches).
    """
    h, w = depth.shape
    labels = np.full((h, w), -1, dtype=np.int32)
    queue = np.empty(h * w, dtype=np.int64)
    nreg = 0
    for idx in order:
        sv = idx // w
        su = idx % w
        if labels[sv, su] != -1 or not valid[sv, su] or not nrm[sv, su, 0] == nrm[sv, su, 0]:
            continue
        labels[sv, su] = nreg
        queue[0] = idx
        head = 0
        tail = 1
        total = weight[sv, su]
        sn = np.zeros(3)
        sp = np.zeros(3)
        sc = np.zeros(3)
        for k in range(3):
            sn[k] = nrm[sv, su, k]
            sp[k] = pts[sv, su, k]
            sc[k] = chroma[sv, su, k]
        while head < tail:
            p = queue[head]
            head += 1
            pv = p // w
            pu = p % w
            inv = 1.0 / tail
            nn = np.sqrt(sn[0] * sn[0] + sn[1] * sn[1] + sn[2] * sn[2])
            for k4 in range(4):
                qv = pv + _DV4[k4]
                qu = pu + _DU4[k4]
                if qv < 0 or qv >= h or qu < 0 or qu >= w:
                    continue
                lab = labels[qv, qu]
                if (lab != -1 and lab != -2) or not valid[qv, qu]:
                    continue
                if not nrm[qv, qu, 0] == nrm[qv, qu, 0]:
                    continue
                if abs(depth[qv, qu] - depth[pv, pu]) > jump:
                    continue
                dot = (
                    nrm[qv, qu, 0] * sn[0] + nrm[qv, qu, 1] * sn[1] + nrm[qv, qu, 2] * sn[2]
                ) / nn
                if dot < cos_angle:
                    continue
                dist = 0.0
                for k in range(3):
                    dist += sn[k] / nn * (pts[qv, qu, k] - sp[k] * inv)
                if abs(dist) > plane_tol:
                    continue
                cd = 0.0
                for k in range(3):
                    diff = chroma[qv, qu, k] - sc[k] * inv
                    cd += diff * diff
                if cd > chroma_lim * chroma_lim:
                    continue
                labels[qv, qu] = nreg
                queue[tail] = qv * w + qu
                tail += 1
                total += weight[qv, qu]
                inv = 1.0 / tail
                for k in range(3):
                    sn[k] += nrm[qv, qu, k]
                    sp[k] += pts[qv, qu, k]
                    sc[k] += chroma[qv, qu, k]
                nn = np.sqrt(sn[0] * sn[0] + sn[1] * sn[1] + sn[2] * sn[2])
        if total < min_total:
            for i in range(tail):
                labels[queue[i] // w, queue[i] % w] = -2
        else:
            nreg += 1
    return labels, nreg


@njit(cache=True)
def _moments(labels, pts, chroma, nreg):
    """Per-patch pixel count, point sum, point outer-product sum and chroma sum."""
    h, w = labels.shape
    cnt = np.zeros(nreg, dtype=np.int64)
    s1 = np.zeros((nreg, 3))
    s2 = np.zeros((nreg, 3, 3))
    sc = np.zeros((nreg, 3))
    for v in range(h):
        for u in range(w):
            r = labels[v, u]
            if r < 0:
                continue
            cnt[r] += 1
            for a in range(3):
                s1[r, a] += pts[v, u, a]
                sc[r, a] += chroma[v, u, a]
                for b in range(3):
                    s2[r, a, b] += pts[v, u, a] * pts[v, u, b]
    return cnt, s1, s2, sc


@njit(cache=True)
def _reassign(
    labels,
    pts,
    nrm,
    chroma,
    depth,
    plane_n,
    plane_d,
    mean_chroma,
    passes,
    plane_tol,
    cos_angle,
    jump,
    chroma_lim,
):
    """Hands leftover (-2) pixels to the best-fitting 4-neighbour patch, ``passes`` times.

    A leftover joins patch r only within ``plane_tol`` of r's plane, with a normal (when it
    has one) within arccos(``cos_angle``) of r's plane normal, and within the chroma limit.

    Each pass decides every pixel from the labels of the previous pass, so the result does not
    depend on scan order. Leftovers that no patch accepts become -1. Works in place.
    """
    h, w = labels.shape
    cand = np.empty(h * w, dtype=np.int64)
    cand_lab = np.empty(h * w, dtype=np.int32)
    for _ in range(passes):
        nc = 0
        for v in range(h):
            for u in range(w):
                if labels[v, u] != -2:
                    continue
                best = -1
                best_dist = plane_tol
                for k4 in range(4):
                    qv = v + _DV4[k4]
                    qu = u + _DU4[k4]
                    if qv < 0 or qv >= h or qu < 0 or qu >= w:
                        continue
                    r = labels[qv, qu]
                    if r < 0 or abs(depth[qv, qu] - depth[v, u]) > jump:
                        continue
                    if nrm[v, u, 0] == nrm[v, u, 0]:
                        dot = (
                            nrm[v, u, 0] * plane_n[r, 0]
                            + nrm[v, u, 1] * plane_n[r, 1]
                            + nrm[v, u, 2] * plane_n[r, 2]
                        )
                        if dot < cos_angle:
                            continue
                    dist = abs(
                        plane_n[r, 0] * pts[v, u, 0]
                        + plane_n[r, 1] * pts[v, u, 1]
                        + plane_n[r, 2] * pts[v, u, 2]
                        + plane_d[r]
                    )
                    cd = 0.0
                    for k in range(3):
                        diff = chroma[v, u, k] - mean_chroma[r, k]
                        cd += diff * diff
                    if cd > chroma_lim * chroma_lim:
                        continue
                    if dist < best_dist:
                        best_dist = dist
                        best = r
                if best >= 0:
                    cand[nc] = v * w + u
                    cand_lab[nc] = best
                    nc += 1
        if nc == 0:
            break
        for i in range(nc):
            labels[cand[i] // w, cand[i] % w] = cand_lab[i]
    for v in range(h):
        for u in range(w):
            if labels[v, u] == -2:
                labels[v, u] = -1


PAIR_STATS: tuple[str, ...] = (
    "n2d",  # pixel pairs at image L1 distance <= 2 (the 2-D border)
    "depth_sum",  # sum of their depth difference (m)
    "depth_sq_sum",  # its sum of squares
    "n2d_touch",  # 2-D border pairs closer than ``touch`` in 3-D
    "n3d",  # pixel pairs (any offset in the window) closer than ``touch`` (the 3-D border)
    "convexity_sum",  # sum of (n_p - n_q) . (p - q) / |p - q| over the 3-D border
    "crease_sum",  # sum of 1 - n_p . n_q over the 3-D border
    "crease_sq_sum",  # its sum of squares
    "rgb_diff_sum",  # sum of the mean absolute RGB difference over the 3-D border
    "min_distance",  # smallest 3-D distance over all pixel pairs in the window (inf if none)
    "n_convex",  # 3-D border pairs with positive convexity
)
"""Channels of :func:`_pair_stats`, in order; the constants below index them."""
N2D = 0
DEPTH_SUM = 1
DEPTH_SQ_SUM = 2
N2D_TOUCH = 3
N3D = 4
CONVEXITY_SUM = 5
CREASE_SUM = 6
CREASE_SQ_SUM = 7
RGB_DIFF_SUM = 8
MIN_DISTANCE = 9
N_CONVEX = 10
N_STATS = len(PAIR_STATS)


@njit(cache=True)
def _pair_stats(labels, pts, nrm, depth, rgb, nreg, radius, touch, step_u, step_v, reach):
    """Border statistics of every patch pair, from pixel pairs within ``radius`` pixels.

    Of the offsets (dv, du) within ``radius``, a pixel (v, u) pairs only with those where
    (du step_u[v, u])^2 + (dv step_v[v, u])^2 <= reach^2 (``step_*``: (H, W) float64, the
    metres per pixel at the pixel's depth; all 1 with ``reach = radius``: every offset).

    Returns a (len(PAIR_STATS), n, n) float64 array, filled for i < j only; channel k is
    ``PAIR_STATS[k]`` (:data:`PAIR_STATS` documents each).
    """
    h, w = labels.shape
    st = np.zeros((N_STATS, nreg, nreg))
    for i in range(nreg):
        for j in range(nreg):
            st[MIN_DISTANCE, i, j] = np.inf
    offs = []
    for dv in range(0, radius + 1):
        for du in range(-radius, radius + 1):
            if dv == 0 and du <= 0:
                continue
            if dv * dv + du * du <= radius * radius:
                offs.append((dv, du))
    for v in range(h):
        for u in range(w):
            a = labels[v, u]
            if a < 0:
                continue
            su = step_u[v, u]
            sv = step_v[v, u]
            for dv, du in offs:
                qv = v + dv
                qu = u + du
                if qv >= h or qu < 0 or qu >= w:
                    continue
                if (du * su) * (du * su) + (dv * sv) * (dv * sv) > reach * reach:
                    continue
                b = labels[qv, qu]
                if b < 0 or b == a:
                    continue
                i = min(a, b)
                j = max(a, b)
                dx = pts[v, u, 0] - pts[qv, qu, 0]
                dy = pts[v, u, 1] - pts[qv, qu, 1]
                dz = pts[v, u, 2] - pts[qv, qu, 2]
                dist = np.sqrt(dx * dx + dy * dy + dz * dz)
                if dist < st[MIN_DISTANCE, i, j]:
                    st[MIN_DISTANCE, i, j] = dist
                near = dist < touch
                if abs(dv) + abs(du) <= 2:
                    dd = abs(depth[v, u] - depth[qv, qu])
                    st[N2D, i, j] += 1.0
                    st[DEPTH_SUM, i, j] += dd
                    st[DEPTH_SQ_SUM, i, j] += dd * dd
                    if near:
                        st[N2D_TOUCH, i, j] += 1.0
                if near:
                    st[N3D, i, j] += 1.0
                    conv = 0.0
                    if dist > 0:
                        conv = (
                            (nrm[v, u, 0] - nrm[qv, qu, 0]) * dx
                            + (nrm[v, u, 1] - nrm[qv, qu, 1]) * dy
                            + (nrm[v, u, 2] - nrm[qv, qu, 2]) * dz
                        ) / dist
                    st[CONVEXITY_SUM, i, j] += conv
                    if conv > 0:
                        st[N_CONVEX, i, j] += 1.0
                    crease = 1.0 - (
                        nrm[v, u, 0] * nrm[qv, qu, 0]
                        + nrm[v, u, 1] * nrm[qv, qu, 1]
                        + nrm[v, u, 2] * nrm[qv, qu, 2]
                    )
                    st[CREASE_SUM, i, j] += crease
                    st[CREASE_SQ_SUM, i, j] += crease * crease
                    st[RGB_DIFF_SUM, i, j] += (
                        abs(rgb[v, u, 0] - rgb[qv, qu, 0])
                        + abs(rgb[v, u, 1] - rgb[qv, qu, 1])
                        + abs(rgb[v, u, 2] - rgb[qv, qu, 2])
                    ) / 3.0
    return st


@njit(cache=True)
def _pair_min_distances(pts, starts, counts, pairs):
    """(m,) minimum distance between the point runs of each pair of patches.

    Patch k owns ``pts[starts[k]: starts[k] + counts[k]]``.
    """
    m = pairs.shape[0]
    out = np.full(m, np.inf)
    for e in range(m):
        a, b = pairs[e, 0], pairs[e, 1]
        best = np.inf
        for s in range(starts[a], starts[a] + counts[a]):
            for t in range(starts[b], starts[b] + counts[b]):
                dx = pts[s, 0] - pts[t, 0]
                dy = pts[s, 1] - pts[t, 1]
                dz = pts[s, 2] - pts[t, 2]
                d = dx * dx + dy * dy + dz * dz
                if d < best:
                    best = d
        out[e] = np.sqrt(best)
    return out


@njit(cache=True)
def _inside_convex(points, mask, poly):
    """``mask`` restricted to points whose (x, y) lies inside the convex counter-clockwise
    polygon ``poly`` (k, 2) (on an edge counts as inside)."""
    h, w = mask.shape
    out = np.zeros((h, w), dtype=np.bool_)
    k = poly.shape[0]
    for v in range(h):
        for u in range(w):
            if not mask[v, u]:
                continue
            x = points[v, u, 0]
            y = points[v, u, 1]
            inside = True
            for e in range(k):
                x0, y0 = poly[e, 0], poly[e, 1]
                x1, y1 = poly[(e + 1) % k, 0], poly[(e + 1) % k, 1]
                if (x1 - x0) * (y - y0) - (y1 - y0) * (x - x0) < 0:
                    inside = False
                    break
            out[v, u] = inside
    return out


@njit(cache=True)
def _refine_boundaries(
    labels, pts, chroma, depth, plane_n, plane_d, mean_chroma, passes, plane_tol, jump, chroma_lim
):
    """Moves boundary pixels to a 4-neighbour patch whose fitted plane fits them better.

    A pixel of patch a next to a pixel of patch b moves to b when it is closer to b's plane
    than to a's, within ``plane_tol`` of it, within ``chroma_lim`` of b's mean chromaticity and
    within ``jump`` in depth of that neighbour. Each pass decides from the previous pass's
    labels. Returns the number of pixels moved. Works in place.
    """
    h, w = labels.shape
    cand = np.empty(h * w, dtype=np.int64)
    cand_lab = np.empty(h * w, dtype=np.int32)
    moved = 0
    for _ in range(passes):
        nc = 0
        for v in range(h):
            for u in range(w):
                a = labels[v, u]
                if a < 0:
                    continue
                own = abs(
                    plane_n[a, 0] * pts[v, u, 0]
                    + plane_n[a, 1] * pts[v, u, 1]
                    + plane_n[a, 2] * pts[v, u, 2]
                    + plane_d[a]
                )
                best = -1
                best_dist = min(own, plane_tol)
                for k4 in range(4):
                    qv = v + _DV4[k4]
                    qu = u + _DU4[k4]
                    if qv < 0 or qv >= h or qu < 0 or qu >= w:
                        continue
                    b = labels[qv, qu]
                    if b < 0 or b == a or abs(depth[qv, qu] - depth[v, u]) > jump:
                        continue
                    dist = abs(
                        plane_n[b, 0] * pts[v, u, 0]
                        + plane_n[b, 1] * pts[v, u, 1]
                        + plane_n[b, 2] * pts[v, u, 2]
                        + plane_d[b]
                    )
                    if dist >= best_dist:
                        continue
                    cd = 0.0
                    for k in range(3):
                        diff = chroma[v, u, k] - mean_chroma[b, k]
                        cd += diff * diff
                    if cd > chroma_lim * chroma_lim:
                        continue
                    best_dist = dist
                    best = b
                if best >= 0:
                    cand[nc] = v * w + u
                    cand_lab[nc] = best
                    nc += 1
        if nc == 0:
            break
        for i in range(nc):
            labels[cand[i] // w, cand[i] % w] = cand_lab[i]
        moved += nc
    return moved
