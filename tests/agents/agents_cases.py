"""Hand-built beliefs for the agents' tests: segment graphs, particle sets, the paper's case."""

import numpy as np

from agents import Belief
from agents.planning import hypotheses_from
from perception import SegmentGraph
from sampler import CompositionDistribution, sample_compositions
from sampler.graph import connected_groups


def top_face(cx, cy, sx, sy, z, n=21):
    u, v = np.meshgrid(np.linspace(-sx / 2, sx / 2, n), np.linspace(-sy / 2, sy / 2, n))
    return np.c_[cx + u.ravel(), cy + v.ravel(), np.full(u.size, z)].astype(np.float32)


def graph_of(points, edges):
    n = len(points)
    prob = np.full((n, n), 0.5)
    np.fill_diagonal(prob, 1.0)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    groups = tuple(connected_groups(n, edges))
    return SegmentGraph(
        n_segments=n,
        segment_map=np.full((4, 4), -1, np.int32),
        points=tuple(points),
        colors=np.zeros((n, 3)),
        normals=np.tile([0.0, 0.0, 1.0], (n, 1)),
        centroids=np.array([p.mean(axis=0) for p in points]).reshape(n, 3),
        edges=edges,
        prob=prob,
        groups=groups,
    )


def distribution_of(graph, particles):
    """particles: list of (labels, weight)."""
    labels = np.array([p for p, _ in particles], dtype=np.int64)
    weights = np.array([w for _, w in particles], dtype=np.float64)
    ei, ej = graph.edges.T if len(graph.edges) else (np.zeros(0, int), np.zeros(0, int))
    delta = labels[:, ei] == labels[:, ej]
    return CompositionDistribution(
        n_segments=graph.n_segments,
        edges=graph.edges,
        delta=delta,
        labels=labels,
        weights=weights / weights.sum(),
        ess_min=float("inf"),
        n_generated=len(particles),
        cftp_horizon=0,
        cftp_coalesced=True,
        seconds=0.0,
        groups=list(graph.groups),
    )


def narrow_first(grasp, segments, graph):
    """Hand-computable utility: U = 1 - 10 * spread (to the micrometre) if valid, else 0."""
    return round(1.0 - 10.0 * grasp.spread, 5) if grasp.valid else 0.0


def belief_of(graph, dist, truth=None):
    hyps, index, ml = hypotheses_from(graph, dist, narrow_first)
    return Belief(graph, dist, hyps, index, ml, truth, seed=0)


def paper_case():
    """Two 2x4 bricks side by side: merged they are 63.6 mm wide, too wide to grasp."""
    a = top_face(0.0, 0.0, 0.0636, 0.0318, 0.0192)
    b = top_face(0.0, 0.0318, 0.0636, 0.0318, 0.0192)
    g = graph_of([a, b], [[0, 1]])
    d = distribution_of(g, [([0, 0], 0.6), ([0, 1], 0.4)])
    return belief_of(g, d)


def empty_case():
    """A scene with nothing on the table: no segments, one empty composition."""
    graph = SegmentGraph.empty(4, 4)
    dist = sample_compositions(0, np.zeros((0, 2), np.int64), np.zeros((0, 0)))
    return belief_of(graph, dist, truth=())
