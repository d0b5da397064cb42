"""Top-down grasp planning for an object hypothesis from its points.

After the paper's reference [24]: the grasp centre is the middle of the hypothesis' footprint on
the table, the hand rotates so that the fingers close across the footprint's minor axis, the
spread is the footprint's extent along the closing direction, and the height comes from the top
surface. The footprint is the minimum-area rectangle around the points projected on the table
(OpenCV's rotating calipers on the convex hull): for box-shaped bricks it gives the true sides,
where principal axes are undefined on square bricks. The paper labels a grasp valid when its
spread does not exceed 4 cm.

Which of the two closing lines (when both satisfy that rule), which hand orientation (finger 1
on either side) and which pre-close finger opening (:data:`OPENINGS`) is chosen by the hand's own
kinematics: the volume the Jaco's fingers sweep on the way down and while closing
(``agents.hand``) is checked against every point that is not the hypothesis, and the grasp with
the most clearance wins. When every such straight grasp would put a finger on something, the
hand is also tried turned about the grasp centre (:data:`TURNS`): its two fingers on one side
spread 86 mm across the closing line, and a small turn often takes one off a neighbour. The
clearance is a grasp attribute the success model uses; it never changes validity. Two things
do, because they make a grasp impossible rather than risky: an action outside
``BrickPile-v0``'s action bounds (``step`` would refuse it), and fingers that would run into a
fixture (the bin's walls do not give way as a neighbouring brick may).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from agents.hand import CLEARANCE_CAP, FingerPaths, finger_paths
from brickpile.interface import FINGER_OPEN, PRECLOSE_MAX, in_action_bounds

MAX_SPREAD = 0.04
"""The paper's validity rule: a grasp is valid when its spread does not exceed 4 cm."""

OPENINGS = (FINGER_OPEN, 0.5, 0.8)
"""Pre-close finger angles (rad) the planner tries, fully open first. With the Jaco's fingers at
0.15 / 0.5 / 0.8 rad the fingertips reach 97 / 76 / 54 mm beside the grasp centre and stop 28 /
9 / 0 mm above it (``envs.jaco.finger_hulls``), while the inner tips stay 31 mm or more from it at
0.8 rad: wider than half the largest valid spread (20 mm). Pre-closing keeps the fingers off
neighbours and bin walls that the open hand would land on; the clearance decides."""

TURNS = (0.2, -0.2, 0.4, -0.4)
"""Turns (rad) of the hand about the grasp centre, away from the closing line across the
footprint, that the planner tries when every straight candidate's fingers would touch a point
that is not the hypothesis. Measured with the oracle on 30 fresh piles seeded ``grasp-dev``
(``bench_grasps``, U unchanged; in the history of BENCHMARKS.md): 144 of 180 attempts moved a
brick without turns, 152 with these (149 with +-0.15 / 0.3 / 0.45, 153 trying them on every
grasp). On the ``grasp-targets`` piles, shifting the grasp centre 10 mm along the brick as well
turned obstructions into misses (151 of 180 against 162 with turns alone, trying them on every
grasp)."""

_TURN_MARGIN = 0.002
"""A turned candidate replaces a straight one only if its clearance is larger by more than this
(metres) beyond :data:`_CANDIDATE_MARGIN`: a turned hand closes on the brick's corners first."""

_TOP_PERCENTILE = 95.0
"""Top surface height = this percentile of the points' z (robust to depth noise spikes)."""

_BELOW_TOP = 0.015
"""Grasp centre this far below the top surface (metres): about 4 mm above the bottom of a 19.2 mm
brick. BrickPile-v0's action z is where the closed fingertips meet, and they sweep down while
closing, so aiming low pinches the brick across its lower half. Tuned on pile grasps at the
highest true bricks (0.004: 0/16 succeeded; 0.012 / 0.015 / 0.017: 21 / 23 / 24 of 32)."""

_TILTED_FRACTION = 0.35
"""When the hypothesis' visible points span more height than the grasp's depth below the top
needs (a brick leaning on others shows its sloping face), the grasp centre goes no higher than
this fraction of that span above its lowest points (5th percentile), the rule BrickPile-v0's own
oracle uses for objects resting on others."""

_MIN_GRASP_Z = 0.004
"""Lowest grasp-centre height above the table (metres), the same floor BrickPile-v0's own oracle
grasps use (the fingertips dip ~2 mm below the centre while closing)."""

_MIN_POINTS = 12
"""Fewer points than this cannot support a footprint estimate: such a grasp is invalid."""

