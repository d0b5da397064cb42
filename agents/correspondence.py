"""Frame to frame: which patches of the previous frame stayed or moved, where the moved ones
went, how the current patches continue the previous ones, and the motion evidence this gives
each pair (the geometry :class:`agents.tracker.BeliefTracker` runs on; the method is described
in :mod:`agents.tracker`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from perception import SegmentGraph

DISPARITY_STEP_PER_Z2 = 1.0 / 346.1
"""Depth step of the Kinect's disparity quantisation, metres per metre^2 of depth
(``envs.sensor.KinectSensor.steps_per_metre`` = 346.1, fitted to real Kinect v1 frames): at
0.9 m one step is 2.3 mm."""


DEPTH_CHANGE_STEPS = 3.0
"""A pixel's depth changed when two frames differ by more than this many disparity steps. The
sensor's per-frame noise is 0.58 steps (``KinectSensor.noise_steps``); the difference of two
quantised noisy readings has a standard deviation of about 0.92 steps, so a same-surface pixel
passes 3 steps (2.7 sigma) in about 0.7% of pixels."""


REVEALED_MOVED = 0.10
"""A previous patch moved when at least this share of its compared pixels is revealed. With
0.7% false reveals per pixel, a 30-pixel patch shows 3 or more by chance with probability
1.4e-3 (Poisson); a brick top shifted by 5 mm (about 2.5 px of a 17 px top) reveals ~15%."""


REVEALED_STILL = 0.02
"""A previous patch stayed when at most this share of its compared pixels is revealed (about
three times the noise rate)."""


MIN_COMPARED = 12
"""Pixels a previous patch needs with valid depth in both frames to be classified at all."""


MATCH_RADIUS = 0.006
"""Nearest-neighbour radius (m) of patch correspondence in the table frame: at the pile's
~0.9 m, one pixel is 1.7 mm apart (fx = 525 px) and the axial noise is 1.4 mm, so a point of
an unchanged surface has a neighbour within 1.7 + 3 x 1.4 = 5.9 mm."""


FIT_SEARCH = 0.03
"""A moved patch is looked for among the current patches within this distance (m): a pushed
brick moves by up to a brick width; farther (lifted, carried, fallen) it is a new patch."""


FIT_SIZE_RATIO = 1.5
"""A current patch can be a moved one's new view when their point counts differ by at most
this factor (a patch's pixel count changes with partial occlusion and the boundary noise)."""


FIT_MAX_RESIDUAL = 0.003
"""A moved patch's translation fit holds when the median distance of its shifted points to
the current cloud is at most this (m): about twice the axial noise at 0.9 m."""


FIT_MIN_INLIERS = 0.6
"""...and at least this share of its shifted points has a neighbour within
:data:`MATCH_RADIUS`."""


SAME_MOTION = 0.01
"""Two moved patches moved with one rigid motion when their fitted translations differ by at
most this (m): two fits each good to ~3 mm, plus the lever of a rotation up to 0.2 rad over a
patch spacing of ~1.5 cm."""


LLR_APART = -1.2
"""Log likelihood ratio of 'one moved, its touching neighbour stayed' (or 'both moved,
differently'), fitted on held-out episodes (``python -m experiments.train.tracking
--scenes 8 --seed-name bench-tracking-fit``, default and one-colour bin): 183 of 335 such
previous-frame edges were one object against 3,638 of 4,526 of all edges, logit 0.546 - logit
0.804 = -1.22 (95% interval -1.44 .. -1.01). A rigid brick cannot do it, but a patch that
straddles two bricks, or a brick's side patch uncovered by its neighbour's departure, can: the
first hand-set value (-3, odds 1:20) was over-confident."""


LLR_TOGETHER = -0.4
"""Log likelihood ratio of 'both moved with one translation', fitted as :data:`LLR_APART`: 37
of 50 such edges were one object (0.74 against 0.804 overall: -0.36, 95% interval -0.93 ..
+0.42). Moving together is no evidence of one object in these piles -- a pushed heap shifts as
a block -- and the fit is what the tracker adds (the first hand-set +1.4 assumed otherwise)."""


# Motion events of a previous edge (j, l), the codes of :func:`_pair_events`.
NO_EVENT, ONE_STAYED, TOGETHER, DIFFERENT = 0, 1, 2, 3
EVENTS = ("none", "one moved, one stayed", "moved together", "moved differently")
"""Names of the motion events, by code."""

GRASP_LLRS = (0.0, LLR_APART, LLR_TOGETHER, LLR_APART)
"""Log likelihood ratio of each motion event (by code) after a grasp or between frames."""

PUSH_LLRS = (0.0, -0.6, 0.6, 0.0)
"""... and after the robot's own push (BrickPile-v1), fitted on pushes of seeds of their own
(``python -m experiments.train.push_evidence --scenes 40 --seed-name push-evidence-fit``:
``push-widest`` on 40 scenes each of the default and the paper's condition, 51 pushes; pooled,
against the 61.3% of all 4,491 previous-frame edges that were one object): one moved while its
neighbour stayed, 103 of 222 one object, -0.58; moved together, 38 of 51, +0.64; moved
differently, 45 of 75, -0.03 (0). A push moves whole heaps, so a neighbour that stayed says
less than after a grasp (-1.2) and moving together says more (-0.4 there)."""


def _logit(p: np.ndarray) -> np.ndarray:
    return np.log(p) - np.log1p(-p)


@dataclass
class _Frame:
    """What the tracker keeps of one frame."""

    graph: SegmentGraph
    depth: np.ndarray
    mean: np.ndarray  # (n, n) mean appearance log-odds over the frames that saw the pair
    count: np.ndarray  # (n, n) how many frames (fractional through correspondence)
    physical: np.ndarray  # (n, n) summed motion log likelihood ratios


def _revealed_share(prev: _Frame, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n_prev,) share of each previous patch's compared pixels whose surface left, and
    (n_prev,) how many pixels were compared."""
    seg = np.asarray(prev.graph.segment_map)
    d0 = np.asarray(prev.depth, dtype=np.float64)
    d1 = np.asarray(depth, dtype=np.float64)
    both = (seg >= 0) & (d0 > 0) & (d1 > 0)
    tol = DEPTH_CHANGE_STEPS * DISPARITY_STEP_PER_Z2 * d0**2
    revealed = both & (d1 > d0 + tol)
    n = prev.graph.n_segments
    compared = np.bincount(seg[both], minlength=n)[:n]
    left = np.bincount(seg[revealed], minlength=n)[:n]
    share = np.where(compared > 0, left / np.maximum(compared, 1), 0.0)
    return share, compared


def _fit_translation(
    points: np.ndarray, graph: SegmentGraph, tree: Any, owner: np.ndarray
) -> np.ndarray | None:
    """Translation carrying a moved patch's ``points`` onto the current frame, or ``None``.

    Candidates are the current patches within :data:`FIT_SEARCH` of the patch and of a similar
    size (:data:`FIT_SIZE_RATIO`); a candidate proposes the shift of its centroid, and the
    proposal holds when the shifted points lie on the current cloud (:data:`FIT_MIN_INLIERS`
    within :data:`MATCH_RADIUS`, median distance <= :data:`FIT_MAX_RESIDUAL`); of the proposals
    that hold, the smallest shift wins (a push moves a brick a little; an equal neighbour
    further on would fit as well, but further). Centroids, not
    nearest-neighbour ICP: a flat top slid along its neighbour's equal-height top would find
    neighbours at every shift (the aperture problem), so ICP would stay at zero.
    """
    dist, idx = tree.query(points, distance_upper_bound=FIT_SEARCH)
    ok = np.isfinite(dist)
    if not ok.any():
        return None
    centre = points.mean(axis=0)
    best, best_shift = None, np.inf
    for i in np.unique(owner[idx[ok]]).tolist():
        cand = np.asarray(graph.points[i], dtype=np.float64)
        ratio = len(cand) / len(points)
        if not 1.0 / FIT_SIZE_RATIO <= ratio <= FIT_SIZE_RATIO:
            continue
        t = cand.mean(axis=0) - centre
        d, _ = tree.query(points + t, distance_upper_bound=MATCH_RADIUS)
        hit = np.isfinite(d)
        if hit.mean() < FIT_MIN_INLIERS:
            continue
        shift = float(np.linalg.norm(t))
        if float(np.median(np.where(hit, d, np.inf))) <= FIT_MAX_RESIDUAL and shift < best_shift:
            best, best_shift = t, shift
    return best


@dataclass(frozen=True)
class _Motion:
    """Per previous patch: moved / still, and the translation carrying it to now."""

    moved: np.ndarray  # (n_prev,) bool
    still: np.ndarray  # (n_prev,) bool
    shift: list  # n_prev translations (3,) or None (no correspondence)


def _motion(
    prev: _Frame, graph: SegmentGraph, depth: np.ndarray, tree: Any, owner: np.ndarray
) -> _Motion:
    share, compared = _revealed_share(prev, depth)
    known = compared >= MIN_COMPARED
    moved = known & (share >= REVEALED_MOVED)
    still = known & (share <= REVEALED_STILL)
    shift: list = []
    for j in range(prev.graph.n_segments):
        if moved[j]:
            pts = np.asarray(prev.graph.points[j], dtype=np.float64)
            fit = tree is not None and len(pts) > 0
            shift.append(_fit_translation(pts, graph, tree, owner) if fit else None)
        else:
            shift.append(np.zeros(3))
    return _Motion(moved, still, shift)


def _correspondence(
    prev: _Frame, graph: SegmentGraph, motion: _Motion, tree: Any, owner: np.ndarray
) -> np.ndarray:
    """(n_cur, n_prev) share of each current patch's points that each previous patch explains
    (after its translation; rows sum to at most 1)."""
    n0, n1 = prev.graph.n_segments, graph.n_segments
    counts = np.zeros((n1, n0))
    if tree is None or n0 == 0:
        return counts
    for j in range(n0):
        t = motion.shift[j]
        pts = np.asarray(prev.graph.points[j], dtype=np.float64)
        if t is None or not len(pts):
            continue
        dist, idx = tree.query(pts + t, distance_upper_bound=MATCH_RADIUS)
        ok = np.isfinite(dist)
        counts[:, j] = np.bincount(owner[idx[ok]], minlength=n1)[:n1]
    sizes = np.array([len(p) for p in graph.points], dtype=np.float64)
    norm = np.maximum(np.maximum(sizes, counts.sum(axis=1)), 1.0)
    return counts / norm[:, None]


def _pair_events(prev: _Frame, motion: _Motion) -> np.ndarray:
    """(n_prev, n_prev) int: the motion event (:data:`EVENTS` code) of every previous edge."""
    n = prev.graph.n_segments
    out = np.zeros((n, n), dtype=np.int64)
    for j, l in np.asarray(prev.graph.edges, dtype=np.int64).reshape(-1, 2).tolist():
        mj, ml = motion.moved[j], motion.moved[l]
        code = NO_EVENT
        if (mj and motion.still[l]) or (ml and motion.still[j]):
            code = ONE_STAYED
        elif mj and ml and motion.shift[j] is not None and motion.shift[l] is not None:
            gap = float(np.linalg.norm(motion.shift[j] - motion.shift[l]))
            if gap <= SAME_MOTION:
                code = TOGETHER
            elif gap > 2 * SAME_MOTION:
                code = DIFFERENT
        out[j, l] = out[l, j] = code
    return out


def _pair_motion(
    prev: _Frame, motion: _Motion, llrs: tuple[float, ...] = GRASP_LLRS
) -> tuple[np.ndarray, np.ndarray]:
    """(n_prev, n_prev) motion log likelihood ratio of every previous edge (``llrs[code]`` of
    its event), and the event codes."""
    codes = _pair_events(prev, motion)
    return np.asarray(llrs, dtype=np.float64)[codes], codes


def _carry(w: np.ndarray, values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """``sum_{j != l} w[i, j] w[k, l] values[j, l]`` for every current edge (i, k)."""
    v = values.copy()
    np.fill_diagonal(v, 0.0)
    return np.einsum("ej,jl,el->e", w[edges[:, 0]], v, w[edges[:, 1]])


def _cloud_tree(graph: SegmentGraph) -> tuple[Any, np.ndarray]:
    """KD tree of the current frame's patch points and each point's patch."""
    from scipy.spatial import cKDTree

    pts = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in graph.points]
    if not pts or sum(len(p) for p in pts) == 0:
        return None, np.zeros(0, dtype=np.int64)
    owner = np.concatenate([np.full(len(p), i, dtype=np.int64) for i, p in enumerate(pts)])
    return cKDTree(np.concatenate(pts)), owner
