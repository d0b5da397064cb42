"""What a push predicts on a belief: which patches each composition moves, and the expected best
grasp value after it (``best-grasp-push``'s valuation, :class:`PushValuer`).

A push (``brickpile.interface.push_v1``: start ``s``, grasp-centre height ``z``, direction
``u = (cos yaw, sin yaw)``, travel ``L``) is modelled on ``envs.push``'s measured finger
geometry, for every composition ``k`` of the belief's particles (:func:`push_moves`):

* The closed fingers sweep a corridor :data:`FINGER_HALF_WIDTH` either side of the travel
  line. A point ``h`` above ``z`` (``h`` > :data:`FINGERTIP`) is met when the grasp centre is
  :func:`front_reach` ``(h)`` short of it along ``u``. A patch or fixture point the fingers
  would come down on (within the front at the start, back to :data:`FINGER_TRAIL` behind the
  centre) makes the push *blocked*: no candidate. A push toward a wall is shortened to stop
  :data:`WALL_MARGIN` before its front would meet it (the env's guarded move would stop there,
  ``"collided"``).
* A patch the front meets after a travel ``tau`` (the first one, and any other it meets on
  the way) belongs to one object of ``k``: that object moves by the rest of the travel
  ``L - tau``, rigidly, along ``u``. So does every object resting on a moved one (a patch
  joined by a graph edge to a moved top surface, with points just above it:
  :data:`REST_HEIGHT`), and every object a moved one runs into: a patch ahead of it along
  ``u`` (the gap between their extents along ``u`` at least ``-TOUCH`` and less than the
  moved one's displacement) whose extent across ``u`` overlaps the moved one's by more than
  :data:`OVERLAP`; it moves by what is left of the displacement after the gap. An object
  stops :data:`WALL_MARGIN` short of a wall ahead of it (a fixture point within its extent
  across the push), and whatever pushed it stops behind it. (Bricks also turn, slip and climb;
  here they translate.)
* What the camera then sees is which patches moved and by how much. Compositions that predict
  the same moves cannot be told apart by the push; the others are ruled out: the posterior of
  the belief's particles on that observation, exact Bayes. This is the tracker's motion
  evidence taken as certain: P(c_ij) goes to 0 for every pair one moved and one not (no
  remaining composition joins them), to 1 for a pair inside a moved object that no remaining
  composition splits.
* After the push, every grasp pose's U(o, a) is recomputed on the moved geometry
  (``agents.poses._pairs`` with each patch's points and the poses over it translated: the
  clearances to the neighbours a push separated, to the walls a brick was pushed toward), with
  the same utility. The seeing utility's detector logit stays the current image's: the image
  after the push is not predicted.

The value of a push is the expected best grasp EU after seeing what moved,

    V(push) = sum over the classes C of compositions predicting the same moves of
              max over poses a of sum over k in C of w_k U_after,C(o_k(a), a),

``o_k(a)`` the object of ``k`` holding the patch under ``a``. A push that moves nothing is worth
the best EU now (one class, nothing moved).

Its *gain* over ``h`` grasps after it: what those grasps could take, each object once,

    C_h(EU) = sum over compositions k of w_k * (sum of the h largest values among the
              objects o of k, the value of o the largest EU of a pose over its patches),

after the push (each class with its posterior EU_C) less now: ``sum over C of C_h(EU_C) over
C's compositions - C_h(EU)``. A push that makes one brick easier to grasp gains that once; one
that frees several gains each. Reads the belief only.

Two settings give ``best-grasp-push``'s grasping sequence (``valuation="sequence"``):

* ``retry``: a grasp that fails leaves its object to be tried again, so the moves, not the
  objects, are what the budget counts. ``R_h`` spends ``h`` moves on the objects of each
  composition best value first, each object worth its value ``v`` per move until it is taken
  (``1 / v`` moves on average, the last one the moves left allow counted in part):

      R_h = sum over k of w_k * sum over objects i of k (values v_1 >= v_2 >= ...) of
            min(1, max(0, (h - sum over j < i of 1 / v_j) * v_i)).

  With more moves than the objects need, a push that spends one costs nothing; with the
  budget binding, it costs the rate of the last object the moves reach.
* ``geometry=False``: the grasps after a push valued with every U(o, a) as now, only the
  posterior of each outcome changed: what the push tells, not where it puts the bricks (the
  prediction of the moved geometry credits a push with every brick it frees from a neighbour,
  though the grasps it replaces free the same bricks one neighbour at a time).

``floor``: object values below it count 0 (an agent that stops below ``min_value`` takes none
of them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.belief import Belief, _objects_of
from agents.poses import (
    STEEP_NORMAL_Z,
    PoseCandidates,
    PoseUtility,
    _pairs,
    _segment_arrays,
    check_values,
    pose_pairs,
)

FINGERTIP = 0.003
"""The closed fingertips' lowest point above the grasp centre, m (``envs.push``)."""
FRONT_HEIGHTS = np.array([0.003, 0.005, 0.010, 0.020, 0.030])
FRONT_REACH = np.array([0.004, 0.006, 0.010, 0.016, 0.022])
"""How far ahead of the grasp centre (m) the closed fingers' front reaches at these heights
above it (m): ``envs.push``'s measurements on the Jaco meshes (6 mm at 5 mm, 10 at 10, 16 at
20, 22 at 30), the first entry extrapolated; held constant beyond the ends."""
FINGER_HALF_WIDTH = 0.028
"""Half the front's width across the travel, m: fingers 2 and 3 lead, 25-30 mm to either side
(``envs.push``)."""
FINGER_TRAIL = 0.01
"""How far behind the grasp centre (m) the descending fingers reach (finger 1 trails; an
assumption, not measured): a point there under the fingertips blocks the descent."""
REST_HEIGHT = 0.01
REST_NEAR = 0.006
REST_STRIDE = 4
"""A patch rests on a top surface (a patch no steeper than ``agents.poses.STEEP_NORMAL_Z``)
it is joined to by a graph edge when one of its points lies within REST_NEAR (m) of one of
that surface's horizontally and more than REST_HEIGHT (m) above it (a 2x4 brick is 19.2 mm
tall): it moves when that one moves. Every REST_STRIDE-th point of each patch is compared."""
TOUCH = 0.008
"""Two patches whose extents along the push overlap by at most this (m) are one ahead of the
other (the sensor's edge noise at a shared boundary)."""
OVERLAP = 0.005
"""A moved patch runs into a patch ahead of it when their extents across the push overlap by
more than this (m)."""
WALL_MARGIN = 0.005
"""A push toward a wall stops this far (m) short of it (:func:`short_of_walls`)."""
SAME_MOVE = 1e-4
"""Two compositions predict the same observation when every patch's displacement agrees to
this (m): the camera cannot tell 0.1 mm apart."""


