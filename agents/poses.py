"""Eq. 3 over grasp poses: ``best-grasp`` and ``best-grasp-hstar``.

The paper's application takes "the object to grasp" as the action, which turns Eq. 3 into
P(object exists) * U. A grasp is a pose, though, and the fingers close on whatever is there.
Here the action is the pose ``a`` itself and its value is the expectation over the
compositions of what the fingers meet: the patch ``p`` under the grasp centre belongs to
exactly one object of each composition, so

    EU(a) = sum over the hypotheses o that hold p of existence(o) * U(o, a),

where ``U(o, a)`` is the success of the FIXED pose ``a`` on object ``o``: the planner's grasp
attributes recomputed for that pose against that object (:func:`pose_pairs`: o's extent along
``a``'s closing line under the fingers (:data:`BAND`, :data:`REACH`) and across it, its top,
the clearance of ``a``'s fingers from every point that is not ``o`` and from the fixtures, from
``o``'s own points), so that a pose wider than the hand on ``o`` is worth nothing on ``o``
(validity is part of U, not a filter on the poses).

Candidate poses (:func:`pose_candidates`): every hypothesis' planned grasp, and grasps on
parts of the hypotheses whose own grasp is not valid (wider than the hand, or otherwise):
single patches and connected pairs and triples of their patches, each closing across the
part's own minor axis (and its major axis when that is narrow enough), in both hand
orientations, as the planner (``agents.grasp``) frames them; every pose with each pre-close
opening of :data:`agents.grasp.OPENINGS`. Poses within 1 cm and 0.15 rad of an earlier one with
the same opening are dropped (:data:`DEDUPE_XY`, :data:`DEDUPE_YAW`).

:func:`pose_values` is the valuation, public so that other agents can build on it; a pose
utility (:class:`PoseUtility`) turns the pose-on-object attributes into U
(:class:`GeometryPoseUtility`: the shipped grasp-success model on them).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numba import njit

from agents.belief import Belief
from agents.grasp import (
    _MIN_POINTS,
    _NEAR,
    FIXTURE_MARGIN,
    MAX_SPREAD,
    OPENINGS,
    RAW_NAMES,
    _frame,
    _poses,
    grasp_features,
)
from agents.hand import _GRID_HI, _GRID_LO, _VOXEL, CLEARANCE_CAP, finger_paths
from agents.pose_utility import _LAST_LOGITS, _on_object, load_pose_utility
from agents.rules import Agent, Decision
from agents.utility import GraspSuccessModel, load_grasp_model
from brickpile.interface import ACTION_SPACE_HIGH, ACTION_SPACE_LOW

if TYPE_CHECKING:
    from agents.pipeline import BeliefPipeline
    from sampler import SamplerConfig

PATCH_RADIUS = 0.006
"""The patch under a grasp centre: the top-most patch point within this horizontal distance
(metres) of it; none (value 0) when no patch point is that near. Three depth pixels at the
table, so holes of invalid depth in a patch do not leave its centre without a patch."""

STEEP_NORMAL_Z = 0.5
"""Parts made only of patches whose normal is steeper than this (|n_z| below it: more than 60
degrees off vertical) are side faces seen from above: no top for the fingers to close across, so
no poses are framed on them."""

MAX_PART = 2
"""Parts of an invalid hypothesis are its connected sets of up to this many patches: single
patches and connected pairs. A brick's top patch frames nearly the pose of the whole brick
(its side faces add little to the footprint seen from above), and triples were 203 of the 293
parts of a paper's-condition belief (``osd``, one colour, bin), so they would triple the cost
for poses the singles and pairs mostly give already (``max_part=3`` offers them)."""

BAND = 0.03
REACH = 0.05
"""What the closing fingers squeeze of an object: its points within BAND metres of the closing
line (fingers 2 and 3 sit 28 mm to either side of it, finger 1 on it) and within REACH of the
grasp centre along it (the largest valid spread is 40 mm). A pose's spread on an object is the
extent of those points along the closing line when that is less than the object's footprint
extent (an object merged from several bricks is as wide under the fingers as the brick they
close on); a hypothesis' own planned pose keeps the planner's footprint spread."""

DEDUPE_XY = 0.01
DEDUPE_YAW = 0.15
"""Two candidates are the same grasp when their centres are within DEDUPE_XY metres, their yaws
within DEDUPE_YAW rad (yaw and yaw + pi are different hands) and their openings equal: the
tolerance ``agents.tracker.same_grasp`` uses for repeated grasps."""

DEFAULT_MIN_VALUE = 0.1
"""``best-grasp``'s stop value with a utility that records none (the geometry one; not
tuned). The seeing utility's file records the one chosen on its training scenes
(``BENCHMARKS.md``, "best-grasp")."""

N_ATTRIBUTES = 6
"""Per pose, opening and object the kernel gives: clearance to the movable points, to the
fixtures, to the object's own points (descent), landing, blocked count, blocked height."""


