"""``best-grasp-push``: best-grasp's grasp or the push of highest expected value, whichever is
worth more over the moves left (BrickPile-v1).

At each decision, over the belief's particles:

* ``EU_now``: best-grasp's value, the largest EU of its candidate poses (``agents.poses``).
* Candidate pushes (:func:`push_candidates`): the one push-widest would make
  (``agents.push_widest.widest_push``), and for each of the first ``max_targets`` hypotheses
  (by existence) whose grasp is invalid or that holds an uncertain pair (a graph edge inside it
  joined in some particles and apart in others: P(delta) within :data:`UNCERTAIN` of neither 0
  nor 1), pushes along its long axis in both directions from beyond its end and across it at
  either end (the fingers on the end patch alone), both ways, with every travel of
  ``lengths``, at push-widest's height (``agents.push_widest.push_from_end``); kept when the
  action lies in BrickPile-v1's bounds, its travel ends inside the work area's x, y bounds and
  the fingers do not come down on a patch or a wall; a push toward a wall is shortened to stop
  short of it (``agents.push_value``).
* ``V``: each push's value, the expected best grasp EU after seeing what it moved
  (``agents.push_value.PushValuer``: per composition, which objects it moves and so which
  compositions it rules out, and which grasps its new clearances make valid).

The choice is over the budget. A push spends a move, so it costs the grasp that move would
make now, ``EU_now``; what it buys is the rise in what the grasps after it can take
(``agents.push_value``: with ``m`` moves left, the expected sum of the ``m - 1`` best object
values after the push, each object once, less that sum now). It pushes the push of largest
gain when ``gain - push_cost > EU_now`` and its best EU after reaches ``min_value``, else
decides as best-grasp (a grasp, or best-grasp's stop). So a push that only makes the next brick
easier (gain below one grasp's EU) is not worth it, one that frees several bricks or makes a
grasp possible where none is may be; with one move left it never pushes. ``push_cost``
(bricks, default 0) is what a push may cost beyond its move, none by default. It never pushes
twice in a row: a single frame's belief does not remember the push, so after one that changed
less than predicted the same push would look as good again.

That is ``valuation="held"``, the rule of the first ``results/push`` sets. It values the
grasps after a push on the scene the push is predicted to leave, so it credits a push with
every brick it frees from a neighbour, though the grasps it replaces free the same bricks one
neighbour at a time; and it counts the objects, not the moves, so a failed grasp's retry is
free. With the budget binding (the default condition: 12 bricks in 12 moves) that cost a
quarter of a brick per scene. ``valuation="sequence"`` (the default) compares a push with the
grasping sequence it replaces (``agents.push_value``'s ``retry``, ``geometry`` and ``floor``):

* What the ``m - 1`` moves after a push take: ``R_(m-1)``, the moves spent on the objects best
  first, each tried until taken (a failed grasp is a move, as a push is), in each of the
  push's outcomes, with every U(o, a) as now: what the push tells (the compositions it rules
  out), not where it puts the bricks. Its gain is that less ``R_(m-1)`` now, and it pushes
  when the gain less ``push_cost`` is larger than the grasp it displaces, EU now (by more than
  :data:`TIE`), and the best EU after it reaches ``min_value``; never twice in a row. The
  grasp it displaces is charged in full, not the last move's worth ``R_m - R_(m-1)``, because
  one frame's belief sees fewer objects than the grasps will: on the development seed 99 it
  valued 12 moves at 3.0 bricks in a scene best-grasp cleared 11 from, so the budget looked
  slack, a move free, and pushes that told a thousandth of a brick cost three.
* When best-grasp would stop (no pose reaches ``min_value``) with two moves or more left, the
  moves left are worth nothing to grasping, so a push costs nothing: it makes the push whose
  ``R_(m-1)`` after it, objects below ``min_value`` worth 0 (best-grasp would stop again
  rather than take them), is largest, valued on the scene the push is predicted to leave (the
  bricks it frees count here: no grasp would free them), ties (a belief that sees nothing to
  gain) broken toward the push predicted to move the scene the most (the sum over the patches
  of how far each moves); it pushes when that value less
  ``push_cost`` is at least 0 (stopping is worth exactly 0) and the push moves something. Here
  it may push again after a push: each push leaves a new scene.

``m`` is ``max_moves`` (the episode's budget: the experiments pass the run's ``--max-moves``)
less the decisions this agent has made; an agent is made per episode (as every stateful
agent), so the count starts at 0 with each episode. It reads the belief only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from agents.belief import Belief
from agents.poses import BestGrasp, _candidates_of
from agents.push_value import FINGER_HALF_WIDTH, PushValue, PushValuer
from agents.push_widest import PUSH_LENGTH, footprint, push_from_end, widest_push
from agents.rules import Decision
from brickpile.interface import (
    ACTION_SPACE_HIGH,
    ACTION_SPACE_LOW,
    PUSH_LENGTH_MAX,
    in_v1_action_bounds,
)

UNCERTAIN = 0.02
"""A pair is uncertain when its P(delta) lies in [UNCERTAIN, 1 - UNCERTAIN]: at least one
particle in fifty says otherwise."""
MAX_TARGETS = 4
"""Hypotheses pushed, at most (the likeliest first): along the long axis both ways and across
it at either end both ways, with every travel: 12 pushes each with the default travels."""
LENGTHS = (PUSH_LENGTH, PUSH_LENGTH_MAX)
"""Travels tried: push-widest's 5 cm and the env's longest, 10 cm."""
END_MARGIN = 0.002
"""The fingers' corridor starts this far (m) inside an end patch's inner edge (a push across
the axis at an end: :func:`_end_pushes`)."""
DEFAULT_MAX_MOVES = 6
"""``max_moves``' default: BrickPile-v0's and v1's, and ``experiments.compare``'s."""
TIE = 1e-9
"""A push must take more than this (bricks) beyond the grasps it replaces: equal sums computed
along different paths differ in their last bits, and a tie goes to the grasp."""
VALUATIONS = ("sequence", "held")
"""What a push is compared with (module docstring): the grasping sequence it replaces (the
default) or the belief held still (the first results/push sets)."""


def uncertain_pairs(belief: Belief) -> np.ndarray:
    """(E,) whether each graph edge is uncertain (:data:`UNCERTAIN`) under the particles."""
    dist = belief.distribution
    delta = np.asarray(dist.delta, dtype=np.float64).reshape(len(dist.weights), -1)
    p = np.asarray(dist.weights, dtype=np.float64) @ delta
    return (p >= UNCERTAIN) & (p <= 1.0 - UNCERTAIN)


def push_candidates(
    belief: Belief, lengths: tuple[float, ...] = LENGTHS, max_targets: int = MAX_TARGETS
) -> list[tuple[int, np.ndarray]]:
    """The pushes to value (module docstring): ``(hypothesis pushed, (7,) action)`` each,
    push-widest's first, without repeats or actions outside the bounds (blocked pushes are
    left to :meth:`agents.push_value.PushValuer.value`)."""
    out: list[tuple[int, np.ndarray]] = []
    widest = widest_push(belief)
    if widest is not None:
        out.append(widest)
    edges = np.asarray(belief.graph.edges, dtype=np.int64).reshape(-1, 2)
    unsure = edges[uncertain_pairs(belief)] if len(edges) else edges
    targets = 0
    for i, h in enumerate(belief.hypotheses):
        if targets == max_targets:
            break
        ids = list(h.segments)
        inside = np.isin(unsure[:, 0], ids) & np.isin(unsure[:, 1], ids)
        if h.grasp.valid and not inside.any():
            continue
        shape = footprint(belief, h.segments) if h.segments else None
        if shape is None:
            continue
        targets += 1
        _, centre, axis, half = shape
        for direction in (axis, -axis):
            for length in lengths:
                out.append((i, push_from_end(belief, h.segments, centre, direction, half, length)))
        for centre_, direction, half_ in _end_pushes(belief, h.segments, centre, axis):
            for length in lengths:
                out.append(
                    (i, push_from_end(belief, h.segments, centre_, direction, half_, length))
                )
    kept: list[tuple[int, np.ndarray]] = []
    for i, act in out:
        end = act[1:3] + act[6] * np.array([np.cos(act[4]), np.sin(act[4])])
        on_table = np.all((end >= ACTION_SPACE_LOW[:2]) & (end <= ACTION_SPACE_HIGH[:2]))
        if (
            in_v1_action_bounds(act)
            and on_table
            and not any(np.array_equal(act, a) for _, a in kept)
        ):
            kept.append((i, act))
    return kept


def _end_pushes(belief: Belief, segments: frozenset[int], centre: np.ndarray, axis: np.ndarray):
    """Pushes across ``axis`` of the patches at either end of ``segments`` along it, both ways:
    ``(line centre (2,), direction (2,), half extent against it)`` each. The travel line is set
    :data:`FINGER_HALF_WIDTH` plus :data:`END_MARGIN` from the end patch's inner edge, so the
    fingers' front meets that patch and not its neighbour along the axis."""
    if len(segments) < 2:
        return []
    pts = {s: np.asarray(belief.graph.points[s], np.float64)[:, :2] for s in sorted(segments)}
    pts = {s: p for s, p in pts.items() if len(p)}
    if len(pts) < 2:
        return []
    every = np.concatenate(list(pts.values()))
    along = {s: (p - centre) @ axis for s, p in pts.items()}
    mid = {s: float(np.mean(a)) for s, a in along.items()}
    across = np.array([-axis[1], axis[0]])
    out = []
    for end, inner, sign in (
        (max(mid, key=mid.get), lambda a: a.min(), 1.0),
        (min(mid, key=mid.get), lambda a: a.max(), -1.0),
    ):
        line = centre + (inner(along[end]) + sign * (FINGER_HALF_WIDTH + END_MARGIN)) * axis
        for direction in (across, -across):
            half = float(np.max(-(every - line) @ direction))
            out.append((line, direction, half))
    return out