def front_reach(h: np.ndarray) -> np.ndarray:
    """How far ahead of the grasp centre (m) the closed fingers meet a point ``h`` m above it
    (:data:`FRONT_HEIGHTS` / :data:`FRONT_REACH`, interpolated)."""
    return np.interp(h, FRONT_HEIGHTS, FRONT_REACH)


@dataclass(frozen=True)
class Compositions:
    """The belief's distinct particles.

    Attributes:
        labels: (K, n) each distinct particle's per-patch labels.
        weights: (K,) their summed weights.
        objects: (K, n) index into ``belief.hypotheses`` of the object holding each patch.
    """

    labels: np.ndarray
    weights: np.ndarray
    objects: np.ndarray


def compositions(belief: Belief) -> Compositions:
    """The distinct particles of ``belief`` with their summed weights and objects."""
    dist = belief.distribution
    n = int(belief.graph.n_segments)
    labels = np.asarray(dist.labels, dtype=np.int64).reshape(-1, n)
    uniq, inverse = np.unique(labels, axis=0, return_inverse=True)
    weights = np.bincount(
        inverse.ravel(), weights=np.asarray(dist.weights, np.float64), minlength=len(uniq)
    )
    objects = np.full(uniq.shape, -1, dtype=np.int64)
    for k, row in enumerate(uniq):
        for obj in _objects_of(row):
            objects[k, sorted(obj)] = belief.index[obj]
    return Compositions(uniq, weights, objects)