_CANDIDATE_MARGIN = 0.001
"""A candidate closing line or hand orientation replaces an earlier one only if its score is
larger by more than this (metres): ties keep the footprint's minor axis, in the orientation with
the smaller wrist turn (yaw in [-pi/2, pi/2))."""

FIXTURE_MARGIN = 0.006
"""The fingers' path must stay at least this far (metres) from fixtures for a grasp to be valid.
The grasp cycle closes within 3 mm and 3 degrees of the commanded pose (3 mm more at the 54-97
mm reach of the fingertips); measured in the bin layout (118 attempts of best-object and the
oracle at a 3 mm margin, walls from ``agents.fixtures.fixture_surface``): 11 of 25 grasps with 3-6
mm clearance to the walls ended "collided" (a fingertip on a wall), 5 of 93 with more."""

_NEAR = 0.16
"""Only scene points within this horizontal distance (metres) of the grasp centre can meet the
fingers (they reach at most 97 mm beside it, 0.115 m with the grid margin)."""


@dataclass(frozen=True)
class Grasp:
    """A planned top-down grasp.

    Attributes:
        action: (4,) float ``[x, y, z, yaw]`` in the table frame (see ARCHITECTURE.md); the
            hand takes the yaw exactly (finger 1 on the +(cos yaw, sin yaw) side).
        spread: Footprint extent along the closing direction (metres).
        length: Footprint extent across the closing direction (metres).
        top: Top-surface height above the table (metres).
        n_points: Number of points the plan used.
        obstruction: How deep (metres) the deepest point that is not the hypothesis lies inside
            the fingers' path (descent and closing); 0 when the path is clear.
        tilt: Angle (radians) between the hypothesis' mean surface normal and the vertical.
        valid: Whether the paper's rule holds (spread <= max spread) and the plan is well-posed:
            enough points, ``in_bounds``, and fingers clear of fixtures.
        clearance: Signed distance (metres, within +-:data:`agents.hand.CLEARANCE_CAP`) from
            the fingers' path to the nearest point that is not the hypothesis (other segments
            and extra obstacles); negative: a finger would touch it.
        self_clearance: Signed distance from the descending fingers to the hypothesis' own
            points; negative: a finger would land on the object instead of beside it.
        opening: Pre-close finger angle (rad) the plan assumes (``command`` sends it).
        in_bounds: Whether ``action`` lies inside ``BrickPile-v0``'s action bounds
            (:data:`brickpile.interface.ACTION_LOW` .. ``ACTION_HIGH``); a grasp outside them is not
            valid (``step`` would refuse it).
        fixture_clearance: Signed distance from the fingers' path to the ``obstacles`` alone
            (fixtures such as the bin's walls, which do not give way); a grasp whose fingers
            would pass nearer than :data:`FIXTURE_MARGIN` to one is not valid.
        landing: Signed distance from the descending (pre-close) fingers to the points that are
            not the hypothesis, outside the object's sides; negative: a finger would come down
            on a neighbour rather than push it aside while closing.
        blocked: How many points that are not the hypothesis lie inside the fingers' path
            (0 when ``clearance`` >= 0): a sliver of a neighbour or a whole one.
        blocked_height: Height (metres) of the highest of those points above the grasp centre
            (0 when none).
        turn: Angle (rad) the hand is turned from the closing line across the footprint
            (one of :data:`TURNS`, or 0 for a straight grasp).
    """

    action: np.ndarray
    spread: float
    length: float
    top: float
    n_points: int
    obstruction: float
    tilt: float
    valid: bool
    clearance: float = CLEARANCE_CAP
    self_clearance: float = CLEARANCE_CAP
    opening: float = FINGER_OPEN
    in_bounds: bool = True
    fixture_clearance: float = CLEARANCE_CAP
    landing: float = CLEARANCE_CAP
    blocked: int = 0
    blocked_height: float = 0.0
    turn: float = 0.0

    @property
    def command(self) -> np.ndarray:
        """(5,) ``[x, y, z, yaw, opening]``: the action with its pre-close opening, what the
        agents send to ``BrickPile-v0`` (a 4-entry ``action`` would use the env's ``preclose``
        instead of the opening this grasp was planned with)."""
        return np.r_[self.action, self.opening]

    def raw(self) -> np.ndarray:
        """The attributes :func:`grasp_features` takes, in :data:`RAW_NAMES` order (float64)."""
        return np.array([getattr(self, name) for name in RAW_NAMES], dtype=np.float64)

    def features(self) -> np.ndarray:
        """Features for the grasp-success model, in :data:`FEATURE_NAMES` order."""
        return grasp_features(self.raw()[None])[0]


