"""The belief every agent decides on: the records of one step's belief.

``agents.BeliefPipeline`` (and ``agents.build_belief`` over it) runs the paper's pipeline once
per step: over-segmentation and pair probabilities (a ``perception.Segmenter``), the distribution
over object compositions (``sampler.sample_compositions``), and a planned top-down grasp with its
utility for every object hypothesis that appears in any particle (:mod:`agents.planning`; known
fixtures: :mod:`agents.fixtures`). This module holds the records it makes: :class:`Hypothesis`,
:class:`Frame`, :class:`LazyTruth` and :class:`Belief`. Several agents can then decide on the very
same belief, which is how the experiments record counterfactual decisions.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.grasp import Grasp
from brickpile.deprecation import moved_names

if TYPE_CHECKING:  # for annotations only: importing perception costs ~1 s of numba set-up
    from perception import SegmentGraph
    from sampler import CompositionDistribution

MISSING_MIN_EXISTENCE = 0.05
"""Existence probability from which an object outside h* counts as missing from it
(``Belief.missing_graspable``): one particle in twenty holds it."""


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


__getattr__ = moved_names(
    "agents.belief",
    {
        **dict.fromkeys(("hypotheses_from", "truth_hypotheses", "temper"), "agents.planning"),
        **dict.fromkeys(
            ("fixture_points", "fixture_surface", "FIXTURE_SPACING"), "agents.fixtures"
        ),
    },
)