def _check(name: str, value: Any, low: float, high: float, *, integer: bool = False) -> None:
    number = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool
    )
    if integer and not isinstance(value, int | np.integer):
        number = False
    if not number or not (low <= float(value) <= high) or math.isnan(float(value)):
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{name}={value!r} must be {kind} in [{low:g}, {high:g}]")


class BestGraspPush(BestGrasp):
    """best-grasp's grasp or the push of highest expected value (module docstring).

    Args:
        *args, **kwargs: :class:`agents.poses.BestGrasp`'s.
        max_moves: The episode's budget of moves (pushes count), at least 1.
        push_cost: What a push costs beyond its move, in bricks (>= 0, finite).
        lengths: Push travels tried (m, each in (0, 0.10]).
        max_targets: Hypotheses pushed along their long axis, at most (>= 0).
        valuation: ``"sequence"`` or ``"held"`` (module docstring).

    Raises:
        ValueError: Naming the argument, for a bad one (and as :class:`BestGrasp` does).
    """

    name = "best-grasp-push"
    pushes = True  # it needs BrickPile-v1 (experiments.compare refuses it on v0)

    def __init__(
        self,
        *args: Any,
        max_moves: int = DEFAULT_MAX_MOVES,
        push_cost: float = 0.0,
        lengths: tuple[float, ...] = LENGTHS,
        max_targets: int = MAX_TARGETS,
        valuation: str = "sequence",
        **kwargs: Any,
    ) -> None:
        if valuation not in VALUATIONS:
            raise ValueError(f"valuation={valuation!r} must be one of {', '.join(VALUATIONS)}")
        _check("max_moves", max_moves, 1, math.inf, integer=True)
        _check("push_cost", push_cost, 0.0, 1e9)
        _check("max_targets", max_targets, 0, math.inf, integer=True)
        lengths = tuple(lengths)
        if not lengths:
            raise ValueError("lengths is empty: give at least one push travel")
        for length in lengths:
            _check("lengths entry", length, 1e-9, PUSH_LENGTH_MAX)
        super().__init__(*args, **kwargs)
        self.max_moves, self.push_cost = int(max_moves), float(push_cost)
        self.lengths, self.max_targets = tuple(float(v) for v in lengths), int(max_targets)
        self.valuation = valuation
        self._decisions = 0  # decisions made in this episode (the agent is made per episode)
        self._pushed = False  # whether the last one was a push

    def describe(self) -> dict[str, Any]:
        """best-grasp's record and the push rule's settings."""
        return {
            **super().describe(),
            "max_moves": self.max_moves,
            "push_cost": self.push_cost,
            "lengths": list(self.lengths),
            "max_targets": self.max_targets,
            # The held rule's record is the first results/push sets' (they carry no entry).
            **({} if self.valuation == "held" else {"valuation": self.valuation}),
        }

    def decide(self, belief: Belief) -> Decision:
        left = max(self.max_moves - self._decisions, 1)  # this move included
        self._decisions += 1
        grasp = super().decide(belief)
        if self.valuation == "sequence":
            return self._decide_sequence(belief, grasp, left)
        spread = self.pipeline.max_spread
        cands = _candidates_of(belief, self.max_part, spread)
        if self._pushed or left == 1 or not len(cands):
            why = "it pushed last" if self._pushed else f"{left} move left"
            self._pushed = False
            return _annotated(grasp, f"no push: {why}" if len(cands) else "no push")
        valuer = PushValuer(belief, cands, self.utility, spread)
        eu_now = float(np.max(valuer.eu))
        pushes = push_candidates(belief, self.lengths, self.max_targets)
        best_i, best_v, n_valued = _best_push(valuer, pushes, left - 1, lambda v: v.gain)
        n = len(cands) + len(pushes)
        grasp = _annotated(grasp, f"{len(pushes)} pushes ({n_valued} unblocked)", n)
        if best_v is None:
            self._pushed = False
            return _annotated(grasp, "no push")
        net = best_v.gain - self.push_cost - eu_now
        summary = (
            f"with {left} moves left, the best push gains {best_v.gain:.3f} over the next "
            f"{left - 1} grasps (best EU "
            f"{eu_now:.3f} -> {best_v.value:.3f}), less {self.push_cost:g}, less the grasp now "
            f"{eu_now:.3f}: {net:+.3f}"
        )
        if net <= 0 or not best_v.value >= self.min_value:
            self._pushed = False
            return _annotated(grasp, summary)
        return self._push(belief, best_i, best_v, summary, n)

    def _decide_sequence(self, belief: Belief, grasp: Decision, left: int) -> Decision:
        """``valuation="sequence"``'s choice between ``grasp`` (best-grasp's decision) and a
        push, with ``left`` moves left (module docstring)."""
        spread = self.pipeline.max_spread
        cands = _candidates_of(belief, self.max_part, spread)
        stopping = grasp.stop
        if left == 1 or not len(cands) or (self._pushed and not stopping):
            why = f"{left} move left" if left == 1 else "it pushed last"
            self._pushed = False
            return _annotated(grasp, f"no push: {why}" if len(cands) else "no push")
        valuer = PushValuer(belief, cands, self.utility, spread)
        pushes = push_candidates(belief, self.lengths, self.max_targets)
        floor = self.min_value if stopping else 0.0
        settings = {"geometry": stopping, "floor": floor, "retry": True}
        best_i, best_v, n_valued = _best_push(
            valuer, pushes, left - 1, lambda v: (v.after, v.travel), **settings
        )
        n = len(cands) + len(pushes)
        grasp = _annotated(grasp, f"{len(pushes)} pushes ({n_valued} unblocked)", n)
        self._pushed = False
        if best_v is None:
            return _annotated(grasp, "no push")
        if stopping:
            net = best_v.after - self.push_cost
            summary = (
                f"best-grasp stops with {left} moves left; the best push leaves "
                f"{best_v.after:.3f} for the next {left - 1} grasps ({best_v.moved:.1f} patches "
                f"moved), less {self.push_cost:g}, against stopping's 0: {net:+.3f}"
            )
            if net < 0 or not best_v.moved > 0:
                return _annotated(grasp, summary)
        else:
            eu_now = float(np.max(valuer.eu))
            net = best_v.gain - self.push_cost - eu_now
            summary = (
                f"with {left} moves left, the best push adds {best_v.gain:.3f} to what the next "
                f"{left - 1} moves take ({best_v.after:.3f}; best EU {eu_now:.3f} -> "
                f"{best_v.value:.3f}), less {self.push_cost:g}, less the grasp it displaces "
                f"{eu_now:.3f}: {net:+.3f}"
            )
            if not net > TIE or not best_v.value >= self.min_value:
                return _annotated(grasp, summary)
        return self._push(belief, best_i, best_v, summary, n)

    def _push(self, belief: Belief, index: int, value: PushValue, summary: str, n: int) -> Decision:
        """The push ``value`` of hypothesis ``index`` as this agent's decision (remembered:
        it never pushes twice in a row while grasping), ``summary`` its reason's tail and
        ``n`` the candidates weighed."""
        h = belief.hypotheses[index]
        self._pushed = True
        return Decision.push(
            self.name,
            value.action,
            hypothesis=index,
            segments=h.segments,
            existence=h.probability,
            value=value.value,
            reason=f"push hypothesis {index} ({value.moved:.1f} patches moved, "
            f"{value.classes} outcome(s)): {summary}",
            n_candidates=n,
        )


