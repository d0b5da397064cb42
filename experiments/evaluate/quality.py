"""Quality measures of a segmentation against ground-truth object labels.

Pure functions over label images and probability arrays. ``truth`` images hold the object
index of every pixel, -1 where there is no object (the environment's ``info["segmentation"]``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from sklearn.metrics import brier_score_loss, roc_auc_score

if TYPE_CHECKING:
    from perception.graph import SegmentGraph

PURE_SHARE = 0.95
SPAN_SHARE = 0.05


def _check_pair(segment_map: np.ndarray, truth: np.ndarray) -> None:
    if segment_map.shape != truth.shape or segment_map.ndim != 2:
        raise ValueError(f"segment_map {segment_map.shape} and truth {truth.shape} differ")


def patch_shares(segment_map: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per patch: the object holding most of its pixels, and the sorted shares of objects.

    Args:
        segment_map: (H, W) int patch labels, -1 for none; patches are 0..n-1.
        truth: (H, W) int object labels, -1 for none.

    Returns:
        (majority (n,) int64 object index or -1 when the patch has no object pixel,
        shares (n, 2) float64: fraction of the patch's pixels on its first and second object).
    """
    _check_pair(segment_map, truth)
    n = int(segment_map.max()) + 1 if segment_map.size else 0
    majority = np.full(n, -1, dtype=np.int64)
    shares = np.zeros((n, 2))
    if n == 0:
        return majority, shares
    m = segment_map >= 0
    lab, obj = segment_map[m].astype(np.int64), truth[m].astype(np.int64)
    sizes = np.bincount(lab, minlength=n)
    n_obj = max(int(obj.max()) + 2, 2)
    counts = np.bincount(lab * n_obj + (obj + 1), minlength=n * n_obj).reshape(n, n_obj)
    counts[:, 0] = 0  # pixels on no object count against purity but are no object
    order = np.argsort(-counts, axis=1, kind="stable")
    first, second = order[:, 0], order[:, 1]
    rows = np.arange(n)
    top = counts[rows, first]
    majority = np.where(top > 0, first - 1, -1)
    shares[:, 0] = top / np.maximum(sizes, 1)
    shares[:, 1] = counts[rows, second] / np.maximum(sizes, 1)
    return majority, shares


@dataclass(frozen=True)
class PatchQuality:
    """Patch quality of one frame.

    Attributes:
        n_patches: Number of patches.
        n_objects: Objects with at least one visible pixel.
        n_pure: Patches with at least 95% of their pixels on one object.
        n_spanning: Patches where a second object holds at least 5% of the pixels.
        covered_pixels: Object pixels that lie in some patch.
        object_pixels: Visible object pixels.
        pure_pixels: Patch pixels on their patch's majority object.
        patch_pixels: Pixels in patches.
        n_uncovered: Visible objects with no pixel in any patch.
        n_unmatched: Visible objects that are no patch's majority object (merged into a patch
            of another object, or uncovered).
    """

    n_patches: int
    n_objects: int
    n_pure: int
    n_spanning: int
    covered_pixels: int
    object_pixels: int
    pure_pixels: int
    patch_pixels: int
    n_uncovered: int = 0
    n_unmatched: int = 0

    @property
    def purity(self) -> float:
        return self.n_pure / self.n_patches if self.n_patches else 1.0

    @property
    def spanning(self) -> float:
        return self.n_spanning / self.n_patches if self.n_patches else 0.0

    @property
    def coverage(self) -> float:
        return self.covered_pixels / self.object_pixels if self.object_pixels else 1.0

    @property
    def patches_per_object(self) -> float:
        return self.n_patches / self.n_objects if self.n_objects else 0.0


def patch_quality(segment_map: np.ndarray, truth: np.ndarray) -> PatchQuality:
    """Purity, spanning and coverage of the patches of one frame (see :class:`PatchQuality`)."""
    majority, shares = patch_shares(segment_map, truth)
    sizes = np.bincount(segment_map[segment_map >= 0], minlength=len(majority))
    objects = truth >= 0
    visible = np.unique(truth[objects])
    covered = np.unique(truth[objects & (segment_map >= 0)])
    return PatchQuality(
        n_patches=len(majority),
        n_objects=len(visible),
        n_pure=int((shares[:, 0] >= PURE_SHARE).sum()),
        n_spanning=int((shares[:, 1] >= SPAN_SHARE).sum()),
        covered_pixels=int((objects & (segment_map >= 0)).sum()),
        object_pixels=int(objects.sum()),
        pure_pixels=int(np.rint(shares[:, 0] * sizes).sum()),
        patch_pixels=int(sizes.sum()),
        n_uncovered=len(np.setdiff1d(visible, covered)),
        n_unmatched=len(np.setdiff1d(visible, majority)),
    )


