"""Segmenters outside the presets, loaded by import path (``custom_segmenters:CoinFlip``)."""

from __future__ import annotations

import dataclasses

import numpy as np

from perception import make_segmenter


class CoinFlip:
    """The ``sim`` preset's patches, with P(c_ij) = 0.5 on every pair that touches: a segmenter
    that knows where the surfaces are but nothing about which belong together."""

    name = "coin-flip"

    def __call__(self, rgb, depth, camera):
        graph = make_segmenter("sim")(rgb, depth, camera)
        prob = graph.prob.copy()
        i, j = graph.edges.T
        prob[i, j] = prob[j, i] = 0.5
        return dataclasses.replace(graph, prob=prob)


class Overconfident(CoinFlip):
    """A broken segmenter: one probability above 1."""

    name = "overconfident"

    def __call__(self, rgb, depth, camera):
        graph = super().__call__(rgb, depth, camera)
        prob = graph.prob.copy()
        i, j = graph.edges[0]
        prob[i, j] = prob[j, i] = 1.4
        return dataclasses.replace(graph, prob=prob)


def patches_only(rgb, depth, camera):
    """A segmenter given as a plain function: every pair certainly apart (P at the floor)."""
    graph = make_segmenter("sim")(rgb, depth, camera)
    prob = np.full_like(graph.prob, 1e-3)
    np.fill_diagonal(prob, 1.0)
    return dataclasses.replace(graph, prob=prob)


def no_patches(rgb, depth, camera):
    """A valid segmenter that finds nothing: the graph of an empty table."""
    from perception import SegmentGraph

    return SegmentGraph.empty(*np.shape(depth)[:2])
