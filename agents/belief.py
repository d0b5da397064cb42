"""The belief every agent decides on: segments, compositions, hypotheses and their grasps.

``agents.BeliefPipeline`` (and ``agents.build_belief`` over it) runs the paper's pipeline once
per step: over-segmentation and pair probabilities (a ``perception.Segmenter``), the distribution
over object compositions (``sampler.sample_compositions``), and a planned top-down grasp with its
utility for every object hypothesis that appears in any particle; this module holds the records
and the pieces it is made of. Several agents can then decide on the very same belief,
which is how the experiments record counterfactual decisions.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.grasp import MAX_SPREAD, Grasp, plan_grasp, plan_grasps
from agents.utility import Utility

if TYPE_CHECKING:  # for annotations only: importing perception costs ~1 s of numba set-up
    from perception import SegmentGraph
    from sampler import CompositionDistribution

_MIN_TRUTH_PIXELS = 12
"""Ground-truth objects with fewer visible valid pixels than this are not offered to the oracle."""

MISSING_MIN_EXISTENCE = 0.05
"""Existence probability from which an object outside h* counts as missing from it
(``Belief.missing_graspable``): one particle in twenty holds it."""

_ABOVE_TABLE = 0.005
"""Points lower than this above the table are the table itself (metres)."""


@dataclass(frozen=True)
class Hypothesis:
    """One object hypothesis with its planned grasp.

    Attributes:
        segments: The segment ids forming the object (empty for a ground-truth object).
        probability: Existence probability: total weight of the particles containing exactly
            this object (1 for a ground-truth object).
        grasp: The planned top-down grasp.
        success: U: the grasp's success probability if the object exists (0 if invalid).
        object_id: The true object's index for a ground-truth hypothesis, else -1.
    """

    segments: frozenset[int]
    probability: float
    grasp: Grasp
    success: float
    object_id: int = -1

    @property
    def expected_utility(self) -> float:
        """Eq. 3's sum over compositions for this grasp: P(object exists) * U."""
        return self.probability * self.success


@dataclass(frozen=True)
class Frame:
    """The observation a belief was built from.

    Attributes:
        rgb: (H, W, 3) uint8 colour image.
        depth: (H, W) depth in metres, 0 invalid, with pixels on known fixtures set to 0.
        camera: The camera dict (``ARCHITECTURE.md``).
        obstacles: (j, 3) points on the known fixtures' surfaces, or ``None``.
    """

    rgb: np.ndarray
    depth: np.ndarray
    camera: Mapping[str, Any]
    obstacles: np.ndarray | None


class LazyTruth(Sequence[Hypothesis]):
    """The oracle's ground-truth hypotheses, planned on first access and kept.

    Args:
        plan: Returns the hypotheses (called at most once).
        timings: The belief's timings dict; the planning time is added as ``truth``.
    """

    def __init__(self, plan: Callable[[], tuple[Hypothesis, ...]], timings: dict[str, float]):
        self._plan: Callable[[], tuple[Hypothesis, ...]] | None = plan
        self._timings = timings
        self._items: tuple[Hypothesis, ...] = ()

    def _resolved(self) -> tuple[Hypothesis, ...]:
        if self._plan is not None:
            t0 = time.perf_counter()
            self._items, self._plan = self._plan(), None
            self._timings["truth"] = time.perf_counter() - t0
        return self._items

    @property
    def planned(self) -> bool:
        """Whether the hypotheses have been planned yet."""
        return self._plan is None

    def __getitem__(self, i):  # type: ignore[override]
        return self._resolved()[i]

    def __len__(self) -> int:
        return len(self._resolved())

    def __iter__(self) -> Iterator[Hypothesis]:
        return iter(self._resolved())

    def __eq__(self, other: object) -> bool:
        if isinstance(other, LazyTruth):
            other = other._resolved()
        return isinstance(other, tuple) and self._resolved() == other

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"LazyTruth({self._resolved()!r})" if self.planned else "LazyTruth(<not planned>)"


@dataclass(frozen=True)
class Belief:
    """What an agent knows at one decision.

    Attributes:
        graph: The perception stage's ``SegmentGraph``.
        distribution: The sampler's ``CompositionDistribution``.
        hypotheses: Every object hypothesis found in any particle, by existence probability
            (descending; ties by sorted segment ids).
        index: Maps a hypothesis' segment set to its position in ``hypotheses``.
        most_likely: Indices into ``hypotheses`` of the objects of the most probable composition.
        truth: Ground-truth objects for the oracle (``None`` when ``info`` had no segmentation);
            from a pipeline a :class:`LazyTruth`, planned the first time it is read, so agents
            that never look at the truth do not pay for it.
        seed: The seed the belief was built with.
        timings: Seconds spent per stage (``perception``, ``sampler``, ``planning``; ``truth``
            once the truth has been planned).
        frame: What the sensor gave, after the known fixtures were cut from the depth
            (:class:`Frame`), for agents that decide on the image itself.
    """

    graph: SegmentGraph
    distribution: CompositionDistribution
    hypotheses: tuple[Hypothesis, ...]
    index: Mapping[frozenset[int], int]
    most_likely: tuple[int, ...]
    truth: Sequence[Hypothesis] | None
    seed: int
    timings: dict[str, float] = field(default_factory=dict)
    frame: Frame | None = None

    def missing_graspable(self, min_existence: float = MISSING_MIN_EXISTENCE) -> list[int]:
        """The paper's mechanism: graspable objects that h* does not contain.

        Indices into ``hypotheses`` of the objects with a valid grasp and existence probability
        at least ``min_existence`` that are not objects of the most likely composition h* (the
        paper: h* "was often missing graspable objects that were part of other object
        compositions"), in ``hypotheses`` order.

        Raises:
            ValueError: If ``min_existence`` is outside [0, 1].
        """
        if not 0.0 <= min_existence <= 1.0:
            raise ValueError(f"min_existence={min_existence} is outside [0, 1]")
        hstar = set(self.most_likely)
        return [
            i
            for i, h in enumerate(self.hypotheses)
            if i not in hstar and h.grasp.valid and h.probability >= min_existence
        ]

    def particle_objects(self, k: int) -> list[int]:
        """Indices into ``hypotheses`` of the objects of particle ``k``."""
        labels = self.distribution.labels[k]
        return [self.index[obj] for obj in _objects_of(labels)]


