"""Figure of a segment graph over its RGB image, like the paper's Fig. 1a."""

from __future__ import annotations

from typing import Any

import numpy as np

from perception.graph import SegmentGraph, segment_boundaries

__all__ = ["draw_segments", "image_centroids", "reliability_figure", "segment_boundaries"]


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


def reliability_figure(summary: dict[str, Any], path: str) -> None:
    """Writes a reliability diagram (PNG) of an evaluation summary's touching and non-touching
    same-group pairs: observed frequency against mean predicted P(c_ij) per bin, bin sizes.

    Args:
        summary: A ``summary()`` of :mod:`experiments.evaluate.perception` or
            :mod:`experiments.evaluate.osd`
            (keys ``touching_reliability``, ``group_reliability``, ``touching_pairs``,
            ``group_pairs``).
        path: PNG file to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 4.2))
    for ax, key, title in zip(
        axes,
        ("touching", "group"),
        ("touching pairs", "non-touching same-group pairs"),
        strict=True,
    ):
        table = np.array(summary[f"{key}_reliability"], dtype=float)
        q = summary[f"{key}_pairs"]
        full = table[:, 2] > 0
        ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--")
        ax.plot(table[full, 3], table[full, 4], "o-", color="C0")
        for row in table[full]:
            ax.annotate(
                f"{int(row[2])}",
                (row[3], row[4]),
                fontsize=7,
                xytext=(3, -9),
                textcoords="offset points",
            )
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("mean predicted P(c_ij = 1) in bin")
        ax.set_ylabel("observed frequency of same object")
        ax.set_title(
            f"{title}\nn={int(q['n'])}  AUC {q['auc']:.3f}  Brier {q['brier']:.3f}  "
            f"ECE {q['ece']:.3f}",
            fontsize=9,
        )
        ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