def _best_push(
    valuer: PushValuer,
    pushes: list[tuple[int, np.ndarray]],
    horizon: int,
    rank: Callable[[PushValue], Any],
    **settings: Any,
) -> tuple[int, PushValue | None, int]:
    """The push of ``pushes`` (``(hypothesis, action)`` each) whose value with ``horizon``
    grasps after it (``PushValuer.value`` with ``settings``) ranks highest by ``rank``, the
    first of equals: its hypothesis, its value (None when every push is blocked) and how many
    pushes were not blocked."""
    best_i, best_v, n_valued = -1, None, 0
    for i, act in pushes:
        v = valuer.value(act, horizon, **settings)
        if v is None:
            continue
        n_valued += 1
        if best_v is None or rank(v) > rank(best_v):
            best_i, best_v = i, v
    return best_i, best_v, n_valued


class BestGraspPushHeld(BestGraspPush):
    """best-grasp-push with ``valuation="held"`` (module docstring): the rule of the first
    results/push sets, by a name of its own so that one run can play it beside the default."""

    name = "best-grasp-push-held"

    def __init__(self, *args: Any, max_moves: int = DEFAULT_MAX_MOVES, **kwargs: Any) -> None:
        if kwargs.setdefault("valuation", "held") != "held":
            raise ValueError(f"{self.name} values pushes held still (valuation='held')")
        super().__init__(*args, max_moves=max_moves, **kwargs)

    def describe(self) -> dict[str, Any]:
        """best-grasp-push's record, of this class."""
        return {**super().describe(), "valuation": "held"}


def _annotated(decision: Decision, note: str, n_candidates: int | None = None) -> Decision:
    """``decision`` as best-grasp-push's, its reason followed by ``note``."""
    return replace(
        decision,
        reason=f"{decision.reason}; {note}",
        n_candidates=decision.n_candidates if n_candidates is None else n_candidates,
    )
