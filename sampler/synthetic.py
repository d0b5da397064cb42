"""Synthetic segment graphs for benchmarks and tests.

:func:`planar_graph` places ``n`` points uniformly in the unit square, takes their Delaunay
triangulation and keeps its shortest edges until the mean degree is about 4 (over-segmented
images give roughly planar adjacency graphs of that degree), adding back the shortest removed
edges needed to keep the graph connected. Two probability workloads:

* *confident*: like a calibrated classifier's output, ``Beta(0.3, 0.6)`` clipped to
  ``[0.02, 0.98]``;
* *hard*: uniform on ``(0.05, 0.95)``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

WORKLOADS = ("confident", "hard")


def planar_graph(n_segments: int, rng: np.random.Generator, mean_degree: float = 4.0) -> np.ndarray:
    """Return (E, 2) int64 connections ``i < j`` of a connected planar-like graph.

    Raises:
        ValueError: ``n_segments < 3`` or ``mean_degree <= 0``.
    """
    if n_segments < 3:
        raise ValueError(f"n_segments={n_segments} must be at least 3 for a triangulation")
    if mean_degree <= 0:
        raise ValueError(f"mean_degree={mean_degree} must be positive")
    points = rng.random((n_segments, 2))
    tri = Delaunay(points)
    pairs = set()
    for simplex in tri.simplices:
        for a in range(3):
            i, j = sorted((int(simplex[a]), int(simplex[(a + 1) % 3])))
            pairs.add((i, j))
    all_edges = np.array(sorted(pairs), dtype=np.int64)
    length = np.linalg.norm(points[all_edges[:, 0]] - points[all_edges[:, 1]], axis=1)
    order = np.argsort(length, kind="stable")
    target = min(len(order), round(mean_degree * n_segments / 2))
    keep = np.zeros(len(order), dtype=bool)
    keep[order[:target]] = True
    # Kruskal pass over the remaining edges, shortest first, to restore connectivity.
    parent = np.arange(n_segments)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for k in np.flatnonzero(keep):
        parent[find(all_edges[k, 0])] = find(all_edges[k, 1])
    for k in order[target:]:
        a, b = find(all_edges[k, 0]), find(all_edges[k, 1])
        if a != b:
            parent[a] = b
            keep[k] = True
    return all_edges[keep]


def pair_probabilities(n_segments: int, workload: str, rng: np.random.Generator) -> np.ndarray:
    """Return a symmetric (n, n) matrix of ``P(c_uv = 1)`` for the named workload.

    Raises:
        ValueError: unknown workload.
    """
    iu = np.triu_indices(n_segments, 1)
    if workload == "confident":
        values = np.clip(rng.beta(0.3, 0.6, size=iu[0].shape[0]), 0.02, 0.98)
    elif workload == "hard":
        values = rng.uniform(0.05, 0.95, size=iu[0].shape[0])
    else:
        raise ValueError(f"unknown workload {workload!r}; known: {WORKLOADS}")
    prob = np.full((n_segments, n_segments), 0.5)
    prob[iu] = values
    prob.T[iu] = values
    return prob
