"""The Fig. 1a-style drawing: boundaries over the image, edges coloured by P(c_ij)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from experiments.evaluate.plot import draw_segments, image_centroids, segment_boundaries  # noqa: E402
from perception.graph import SegmentGraph, connected_groups  # noqa: E402


def _graph():
    seg = np.full((20, 30), -1, dtype=np.int32)
    seg[2:8, 2:10] = 0
    seg[2:8, 10:20] = 1
    seg[12:18, 5:15] = 2
    edges = np.array([[0, 1], [0, 2]], dtype=np.int64)
    prob = np.array([[1, 0.9, 0.2], [0.9, 1, 0.1], [0.2, 0.1, 1.0]])
    pts = tuple(np.zeros((int((seg == k).sum()), 3), np.float32) for k in range(3))
    return SegmentGraph(
        3,
        seg,
        pts,
        np.zeros((3, 3)),
        np.tile([0, 0, 1.0], (3, 1)),
        np.zeros((3, 3)),
        edges,
        prob,
        connected_groups(3, edges),
    )


def test_boundaries_and_image_centroids():
    g = _graph()
    b = segment_boundaries(g.segment_map)
    assert b[2, 2] and b[4, 9] and b[4, 10] and not b[4, 5] and not b[0, 0]
    np.testing.assert_allclose(image_centroids(g.segment_map, 3)[0], [5.5, 4.5])


def test_edges_are_drawn_between_centroids_coloured_by_probability():
    g = _graph()
    rgb = np.zeros((20, 30, 3), dtype=np.uint8)
    ax = draw_segments(rgb, g)
    (lines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    np.testing.assert_allclose(lines.get_array(), [0.9, 0.2])
    np.testing.assert_allclose(lines.get_segments()[0], [[5.5, 4.5], [14.5, 4.5]])
    with pytest.raises(ValueError, match="does not match"):
        draw_segments(rgb[:10], g)
