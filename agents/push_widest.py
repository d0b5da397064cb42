"""``push-widest``: a fixed push heuristic for BrickPile-v1, the baseline of pushing agents.

At a decision after one that was not a push, it pushes the widest object hypothesis whose grasp
is invalid (the footprint of its patches' points widest across its long axis: the likeliest
to be several bricks the segmenter joined), along that long axis, from beyond its end toward the
table's centre; at every other decision (and when every hypothesis' grasp is valid) it decides
as ``best-grasp``. It never pushes twice in a row, so at most half of its moves are pushes. It
reads the belief only (no simulator truth) and needs ``BrickPile-v1`` (v0 refuses a push).
"""

from __future__ import annotations

import numpy as np

from agents.belief import Belief
from agents.poses import BestGrasp
from agents.rules import Decision
from brickpile.interface import ACTION_HIGH, ACTION_LOW, push_v1

PUSH_LENGTH = 0.05
"""Travel of each push, m: about one brick's short side beyond first contact."""
PUSH_CLEARANCE = 0.02
"""The push starts this far (m) beyond the hypothesis' end along the axis: the closed fingers
reach ~11 mm ahead of the grasp centre (``envs.push``), so they come down clear of it."""
PUSH_BELOW_TOP = 0.012
"""The grasp centre travels this far (m) below the hypothesis' top surface (the closed
fingertips 3 mm above it): into the upper half of a 19.2 mm brick."""
PUSH_MIN_Z = 0.004
"""Lowest push height of the grasp centre, m (the fingertips 7 mm above the table)."""


def footprint(
    belief: Belief, segments: frozenset[int]
) -> tuple[float, np.ndarray, np.ndarray, float] | None:
    """The table-plane footprint of a set of patches: ``(width, centre (2,), long axis (2,),
    half length)``, or None for fewer than 3 points.

    The principal axes of the patches' points in the table plane; width is their extent
    across the long axis, half length half the extent along it. The axis points toward the
    table's centre from the footprint's centre (+x when that is the centre).
    """
    graph = belief.graph
    xy = np.concatenate([np.asarray(graph.points[s])[:, :2] for s in sorted(segments)])
    xy = xy.astype(np.float64)
    if len(xy) < 3:
        return None
    centre = xy.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((xy - centre).T))
    axis, across = vecs[:, 1], vecs[:, 0]
    along = (xy - centre) @ axis
    width = float(np.ptp((xy - centre) @ across))
    inward = -centre if np.linalg.norm(centre) > 1e-9 else np.array([1.0, 0.0])
    if axis @ inward < 0 or (axis @ inward == 0 and axis[0] < 0):
        axis = -axis
        along = -along
    half = float(max(-along.min(), along.max()))
    return width, centre, axis, half


def push_from_end(
    belief: Belief,
    segments: frozenset[int],
    centre: np.ndarray,
    axis: np.ndarray,
    half: float,
    length: float,
) -> np.ndarray:
    """The push along ``axis`` of the patches ``segments`` (footprint ``centre``, ``half``
    length): from :data:`PUSH_CLEARANCE` beyond their end against ``axis`` (clipped to the
    action's x, y bounds), :data:`PUSH_BELOW_TOP` below their median top (at least
    :data:`PUSH_MIN_Z`), ``length`` of travel: a (7,) ``brickpile.interface.push_v1``."""
    xy = np.clip(centre - (half + PUSH_CLEARANCE) * axis, ACTION_LOW[:2], ACTION_HIGH[:2])
    top = float(np.median(np.concatenate([belief.graph.points[s][:, 2] for s in segments])))
    z = max(PUSH_MIN_Z, top - PUSH_BELOW_TOP)
    yaw = float(np.arctan2(axis[1], axis[0]))
    return push_v1(float(xy[0]), float(xy[1]), z, yaw, length)


def widest_invalid(belief: Belief) -> tuple[int, float, np.ndarray, np.ndarray, float] | None:
    """The hypothesis to push: ``(index, width, centre (2,), long axis (2,), half length)``
    (its :func:`footprint`), or None when every hypothesis with patches has a valid grasp.
    Ties go to the lower index (hypotheses come by existence probability, descending).
    """
    best = None
    for i, h in enumerate(belief.hypotheses):
        if h.grasp.valid or not h.segments:
            continue
        shape = footprint(belief, h.segments)
        if shape is not None and (best is None or shape[0] > best[1]):
            best = (i, *shape)
    return best


def widest_push(belief: Belief, length: float = PUSH_LENGTH) -> tuple[int, np.ndarray] | None:
    """push-widest's push on ``belief``: ``(hypothesis, (7,) action)``, or None when
    :func:`widest_invalid` finds no hypothesis."""
    target = widest_invalid(belief)
    if target is None:
        return None
    i, _, centre, axis, half = target
    return i, push_from_end(belief, belief.hypotheses[i].segments, centre, axis, half, length)


class PushWidest(BestGrasp):
    """Push the widest hypothesis whose grasp is invalid along its long axis, then grasp as
    ``best-grasp`` (module docstring). Arguments: :class:`agents.poses.BestGrasp`'s, and
    ``length`` (m, the push's travel, at most 0.10)."""

    name = "push-widest"
    pushes = True  # it needs BrickPile-v1 (experiments.compare refuses it on v0)

    def __init__(self, *args, length: float = PUSH_LENGTH, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if not 0.0 < length <= 0.10:
            raise ValueError(f"length={length!r} must be in (0, 0.10] m")
        self.length = float(length)
        self._pushed = False  # whether this agent's last decision was a push

    def decide(self, belief: Belief) -> Decision:
        target = None if self._pushed else widest_invalid(belief)
        if target is None:
            self._pushed = False
            return super().decide(belief)
        i, width, centre, axis, half = target
        h = belief.hypotheses[i]
        self._pushed = True
        return Decision.push(
            self.name,
            push_from_end(belief, h.segments, centre, axis, half, self.length),
            hypothesis=i,
            segments=h.segments,
            existence=h.probability,
            reason=f"push the widest invalid hypothesis ({1000 * width:.0f} mm wide) along "
            "its long axis",
        )