def pair_truth(majority: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """(m,) bool: both patches of each pair have the same majority object (not none)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    a, b = majority[pairs[:, 0]], majority[pairs[:, 1]]
    return (a == b) & (a >= 0)


def reliability_table(prob: np.ndarray, outcome: np.ndarray, bins: int = 10) -> np.ndarray:
    """Predicted against observed frequency in equal-width probability bins.

    Returns:
        (bins, 5) float64 rows of (bin low, bin high, count, mean predicted, observed
        frequency); the last two are NaN in empty bins.
    """
    prob = np.asarray(prob, dtype=np.float64)
    outcome = np.asarray(outcome, dtype=np.float64)
    if prob.shape != outcome.shape:
        raise ValueError(f"prob {prob.shape} and outcome {outcome.shape} differ")
    edges = np.linspace(0.0, 1.0, bins + 1)
    idx = np.clip(np.searchsorted(edges, prob, side="right") - 1, 0, bins - 1)
    count = np.bincount(idx, minlength=bins).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(idx, weights=prob, minlength=bins) / count
        freq = np.bincount(idx, weights=outcome, minlength=bins) / count
    return np.column_stack([edges[:-1], edges[1:], count, mean_p, freq])


def expected_calibration_error(prob: np.ndarray, outcome: np.ndarray, bins: int = 10) -> float:
    """ECE: the pair-weighted mean of |mean predicted - observed frequency| over equal-width
    probability bins (those of :func:`reliability_table`); NaN without pairs."""
    table = reliability_table(prob, outcome, bins)
    count = table[:, 2]
    if count.sum() == 0:
        return float("nan")
    full = count > 0
    gap = np.abs(table[full, 3] - table[full, 4])
    return float((count[full] * gap).sum() / count.sum())


def probability_quality(prob: np.ndarray, outcome: np.ndarray) -> dict[str, float]:
    """ROC AUC, Brier score, expected calibration error and base rate of pair probabilities
    against outcomes."""
    prob = np.asarray(prob, dtype=np.float64)
    outcome = np.asarray(outcome, dtype=bool)
    both = 0 < outcome.sum() < len(outcome)
    return {
        "n": float(len(outcome)),
        "positive_rate": float(outcome.mean()) if len(outcome) else float("nan"),
        "auc": float(roc_auc_score(outcome, prob)) if both else float("nan"),
        "brier": float(brier_score_loss(outcome, prob)) if len(outcome) else float("nan"),
        "ece": expected_calibration_error(prob, outcome) if len(outcome) else float("nan"),
    }


def pair_outcomes(
    graph: SegmentGraph, truth: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """P(c_ij) and ground truth (same majority object) of the scored pairs of a graph.

    Returns:
        (touching-pair probabilities, their outcomes, non-touching same-group pair
        probabilities, their outcomes).
    """
    g = graph
    majority, _ = patch_shares(g.segment_map, truth)
    iu, ju = np.triu_indices(g.n_segments, k=1)
    touching = np.zeros((g.n_segments, g.n_segments), dtype=bool)
    touching[g.edges[:, 0], g.edges[:, 1]] = True
    group_of = g.group_of()
    keep = (group_of[iu] == group_of[ju]) & ~touching[iu, ju]
    others = np.column_stack([iu[keep], ju[keep]])
    return (
        g.prob[g.edges[:, 0], g.edges[:, 1]],
        pair_truth(majority, g.edges),
        g.prob[others[:, 0], others[:, 1]],
        pair_truth(majority, others),
    )


@dataclass
class PairRecord:
    """Patch quality and scored pairs accumulated over frames.

    Attributes:
        patches: Patch quality per frame.
        edge_prob, edge_truth: P(c_ij) and outcome of every touching pair, per frame.
        other_prob, other_truth: The same for non-touching pairs inside a group.
    """

    patches: list[PatchQuality] = field(default_factory=list)
    edge_prob: list[np.ndarray] = field(default_factory=list)
    edge_truth: list[np.ndarray] = field(default_factory=list)
    other_prob: list[np.ndarray] = field(default_factory=list)
    other_truth: list[np.ndarray] = field(default_factory=list)

    def record(self, graph: SegmentGraph, truth: np.ndarray) -> None:
        """Adds one frame's graph, scored against ``truth`` (object index per pixel, -1)."""
        self.patches.append(patch_quality(graph.segment_map, truth))
        ep, et, op, ot = pair_outcomes(graph, truth)
        self.edge_prob.append(ep)
        self.edge_truth.append(et)
        self.other_prob.append(op)
        self.other_truth.append(ot)

    def pooled(self) -> dict[str, Any]:
        """Pooled patch and pair figures (JSON-serialisable)."""
        q = self.patches
        n = sum(p.n_patches for p in q)
        objects = sum(p.n_objects for p in q)
        ep, et = np.concatenate(self.edge_prob), np.concatenate(self.edge_truth)
        op, ot = np.concatenate(self.other_prob), np.concatenate(self.other_truth)
        return {
            "scenes": len(q),
            "patches": n,
            "purity_pooled": sum(p.n_pure for p in q) / max(n, 1),
            "spanning_pooled": sum(p.n_spanning for p in q) / max(n, 1),
            "pixel_purity": sum(p.pure_pixels for p in q) / max(sum(p.patch_pixels for p in q), 1),
            "patches_per_object_pooled": n / max(objects, 1),
            "patches_per_object_median": float(np.median([p.patches_per_object for p in q])),
            "coverage": sum(p.covered_pixels for p in q) / max(sum(p.object_pixels for p in q), 1),
            "objects_without_patch": sum(p.n_uncovered for p in q) / max(objects, 1),
            "objects_no_patch_majority": sum(p.n_unmatched for p in q) / max(objects, 1),
            "touching_pairs": probability_quality(ep, et),
            "touching_reliability": reliability_table(ep, et).tolist(),
            "group_pairs": probability_quality(op, ot),
            "group_reliability": reliability_table(op, ot).tolist(),
        }