@dataclass(frozen=True)
class Scene:
    """The belief's geometry a push reads: patch points and owners, fixture points, which
    patch rests on which (``rest_top[i]`` on ``rest_base[i]``, :data:`REST_HEIGHT`) and the
    graph's edges."""

    points: np.ndarray
    owner: np.ndarray
    fixed: np.ndarray
    rest_top: np.ndarray
    rest_base: np.ndarray
    edges: np.ndarray


def scene_of(belief: Belief) -> Scene:
    """The :class:`Scene` of ``belief``."""
    every, owner, fixed = _segment_arrays(belief)
    edges = np.asarray(belief.graph.edges, dtype=np.int64).reshape(-1, 2)
    normals = np.asarray(belief.graph.normals, dtype=np.float64).reshape(-1, 3)
    flat = np.abs(normals[:, 2]) >= STEEP_NORMAL_Z
    points = [every[owner == s][::REST_STRIDE] for s in range(int(belief.graph.n_segments))]
    top, base = [], []
    for i, j in edges.tolist():
        for a, b in ((i, j), (j, i)):
            if flat[b] and _above(points[a], points[b]):
                top.append(a)
                base.append(b)
    return Scene(every, owner, fixed, np.array(top, np.int64), np.array(base, np.int64), edges)


def _above(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether some point of ``a`` lies within :data:`REST_NEAR` of a point of ``b``
    horizontally and more than :data:`REST_HEIGHT` above it."""
    if not len(a) or not len(b):
        return False
    near = np.sum((a[:, None, :2] - b[None, :, :2]) ** 2, axis=-1) < REST_NEAR**2
    return bool(np.any(near & (a[:, None, 2] - b[None, :, 2] > REST_HEIGHT)))


def _frame(points: np.ndarray, action: np.ndarray):
    """Along ``u``, across it, and height above the push's z of ``points``; which lie in the
    fingers' corridor above the fingertips, and the travel at which the front meets them."""
    x, y, z, yaw = (float(v) for v in action[1:5])
    u = np.array([np.cos(yaw), np.sin(yaw)])
    rel = points[:, :2] - (x, y)
    t = rel @ u
    c = rel @ np.array([-u[1], u[0]])
    h = points[:, 2] - z
    inside = (np.abs(c) <= FINGER_HALF_WIDTH) & (h > FINGERTIP)
    return t, c, inside, t - front_reach(h)


def short_of_walls(scene: Scene, action: np.ndarray) -> np.ndarray | None:
    """``action`` with its travel shortened so that the fingers' front stops
    :data:`WALL_MARGIN` short of the first fixture point it would meet (the env's guarded move
    would stop there as ``"collided"``), or None when that leaves no travel."""
    if not len(scene.fixed):
        return action
    tf, _, inside_f, tau_f = _frame(scene.fixed, action)
    limit = float(np.min(tau_f[inside_f & (tf > -FINGER_TRAIL)], initial=np.inf)) - WALL_MARGIN
    if limit >= action[6]:
        return action
    if not limit > 0:
        return None
    out = np.array(action, dtype=np.float64)
    out[6] = limit
    return out


def push_moves(scene: Scene, comps: Compositions, action: np.ndarray) -> np.ndarray | None:
    """(K, n) how far (m) each patch moves along the push under each composition (module
    docstring), or None when the push is blocked (the fingers would come down on a patch or a
    fixture)."""
    length = float(action[6])
    t, c, inside, tau = _frame(scene.points, action)
    if np.any(inside & (tau < 0) & (t > -FINGER_TRAIL)):
        return None
    if len(scene.fixed):
        tf, _, inside_f, tau_f = _frame(scene.fixed, action)
        ahead = inside_f & (tf > -FINGER_TRAIL)
        length = min(length, float(np.min(tau_f[ahead], initial=np.inf)))
        if not length > 0:
            return None
    k, n = comps.labels.shape
    disp = np.zeros((k, n))
    hit = inside & (tau <= length)
    if not hit.any():
        return disp
    direct = np.zeros(n)  # the rest of the travel after the front meets each patch
    np.maximum.at(direct, scene.owner[hit], length - tau[hit])
    lab = comps.labels
    extents = _extents(scene, t, c, n)
    a, b, gap = _ahead(extents, n, length)
    rows = np.broadcast_to(np.arange(k)[:, None], lab.shape)
    for _ in range(n + 1):
        reach = np.maximum(disp, direct[None, :])
        if len(scene.rest_top):
            np.maximum.at(reach.T, scene.rest_top, disp.T[scene.rest_base])
        if len(a):
            left = disp[:, a] - gap
            np.maximum.at(reach.T, b, np.where(disp[:, a] > 0, np.maximum(left, 0.0), 0.0).T)
        rigid = np.zeros((k, n))
        np.maximum.at(rigid, (rows, lab), reach)
        moved = rigid[rows, lab]
        if np.array_equal(moved, disp):
            break
        disp = moved
    if len(scene.fixed):
        disp = _stopped_by_walls(disp, lab, rows, _wall_room(scene, action, extents), a, b, gap)
    return disp


def _stopped_by_walls(disp, lab, rows, room, a, b, gap) -> np.ndarray:
    """``disp`` with every object stopped where one of its patches reaches a wall (``room``,
    (n,) m) and every object that pushed it stopped behind it (its gap further back)."""
    n = disp.shape[1]
    for _ in range(n + 1):
        cap = np.minimum(disp, room[None, :])
        if len(a):
            pushing = disp[:, a] > gap
            np.minimum.at(cap.T, a, np.where(pushing, disp[:, b] + gap, np.inf).T)
        rigid = np.full(disp.shape, np.inf)
        np.minimum.at(rigid, (rows, lab), cap)
        stopped = rigid[rows, lab]
        if np.array_equal(stopped, disp):
            break
        disp = stopped
    return disp


def _extents(scene: Scene, t: np.ndarray, c: np.ndarray, n: int) -> tuple[np.ndarray, ...]:
    """Each patch's extent along the push (``t_lo``, ``t_hi``) and across it (``c_lo``,
    ``c_hi``), m; inf / -inf for a patch without points."""
    t_lo, t_hi = np.full(n, np.inf), np.full(n, -np.inf)
    c_lo, c_hi = np.full(n, np.inf), np.full(n, -np.inf)
    np.minimum.at(t_lo, scene.owner, t)
    np.maximum.at(t_hi, scene.owner, t)
    np.minimum.at(c_lo, scene.owner, c)
    np.maximum.at(c_hi, scene.owner, c)
    return t_lo, t_hi, c_lo, c_hi


def _wall_room(scene: Scene, action: np.ndarray, extents: tuple[np.ndarray, ...]) -> np.ndarray:
    """(n,) how far (m) each patch can move along the push before it comes :data:`WALL_MARGIN`
    short of a fixture point ahead of it across its extent (inf when none is)."""
    t_lo, t_hi, c_lo, c_hi = extents
    tf, cf, _, _ = _frame(scene.fixed, action)
    across = (cf[None, :] >= c_lo[:, None]) & (cf[None, :] <= c_hi[:, None])
    ahead = across & (tf[None, :] >= t_hi[:, None] - TOUCH)
    free = np.where(ahead, tf[None, :] - t_hi[:, None], np.inf).min(axis=1, initial=np.inf)
    return np.maximum(free - WALL_MARGIN, 0.0)


def _ahead(extents: tuple[np.ndarray, ...], n: int, length: float):
    """Patch pairs ``a -> b`` where a moved ``a`` runs into ``b`` (module docstring), with the
    gap between them (m, at least 0)."""
    t_lo, t_hi, c_lo, c_hi = extents
    gap = t_lo[None, :] - t_hi[:, None]
    overlap = np.minimum(c_hi[:, None], c_hi[None, :]) - np.maximum(c_lo[:, None], c_lo[None, :])
    ok = (overlap > OVERLAP) & (gap >= -TOUCH) & (gap < length) & ~np.eye(n, dtype=bool)
    a, b = np.nonzero(ok)
    return a, b, np.maximum(gap[a, b], 0.0)


def move_classes(disp: np.ndarray) -> list[np.ndarray]:
    """The compositions (row indices of ``disp``) predicting the same moves
    (:data:`SAME_MOVE`), in order of their first member."""
    key = np.round(disp / SAME_MOVE).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    return [np.flatnonzero(inverse == j) for j in np.argsort(first, kind="stable")]


@dataclass(frozen=True)
class PushValue:
    """A push's prediction: ``value`` (the expected best grasp EU after it), ``gain`` (how
    much it raises what the next grasps can take: :meth:`PushValuer.value`), ``moved`` (the
    expected number of patches it moves), ``classes`` (how many observations it can give),
    ``action`` (the push valued: the one asked for, its travel shortened at a wall), ``after``
    (``C_h`` after it: what the grasps after it can take, summed over its outcomes),
    ``travel`` (the expected sum over the patches of how far each moves, m)."""

    value: float
    gain: float
    moved: float
    classes: int
    action: np.ndarray
    after: float = 0.0
    travel: float = 0.0


class PushValuer:
    """Values grasps now and pushes on one belief (module docstring).

    Args:
        belief: The belief.
        candidates: Its grasp candidates (``agents.poses.pose_candidates``).
        utility: U(o, a), as ``agents.poses.pose_values`` takes it.
        max_spread: The hand's limit (m) in the validity rule.
    """

    def __init__(
        self,
        belief: Belief,
        candidates: PoseCandidates,
        utility: PoseUtility,
        max_spread: float,
    ) -> None:
        self.belief, self.candidates, self.utility = belief, candidates, utility
        self.max_spread = max_spread
        self.comps = compositions(belief)
        self.scene = scene_of(belief)
        n_hyp = len(belief.hypotheses)
        patch = candidates.patch[candidates.pose]
        obj = np.where(patch >= 0, self.comps.objects[:, np.maximum(patch, 0)], n_hyp)
        self._obj = np.where(obj < 0, n_hyp, obj)  # (K, k): column n_hyp holds U = 0
        self._now = self._dense(None)
        self.eu = self.expected(self._now, np.arange(len(self.comps.weights)))
        # (horizon, floor, retry) -> what the grasps could take now
        self._clearing_now: dict[tuple[int, float, bool], float] = {}

    def _dense(self, shift: np.ndarray | None) -> np.ndarray:
        """(k, H + 1) U(o, a) of every candidate on every hypothesis holding its patch (0
        elsewhere), on the scene moved by ``shift`` ((n, 2) m, None: as it is)."""
        if shift is None:  # best-grasp's pairs of this belief (kept for the last belief)
            pairs = pose_pairs(self.belief, self.candidates, max_spread=self.max_spread)
        else:
            pairs = _pairs(self.belief, self.candidates, self.max_spread, shift)
        name = getattr(self.utility, "__qualname__", type(self.utility).__qualname__)
        u = check_values(self.utility(pairs), len(pairs), name)
        dense = np.zeros((len(self.candidates), len(self.belief.hypotheses) + 1))
        dense[pairs.candidate, pairs.hypothesis] = u
        return dense

    def expected(self, dense: np.ndarray, members: np.ndarray) -> np.ndarray:
        """(k,) sum over the compositions ``members`` of w_k U(o_k(a), a) per candidate."""
        cols = np.arange(dense.shape[0])
        return self.comps.weights[members] @ dense[cols[None, :], self._obj[members]]

    def clearing(
        self,
        eu: np.ndarray,
        members: np.ndarray,
        horizon: int,
        floor: float = 0.0,
        retry: bool = False,
    ) -> float:
        """Sum over the compositions ``members`` of w_k times the sum of the ``horizon``
        largest object values of composition k, an object's value the largest ``eu`` of the
        candidates over its patches (0 when below ``floor``): what ``horizon`` grasps could
        take, each object once; ``retry``: ``R_horizon`` (module docstring), ``horizon`` moves
        spent on the objects best first until each is taken."""
        if horizon < 1 or not len(members):
            return 0.0
        obj = self._obj[members]
        best = np.zeros((len(members), len(self.belief.hypotheses) + 1))
        rows = np.broadcast_to(np.arange(len(members))[:, None], obj.shape)
        np.maximum.at(best, (rows, obj), np.broadcast_to(eu, obj.shape))
        best[:, -1] = 0.0  # candidates over no patch
        if floor > 0:
            best[best < floor] = 0.0
        ranked = -np.sort(-best, axis=1)
        if not retry:
            top = ranked[:, :horizon].sum(axis=1)
        else:
            top = retry_take(ranked, horizon)
        return float(self.comps.weights[members] @ top)

    def now(self, horizon: int, floor: float = 0.0, retry: bool = False) -> float:
        """What the grasps could take of the belief as it is (:meth:`clearing`), computed once
        per setting."""
        key = (int(horizon), float(floor), bool(retry))
        if key not in self._clearing_now:
            everyone = np.arange(len(self.comps.weights))
            self._clearing_now[key] = self.clearing(self.eu, everyone, horizon, floor, retry)
        return self._clearing_now[key]

    def value(
        self,
        action: np.ndarray,
        horizon: int = 1,
        *,
        geometry: bool = True,
        floor: float = 0.0,
        retry: bool = False,
    ) -> PushValue | None:
        """The :class:`PushValue` of ``action`` stopped short of the walls
        (:func:`short_of_walls`) with ``horizon`` grasps after it, or None when it is blocked
        (:func:`push_moves`). ``geometry``, ``floor`` and ``retry``: how the grasps after it
        and now are valued (module docstring)."""
        action = short_of_walls(self.scene, action)
        disp = None if action is None else push_moves(self.scene, self.comps, action)
        if disp is None:
            return None
        u = np.array([np.cos(action[4]), np.sin(action[4])])
        best, after = 0.0, 0.0
        classes = move_classes(disp)
        edges = self.scene.edges
        for members in classes:
            row = disp[members[0]]
            split = len(edges) and np.any((row[edges[:, 0]] > 0) != (row[edges[:, 1]] > 0))
            # A push that separates nothing changes no clearance between patches (only to the
            # walls, which are left out): U as now.
            moved_scene = split and geometry
            dense = self._dense(row[:, None] * u) if moved_scene else self._now
            eu = self.expected(dense, members)
            best += float(np.max(eu, initial=0.0))
            weight = float(self.comps.weights[members].sum())
            after += self.clearing(
                eu / weight if weight > 0 else eu, members, horizon, floor, retry
            )
        gain = after - self.now(horizon, floor, retry)
        moved = float(self.comps.weights @ np.count_nonzero(disp > 0, axis=1))
        travel = float(self.comps.weights @ disp.sum(axis=1))
        return PushValue(best, gain, moved, len(classes), action, after, travel)


def retry_take(ranked: np.ndarray, moves: int) -> np.ndarray:
    """(K,) what ``moves`` moves take of each row of object values ``ranked`` (each row in
    descending order), each object tried until taken: ``R_h``'s inner sum (module docstring).
    """
    worth = ranked > 0  # the zeros come last and take nothing
    cost = np.where(worth, 1.0 / np.where(worth, ranked, 1.0), 0.0)  # moves per object
    before = np.cumsum(cost, axis=1) - cost
    share = np.clip((moves - before) * ranked, 0.0, 1.0)
    return np.where(worth, share, 0.0).sum(axis=1)
