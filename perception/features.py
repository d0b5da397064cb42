"""Stage 3: the touching-pair graph and the pair features of [11] (Richtsfeld et al. 2012).

Two patches *touch* (an edge: they could be directly connected) when enough of their pixel
pairs within a small image window are closer than ``touch_distance`` in 3-D; patches with only
air between them never touch. Touching pairs get the "structural level" features of [11]
adapted to untextured objects; pairs inside one group of touching patches that do not touch
themselves get the non-neighbouring features. Every feature is symmetric in the two patches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception import _kernels
from perception.cloud import Cloud
from perception.config import DEFAULT_CONFIG, MAX_PIXEL_RADIUS, SegmentConfig
from perception.graph import connected_groups, group_index, segment_boundaries
from perception.patches import Patches

NEIGHBOUR_FEATURES: tuple[str, ...] = (
    "hist_similarity",  # colour (chromaticity) histogram intersection
    "mean_rgb_diff",  # distance of the mean colours
    "chroma_diff",  # distance of the mean chromaticities
    "relative_size",  # min / max pixel count
    "normal_alignment",  # |n_i . n_j| of the fitted planes
    "coplanarity",  # mean distance of each centroid from the other plane (m)
    "border_color_diff",  # mean |RGB difference| along the 3-D border
    "border_crease",  # mean 1 - n_p . n_q along the 3-D border
    "border_crease_var",  # its variance
    "border_convexity",  # mean (n_p - n_q) . (p - q) / |p - q| along the 3-D border
    "border_convex_fraction",  # fraction of 3-D border pairs that are convex
    "border_depth_mean",  # mean depth step along the 2-D border (m)
    "border_depth_var",  # its variance
    "border_3d_2d_ratio",  # fraction of the 2-D border that is also a 3-D border
    "border_3d_length",  # 3-D border pixel pairs / smaller patch's pixel count
    "min_distance",  # smallest 3-D distance of pixel pairs in the window (m)
)

NON_NEIGHBOUR_FEATURES: tuple[str, ...] = (
    "hist_similarity",
    "mean_rgb_diff",
    "chroma_diff",
    "relative_size",
    "normal_alignment",
    "coplanarity",
    "min_distance",  # between the patches' boundary pixels (m)
    "centroid_distance",  # m
    "front_max",  # larger signed distance of a centroid from the other plane (m, + = camera side)
    "front_min",  # smaller one: both < 0 when the two patches are mutually convex
)

_HIST_BINS = 6


@dataclass(frozen=True)
class PairFeatures:
    """Touching pairs, group structure and the feature matrices of one frame.

    Attributes:
        edges: (E, 2) int64 touching pairs i < j, sorted lexicographically.
        groups: Connected components of the edge graph.
        neighbour: (E, len(NEIGHBOUR_FEATURES)) float64 features of ``edges``.
        others: (M, 2) int64 pairs i < j in one group that do not touch, sorted.
        non_neighbour: (M, len(NON_NEIGHBOUR_FEATURES)) float64 features of ``others``.
    """

    edges: np.ndarray
    groups: tuple[np.ndarray, ...]
    neighbour: np.ndarray
    others: np.ndarray
    non_neighbour: np.ndarray


def _histograms(labels: np.ndarray, chroma: np.ndarray, n: int) -> np.ndarray:
    lab = labels.ravel()
    keep = lab >= 0
    c = chroma.reshape(-1, 3)[keep]
    total = np.maximum(c.sum(axis=1), 1e-6)
    r = np.minimum((c[:, 0] / total * _HIST_BINS).astype(np.int64), _HIST_BINS - 1)
    g = np.minimum((c[:, 1] / total * _HIST_BINS).astype(np.int64), _HIST_BINS - 1)
    bins = _HIST_BINS * _HIST_BINS
    hist = np.bincount(lab[keep] * bins + r * _HIST_BINS + g, minlength=n * bins)
    hist = hist.reshape(n, bins).astype(np.float64)
    return hist / np.maximum(hist.sum(axis=1, keepdims=True), 1.0)


def _unary_pair(p: Patches, hist: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Columns shared by both feature sets: the first six of each."""
    hs = np.minimum(hist[i], hist[j]).sum(axis=1)
    rgb = np.linalg.norm(p.colors[i] - p.colors[j], axis=1)
    chroma = np.linalg.norm(p.chroma[i] - p.chroma[j], axis=1)
    size = np.minimum(p.counts[i], p.counts[j]) / np.maximum(p.counts[i], p.counts[j])
    align = np.abs(np.einsum("ij,ij->i", p.normals[i], p.normals[j]))
    d_ij = np.abs(np.einsum("ij,ij->i", p.normals[i], p.centroids[j]) + p.offsets[i])
    d_ji = np.abs(np.einsum("ij,ij->i", p.normals[j], p.centroids[i]) + p.offsets[j])
    return np.column_stack([hs, rgb, chroma, size, align, 0.5 * (d_ij + d_ji)])


