"""Figure of a segment graph over its RGB image, like the paper's Fig. 1a."""

from __future__ import annotations

from typing import Any

import numpy as np

from perception.graph import SegmentGraph


def segment_boundaries(segment_map: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels of a patch with a 4-neighbour outside that patch."""
    m = np.asarray(segment_map)
    edge = np.zeros(m.shape, dtype=bool)
    diff_v = m[1:] != m[:-1]
    diff_u = m[:, 1:] != m[:, :-1]
    edge[1:] |= diff_v
    edge[:-1] |= diff_v
    edge[:, 1:] |= diff_u
    edge[:, :-1] |= diff_u
    return edge & (m >= 0)


def image_centroids(segment_map: np.ndarray, n: int) -> np.ndarray:
    """(n, 2) mean pixel (u, v) of every patch."""
    v, u = np.nonzero(segment_map >= 0)
    lab = segment_map[v, u]
    count = np.maximum(np.bincount(lab, minlength=n), 1)
    return np.column_stack(
        [
            np.bincount(lab, weights=u, minlength=n) / count,
            np.bincount(lab, weights=v, minlength=n) / count,
        ]
    )


def draw_segments(
    rgb: np.ndarray, graph: SegmentGraph, ax: Any = None, crop: bool = True, cmap: str = "RdYlGn"
) -> Any:
    """Draws patch boundaries over the image and every edge coloured by P(c_ij).

    Args:
        rgb: (H, W, 3) uint8 image the graph was computed from.
        graph: The segment graph.
        ax: Matplotlib axes to draw into; a new figure is made when ``None``.
        crop: Zoom to the patches' bounding box (plus a margin).
        cmap: Colour map for P(c_ij) in [0, 1] (red: different objects, green: same).

    Returns:
        The axes.
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    if rgb.shape[:2] != graph.segment_map.shape:
        raise ValueError(
            f"rgb size {rgb.shape[:2]} does not match the graph's {graph.segment_map.shape}"
        )
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 6))
    img = rgb.astype(np.float32) / 255.0
    img[segment_boundaries(graph.segment_map)] = (1.0, 1.0, 1.0)
    ax.imshow(img)
    centres = image_centroids(graph.segment_map, graph.n_segments)
    if len(graph.edges):
        p = graph.prob[graph.edges[:, 0], graph.edges[:, 1]]
        segments = np.stack([centres[graph.edges[:, 0]], centres[graph.edges[:, 1]]], axis=1)
        lines = LineCollection(segments, array=p, cmap=cmap, linewidths=2.0)
        lines.set_clim(0.0, 1.0)
        ax.add_collection(lines)
        ax.figure.colorbar(lines, ax=ax, fraction=0.035, label="P(c_ij = 1)")
    if graph.n_segments:
        ax.scatter(centres[:, 0], centres[:, 1], s=8, c="k")
        if crop:
            v, u = np.nonzero(graph.segment_map >= 0)
            ax.set_xlim(max(u.min() - 20, 0), min(u.max() + 20, rgb.shape[1] - 1))
            ax.set_ylim(min(v.max() + 20, rgb.shape[0] - 1), max(v.min() - 20, 0))
    ax.set_axis_off()
    return ax