@dataclass(frozen=True)
class PoseCandidates:
    """The grasp poses of one belief.

    Attributes:
        poses: (P, 4) distinct ``[x, y, z, yaw]``.
        patch: (P,) the patch under each pose's centre (:data:`PATCH_RADIUS`), -1 for none.
        source: (P,) the segment set each pose was planned on.
        hypothesis: (P,) index into ``belief.hypotheses`` of that set, -1 for a part that is no
            hypothesis.
        pose: (k,) each candidate's pose (index into ``poses``).
        opening: (k,) each candidate's opening (index into :data:`agents.grasp.OPENINGS`).
    """

    poses: np.ndarray
    patch: np.ndarray
    source: tuple[frozenset[int], ...]
    hypothesis: np.ndarray
    pose: np.ndarray
    opening: np.ndarray

    def __len__(self) -> int:
        return len(self.pose)

    @property
    def commands(self) -> np.ndarray:
        """(k, 5) float64 ``[x, y, z, yaw, opening]``: what ``BrickPile-v0`` executes."""
        openings = np.asarray(OPENINGS, dtype=np.float64)
        return np.c_[self.poses[self.pose], openings[self.opening]]


@dataclass(frozen=True)
class PosePairs:
    """Every (candidate, object holding its patch) pair of a valuation: what a
    :class:`PoseUtility` sees.

    Attributes:
        candidate: (n,) index into the candidates.
        hypothesis: (n,) the object ``o``: index into ``belief.hypotheses``.
        existence: (n,) its existence probability.
        raw: (n, len(RAW_NAMES)) the grasp attributes of the candidate's pose on ``o``
            (:data:`agents.grasp.RAW_NAMES`, the planner's meaning).
        valid: (n,) whether the pose is a valid grasp of ``o`` (the planner's rule: spread
            within the hand's limit, enough points, inside the action bounds, fingers clear of
            the fixtures).
        commands: (n, 5) the candidate's command.
        belief: The belief (its ``frame`` for utilities that look at the depth image).
        in_bounds: (n,) whether the command lies inside the action bounds.
        fixture_blocked: (n,) whether the fingers would pass nearer than the planner's
            ``FIXTURE_MARGIN`` to a fixture (impossible, not risky: the walls do not give way).
        candidates: The candidates the pairs index (a utility that scores every candidate in
            one batch, as the seeing one does, gives each the same value whichever pairs it
            is asked about).
    """

    candidate: np.ndarray
    hypothesis: np.ndarray
    existence: np.ndarray
    raw: np.ndarray
    valid: np.ndarray
    commands: np.ndarray
    belief: Belief
    in_bounds: np.ndarray | None = None
    fixture_blocked: np.ndarray | None = None
    candidates: PoseCandidates | None = None

    def __len__(self) -> int:
        return len(self.candidate)


@runtime_checkable
class PoseUtility(Protocol):
    """U(o, a) for every pair of a :class:`PosePairs`: (n,) values in [0, 1]."""

    def __call__(self, pairs: PosePairs) -> np.ndarray: ...


@dataclass(frozen=True)
class GeometryPoseUtility:
    """The shipped grasp-success model (``agents.GraspSuccessModel``) on the pose-on-object
    attributes; 0 on an object the pose is not a valid grasp of.

    For a hypothesis' own planned grasp on that hypothesis it gives the hypothesis' ``success``
    (the attributes are the planner's bit for bit; the batched product may differ from the
    single grasp's in the last bits).
    """

    model: GraspSuccessModel | None = None

    @staticmethod
    def _flat(grasp: Any, segments: frozenset[int], graph: Any) -> float:
        """U(h, a) = 1 for a valid planned grasp (the probe belief's hypotheses)."""
        return 1.0 if grasp.valid else 0.0

    def __call__(self, pairs: PosePairs) -> np.ndarray:
        model = self.model if self.model is not None else load_grasp_model()
        out = np.zeros(len(pairs))
        if pairs.valid.any():
            out[pairs.valid] = model.probability(grasp_features(pairs.raw[pairs.valid]))
        return out


def check_values(values: np.ndarray, n: int, name: str) -> np.ndarray:
    """A utility's output as (n,) float64 in [0, 1].

    Raises:
        ValueError: Naming the utility, for another shape, NaN or a value outside [0, 1].
    """
    out = np.asarray(values, dtype=np.float64)
    if out.shape != (n,):
        raise ValueError(f"pose utility {name} returned shape {out.shape} for {n} pairs")
    bad = ~((out >= 0.0) & (out <= 1.0))  # NaN fails both
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"pose utility {name} returned {out[i]!r} for pair {i}: values must be in [0, 1]"
        )
    return out


