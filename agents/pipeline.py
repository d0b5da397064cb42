"""The belief pipeline: segmenter -> pair probabilities -> compositions -> planned grasps.

:class:`BeliefPipeline` holds every choice that shapes a belief -- the segmenter (a
``perception.Segmenter`` or a preset name), the sampler's settings, the utility U(h, a), a
temperature on the pair probabilities and the grasp validity threshold -- and builds the
:class:`~agents.belief.Belief` of one observation with :meth:`BeliefPipeline.build`. Episodes,
videos, the learning environment and the benchmarks all build their beliefs through one, so a
user's segmenter works everywhere at once::

    from agents import BeliefPipeline
    pipeline = BeliefPipeline(segmenter="osd", temperature=2.0)
    belief = pipeline.build(obs, info, seed=0)
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.belief import Belief, Frame, LazyTruth
from agents.fixtures import fixture_points, fixture_surface
from agents.grasp import MAX_SPREAD
from agents.planning import hypotheses_from, temper, truth_hypotheses
from agents.utility import Utility, load_grasp_model

if TYPE_CHECKING:  # importing perception or the sampler costs ~1 s of numba set-up
    from perception import PairModel, Segmenter
    from sampler import SamplerConfig


@dataclass(frozen=True)
class BeliefPipeline:
    """Everything that turns an observation into a belief.

    Attributes:
        segmenter: A ``perception.Segmenter``, or a name ``perception.make_segmenter`` resolves
            (a preset such as ``"sim"`` or ``"osd"``, ``"module:Attribute"``, an entry point);
            ``None``: the default preset ``"sim"``, resolved when first used.
        sampler: ``sampler.SamplerConfig`` of Algorithm 2 (``None``: the paper's settings).
        utility: U(h, a) of a planned grasp (``None``: the shipped grasp-success model).
        temperature: Temperature on the pair probabilities before sampling
            (:func:`agents.planning.temper`; 1 leaves the segmenter's output as it is).
        max_spread: Grasp validity threshold in metres (the paper's 4 cm).

    Raises:
        ValueError: For an unknown segmenter name, a temperature that is not a positive finite
            number, or a non-positive ``max_spread``.
    """

    segmenter: Segmenter | str | None = None
    sampler: SamplerConfig | None = None
    utility: Utility | None = None
    temperature: float = 1.0
    max_spread: float = MAX_SPREAD
    _resolved: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = self.temperature
        if isinstance(t, bool) or not isinstance(t, int | float) or not (np.isfinite(t) and t > 0):
            raise ValueError(f"temperature={t!r} must be a positive finite number")
        m = self.max_spread
        if isinstance(m, bool) or not isinstance(m, int | float) or not (np.isfinite(m) and m > 0):
            raise ValueError(f"max_spread={m!r} must be a positive number of metres")
        if self.segmenter is not None:
            self.perception  # noqa: B018  (resolve a name now: fail before any work)

    @property
    def perception(self) -> Segmenter:
        """The resolved segmenter."""
        if self._resolved is None:
            from perception.segmenters import make_segmenter

            object.__setattr__(self, "_resolved", make_segmenter(self.segmenter))
        return self._resolved

    @property
    def perception_name(self) -> str:
        """The segmenter's name as given (``"sim"`` when none was)."""
        if self.segmenter is None or isinstance(self.segmenter, str):
            return self.segmenter or "sim"
        name = getattr(self.segmenter, "name", None)
        return name if isinstance(name, str) else type(self.segmenter).__qualname__

    def describe(self) -> dict[str, Any]:
        """The resolved settings as JSON-ready values: what a run records of its beliefs."""
        from perception.segmenters import describe_segmenter
        from sampler import SamplerConfig

        spec = self.segmenter if isinstance(self.segmenter, str) else None
        return {
            "perception": describe_segmenter(self.perception, spec),
            "sampler": dataclasses.asdict(self.sampler or SamplerConfig()),
            "temperature": float(self.temperature),
            "max_spread": float(self.max_spread),
        }

    def observe(self, outcome: Any) -> None:
        """Nothing: each belief of a pipeline is of its own frame alone (``BeliefSource``)."""

    def segment(self, obs: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> tuple[Any, Frame]:
        """Perception alone: the checked, tempered segment graph and the frame it came from.

        Pixels on known fixtures (``info["fixtures"]``, the bin's walls) are made invalid first
        (:func:`agents.fixtures.fixture_points`); the fixtures' surfaces
        (:func:`agents.fixtures.fixture_surface`) become the frame's grasp obstacles.

        Raises:
            ValueError: If ``obs``/``info`` lack what perception needs, or the segmenter returns
                a malformed graph (naming the segmenter and the field).
        """
        from perception.segmenters import check_graph

        for key in ("rgb", "depth"):
            if key not in obs:
                raise ValueError(f"observation lacks {key!r}")
        if "camera" not in info:
            raise ValueError("info lacks 'camera' (intrinsics and cam_to_world)")
        depth = obs["depth"]
        on_fixture, _ = fixture_points(depth, info)
        walls = fixture_surface(info.get("fixtures"))
        if on_fixture.any():
            depth = np.where(on_fixture, 0.0, depth).astype(np.asarray(depth).dtype)
        graph = check_graph(
            self.perception(obs["rgb"], depth, info["camera"]),
            self.perception_name,
            tuple(np.shape(depth)[:2]),
        )
        if self.temperature != 1.0:
            graph = dataclasses.replace(graph, prob=temper(graph.prob, self.temperature))
        frame = Frame(obs["rgb"], depth, info["camera"], walls if len(walls) else None)
        return graph, frame

    def build(
        self, obs: Mapping[str, np.ndarray], info: Mapping[str, Any], seed: int = 0
    ) -> Belief:
        """Run perception, the sampler and grasp planning on one observation.

        Args:
            obs: Observation with ``rgb`` (H, W, 3) uint8 and ``depth`` (H, W) metres.
            info: The step's info; needs ``camera``. ``segmentation`` (ground truth) is used
                only for the oracle's truth hypotheses, planned lazily when an agent reads
                ``belief.truth``.
            seed: Seed of the sampler's random numbers.

        Raises:
            ValueError: See :meth:`segment`.
        """
        t0 = time.perf_counter()
        graph, frame = self.segment(obs, info)
        return self.compose(graph, frame, info, seed, {"perception": time.perf_counter() - t0})

    def compose(
        self,
        graph: Any,
        frame: Frame,
        info: Mapping[str, Any],
        seed: int = 0,
        timings: Mapping[str, float] | None = None,
        reuse: Belief | None = None,
    ) -> Belief:
        """The sampler and grasp planning on a segment graph: the rest of :meth:`build`.

        ``build(obs, info, seed)`` is ``compose(*segment(obs, info), info, seed)``; a caller that
        changes the graph's pair probabilities in between (``agents.BeliefTracker``) gets the
        belief of the changed graph, planned and sampled exactly as a frame's own.

        Args:
            graph: A ``SegmentGraph`` (as :meth:`segment` returns it, or with other ``prob``).
            frame: The frame it was made from.
            info: The step's info (``segmentation``: the oracle's truth, planned lazily).
            seed: Seed of the sampler's random numbers.
            timings: Seconds of the stages before (kept in the belief's ``timings``).
            reuse: A belief of the same frame and patches (other pair probabilities): its
                planned objects are not planned again (``agents.planning.hypotheses_from``) and
                its truth is shared (``info`` is then not read).
        """
        from sampler import sample_compositions

        utility = load_grasp_model() if self.utility is None else self.utility
        t1 = time.perf_counter()
        dist = sample_compositions(
            graph.n_segments, graph.edges, graph.prob, config=self.sampler, seed=seed
        )
        t2 = time.perf_counter()
        obstacles = frame.obstacles if frame is not None else None
        hyps, index, most_likely = hypotheses_from(
            graph, dist, utility, max_spread=self.max_spread, obstacles=obstacles, reuse=reuse
        )
        t3 = time.perf_counter()
        timings = {**(timings or {}), "sampler": t2 - t1, "planning": t3 - t2}
        truth = None if reuse is None else reuse.truth
        if reuse is None and "segmentation" in info:
            spread = self.max_spread

            def plan_truth() -> tuple:
                planned = truth_hypotheses(
                    frame.depth, info, utility, max_spread=spread, obstacles=obstacles
                )
                return () if planned is None else planned

            truth = LazyTruth(plan_truth, timings)
        return Belief(graph, dist, hyps, index, most_likely, truth, int(seed), timings, frame)


def build_belief(
    obs: Mapping[str, np.ndarray],
    info: Mapping[str, Any],
    sampler_config: SamplerConfig | None = None,
    seed: int = 0,
    *,
    perception_model: PairModel | None = None,
    utility: Utility | None = None,
    max_spread: float = MAX_SPREAD,
    prob_temperature: float = 1.0,
) -> Belief:
    """Run perception, the sampler and grasp planning on one observation.

    The one-line convenience over :class:`agents.BeliefPipeline` with the default segmenter
    (``perception_model`` replaces its pair classifier); see :meth:`BeliefPipeline.build`.

    Args:
        obs: ``BrickPile-v0`` observation with ``rgb`` (H, W, 3) uint8 and ``depth`` (H, W).
        info: The step's info; needs ``camera`` (see :meth:`BeliefPipeline.build`).
        sampler_config: A ``sampler.SamplerConfig`` (``None``: the paper's settings).
        seed: Seed of the sampler's random numbers.
        perception_model: Patch-pair classifier (``None``: the shipped default).
        utility: U(h, a) (``None``: the shipped grasp-success model).
        max_spread: Grasp validity threshold in metres (the paper's 4 cm by default).
        prob_temperature: Temperature applied to the pair probabilities before sampling
            (:func:`temper`; 1 leaves the classifier's output as it is).

    Raises:
        ValueError: If ``obs`` or ``info`` lack what the pipeline needs.
    """
    segmenter = None
    if perception_model is not None:
        from perception.segmenters import DEFAULT_SEGMENTER, PRESETS

        segmenter = dataclasses.replace(PRESETS[DEFAULT_SEGMENTER], model=perception_model)
    pipeline = BeliefPipeline(
        segmenter=segmenter,
        sampler=sampler_config,
        utility=utility,
        temperature=prob_temperature,
        max_spread=max_spread,
    )
    return pipeline.build(obs, info, seed)