def _front_distances(p: Patches, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(m, 2) signed distances of centroid j from plane i and of centroid i from plane j.

    Planes face the camera, so a positive distance puts the other centroid in front of the
    plane: faces of one convex object lie behind each other's planes (both negative), while
    e.g. the side of a box standing on another box lies in front of the lower box's top.
    """
    d_ij = np.einsum("ij,ij->i", p.normals[i], p.centroids[j]) + p.offsets[i]
    d_ji = np.einsum("ij,ij->i", p.normals[j], p.centroids[i]) + p.offsets[j]
    return np.column_stack([d_ij, d_ji])


BOUNDARY_SAMPLE = 256
"""Boundary pixels per patch (an even stride over them) for the non-touching pairs' minimum
distance: the feature needs millimetres, not the exact pixel pair, and the cost is quadratic."""


def _boundary_min_distances(
    labels: np.ndarray, points: np.ndarray, n: int, pairs: np.ndarray
) -> np.ndarray:
    """(m,) smallest 3-D distance between the boundary pixels of each pair of patches.

    Boundary pixels have a 4-neighbour outside their patch (or lie on the crop's edge); at
    most :data:`BOUNDARY_SAMPLE` per patch, evenly spaced in raster order, are compared.
    """
    lab = labels.ravel()
    idx = np.flatnonzero(segment_boundaries(labels, image_edge=True).ravel())
    idx = idx[np.argsort(lab[idx], kind="stable")]
    counts = np.bincount(lab[idx], minlength=n)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    keep = []
    for k in range(n):
        stride = -(-counts[k] // BOUNDARY_SAMPLE)  # ceil
        keep.append(idx[starts[k] : starts[k] + counts[k] : max(stride, 1)])
    sub = np.concatenate(keep) if keep else idx[:0]
    sub_counts = np.array([len(x) for x in keep], dtype=np.int64)
    sub_starts = np.concatenate([[0], np.cumsum(sub_counts)[:-1]]).astype(np.int64)
    pts = np.ascontiguousarray(points.reshape(-1, 3)[sub], dtype=np.float64)
    return _kernels._pair_min_distances(pts, sub_starts, sub_counts, pairs)


def touch_window(
    cloud: Cloud, mask: np.ndarray, config: SegmentConfig
) -> tuple[int, np.ndarray, np.ndarray, float]:
    """The window searched for touching pixel pairs, as :func:`_kernels._pair_stats` takes it.

    Returns:
        (largest pixel radius, metres per pixel along rows and columns at each pixel's depth,
        reach): ``window_radius`` pixels with unit steps, or ``window_distance`` metres with
        steps z / fx and z / fy and the radius that reach needs at the nearest pixel of
        ``mask`` (at most :data:`perception.config.MAX_PIXEL_RADIUS`).
    """
    shape = cloud.depth.shape
    if config.window_distance is None:
        ones = np.ones(shape)
        return config.window_radius, ones, ones, float(config.window_radius)
    z = cloud.depth.astype(np.float64)
    step_u, step_v = z / cloud.focal[0], z / cloud.focal[1]
    near = float(z[mask].min()) if mask.any() else 1.0
    px = config.window_distance * max(cloud.focal) / max(near, 1e-9)
    return int(min(np.ceil(px), MAX_PIXEL_RADIUS)), step_u, step_v, float(config.window_distance)


def pair_features(
    cloud: Cloud, patches: Patches, config: SegmentConfig = DEFAULT_CONFIG
) -> PairFeatures:
    """Finds touching patch pairs and computes both feature sets.

    Args:
        cloud: The cropped cloud the patches were grown on.
        patches: Output of :func:`perception.patches.grow_patches`.
        config: ``touch_distance``, ``touch_min_pairs`` and ``window_radius`` (or, when
            set, ``window_distance``).

    Returns:
        The pair features of the frame.
    """
    n = patches.n
    nf, mf = len(NEIGHBOUR_FEATURES), len(NON_NEIGHBOUR_FEATURES)
    if n == 0:
        z = np.zeros((0, 2), dtype=np.int64)
        return PairFeatures(z, (), np.zeros((0, nf)), z.copy(), np.zeros((0, mf)))
    normals = np.nan_to_num(cloud.normals)
    radius, step_u, step_v, reach = touch_window(cloud, patches.labels >= 0, config)
    st = _kernels._pair_stats(
        patches.labels,
        cloud.points,
        normals,
        cloud.depth,
        cloud.rgb,
        n,
        radius,
        config.touch_distance,
        step_u,
        step_v,
        reach,
    )
    touching = st[_kernels.N3D] >= config.touch_min_pairs
    ii, jj = np.nonzero(np.triu(touching, k=1))
    edges = np.column_stack([ii, jj]).astype(np.int64).reshape(-1, 2)
    groups = connected_groups(n, edges)
    hist = _histograms(patches.labels, cloud.chroma, n)

    def at(channel: int) -> np.ndarray:
        return st[channel, ii, jj]

    n3d, n2d = at(_kernels.N3D), at(_kernels.N2D)
    has2d = n2d > 0
    safe2d = np.maximum(n2d, 1.0)
    crease = at(_kernels.CREASE_SUM) / n3d
    depth_mean = np.where(has2d, at(_kernels.DEPTH_SUM) / safe2d, config.touch_distance)
    depth_var = np.where(has2d, at(_kernels.DEPTH_SQ_SUM) / safe2d - depth_mean**2, 0.0)
    neighbour = np.column_stack(
        [
            _unary_pair(patches, hist, ii, jj),
            at(_kernels.RGB_DIFF_SUM) / n3d,
            crease,
            np.maximum(at(_kernels.CREASE_SQ_SUM) / n3d - crease**2, 0.0),
            at(_kernels.CONVEXITY_SUM) / n3d,
            at(_kernels.N_CONVEX) / n3d,
            depth_mean,
            np.maximum(depth_var, 0.0),
            np.where(has2d, at(_kernels.N2D_TOUCH) / safe2d, 1.0),
            n3d / np.minimum(patches.counts[ii], patches.counts[jj]),
            at(_kernels.MIN_DISTANCE),
        ]
    ).reshape(-1, nf)

    group_of = group_index(n, groups)
    oi, oj = np.triu_indices(n, k=1)
    keep = (group_of[oi] == group_of[oj]) & ~touching[oi, oj]
    oi, oj = oi[keep], oj[keep]
    others = np.column_stack([oi, oj]).astype(np.int64).reshape(-1, 2)
    if len(others):
        mind = _boundary_min_distances(patches.labels, cloud.points, n, others)
        mind = np.minimum(mind, st[_kernels.MIN_DISTANCE, oi, oj])
        cdist = np.linalg.norm(patches.centroids[oi] - patches.centroids[oj], axis=1)
        front = _front_distances(patches, oi, oj)
        non_neighbour = np.column_stack(
            [_unary_pair(patches, hist, oi, oj), mind, cdist, front.max(axis=1), front.min(axis=1)]
        )
    else:
        non_neighbour = np.zeros((0, mf))
    return PairFeatures(edges, groups, neighbour, others, non_neighbour.reshape(-1, mf))
