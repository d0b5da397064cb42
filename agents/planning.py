"""Planning a belief's hypotheses: a grasp and its utility for every object of a composition
distribution (:func:`hypotheses_from`), the ground-truth objects for the oracle
(:func:`truth_hypotheses`), and the temperature on pair probabilities (:func:`temper`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.belief import Belief, Hypothesis, _objects_of
from agents.grasp import MAX_SPREAD, plan_grasp, plan_grasps
from agents.utility import Utility

if TYPE_CHECKING:  # for annotations only: importing perception costs ~1 s of numba set-up
    from perception import SegmentGraph
    from sampler import CompositionDistribution

_MIN_TRUTH_PIXELS = 12
"""Ground-truth objects with fewer visible valid pixels than this are not offered to the oracle."""


_ABOVE_TABLE = 0.005
"""Points lower than this above the table are the table itself (metres)."""


def hypotheses_from(
    graph: SegmentGraph,
    distribution: CompositionDistribution,
    utility: Utility,
    *,
    max_spread: float = MAX_SPREAD,
    obstacles: np.ndarray | None = None,
    reuse: Belief | None = None,
) -> tuple[tuple[Hypothesis, ...], dict[frozenset[int], int], tuple[int, ...]]:
    """Plan a grasp for every object hypothesis of a composition distribution.

    Args:
        graph: A ``SegmentGraph`` (``points``, ``normals``).
        distribution: A ``CompositionDistribution`` over the graph's segments.
        utility: U(h, a) for a planned grasp.
        max_spread: The grasp validity threshold (metres).
        obstacles: Optional (j, 3) points of fixtures every grasp's fingers must avoid.
        reuse: A belief on the same patches (same points and normals, other pair
            probabilities, as ``agents.BeliefTracker`` makes them): objects it has planned keep
            its grasp and U exactly (they depend on the patches' points, not on the pair
            probabilities; each grasp is planned on its own), only the others are planned.

    Returns:
        The hypotheses (by existence probability, descending), the segment-set → index map, and
        the indices of the most likely composition's objects.
    """
    objects = distribution.objects()
    known = {} if reuse is None else reuse.index
    keys = [k for k in objects if k not in known]
    grasps = [] if not keys else plan_grasps(
        graph.points, keys, normals=graph.normals, obstacles=obstacles, max_spread=max_spread
    )  # fmt: skip
    planned = {
        key: Hypothesis(
            segments=key,
            probability=float(objects[key]),
            grasp=g,
            success=float(utility(g, key, graph)),
        )
        for key, g in zip(keys, grasps, strict=True)
    }
    hyps = tuple(
        planned[key]
        if key in planned
        else dataclasses.replace(reuse.hypotheses[known[key]], probability=float(p))
        for key, p in objects.items()
    )
    index = {h.segments: i for i, h in enumerate(hyps)}
    ml = distribution.most_likely() if graph.n_segments else np.zeros(0, dtype=np.int64)
    most_likely = tuple(sorted(index[obj] for obj in _objects_of(ml)))
    return hyps, index, most_likely


def truth_hypotheses(
    depth: np.ndarray,
    info: Mapping[str, Any],
    utility: Utility,
    *,
    max_spread: float = MAX_SPREAD,
    obstacles: np.ndarray | None = None,
) -> tuple[Hypothesis, ...] | None:
    """Ground-truth objects planned from their visible pixels, for the oracle.

    Uses ``info["segmentation"]`` and the depth image: each object still on the table with enough
    valid pixels becomes a hypothesis of probability 1. ``obstacles``: (j, 3) fixture points
    the fingers must also avoid.
    """
    from perception import backproject

    if "segmentation" not in info or "camera" not in info:
        return None
    seg = np.asarray(info["segmentation"])
    cloud = backproject(depth, info["camera"])
    valid = np.isfinite(cloud[..., 2]) & (cloud[..., 2] > _ABOVE_TABLE)
    on_table = None
    if "objects" in info and "on_table" in info["objects"]:
        on_table = np.asarray(info["objects"]["on_table"], dtype=bool)
    scene = cloud[valid & (seg >= 0)]
    owner = seg[valid & (seg >= 0)]
    truth = []
    for obj in np.unique(owner).tolist():
        if on_table is not None and (obj >= len(on_table) or not on_table[obj]):
            continue
        mine = owner == obj
        if mine.sum() < _MIN_TRUTH_PIXELS:
            continue
        g = plan_grasp(scene[mine], others=scene[~mine], obstacles=obstacles, max_spread=max_spread)
        truth.append(Hypothesis(frozenset(), 1.0, g, float(utility(g, frozenset(), None)), obj))
    return tuple(truth)


def temper(prob: np.ndarray, temperature: float) -> np.ndarray:
    """Temperature-scale pair probabilities: ``sigmoid(logit(p) / T)`` off the diagonal.

    ``T > 1`` softens an over-confident classifier (the usual post-hoc calibration knob), ``T < 1``
    sharpens it, ``T = 1`` returns the input unchanged. The diagonal stays 1.

    Raises:
        ValueError: If ``temperature`` is not a positive finite number.
    """
    if not (np.isfinite(temperature) and temperature > 0):
        raise ValueError(f"temperature={temperature} must be a positive finite number")
    prob = np.asarray(prob, dtype=np.float64)
    if temperature == 1.0:
        return prob
    with np.errstate(divide="ignore"):
        logit = np.log(prob) - np.log1p(-prob)
    out = 1.0 / (1.0 + np.exp(-logit / temperature))
    np.fill_diagonal(out, 1.0)
    return out