def _segment_arrays(belief: Belief) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every patch point (float64, concatenated), its patch, and the fixture points."""
    points = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in belief.graph.points]
    sizes = np.array([len(p) for p in points], dtype=np.int64)
    every = np.concatenate(points) if points else np.zeros((0, 3))
    owner = np.repeat(np.arange(len(points), dtype=np.int64), sizes)
    frame = belief.frame
    fixed = np.zeros((0, 3))
    if frame is not None and frame.obstacles is not None:
        fixed = np.asarray(frame.obstacles, dtype=np.float64).reshape(-1, 3)
    return np.ascontiguousarray(every), owner, np.ascontiguousarray(fixed)


def hypothesis_parts(belief: Belief, max_part: int = MAX_PART) -> list[frozenset[int]]:
    """The parts grasps are planned on: for each hypothesis whose planned grasp is not valid,
    its single patches and its connected sets of up to ``max_part`` patches (connected by the
    graph's candidate direct connections within the hypothesis), without the hypothesis itself,
    sets that are hypotheses (those have their own planned grasp) and sets of side faces alone
    (:data:`STEEP_NORMAL_Z`); in hypothesis order, then by size, then by sorted patch ids, each
    once."""
    if isinstance(max_part, bool) or not isinstance(max_part, int) or max_part < 1:
        raise ValueError(f"max_part={max_part!r} must be a positive integer")
    edges = np.asarray(belief.graph.edges, dtype=np.int64).reshape(-1, 2)
    normals = np.asarray(belief.graph.normals, dtype=np.float64).reshape(-1, 3)
    flat = np.abs(normals[:, 2]) >= STEEP_NORMAL_Z
    seen: set[frozenset[int]] = set()
    out: list[frozenset[int]] = []
    for h in belief.hypotheses:
        if h.grasp.valid or len(h.segments) < 2:
            continue
        ids = list(h.segments)
        inside = edges[np.isin(edges[:, 0], ids) & np.isin(edges[:, 1], ids)]
        neighbours: dict[int, set[int]] = {s: set() for s in h.segments}
        for i, j in inside.tolist():
            neighbours[i].add(j)
            neighbours[j].add(i)
        level = [frozenset([s]) for s in sorted(h.segments)]
        for size in range(1, max_part + 1):
            for part in sorted(level, key=sorted):
                if (
                    part != h.segments
                    and part not in belief.index
                    and part not in seen
                    and any(flat[s] for s in part)
                ):
                    seen.add(part)
                    out.append(part)
            if size == max_part:
                break
            grown = {part | {n} for part in level for s in part for n in neighbours[s] - part}
            level = list(grown)
    return out


def pose_candidates(
    belief: Belief, *, max_part: int = MAX_PART, max_spread: float = MAX_SPREAD
) -> PoseCandidates:
    """Every hypothesis' planned grasp and the grasps on parts of the invalid hypotheses
    (:func:`hypothesis_parts`), each with every opening, deduplicated (module docstring).

    A hypothesis' own grasp keeps its planned opening first. A part's poses are the planner's
    straight ones (``agents.grasp._frame`` / ``_poses``: across the part's minor axis, across
    the major axis when the part's length is within ``max_spread``, both hand orientations);
    parts of fewer than the planner's minimum points, closing lines wider than ``max_spread``
    and poses outside the action bounds are left out.
    """
    every, owner, _ = _segment_arrays(belief)
    graph_points = belief.graph.points
    poses: list[np.ndarray] = []
    source: list[frozenset[int]] = []
    hyp: list[int] = []
    first_opening: list[int] = []
    for i, h in enumerate(belief.hypotheses):
        g = h.grasp
        if g.n_points < 3 or not g.in_bounds:
            continue
        poses.append(np.asarray(g.action, dtype=np.float64))
        source.append(h.segments)
        hyp.append(i)
        first_opening.append(int(np.argmin(np.abs(np.asarray(OPENINGS) - g.opening))))
    for part in hypothesis_parts(belief, max_part):
        pts = np.concatenate([np.asarray(graph_points[s], dtype=np.float64) for s in sorted(part)])
        if len(pts) < _MIN_POINTS:
            continue
        frame = _frame(pts, max_spread)
        for pose in _poses(frame, 0.0):
            if pose.spread > max_spread or not _in_bounds4(pose.action):
                continue
            poses.append(pose.action)
            source.append(part)
            hyp.append(-1)
            first_opening.append(0)
    n_open = len(OPENINGS)
    pose_arr = np.array(poses, dtype=np.float64).reshape(-1, 4)
    order = np.array(
        [[f] + [o for o in range(n_open) if o != f] for f in first_opening], dtype=np.int64
    ).reshape(-1, n_open)
    cand_pose = np.repeat(np.arange(len(pose_arr), dtype=np.int64), n_open)
    cand_open = order.reshape(-1)
    keep = _dedupe(pose_arr[cand_pose], cand_open, DEDUPE_XY, DEDUPE_YAW)
    cand_pose, cand_open = cand_pose[keep], cand_open[keep]
    used = np.unique(cand_pose)
    remap = np.full(len(pose_arr), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    pose_arr = pose_arr[used]
    patch = _patch_under(every, owner, np.ascontiguousarray(pose_arr[:, :2]), PATCH_RADIUS)
    return PoseCandidates(
        poses=pose_arr,
        patch=patch,
        source=tuple(source[i] for i in used),
        hypothesis=np.array(hyp, dtype=np.int64)[used] if len(used) else np.zeros(0, np.int64),
        pose=remap[cand_pose],
        opening=cand_open,
    )


def _in_bounds4(action: np.ndarray) -> bool:
    a = np.asarray(action, dtype=np.float64)[:4]
    return bool(np.all((a >= ACTION_SPACE_LOW[:4]) & (a <= ACTION_SPACE_HIGH[:4])))


@njit(cache=True)
def _dedupe(poses, opening, max_xy, max_yaw):  # pragma: no cover
    """Mask of the candidates kept: each unless an earlier kept one with the same opening is
    within ``max_xy`` (centre) and ``max_yaw`` (yaw, wrapped) of it."""
    n = poses.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    kept = np.empty(n, dtype=np.int64)
    n_kept = 0
    for c in range(n):
        same = False
        for q in range(n_kept):
            k = kept[q]
            if opening[k] != opening[c]:
                continue
            dx, dy = poses[c, 0] - poses[k, 0], poses[c, 1] - poses[k, 1]
            dyaw = abs((poses[c, 3] - poses[k, 3] + np.pi) % (2 * np.pi) - np.pi)
            if np.hypot(dx, dy) <= max_xy and dyaw <= max_yaw:
                same = True
                break
        if not same:
            keep[c] = True
            kept[n_kept] = c
            n_kept += 1
    return keep


@njit(cache=True)
def _patch_under(pts, owner, xy, radius):  # pragma: no cover
    """Per centre (P, 2): the patch of the highest point within ``radius`` horizontally
    (the first such point on ties), -1 when there is none."""
    out = np.full(xy.shape[0], -1, dtype=np.int64)
    r2 = radius * radius
    for c in range(xy.shape[0]):
        best = -np.inf
        for k in range(pts.shape[0]):
            dx, dy = pts[k, 0] - xy[c, 0], pts[k, 1] - xy[c, 1]
            if dx * dx + dy * dy <= r2 and pts[k, 2] > best:
                best = pts[k, 2]
                out[c] = owner[k]
    return out


def _footprint_line(h_grasp) -> tuple[float, float, float]:
    """The closing line the planner framed an object with: its yaw (the planned yaw less the
    turn), the object's extent along it and across it."""
    return (
        float(h_grasp.action[3] - h_grasp.turn),
        float(h_grasp.spread),
        float(h_grasp.length),
    )


_LAST_PAIRS: list = []
"""``[belief, candidates, max_spread, pairs]`` of the last :func:`pose_pairs` on every
hypothesis: best-grasp-hstar's pairs are those of h*'s objects among them."""


def pose_pairs(
    belief: Belief,
    candidates: PoseCandidates,
    *,
    hstar: bool = False,
    max_spread: float = MAX_SPREAD,
) -> PosePairs:
    """The attributes of every candidate's pose on every hypothesis that holds its patch
    (``hstar``: on the most likely composition's object that holds it, alone: the same rows,
    each pair's attributes depend on that pair alone).

    Raises:
        ValueError: If ``max_spread`` is not positive.
    """
    if not max_spread > 0:
        raise ValueError(f"max_spread must be positive, got {max_spread}")
    last = _LAST_PAIRS
    if not (last and last[0] is belief and last[1] is candidates and last[2] == max_spread):
        last[:] = [belief, candidates, max_spread, _pairs(belief, candidates, max_spread)]
    pairs = last[3]
    if not hstar:
        return pairs
    keep = np.isin(pairs.hypothesis, np.asarray(belief.most_likely, dtype=np.int64))
    return dataclasses.replace(
        pairs,
        **{
            name: getattr(pairs, name)[keep]
            for name in (
                "candidate", "hypothesis", "existence", "raw", "valid", "commands", "in_bounds",
                "fixture_blocked",
            )
        },
    )  # fmt: skip


def _pairs(
    belief: Belief,
    candidates: PoseCandidates,
    max_spread: float,
    shift: np.ndarray | None = None,
) -> PosePairs:
    """:func:`pose_pairs` on every hypothesis, computed; with ``shift`` ((n_segments, 2)
    metres), on the scene with every patch's points and every pose over it translated by its
    patch's row (what a push predicts: ``agents.push_value``), the objects and their planned
    grasps' attributes unchanged."""
    hyps = belief.hypotheses
    n_seg = int(belief.graph.n_segments)
    holding: list[list[int]] = [[] for _ in range(n_seg)]
    for i, h in enumerate(hyps):
        for s in h.segments:
            holding[s].append(i)
    pair_pose, pair_hyp = [], []
    for p, seg in enumerate(candidates.patch.tolist()):
        if seg >= 0:
            for i in holding[seg]:
                pair_pose.append(p)
                pair_hyp.append(i)
    pair_pose_a = np.array(pair_pose, dtype=np.int64)
    pair_hyp_a = np.array(pair_hyp, dtype=np.int64)
    n_pairs = len(pair_pose_a)
    lines = [_footprint_line(h.grasp) for h in hyps]
    geometry = np.zeros((n_pairs, 3))  # spread, length, turn
    own_pose = np.zeros(n_pairs, dtype=bool)
    for q in range(n_pairs):
        p, o = int(pair_pose_a[q]), int(pair_hyp_a[q])
        g = hyps[o].grasp
        own_pose[q] = candidates.hypothesis[p] == o and np.array_equal(
            candidates.poses[p], g.action
        )
        if own_pose[q]:
            geometry[q] = (g.spread, g.length, g.turn)  # o's own planned pose: the plan's
        else:
            geometry[q] = _on_object(float(candidates.poses[p, 3]), lines[o])
    member = np.zeros((n_pairs, max(n_seg, 1)), dtype=np.bool_)
    for q in range(n_pairs):
        member[q, list(hyps[pair_hyp_a[q]].segments)] = True
    every, owner, fixed = _segment_arrays(belief)
    every, poses = _shifted(every, owner, candidates, shift)
    paths = finger_paths(OPENINGS)
    out = np.zeros((n_pairs, len(OPENINGS), N_ATTRIBUTES))
    if n_pairs:
        cos = np.array([np.cos(v) for v in poses[:, 3]])
        sin = np.array([np.sin(v) for v in poses[:, 3]])
        start = np.searchsorted(pair_pose_a, np.arange(len(poses) + 1))
        local = _local_spread(
            every, owner, np.ascontiguousarray(poses[:, :3]), cos, sin, start, member, BAND, REACH
        )
        geometry[:, 0] = np.where(own_pose, geometry[:, 0], np.minimum(geometry[:, 0], local))
        buckets = _buckets(fixed)
        _pose_kernel(
            every, owner, buckets[0], np.ascontiguousarray(poses[:, :3]), cos, sin, start,
            geometry[:, 0] / 2.0, member, paths.codes, paths.values, _GRID_LO, _VOXEL,
            _NEAR, CLEARANCE_CAP, out, *buckets[1:], _GRID_HALF, BUCKET,
        )  # fmt: skip
    # Candidate-level rows: the pairs of each candidate's pose, at its opening.
    start = np.searchsorted(pair_pose_a, np.arange(len(candidates.poses) + 1))
    counts = start[candidates.pose + 1] - start[candidates.pose]
    cand = np.repeat(np.arange(len(candidates), dtype=np.int64), counts)
    offsets = np.arange(len(cand)) - np.repeat(np.cumsum(counts) - counts, counts)
    rows = start[candidates.pose[cand]] + offsets
    opening = candidates.opening[cand]
    vals = out[rows, opening]  # (n, N_ATTRIBUTES)
    near, wall, own, landing, blocked, bheight = vals.T
    hyp_of = pair_hyp_a[rows]
    top = np.array([hyps[i].grasp.top for i in hyp_of], dtype=np.float64)
    n_points = np.array([hyps[i].grasp.n_points for i in hyp_of], dtype=np.float64)
    tilt = np.array([hyps[i].grasp.tilt for i in hyp_of], dtype=np.float64)
    spread, length, turn = geometry[rows].T if len(rows) else np.zeros((3, 0))
    openings = np.asarray(OPENINGS, dtype=np.float64)[opening]
    raw = np.stack(
        [
            spread, length, top, n_points, np.minimum(near, wall), own, tilt, landing,
            blocked, bheight, openings, turn,
        ],
        axis=1,
    ).reshape(-1, len(RAW_NAMES))  # fmt: skip
    commands = candidates.commands[cand] if len(cand) else np.zeros((0, 5))
    if shift is not None and len(cand):
        commands[:, :4] = poses[candidates.pose[cand]]
    in_bounds = np.all(
        (commands[:, :4] >= ACTION_SPACE_LOW[:4]) & (commands[:, :4] <= ACTION_SPACE_HIGH[:4]),
        axis=1,
    )
    valid = (
        (spread <= max_spread) & (n_points >= _MIN_POINTS) & in_bounds & (wall >= FIXTURE_MARGIN)
    )
    existence = np.array([hyps[i].probability for i in hyp_of], dtype=np.float64)
    return PosePairs(
        cand, hyp_of, existence, raw, valid, commands, belief, in_bounds, wall < FIXTURE_MARGIN,
        candidates,
    )  # fmt: skip


def _shifted(
    every: np.ndarray, owner: np.ndarray, candidates: PoseCandidates, shift: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """The patch points and the candidates' poses, each translated by its patch's row of
    ``shift`` (``None``: as they are)."""
    if shift is None:
        return every, candidates.poses
    every = every.copy()
    every[:, :2] += shift[owner]
    poses = candidates.poses.copy()
    over = candidates.patch >= 0
    poses[over, :2] += shift[candidates.patch[over]]
    return every, poses


@njit(cache=True)
def _local_spread(pts, owner, centres, cos, sin, start, member, band, reach):  # pragma: no cover
    """Per pair: the extent along the pose's closing line of the object's points within
    ``band`` of that line and ``reach`` of the centre along it (inf when there are none)."""
    n_pairs = member.shape[0]
    lo = np.full(n_pairs, np.inf)
    hi = np.full(n_pairs, -np.inf)
    for p in range(centres.shape[0]):
        q0, q1 = start[p], start[p + 1]
        if q0 == q1:
            continue
        c, s = cos[p], sin[p]
        for k in range(pts.shape[0]):
            rx, ry = pts[k, 0] - centres[p, 0], pts[k, 1] - centres[p, 1]
            lx = c * rx + s * ry
            ly = s * rx - c * ry
            if abs(ly) > band or abs(lx) > reach:
                continue
            seg = owner[k]
            for q in range(q0, q1):
                if member[q, seg]:
                    lo[q] = min(lo[q], lx)
                    hi[q] = max(hi[q], lx)
    out = np.full(n_pairs, np.inf)
    for q in range(n_pairs):
        if hi[q] >= lo[q]:
            out[q] = hi[q] - lo[q]
    return out


BUCKET = 0.02
"""Fixture points are kept in square buckets this wide (metres): a pose looks only at the
buckets its fingers' grid can reach (the bin's walls are 9,800 points, most beyond any one
pose's reach). Which points a pose looks at changes no value: minima, maxima and counts do not
depend on the order of the points."""

_GRID_HALF = np.maximum(np.abs(_GRID_LO[:2]), np.abs(_GRID_HI[:2])) + 2 * _VOXEL
"""Half extents (x, y, metres) of the fingers' grid in the grasp frame, with its frame cell
and a voxel to spare."""


def _buckets(fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """Fixture points sorted by bucket, each bucket's first point (CSR), the buckets' origin
    and their counts along x and y."""
    if not len(fixed):
        return fixed, np.zeros(2, np.int64), np.zeros(2), 1, 1
    origin = fixed[:, :2].min(axis=0)
    cell = np.floor((fixed[:, :2] - origin) / BUCKET).astype(np.int64)
    nbx, nby = int(cell[:, 0].max()) + 1, int(cell[:, 1].max()) + 1
    key = cell[:, 0] * nby + cell[:, 1]
    order = np.argsort(key, kind="stable")
    first = np.searchsorted(key[order], np.arange(nbx * nby + 1))
    return np.ascontiguousarray(fixed[order]), first.astype(np.int64), origin, nbx, nby


@njit(cache=True, inline="always")
def _grid_cell(rx, ry, rz, c, s, lo, voxel, nx, ny, nz):  # pragma: no cover
    """The framed table's cell (i, j, m) of a point at (rx, ry, rz) from the grasp centre of a
    pose with (cos, sin) of its yaw, and its grasp-frame x; i = -1 off the grid (the arithmetic
    of ``agents.hand._clearance_kernel``)."""
    fm = np.floor((-rz - lo[2]) / voxel) + 1.0
    lx = c * rx + s * ry
    if not 0.0 < fm < nz:
        return -1, 0, 0, lx
    ly = s * rx - c * ry
    fi = np.floor((lx - lo[0]) / voxel) + 1.0
    fj = np.floor((ly - lo[1]) / voxel) + 1.0
    if not (0.0 < fi < nx and 0.0 < fj < ny):
        return -1, 0, 0, lx
    return int(fi), int(fj), int(fm), lx


@njit(cache=True)
def _pose_kernel(
    pts,
    owner,
    fixed,
    centres,
    cos,
    sin,
    start,
    half,
    member,
    codes,
    values,
    lo,
    voxel,
    near_r,
    cap,
    out,
    first,
    origin,
    nbx,
    nby,
    grid_half,
    bucket,
):  # pragma: no cover
    """Per pose and each of its pairs (``start[p]:start[p + 1]``, object ``member[q]``, half
    spread ``half[q]``) and every opening: the planner's clearances and blocking attributes
    (``agents.hand``'s ``_clearance_kernel`` and ``_blocking_kernel``: the same arithmetic, so
    the same values) into ``out`` (pairs, openings, :data:`N_ATTRIBUTES`).

    Movable points are the patch points that are not the object's and lie within ``near_r`` of
    the centre horizontally (``agents.grasp._near``), checked against the descent between the
    object's sides and the whole path beyond them; the object's own points against the descent
    alone; the fixtures (also within ``near_r``) as the movable points."""
    nx, ny, nz = codes.shape[0] - 1, codes.shape[1] - 1, codes.shape[2] - 1
    n_open = codes.shape[3]
    for q in range(out.shape[0]):
        for o in range(n_open):
            out[q, o, 0] = cap
            out[q, o, 1] = cap
            out[q, o, 2] = cap
            out[q, o, 3] = cap
            out[q, o, 4] = 0.0
            out[q, o, 5] = 0.0
    for p in range(centres.shape[0]):
        q0, q1 = start[p], start[p + 1]
        if q0 == q1:
            continue
        cx, cy, cz = centres[p, 0], centres[p, 1], centres[p, 2]
        c, s = cos[p], sin[p]
        for k in range(pts.shape[0]):
            rx, ry, rz = pts[k, 0] - cx, pts[k, 1] - cy, pts[k, 2] - cz
            i, j, m, lx = _grid_cell(rx, ry, rz, c, s, lo, voxel, nx, ny, nz)
            if i < 0:
                continue
            near = np.sqrt(rx * rx + ry * ry) < near_r
            seg = owner[k]
            for q in range(q0, q1):
                if member[q, seg]:
                    for o in range(n_open):
                        v = values[codes[i, j, m, o, 1]]
                        if v < out[q, o, 2]:
                            out[q, o, 2] = v
                elif near:
                    between = abs(lx) < half[q]
                    path = 1 if between else 0
                    for o in range(n_open):
                        v = values[codes[i, j, m, o, path]]
                        if v < out[q, o, 0]:
                            out[q, o, 0] = v
                        if not between:
                            d = values[codes[i, j, m, o, 1]]
                            if d < out[q, o, 3]:
                                out[q, o, 3] = d
                        if v < 0.0:
                            out[q, o, 4] += 1.0
                            if rz > out[q, o, 5]:
                                out[q, o, 5] = rz
        if fixed.shape[0] == 0:
            continue
        # The buckets within the grid's reach (its bounding box in the table frame, and
        # near_r), each skipped unless its centre could lie within the grid.
        ex = min(abs(c) * grid_half[0] + abs(s) * grid_half[1], near_r) + bucket
        ey = min(abs(s) * grid_half[0] + abs(c) * grid_half[1], near_r) + bucket
        bx0 = max(int(np.floor((cx - ex - origin[0]) / bucket)), 0)
        bx1 = min(int(np.floor((cx + ex - origin[0]) / bucket)), nbx - 1)
        by0 = max(int(np.floor((cy - ey - origin[1]) / bucket)), 0)
        by1 = min(int(np.floor((cy + ey - origin[1]) / bucket)), nby - 1)
        slack = 0.7072 * bucket
        for bx in range(bx0, bx1 + 1):
            for by in range(by0, by1 + 1):
                b = bx * nby + by
                if first[b] == first[b + 1]:
                    continue
                ux = origin[0] + (bx + 0.5) * bucket - cx
                uy = origin[1] + (by + 0.5) * bucket - cy
                if abs(c * ux + s * uy) > grid_half[0] + slack:
                    continue
                if abs(s * ux - c * uy) > grid_half[1] + slack:
                    continue
                for k in range(first[b], first[b + 1]):
                    rx, ry, rz = fixed[k, 0] - cx, fixed[k, 1] - cy, fixed[k, 2] - cz
                    if not np.sqrt(rx * rx + ry * ry) < near_r:
                        continue
                    i, j, m, lx = _grid_cell(rx, ry, rz, c, s, lo, voxel, nx, ny, nz)
                    if i < 0:
                        continue
                    for q in range(q0, q1):
                        path = 1 if abs(lx) < half[q] else 0
                        for o in range(n_open):
                            v = values[codes[i, j, m, o, path]]
                            if v < out[q, o, 1]:
                                out[q, o, 1] = v


def pose_values(
    belief: Belief,
    candidates: PoseCandidates,
    utility: PoseUtility | None = None,
    *,
    hstar: bool = False,
    max_spread: float = MAX_SPREAD,
) -> np.ndarray:
    """(k,) the value of every candidate pose: Eq. 3 over poses, ``EU(a) = sum over the
    hypotheses o holding the patch under a's centre of existence(o) * U(o, a)``; with
    ``hstar``, Eq. 2 over poses: ``U(o*, a)`` with o* the most likely composition's object
    holding that patch. A pose over no patch is worth 0.

    Args:
        belief: The belief.
        candidates: Its :func:`pose_candidates` (or any poses of the same belief).
        utility: U(o, a) (``None``: :class:`GeometryPoseUtility`, the shipped model).
        hstar: Value under the most likely composition alone.
        max_spread: The hand's limit (metres) in the validity rule.

    Raises:
        ValueError: If the utility returns values of another shape, NaN or outside [0, 1].
    """
    pairs = pose_pairs(belief, candidates, hstar=hstar, max_spread=max_spread)
    if utility is None:
        utility = GeometryPoseUtility()
    name = getattr(utility, "__qualname__", type(utility).__qualname__)
    u = check_values(utility(pairs), len(pairs), name)
    weight = u if hstar else pairs.existence * u
    return np.bincount(pairs.candidate, weights=weight, minlength=len(candidates)).astype(
        np.float64
    )


def _check_min_value(min_value: float) -> float:
    if (
        isinstance(min_value, bool)
        or not isinstance(min_value, int | float | np.floating)
        or not 0.0 <= float(min_value) <= 1.0
    ):
        raise ValueError(f"min_value={min_value!r} must be a number in [0, 1]")
    return float(min_value)


class BestGrasp(Agent):
    """Eq. 3 over grasp poses: the candidate pose of largest EU (:func:`pose_values`); stops
    only when no candidate's EU reaches ``min_value``.

    Args:
        sampler_config: ``sampler.SamplerConfig`` of :meth:`act`'s beliefs.
        seed: Seed of the agent's generator (:meth:`act`'s belief seeds).
        pipeline: The belief pipeline of :meth:`act`.
        min_value: Stop when the best EU is below this (in [0, 1]; ``None``: the seeing
            utility file's, chosen on its training scenes, or :data:`DEFAULT_MIN_VALUE` for
            another utility).
        utility: U(o, a): a :class:`PoseUtility`, ``"geometry"`` (:class:`GeometryPoseUtility`,
            the shipped grasp-success model on the pose's geometry) or ``None``: the seeing
            utility (``agents.pose_utility``) of ``path``.
        path: The seeing utility's file (``None``: the shipped ``agents/pose_utility.json``).
        max_part: Largest connected part of an invalid hypothesis grasps are planned on.

    Raises:
        ValueError: For ``min_value`` outside [0, 1], a utility file that does not match (see
            ``agents.pose_utility.load_pose_utility``), a ``utility`` that is not callable or
            that returns values outside [0, 1] (or NaN) on a probe belief.
    """

    name = "best-grasp"
    hstar = False

    def __init__(
        self,
        sampler_config: SamplerConfig | None = None,
        seed: int = 0,
        *,
        pipeline: BeliefPipeline | None = None,
        min_value: float | None = None,
        utility: PoseUtility | str | None = None,
        path: str | None = None,
        max_part: int = MAX_PART,
    ) -> None:
        super().__init__(sampler_config, seed, pipeline=pipeline)
        if isinstance(max_part, bool) or not isinstance(max_part, int) or max_part < 1:
            raise ValueError(f"max_part={max_part!r} must be a positive integer")
        self.max_part = max_part
        if min_value is not None:
            _check_min_value(min_value)
        if path is not None and utility is not None:
            raise ValueError("give a utility or the path of a utility file, not both")
        if utility is None:
            utility = load_pose_utility(path)
        elif utility == "geometry":
            utility = GeometryPoseUtility()
        elif isinstance(utility, str) or not callable(utility):
            raise ValueError(
                f"utility {utility!r} is not a PoseUtility, 'geometry' or None (the seeing one)"
            )
        else:
            probe_utility(utility)
        self.utility = utility
        if min_value is None:
            min_value = getattr(utility, "min_value", None)
        self.min_value = _check_min_value(DEFAULT_MIN_VALUE if min_value is None else min_value)

    def describe(self) -> dict[str, Any]:
        """What a run records of this agent: its class (``module:QualName``; outside agents
        also its source's SHA-256), ``min_value``, ``max_part`` and its utility (the seeing
        utility's file and SHA-256, or the grasp-success model's)."""
        from brickpile.plugins import describe_source

        describe = getattr(self.utility, "describe", None)
        if callable(describe):
            utility = describe()
        elif isinstance(self.utility, GeometryPoseUtility):
            from agents import describe_utility

            utility = {**describe_utility(None), "pose_utility": "agents.poses:GeometryPoseUtility"}
        else:
            utility = describe_source(self.utility)
        # The class's own module and name; a class outside agents also its source's digest
        # (agents' own code is the commit's, in env.json), as agents.describe_agent records.
        code = describe_source(self)
        if code["kind"].startswith("agents."):
            code.pop("source_sha256", None)
        return {
            **code,
            "min_value": self.min_value,
            "max_part": self.max_part,
            "utility": utility,
        }

    def decide(self, belief: Belief) -> Decision:
        spread = self.pipeline.max_spread
        cands = _candidates_of(belief, self.max_part, spread)
        n = len(cands)
        if not n:
            return Decision.finish(self.name, "no candidate grasp pose", n_candidates=0)
        values = pose_values(belief, cands, self.utility, hstar=self.hstar, max_spread=spread)
        best = int(np.argmax(values))
        value = float(values[best])
        what = "U under h*" if self.hstar else "EU"
        if not value >= self.min_value:
            return Decision.finish(
                self.name,
                f"no candidate's {what} reaches min_value={self.min_value:g} (best {value:.3f} "
                f"of {n} candidates)",
                n_candidates=n,
            )
        p = int(cands.pose[best])
        h = int(cands.hypothesis[p])
        segments = cands.source[p]
        existence = float(belief.hypotheses[h].probability) if h >= 0 else 0.0
        kind = f"hypothesis {h}" if h >= 0 else f"part {sorted(segments)}"
        return Decision(
            agent=self.name,
            action=cands.commands[best].copy(),
            hypothesis=h,
            segments=segments,
            existence=existence,
            success=value,
            expected_utility=value,
            reason=f"max {what} {value:.3f} of {n} candidates (planned on {kind})",
            n_candidates=n,
        )


_LAST_CANDIDATES: list = []
"""The last belief's candidates (``[belief, max_part, max_spread, candidates]``): the agents
deciding on one belief (best-grasp and best-grasp-hstar) frame them once."""


def _candidates_of(belief: Belief, max_part: int, max_spread: float) -> PoseCandidates:
    """:func:`pose_candidates`, kept for the last belief (the same object)."""
    last = _LAST_CANDIDATES
    if not (last and last[0] is belief and last[1] == max_part and last[2] == max_spread):
        last[:] = [belief, max_part, max_spread, pose_candidates(belief, max_part=max_part,
                                                                max_spread=max_spread)]  # fmt: skip
    return last[3]


def forget() -> None:
    """Drop what the agents keep of the last belief (its candidates, the seeing utility's
    logits): for benchmarks that time a decision from scratch."""
    _LAST_CANDIDATES.clear()
    _LAST_PAIRS.clear()
    _LAST_LOGITS.clear()


def probe_belief() -> Belief:
    """A small hand-made belief (a lone brick's top and a neighbour, apart or merged) on which a
    custom pose utility is tried once when an agent is made."""
    from perception import SegmentGraph
    from sampler import CompositionDistribution

    def face(cx: float, cy: float) -> np.ndarray:
        u, v = np.meshgrid(np.linspace(-0.0318, 0.0318, 15), np.linspace(-0.0159, 0.0159, 9))
        return np.c_[cx + u.ravel(), cy + v.ravel(), np.full(u.size, 0.0192)]

    points = (face(0.0, 0.0), face(0.0, 0.034))
    edges = np.array([[0, 1]], dtype=np.int64)
    graph = SegmentGraph(
        n_segments=2, segment_map=np.full((4, 4), -1, np.int32), points=points,
        colors=np.zeros((2, 3)), normals=np.tile([0.0, 0.0, 1.0], (2, 1)),
        centroids=np.array([p.mean(axis=0) for p in points]), edges=edges,
        prob=np.array([[1.0, 0.5], [0.5, 1.0]]), groups=(np.array([0, 1]),),
    )  # fmt: skip
    labels = np.array([[0, 1], [0, 0]], dtype=np.int64)
    dist = CompositionDistribution(
        n_segments=2, edges=edges, delta=labels[:, :1] == labels[:, 1:], labels=labels,
        weights=np.array([0.5, 0.5]), ess_min=float("inf"), n_generated=2, cftp_horizon=0,
        cftp_coalesced=True, seconds=0.0, groups=[np.array([0, 1])],
    )  # fmt: skip
    from agents.planning import hypotheses_from

    hyps, index, ml = hypotheses_from(graph, dist, GeometryPoseUtility._flat)
    return Belief(graph, dist, hyps, index, ml, None, seed=0)


def probe_utility(utility: PoseUtility) -> None:
    """Try a custom pose utility once on :func:`probe_belief`.

    Raises:
        ValueError: Naming the utility, if it fails or returns values of another shape, NaN or
            outside [0, 1].
    """
    belief = probe_belief()
    cands = pose_candidates(belief)
    pairs = pose_pairs(belief, cands)
    name = getattr(utility, "__qualname__", type(utility).__qualname__)
    try:
        values = utility(pairs)
    except Exception as exc:  # noqa: BLE001  (whatever it raises, say which utility)
        raise ValueError(f"pose utility {name} failed on a probe belief: {exc!r}") from None
    check_values(values, len(pairs), name)


class BestGraspHstar(BestGrasp):
    """Eq. 2 over grasp poses: ``best-grasp``'s candidates valued under the most likely
    composition h* alone, ``U(o*, a)`` with o* h*'s object holding the patch under a."""

    name = "best-grasp-hstar"
    hstar = True


def candidate_summary(candidates: PoseCandidates) -> dict[str, int]:
    """Counts of a candidate set: poses, candidates, and those planned on parts."""
    return {
        "poses": int(len(candidates.poses)),
        "candidates": int(len(candidates)),
        "part_poses": int(np.count_nonzero(candidates.hypothesis < 0)),
    }