RAW_NAMES = (
    "spread",
    "length",
    "top",
    "n_points",
    "clearance",
    "self_clearance",
    "tilt",
    "landing",
    "blocked",
    "blocked_height",
    "opening",
    "turn",
)
"""The grasp attributes the success model's features are computed from (:meth:`Grasp.raw`)."""


FEATURE_NAMES = (
    "spread",
    "length",
    "top",
    "log_points",
    "obstruction",
    "tilt",
    "clearance",
    "self_blocked",
    "obstruction_x_top",
    "obstruction_sq",
    "clearance_x_spread",
    "top_sq",
    "clearance_x_top",
    "obstruction_x_spread",
    "landing_obstruction",
    "log_blocked",
    "blocked_height",
    "log_blocked_sq",
    "log_blocked_x_obstruction",
    "opening",
    "opening_x_obstruction",
    "opening_x_log_blocked",
    "turn",
    "turn_x_length",
)
"""Features of :meth:`Grasp.features` (:func:`grasp_features`): ``obstruction`` =
max(0, -clearance) and ``self_blocked`` = min(0, self_clearance) let a linear model treat
blocked and clear paths differently; the products are the interactions a second-order logistic
model weighted most on held-out grasp attempts (``experiments.train.utility``). The last eight tell
obstructed grasps apart, which the counterfactual attempts (every valid true object tried from
one state) showed matter for ranking: ``landing_obstruction`` = max(0, -landing) (a finger
coming down on a neighbour), ``log_blocked`` = log(1 + blocked) (how much of a neighbour is in
the path), the blocking points' height and the pre-close opening, with their products (the
ablation ``experiments.train.utility`` reports, without them, is in BENCHMARKS.md).
``turn`` = |turn| and its product with the object's length let U price a hand turned off the
closing line (:data:`TURNS`), which closes on the brick's corners first."""


def grasp_features(raw: np.ndarray) -> np.ndarray:
    """Model features (k, len(FEATURE_NAMES)) from raw grasp attributes (k, 12) in
    :data:`RAW_NAMES` order: spread, length, top, n_points, clearance, self_clearance, tilt,
    landing, blocked, blocked_height, opening, turn (metres, counts, radians)."""
    raw = np.asarray(raw, dtype=np.float64)
    if raw.ndim != 2 or raw.shape[1] < len(RAW_NAMES):
        raise ValueError(f"raw grasp attributes must be (k, {len(RAW_NAMES)}), got {raw.shape}")
    spread, length, top, n_points, clearance, self_clearance, tilt = raw[:, :7].T
    landing, blocked, blocked_height, opening, turn = raw[:, 7 : len(RAW_NAMES)].T
    obstruction = np.maximum(0.0, -clearance)
    log_blocked = np.log1p(blocked)
    return np.stack(
        [
            spread,
            length,
            top,
            np.log1p(n_points),
            obstruction,
            tilt,
            clearance,
            np.minimum(self_clearance, 0.0),
            obstruction * top,
            obstruction**2,
            clearance * spread,
            top**2,
            clearance * top,
            obstruction * spread,
            np.maximum(0.0, -landing),
            log_blocked,
            blocked_height,
            log_blocked**2,
            log_blocked * obstruction,
            opening,
            opening * obstruction,
            opening * log_blocked,
            np.abs(turn),
            np.abs(turn) * length,
        ],
        axis=1,
    )


