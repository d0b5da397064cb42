"""Stage 2: surface patches by region growing over the pixel grid.

Seeds are taken from the flattest pixels first (lowest normal spread). A patch grows over the
4-neighbourhood while a pixel's normal is within ``normal_angle`` of the patch's running mean
normal, the pixel is within ``plane_distance`` of the plane through the running mean point, its
depth differs from the neighbour it is reached from by at most ``depth_jump``, and its
chromaticity is within ``chroma_limit`` of the patch's mean. Patches under
``min_patch_pixels`` (or, when set, an area under ``min_patch_area`` at their depth) are
dissolved; their pixels are handed to touching patches whose refitted
(PCA) plane, normal and colour they fit, and otherwise dropped: the normal check keeps crease
pixels of a neighbouring same-coloured object from joining as thin strips, the main source of
impure patches before it. Finally boundary pixels move to a neighbouring patch whose plane
fits them better. The aim is over-segmentation: a patch should almost never cover two objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception import _kernels
from perception.cloud import Cloud
from perception.config import DEFAULT_CONFIG, SegmentConfig


@dataclass(frozen=True)
class Patches:
    """Patches of a cropped cloud.

    Attributes:
        labels: (h, w) int32 patch index per crop pixel, -1 for none.
        n: Number of patches.
        counts: (n,) pixels per patch.
        centroids: (n, 3) mean table-frame point.
        normals: (n, 3) unit plane normals (PCA), facing the camera.
        offsets: (n,) plane offsets d of ``normal . p + d = 0``.
        flatness: (n,) smallest over largest PCA eigenvalue (0 for a perfect plane).
        colors: (n, 3) mean RGB in [0, 1].
        chroma: (n, 3) mean chromaticity.
    """

    labels: np.ndarray
    n: int
    counts: np.ndarray
    centroids: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    flatness: np.ndarray
    colors: np.ndarray
    chroma: np.ndarray


def _planes(labels: np.ndarray, cloud: Cloud, n: int):
    cnt, s1, s2, sc = _kernels._moments(labels, cloud.points, cloud.chroma, n)
    c = np.maximum(cnt, 1)[:, None]
    centroids = s1 / c
    cov = s2 / c[:, :, None] - centroids[:, :, None] * centroids[:, None, :]
    evals, evecs = np.linalg.eigh(cov)
    normals = evecs[:, :, 0]
    towards = np.einsum("ij,ij->i", normals, cloud.cam_pos[None, :] - centroids)
    normals = np.where(towards[:, None] < 0, -normals, normals)
    offsets = -np.einsum("ij,ij->i", normals, centroids)
    flatness = np.clip(evals[:, 0], 0, None) / np.maximum(evals[:, 2], 1e-12)
    return cnt, centroids, normals, offsets, flatness, sc / c


def _relabel(labels: np.ndarray) -> tuple[np.ndarray, int]:
    """Renumbers non-negative labels 0..n-1 in order of first appearance (raster order)."""
    flat = labels.ravel()
    keep = flat >= 0
    if not keep.any():
        return np.full_like(labels, -1), 0
    uniq, first = np.unique(flat[keep], return_index=True)
    order = np.argsort(first, kind="stable")
    remap = np.full(int(uniq.max()) + 1, -1, dtype=np.int32)
    remap[uniq[order]] = np.arange(len(uniq), dtype=np.int32)
    out = np.where(labels >= 0, remap[np.maximum(labels, 0)], -1).astype(np.int32)
    return out, len(uniq)


def patch_weights(cloud: Cloud, config: SegmentConfig) -> tuple[np.ndarray, float]:
    """(h, w) float64 weight per pixel and the smallest total weight of a kept patch.

    1 per pixel against ``min_patch_pixels``, or each pixel's footprint at its depth
    (:meth:`Cloud.pixel_areas`, m^2) against ``min_patch_area`` when that is set.
    """
    if config.min_patch_area is None:
        return np.ones(cloud.depth.shape), float(config.min_patch_pixels)
    return cloud.pixel_areas(), float(config.min_patch_area)


def grow_patches(cloud: Cloud, config: SegmentConfig = DEFAULT_CONFIG) -> Patches:
    """Over-segments a cropped cloud into surface patches.

    Args:
        cloud: Output of :func:`perception.cloud.build_cloud`.
        config: Thresholds (``normal_angle``, ``plane_distance``, ``depth_jump``,
            ``chroma_limit``, ``min_patch_pixels`` or ``min_patch_area``, ``reassign_*``).

    Returns:
        The patches, numbered in raster order of their first pixel.
    """
    seedable = cloud.valid & np.isfinite(cloud.normals[..., 0])
    curv = np.where(seedable, cloud.curvature, np.float32(2.0)).ravel()
    order = np.argsort(curv, kind="stable")[: int(seedable.sum())]
    weight, min_weight = patch_weights(cloud, config)
    labels, n = _kernels._grow(
        cloud.points,
        cloud.normals,
        cloud.chroma,
        cloud.depth,
        cloud.valid,
        order,
        float(np.cos(config.normal_angle)),
        config.plane_distance,
        config.depth_jump,
        config.chroma_limit,
        weight,
        min_weight,
    )
    # Valid pixels that never joined a patch are leftovers too (e.g. no normal).
    labels[(labels == -1) & cloud.valid] = -2
    if n > 0 and config.reassign_passes > 0:
        _, _, normals, offsets, _, chroma = _planes(labels, cloud, n)
        _kernels._reassign(
            labels,
            cloud.points,
            cloud.normals,
            cloud.chroma,
            cloud.depth,
            normals,
            offsets,
            chroma,
            config.reassign_passes,
            config.reassign_plane_factor * config.plane_distance,
            float(np.cos(config.reassign_angle)),
            config.depth_jump,
            config.chroma_limit,
        )
    labels[labels == -2] = -1
    if n > 0 and config.refine_passes > 0:
        _, _, normals, offsets, _, chroma = _planes(labels, cloud, n)
        _kernels._refine_boundaries(
            labels,
            cloud.points,
            cloud.chroma,
            cloud.depth,
            normals,
            offsets,
            chroma,
            config.refine_passes,
            config.plane_distance,
            config.depth_jump,
            config.chroma_limit,
        )
    labels, n = _relabel(labels)
    cnt, centroids, normals, offsets, flatness, chroma = _planes(labels, cloud, n)
    colors = np.zeros((n, 3))
    if n:
        lab = labels.ravel()
        keep = lab >= 0
        for k in range(3):
            colors[:, k] = (
                np.bincount(lab[keep], weights=cloud.rgb[..., k].ravel()[keep], minlength=n) / cnt
            )
    return Patches(labels, n, cnt, centroids, normals, offsets, flatness, colors, chroma)
