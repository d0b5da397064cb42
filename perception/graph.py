"""The segment graph: the record perception hands to the sampler and the agents."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sampler.graph import connected_groups as sampler_groups


@dataclass(frozen=True)
class SegmentGraph:
    """Surface patches of one RGB-D frame and the probability that patch pairs are one object.

    Attributes:
        n_segments: Number of patches n.
        segment_map: (H, W) int32 patch index per pixel of the full image, -1 for the table,
            background, invalid depth and pixels no patch took.
        points: n arrays (m_i, 3) float32, every valid pixel of patch i in the table frame.
        colors: (n, 3) float64 mean RGB in [0, 1].
        normals: (n, 3) float64 unit plane normals, pointing toward the camera.
        centroids: (n, 3) float64 mean point, table frame.
        edges: (E, 2) int64 pairs ``i < j`` that touch in 3-D (could be directly connected),
            sorted lexicographically.
        prob: (n, n) float64 symmetric P(c_ij = 1), diagonal 1, off-diagonal strictly inside
            (0, 1). Pairs in different groups hold the floor value (they are separated by air
            in every composition).
        groups: Connected components of the edge graph, each a sorted int64 array; ordered by
            their smallest member.
    """

    n_segments: int
    segment_map: np.ndarray
    points: tuple[np.ndarray, ...]
    colors: np.ndarray
    normals: np.ndarray
    centroids: np.ndarray
    edges: np.ndarray
    prob: np.ndarray
    groups: tuple[np.ndarray, ...]

    @staticmethod
    def empty(height: int, width: int) -> SegmentGraph:
        """The graph of a frame with nothing above the table."""
        return SegmentGraph(
            0,
            np.full((height, width), -1, dtype=np.int32),
            (),
            np.zeros((0, 3)),
            np.zeros((0, 3)),
            np.zeros((0, 3)),
            np.zeros((0, 2), dtype=np.int64),
            np.zeros((0, 0)),
            (),
        )

    def group_of(self) -> np.ndarray:
        """(n,) int64 index into ``groups`` of every segment."""
        return group_index(self.n_segments, self.groups)


def group_index(n: int, groups: tuple[np.ndarray, ...]) -> np.ndarray:
    """(n,) int64 index into ``groups`` (a partition of 0..n-1) of every node."""
    out = np.empty(n, dtype=np.int64)
    for g, members in enumerate(groups):
        out[members] = g
    return out


def segment_boundaries(segment_map: np.ndarray, image_edge: bool = False) -> np.ndarray:
    """(H, W) bool: pixels of a patch with a 4-neighbour outside that patch.

    With ``image_edge``, patch pixels on the image's outer rows and columns count as boundary
    too (their outside neighbour is unknown).
    """
    m = np.asarray(segment_map)
    edge = np.zeros(m.shape, dtype=bool)
    diff_v = m[1:] != m[:-1]
    diff_u = m[:, 1:] != m[:, :-1]
    edge[1:] |= diff_v
    edge[:-1] |= diff_v
    edge[:, 1:] |= diff_u
    edge[:, :-1] |= diff_u
    if image_edge:
        edge[0, :] = edge[-1, :] = True
        edge[:, 0] = edge[:, -1] = True
    return edge & (m >= 0)


def connected_groups(n: int, edges: np.ndarray) -> tuple[np.ndarray, ...]:
    """Connected components of an undirected graph on ``n`` nodes.

    Args:
        n: Number of nodes.
        edges: (E, 2) int node pairs.

    Returns:
        Components as sorted int64 arrays, ordered by their smallest node.
    """
    return tuple(sampler_groups(n, edges))