def _as_points(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (m, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points contain NaN or inf; drop invalid pixels first")
    return pts


def _footprint(xy: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Minimum-area rectangle of 2-D points: centre, spread, length, closing yaw."""
    (cx, cy), (w, h), angle_deg = cv2.minAreaRect(xy.astype(np.float32))
    theta = np.deg2rad(angle_deg)  # direction of the side of length w
    if w <= h:
        spread, length, yaw = float(w), float(h), float(theta)
    else:
        spread, length, yaw = float(h), float(w), float(theta + np.pi / 2.0)
    yaw = (yaw + np.pi / 2.0) % np.pi - np.pi / 2.0  # the orientation with the smaller wrist turn
    return np.array([cx, cy], dtype=np.float64), spread, length, yaw


def _wrap(yaw: float) -> float:
    return float((yaw + np.pi) % (2.0 * np.pi) - np.pi)


def _openings(opening: float | Sequence[float] | None) -> tuple[float, ...]:
    if opening is None:
        return OPENINGS
    values = (opening,) if np.isscalar(opening) else tuple(opening)
    if not values:
        raise ValueError("opening: give a pre-close angle, a non-empty sequence of them, or None")
    out = tuple(float(v) for v in values)
    for v in out:
        if not FINGER_OPEN <= v <= PRECLOSE_MAX:
            raise ValueError(f"opening={v} is outside [{FINGER_OPEN}, {PRECLOSE_MAX}] rad")
    return out


class _Frame(NamedTuple):
    """What :func:`plan_grasp` reads off the hypothesis' points: the grasp centre ``[x, y,
    z]``, the top surface's height, and the closing lines ``(yaw, spread, length)`` it tries
    (the footprint's minor axis first)."""

    centre: np.ndarray
    top: float
    lines: tuple[tuple[float, float, float], ...]


class _Pose(NamedTuple):
    """One hand pose of a closing line: the action, the spread and length along / across its
    closing line, and the turn off that line."""

    action: np.ndarray
    spread: float
    length: float
    turn: float


class _Candidate(NamedTuple):
    """One pose and opening (an index into the :class:`agents.hand.FingerPaths`' sweeps)
    :func:`plan_grasp` weighs: fixture-free, its score (min of ``clear`` and ``own``), the
    clearances to other points, to the object itself and to fixtures."""

    pose: _Pose
    opening: int
    free: bool
    score: float
    clear: float
    own: float
    wall: float


def _frame(pts: np.ndarray, max_spread: float) -> _Frame:
    """The grasp centre, top and closing lines of a hypothesis' (m >= 3, 3) points."""
    centre, spread, length, yaw = _footprint(pts[:, :2])
    top, bottom = (
        float(v) for v in np.percentile(pts[:, 2], [_TOP_PERCENTILE, 100.0 - _TOP_PERCENTILE])
    )
    z = max(min(top - _BELOW_TOP, bottom + _TILTED_FRACTION * (top - bottom)), _MIN_GRASP_Z)
    lines = [(yaw, spread, length)]
    if length <= max_spread:
        lines.append((yaw + np.pi / 2.0, length, spread))
    return _Frame(np.array([centre[0], centre[1], z]), top, tuple(lines))


def _tilt(normal: np.ndarray | None) -> float:
    """Angle (rad) between a mean surface normal and the vertical (0 without one)."""
    if normal is None:
        return 0.0
    nz = float(np.clip(abs(np.asarray(normal, dtype=np.float64)[2]), 0.0, 1.0))
    return float(np.arccos(nz))


def _near(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The (checked) points within :data:`_NEAR` of the grasp centre horizontally."""
    return points[np.linalg.norm(points[:, :2] - centre[:2], axis=1) < _NEAR]


def _poses(frame: _Frame, turn: float) -> list[_Pose]:
    """Every closing line in both hand orientations (finger 1 on either side), turned by
    ``turn``: the candidates' order, minor axis and smaller wrist turn first."""
    x, y, z = frame.centre
    return [
        _Pose(np.array([x, y, z, _wrap(line_yaw + flip + turn)]), spread, length, turn)
        for line_yaw, spread, length in frame.lines
        for flip in (0.0, np.pi)
    ]


def _score(
    paths: FingerPaths,
    poses: list[_Pose],
    pts: np.ndarray,
    movable: np.ndarray,
    fixed: np.ndarray,
    losing: float | None = None,
) -> list[_Candidate]:
    """Every pose with every opening, in that order (openings innermost), with its
    clearances: one pass of the clearance kernel over the three point sets. Points between the
    object's sides meet only the descending fingers (see ``FingerSweep.min_clearance``); the
    object's own points are checked against the descent alone.

    With ``losing``, a candidate is of interest only if fixture-free with a score above it:
    the kernel may leave one as soon as it is not (its values are then minima over the points
    seen so far, no smaller than the exact ones, but the value that left it already makes it
    not fixture-free or scored no higher than ``losing``, so it loses as it would have).
    """
    stop = None
    if losing is not None:
        above = float(np.nextafter(losing, np.inf))  # a score below this is at most losing
        stop = [above, max(above, FIXTURE_MARGIN), above]
    out = paths.min_clearances(
        [movable, fixed, pts],
        poses[0].action[:3],
        [pose.action[3] for pose in poses],
        [pose.spread for pose in poses],
        sides=(True, True, False),
        stop_below=stop,
    )
    candidates = []
    for p, pose in enumerate(poses):
        for o in range(len(paths.sweeps)):
            near, wall, own = (float(v) for v in out[p, o])
            clear = min(near, wall)
            score = min(clear, own)
            candidates.append(_Candidate(pose, o, wall >= FIXTURE_MARGIN, score, clear, own, wall))
    return candidates


def _select(
    candidates: list[_Candidate], margin: float, best: _Candidate | None = None
) -> _Candidate:
    """The best of ``candidates`` (and ``best``, already chosen), taken in order: a
    fixture-free candidate beats one that is not, and one replaces the best so far only with a
    score larger by more than ``margin``."""
    for c in candidates:
        if (
            best is None
            or (c.free and not best.free)
            or (c.free == best.free and c.score > best.score + margin)
        ):
            best = c
    return best


def _check_turns(turns: Sequence[float]) -> tuple[float, ...]:
    out = tuple(float(t) for t in turns)
    for t in out:
        if not abs(t) <= np.pi / 4:
            raise ValueError(f"turn={t} is outside [-pi/4, pi/4] rad")
    return out


def plan_grasp(
    points: np.ndarray,
    *,
    normal: np.ndarray | None = None,
    others: np.ndarray | None = None,
    obstacles: np.ndarray | None = None,
    max_spread: float = MAX_SPREAD,
    opening: float | Sequence[float] | None = None,
    turns: Sequence[float] = TURNS,
) -> Grasp:
    """Plan a top-down grasp on one object hypothesis.

    The closing line crosses the footprint's minor axis; when the major axis also satisfies the
    spread rule, closing across it is a candidate too; each line is tried in both hand
    orientations (finger 1 on either side) and with each pre-close opening. The candidate whose
    finger path (from the hand model, :func:`agents.hand.finger_sweep`) keeps clear of the
    fixtures (``obstacles``) and, among those, keeps the largest clearance to everything that is
    not the hypothesis while its descending fingers miss the hypothesis itself, wins; near-ties
    (within 1 mm) keep the earlier candidate: the minor axis, the smaller wrist turn, the wider
    opening. When even the best of these would touch something, the same candidates turned by
    each of ``turns`` about the grasp centre are tried too; one replaces a straight grasp only
    with more than :data:`_TURN_MARGIN` more clearance.

    Args:
        points: (m, 3) table-frame points of the hypothesis (finite).
        normal: Optional mean unit surface normal of the hypothesis, for the tilt feature.
        others: Optional (k, 3) points of the rest of the scene.
        obstacles: Optional (j, 3) further points the fingers must avoid (e.g. fixtures).
        max_spread: Validity threshold on the spread (metres); the paper's 4 cm by default.
        opening: Pre-close finger angle (rad) the grasp will be executed with, a sequence of
            candidate angles, or ``None`` for :data:`OPENINGS`.
        turns: Hand turns (rad, each within +-pi/4) tried when every straight candidate is
            obstructed; ``()`` plans straight grasps only.

    Returns:
        The planned :class:`Grasp`.

    Raises:
        ValueError: If the points are malformed, ``max_spread`` is not positive, an opening
            is outside the fingers' range or a turn is outside +-pi/4.
    """
    if not max_spread > 0:
        raise ValueError(f"max_spread must be positive, got {max_spread}")
    return _plan(
        _as_points(points),
        normal=normal,
        others=np.zeros((0, 3)) if others is None else _as_points(others),
        obstacles=np.zeros((0, 3)) if obstacles is None else _as_points(obstacles),
        max_spread=max_spread,
        paths=finger_paths(_openings(opening)),
        turns=_check_turns(turns),
    )


def _plan(
    pts: np.ndarray,
    *,
    normal: np.ndarray | None,
    others: np.ndarray,
    obstacles: np.ndarray,
    max_spread: float,
    paths: FingerPaths,
    turns: tuple[float, ...],
) -> Grasp:
    """:func:`plan_grasp` on checked inputs: generate the candidates, score them, select."""
    n = len(pts)
    if n < 3:
        action = np.zeros(4) if n == 0 else np.r_[pts.mean(axis=0), 0.0]
        return Grasp(
            action=action,
            spread=np.inf,
            length=np.inf,
            top=float(action[2]),
            n_points=n,
            obstruction=0.0,
            tilt=0.0,
            valid=False,
            opening=paths.sweeps[0].opening,
            in_bounds=in_action_bounds(action),
        )
    frame = _frame(pts, max_spread)
    movable, fixed = _near(others, frame.centre), _near(obstacles, frame.centre)
    best = _select(_score(paths, _poses(frame, 0.0), pts, movable, fixed), _CANDIDATE_MARGIN)
    if best.clear < 0.0 and turns:  # every straight grasp would touch something: try turning
        margin = _CANDIDATE_MARGIN + _TURN_MARGIN
        turned = [pose for turn in turns for pose in _poses(frame, turn)]
        # A fixture-free best is replaced only by fixture-free candidates scoring above
        # best.score + margin, a bound that only rises as the selection goes on.
        losing = best.score + margin if best.free else None
        best = _select(_score(paths, turned, pts, movable, fixed, losing), margin, best)
    return _grasp(best, frame, movable, paths, n=n, tilt=_tilt(normal), max_spread=max_spread)


def _grasp(
    best: _Candidate,
    frame: _Frame,
    movable: np.ndarray,
    paths: FingerPaths,
    *,
    n: int,
    tilt: float,
    max_spread: float,
) -> Grasp:
    """The :class:`Grasp` of the chosen candidate."""
    pose = best.pose
    landing, blocked, blocked_height = paths.blocking(
        movable, pose.action, pose.spread, best.opening
    )
    in_bounds = in_action_bounds(pose.action)
    return Grasp(
        action=pose.action,
        spread=pose.spread,
        length=pose.length,
        top=frame.top,
        n_points=n,
        obstruction=max(0.0, -best.clear),
        tilt=tilt,
        valid=bool(pose.spread <= max_spread and n >= _MIN_POINTS and in_bounds and best.free),
        clearance=best.clear,
        self_clearance=best.own,
        opening=paths.sweeps[best.opening].opening,
        in_bounds=in_bounds,
        fixture_clearance=best.wall,
        landing=landing,
        blocked=blocked,
        blocked_height=blocked_height,
        turn=pose.turn,
    )


def plan_grasps(
    segment_points: Sequence[np.ndarray],
    hypotheses: Sequence[frozenset[int]],
    *,
    normals: np.ndarray | None = None,
    obstacles: np.ndarray | None = None,
    max_spread: float = MAX_SPREAD,
    opening: float | Sequence[float] | None = None,
    turns: Sequence[float] = TURNS,
) -> list[Grasp]:
    """Plan one grasp per hypothesis, each a set of segment ids of one scene.

    Args:
        segment_points: Per-segment (m_i, 3) table-frame points.
        hypotheses: Object hypotheses as sets of segment ids.
        normals: Optional (n, 3) per-segment unit normals; a hypothesis' normal is their
            point-count-weighted mean.
        obstacles: Optional (j, 3) further points every grasp's fingers must avoid.
        max_spread: Validity threshold on the spread (metres).
        opening: Pre-close finger angle(s) (rad) to plan with, as in :func:`plan_grasp`
            (``None``: :data:`OPENINGS`).
        turns: Hand turns tried on obstructed grasps, as in :func:`plan_grasp`.

    Returns:
        The grasps, in the order of ``hypotheses``.
    """
    if not max_spread > 0:
        raise ValueError(f"max_spread must be positive, got {max_spread}")
    n_seg = len(segment_points)
    pts = [_as_points(p) for p in segment_points]
    sizes = np.array([len(p) for p in pts], dtype=np.int64)
    owner = np.repeat(np.arange(n_seg), sizes)
    everything = np.concatenate(pts) if n_seg else np.zeros((0, 3))
    fixed = np.zeros((0, 3)) if obstacles is None else _as_points(obstacles)
    paths, turns = finger_paths(_openings(opening)), _check_turns(turns)
    grasps = []
    for hyp in hypotheses:
        ids = np.array(sorted(hyp), dtype=np.int64)
        if ids.size and (ids.min() < 0 or ids.max() >= n_seg):
            raise ValueError(f"hypothesis {sorted(hyp)} names a segment outside 0..{n_seg - 1}")
        mask = np.isin(owner, ids)
        normal = None
        if normals is not None and ids.size:
            weighted = (normals[ids] * sizes[ids, None]).sum(axis=0)
            norm = np.linalg.norm(weighted)
            normal = weighted / norm if norm > 0 else None
        grasp = _plan(
            everything[mask],
            normal=normal,
            others=everything[~mask],
            obstacles=fixed,
            max_spread=max_spread,
            paths=paths,
            turns=turns,
        )
        grasps.append(grasp)
    return grasps