def _objects_of(labels: np.ndarray) -> list[frozenset[int]]:
    """The objects of one composition given canonical per-segment labels."""
    objects: dict[int, list[int]] = {}
    for seg, lab in enumerate(np.asarray(labels).tolist()):
        objects.setdefault(lab, []).append(seg)
    return [frozenset(v) for _, v in sorted(objects.items())]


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


_FIXTURE_MARGIN = 0.008
"""Points this close to a fixture (metres) belong to it: the Kinect model's noise (~1.5 mm at
0.9 m) and its 1-2 px smoothing ramp (~3 mm) around the walls' edges, with room to spare."""


def _fixture_boxes(
    fixtures: Mapping[str, Any],
) -> Iterator[tuple[np.ndarray, np.ndarray, float, float]]:
    """Each fixture box as (centre (3,), full size (3,), cos yaw, sin yaw)."""
    for centre, size, yaw in zip(
        np.asarray(fixtures["centre"], float),
        np.asarray(fixtures["size"], float),
        np.asarray(fixtures["yaw"], float),
        strict=True,
    ):
        yield centre, size, np.cos(yaw), np.sin(yaw)


def _to_box(d: np.ndarray, c: float, s: float) -> np.ndarray:
    """Offsets from a box's centre (..., 3), table frame -> the box's frame (yaw about z)."""
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2]], -1)


def _from_box(local: np.ndarray, c: float, s: float) -> np.ndarray:
    """Points (m, 3) in a box's frame -> offsets in the table frame (inverse of :func:`_to_box`)."""
    return np.c_[c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]]


def fixture_points(
    depth: np.ndarray, info: Mapping[str, Any], margin: float = _FIXTURE_MARGIN
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels and points of the depth image that lie on known fixtures (``info["fixtures"]``).

    Args:
        depth: (H, W) depth in metres, 0 invalid.
        info: The step's info with ``camera`` and optionally ``fixtures`` (boxes ``centre``
            (k, 3), ``size`` (k, 3) full extents, ``yaw`` (k,), table frame).
        margin: Each box is grown by this much on every side, metres.

    Returns:
        (H, W) bool mask of the pixels inside a grown fixture box, and their (m, 3) points.
    """
    fixtures = info.get("fixtures")
    if fixtures is None or len(fixtures["centre"]) == 0:
        return np.zeros(np.shape(depth), bool), np.zeros((0, 3))
    from perception import backproject

    cloud = backproject(depth, info["camera"]).astype(np.float64)
    inside = np.zeros(cloud.shape[:2], bool)
    for centre, size, c, s in _fixture_boxes(fixtures):
        local = _to_box(cloud - centre, c, s)
        with np.errstate(invalid="ignore"):
            inside |= np.all(np.abs(local) <= 0.5 * size + margin, axis=-1)
    return inside, cloud[inside]


FIXTURE_SPACING = 0.003
"""Fixture surfaces are sampled on a grid this fine (metres) for grasp planning: every point of a
face is within 2.1 mm of a sample, about the 2 mm voxel of the fingers' signed-distance fields
(``agents.hand``); at 2 mm planning in the bin took 4x as long as on an open pile."""


def fixture_surface(
    fixtures: Mapping[str, Any] | None, spacing: float = FIXTURE_SPACING
) -> np.ndarray:
    """Points (m, 3) on the top and the four sides of every fixture box, ``spacing`` apart.

    The fixtures are known geometry (``info["fixtures"]``: ``centre`` (k, 3), ``size`` (k, 3)
    full extents, ``yaw`` (k,), table frame), so a grasp is checked against the whole of each
    wall, not only the pixels the camera sees of it.
    """
    if fixtures is None or len(fixtures["centre"]) == 0:
        return np.zeros((0, 3))
    if not spacing > 0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    out = []
    for centre, size, c, s in _fixture_boxes(fixtures):
        half = 0.5 * size
        axes = [np.linspace(-h, h, max(2, int(np.ceil(2 * h / spacing)) + 1)) for h in half]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        on_face = np.isclose(np.abs(grid[:, :2]), half[:2]).any(axis=1) | np.isclose(
            grid[:, 2], half[2]
        )
        out.append(centre + _from_box(grid[on_face], c, s))
    return np.concatenate(out)
