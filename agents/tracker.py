"""Belief across the steps of an episode: frames before, what moved, and each grasp's outcome.

A :class:`BeliefTracker` is carried through one episode. It wraps a
:class:`~agents.pipeline.BeliefPipeline`, is fed every new observation with :meth:`build` and
what the robot itself knows of the last step -- the :class:`~agents.episode.Outcome` of its own
decision: the action, the grasped segments, the reward -- with :meth:`observe`. It never reads
``info["segmentation"]``, ``info["objects"]`` or any other simulator truth.

Each :meth:`build` returns a :class:`TrackedBelief`: the single-frame belief of the pipeline
(bit for bit what ``pipeline.build`` gives, so untracked agents and counterfactual columns are
unchanged) with the tracked belief as its ``tracked`` attribute, on which the tracked agents
(``best-object-tracked``, ``best-composition-tracked``) decide.

Evidence, per candidate connection (edge) of the current frame's segment graph:

* **Patch correspondence.** The camera is fixed, so a surface that stayed gives the same depth
  at the same pixel up to the sensor's noise. Each patch of the previous frame is classified by
  the share of its pixels now *revealed* (the depth there grew by more than
  :data:`DEPTH_CHANGE_STEPS` disparity steps: the surface left): ``still``, ``moved`` or
  ambiguous. Still patches are carried to the current frame by nearest-neighbour overlap of
  their table-frame points (radius :data:`MATCH_RADIUS`); moved ones after the shift of the
  nearby current patch their points fit best (:func:`_fit_translation`), or not at all when
  none fits (lifted away). ``w[i, j]``: the share of current patch ``i``'s points that
  previous patch ``j`` explains.
* **Motion evidence.** For a previous edge (j, l): one patch moved while its touching neighbour
  stayed -> :data:`LLR_APART`; both moved with one translation (within
  :data:`SAME_MOTION`) -> :data:`LLR_TOGETHER`; both moved with clearly different ones ->
  :data:`LLR_APART`. Carried to the current edges through ``w``. Both ratios are fitted on
  held-out episodes against the truth (``experiments/train/tracking.py``). After the robot's
  own push (BrickPile-v1: the decision it observed was a push) the same events get the push's
  ratios instead, ``agents.correspondence.PUSH_LLRS``, fitted on pushes of seeds of their own
  (``experiments/train/push_evidence.py``): what moves under a push is not what a grasp
  disturbs. ``motion_codes`` holds the last frame change's events for analysis.
* **Outcome evidence.** A failed grasp lowers U of every current hypothesis whose grasp lies
  within :data:`SAME_GRASP_XY` and :data:`SAME_GRASP_YAW` of it (:func:`failure_discount`).
  A successful grasp's departed patches were one object (hindsight on the previous frame,
  :attr:`TrackStats.outcome_pairs`; these surfaces are gone, so they change no current pair).

Combination rule (pair log-odds, stated exactly): with ``a_t = logit p_t(c_ik)`` the segmenter's
output on frame t,

    logit P_t(c_ik) = mean over the frames that saw the pair of a_tau  +  sum of physical LLRs.

Appearance is averaged, not summed: the frames come from one fixed camera, see the same
surfaces from the same side and differ only by sensor noise, so an unchanged view repeats one
measurement rather than adding an independent one (summing T identical views would raise the
odds to the T-th power: certainty from staring). Motion and outcome are physical events that
the segmenter's appearance cues do not see, so they enter as independent likelihood ratios
(Bayes' rule with the evidence conditionally independent given c_ik). Consequence, exact: when
nothing changes between frames the tracked law *is* the single-frame law, bit for bit (the
tracked probabilities equal the segmenter's and the sampler, with the same seed, returns the
same distribution). The mean is over correspondence-weighted frame counts (a patch that only
partly continues an earlier one carries that share of its frames), with the current frame
weighted at least ``current_weight`` (0 by default: the plain mean). Measured
(``experiments/train/tracking.py``, BENCHMARKS.md): the tracked P(c_ij) has a lower Brier
score than one frame's in the default condition and about the same in the one-colour bin, where
the frames share the segmenter's over-confidence.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.belief import Belief, Hypothesis
from agents.correspondence import (
    GRASP_LLRS,
    PUSH_LLRS,
    _carry,
    _cloud_tree,
    _correspondence,
    _Frame,
    _logit,
    _Motion,
    _motion,
    _pair_motion,
)

if TYPE_CHECKING:
    from agents.episode import Outcome
    from agents.pipeline import BeliefPipeline
    from perception import SegmentGraph

LLR_LEFT_TOGETHER = 2.2
"""Hindsight log likelihood ratio that two touching patches which both left with a successful
grasp were one object: one grasp sometimes carries two bricks, odds about 9:1."""


SAME_GRASP_XY = 0.01
"""Two grasps are the same when their centres are within this (m)..."""


SAME_GRASP_YAW = 0.15
"""...and their yaws within this (rad, modulo 2 pi: yaw + pi puts finger 1 on the other side)."""


FAILURE_CONCENTRATION = 1.5
"""Concentration kappa of the Beta prior on a grasp's success around U: after n failures of
the same grasp the success estimate is kappa U / (kappa + n). From the shipped runs
(results/n100 and the one-colour-bin regime condition): 72 repeats of a failed grasp succeeded
33 times (0.46) at a mean U of 0.76, and 0.46 = kappa 0.76 / (kappa + 1) gives kappa = 1.5."""


CURRENT_WEIGHT = 0.0
"""Least weight of the current frame in the mean appearance log-odds (0: the plain mean over
the frames; alpha caps the effective count of earlier frames at 1/alpha - 1)."""


P_LIMIT = 1e-6
"""Tracked probabilities are kept in [P_LIMIT, 1 - P_LIMIT] (the sampler needs (0, 1))."""


@dataclass(frozen=True)
class TrackStats:
    """The tracker's figures at one decision.

    Attributes:
        step: The decision's index in the episode.
        carried: Current edges with appearance evidence carried from earlier frames.
        motion: Current edges whose log-odds motion evidence changed this step.
        outcome_pairs: Previous-frame edges the last grasp's outcome settled in hindsight.
        discounted: Current hypotheses whose U a failed grasp lowered.
        failed: The failed grasps so far, (k, 4) ``[x, y, z, yaw]``.
        moved: Previous patches classified as moved.
        still: Previous patches classified as still.
        seconds: Time the tracking itself took (evidence, second sampler and planner run).
        appearance: (E,) the mean appearance log-odds of every current edge (graph order).
        physical: (E,) the summed motion log likelihood ratios of every current edge.
    """

    step: int
    carried: int
    motion: int
    outcome_pairs: int
    discounted: int
    failed: np.ndarray
    moved: int
    still: int
    seconds: float
    appearance: np.ndarray | None = None
    physical: np.ndarray | None = None


@dataclass(frozen=True)
class TrackedBelief(Belief):
    """The single-frame belief with the tracked belief alongside.

    Attributes:
        tracked: The belief from every frame and outcome so far (the single-frame belief
            itself at step 0).
        track: The tracker's figures of this step.
    """

    tracked: Belief | None = None
    track: TrackStats | None = None


def tracked_view(belief: Belief) -> Belief:
    """The tracked belief of ``belief``, or ``belief`` itself when it carries none."""
    if isinstance(belief, TrackedBelief) and belief.tracked is not None:
        return belief.tracked
    return belief


def same_grasp(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two actions ``[x, y, z, yaw, ...]`` are the same grasp (:data:`SAME_GRASP_XY`,
    :data:`SAME_GRASP_YAW`)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    dyaw = abs((a[3] - b[3] + np.pi) % (2 * np.pi) - np.pi)
    return bool(np.hypot(a[0] - b[0], a[1] - b[1]) <= SAME_GRASP_XY and dyaw <= SAME_GRASP_YAW)


def failure_discount(success: float, failures: int) -> float:
    """U after ``failures`` failures of the same grasp: ``kappa U / (kappa + n)``
    (:data:`FAILURE_CONCENTRATION`)."""
    if failures == 0:
        return success
    return FAILURE_CONCENTRATION * success / (FAILURE_CONCENTRATION + failures)


class BeliefTracker:
    """The belief of one episode's frames, carried from step to step.

    Use one tracker per episode: :meth:`build` on every observation, :meth:`observe` on the
    outcome of every decision (``agents.episode.episode_steps`` calls it), in that order.

    Args:
        pipeline: The belief pipeline of every frame (``None``: the default one).
        current_weight: The least weight of the current frame's appearance log-odds in the
            running mean of a pair's (``None``: :data:`CURRENT_WEIGHT`).
        single_frame: Whether :meth:`build` also makes the single-frame belief (sampler and
            planner run on the segmenter's own probabilities), for agents that decide on it
            beside the tracked ones. ``False``: only the tracked belief is made (one sampler
            and planner run per frame instead of two); every figure of the tracked belief is
            the same bit for bit.

    Raises:
        ValueError: From :meth:`build`/:meth:`observe` when frames or outcomes come out of
            order, the frame's size or camera changes, or the env was reset without a new
            tracker.
    """

    tracked = True

    def __init__(
        self,
        pipeline: BeliefPipeline | None = None,
        current_weight: float | None = None,
        single_frame: bool = True,
    ) -> None:
        from agents.pipeline import BeliefPipeline

        w = CURRENT_WEIGHT if current_weight is None else current_weight
        if isinstance(w, bool) or not isinstance(w, int | float) or not 0.0 <= w <= 1.0:
            raise ValueError(f"current_weight={current_weight!r} is outside [0, 1]")
        self.current_weight = float(w)
        if not isinstance(single_frame, bool):
            raise ValueError(f"single_frame={single_frame!r} must be True or False")
        self.single_frame = single_frame

        if isinstance(pipeline, BeliefTracker):
            pipeline = pipeline.pipeline
        self.pipeline = BeliefPipeline() if pipeline is None else pipeline
        self._prev: _Frame | None = None
        self._shape: tuple[int, int] | None = None
        self._camera: tuple[np.ndarray, np.ndarray] | None = None
        self._step = 0
        self._outcome: Outcome | None = None  # observed, not yet built on
        self._awaiting = False  # built, outcome not yet observed
        self._failed: list[np.ndarray] = []
        self.history: list[TrackStats] = []
        self.hindsight: tuple[SegmentGraph, np.ndarray] | None = None
        """The previous frame's graph and pair log-odds with what the last step revealed."""
        self.motion_evidence: tuple[SegmentGraph, np.ndarray] | None = None
        # The previous frame's graph, its edges' motion events (agents.correspondence.EVENTS
        # codes) and whether a push moved them, after each build from the second on.
        self.motion_codes: tuple[SegmentGraph, np.ndarray, bool] | None = None
        """The previous frame's graph and the motion log likelihood ratio the last step gave
        each of its edges (``LLR_APART``, ``LLR_TOGETHER`` or 0; before carrying)."""

    def fresh(self, single_frame: bool | None = None) -> BeliefTracker:
        """A new tracker over the same pipeline (for the next episode); ``single_frame``:
        another mode than this tracker's (``None``: the same)."""
        mode = self.single_frame if single_frame is None else single_frame
        return BeliefTracker(self.pipeline, self.current_weight, mode)

    # The pipeline's read-only settings, so a tracker stands in for a pipeline.
    def describe(self) -> dict[str, Any]:
        """The pipeline's settings (``BeliefPipeline.describe``) with ``tracked: true``."""
        return {**self.pipeline.describe(), "tracked": True}

    def segment(self, obs: Mapping[str, np.ndarray], info: Mapping[str, Any]):
        """The pipeline's :meth:`~agents.pipeline.BeliefPipeline.segment` (no tracking)."""
        return self.pipeline.segment(obs, info)

    def _check_frame(self, obs: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        depth = obs.get("depth") if isinstance(obs, Mapping) else None
        if depth is None or "camera" not in info:
            raise ValueError("the tracker needs obs['depth'] and info['camera']")
        shape = tuple(np.shape(depth)[:2])
        cam = info["camera"]
        k = np.asarray(cam["intrinsics"], dtype=np.float64)
        c2w = np.asarray(cam["cam_to_world"], dtype=np.float64)
        if self._shape is None:
            self._shape, self._camera = shape, (k.copy(), c2w.copy())
            return
        if shape != self._shape:
            raise ValueError(
                f"frame of size {shape} mid-episode; the episode's frames are {self._shape}"
            )
        if not (np.array_equal(k, self._camera[0]) and np.array_equal(c2w, self._camera[1])):
            raise ValueError("the camera changed mid-episode (intrinsics or cam_to_world)")

    def _check_order(self, obs: Mapping[str, np.ndarray]) -> None:
        if self._awaiting:
            raise ValueError(
                f"build() at step {self._step} before observe() of step {self._step - 1}'s "
                "outcome: an observation out of order, or an env reset without a new tracker "
                "(use BeliefTracker.fresh())"
            )
        if self._outcome is not None:
            seen = self._outcome.obs["depth"]
            if not (obs["depth"] is seen or np.array_equal(obs["depth"], seen)):
                raise ValueError(
                    f"the observation at step {self._step} is not the one step "
                    f"{self._step - 1}'s outcome returned: out of order, or an env reset "
                    "without a new tracker (use BeliefTracker.fresh())"
                )

    def observe(self, outcome: Outcome) -> None:
        """Take in what the robot knows of its last step: its decision and its reward.

        Raises:
            ValueError: If no belief was built for this outcome's step, or it comes twice.
        """
        if not self._awaiting:
            raise ValueError(
                f"observe() of step {getattr(outcome, 'step', '?')} without a belief built for "
                "it (outcomes out of order)"
            )
        if int(outcome.step) != self._step - 1:
            raise ValueError(
                f"outcome of step {outcome.step}, but the last belief was built for step "
                f"{self._step - 1}"
            )
        self._awaiting = False
        self._outcome = outcome
        d = outcome.decision
        if d.primitive == "grasp" and not outcome.reward > 0:  # a push is no failed grasp
            act = np.asarray(d.action, dtype=np.float64).ravel()
            self._failed.append((act[1:5] if act.shape == (7,) else act[:4]).copy())

    def build(
        self, obs: Mapping[str, np.ndarray], info: Mapping[str, Any], seed: int = 0
    ) -> TrackedBelief:
        """The belief of this frame: single-frame, with the tracked one as ``tracked``.

        With ``single_frame=False`` the single-frame belief is not sampled or planned: the
        returned belief's own fields are the tracked belief's (``tracked`` is the same belief),
        for runs in which every agent decides on the tracked belief.

        Raises:
            ValueError: See the class; and the pipeline's own (``BeliefPipeline.build``).
        """
        self._check_order(obs)
        self._check_frame(obs, info)
        if self.single_frame:
            base = self.pipeline.build(obs, info, seed)
            return self._track(base.graph, base.frame, seed, base=base)
        t0 = time.perf_counter()
        graph, frame = self.pipeline.segment(obs, info)
        return self._track(
            graph, frame, seed, info=info, timings={"perception": time.perf_counter() - t0}
        )

    def _track(
        self,
        graph: SegmentGraph,
        frame: Any,
        seed: int,
        base: Belief | None = None,
        info: Mapping[str, Any] | None = None,
        timings: Mapping[str, float] | None = None,
    ) -> TrackedBelief:
        t0 = time.perf_counter()
        depth = frame.depth if frame is not None else None
        if depth is None:
            raise ValueError("the belief has no frame (depth) to track")
        n = graph.n_segments
        edges = np.asarray(graph.edges, dtype=np.int64).reshape(-1, 2)
        prob = np.asarray(graph.prob, dtype=np.float64)
        a = _logit(prob[edges[:, 0], edges[:, 1]]) if len(edges) else np.zeros(0)
        mean = np.zeros((n, n))
        count = np.zeros((n, n))
        physical = np.zeros((n, n))
        carried = motion_pairs = outcome_pairs = n_moved = n_still = 0
        new_mean, new_phys = a, np.zeros(len(edges))
        if self._prev is not None:
            prev = self._prev
            tree, owner = _cloud_tree(graph)
            motion = _motion(prev, graph, depth, tree, owner)
            n_moved, n_still = int(motion.moved.sum()), int(motion.still.sum())
            w = _correspondence(prev, graph, motion, tree, owner)
            pushed = self._outcome is not None and self._outcome.decision.primitive == "push"
            pair_llr, codes = _pair_motion(prev, motion, PUSH_LLRS if pushed else GRASP_LLRS)
            self.motion_codes = (prev.graph, codes, pushed)
            outcome_pairs = self._hindsight(prev, motion)
            self.hindsight = (prev.graph, prev.mean + prev.physical + pair_llr)
            self.motion_evidence = (prev.graph, pair_llr)
            c_count = _carry(w, prev.count, edges)
            c_sum = _carry(w, prev.count * prev.mean, edges)
            c_phys = _carry(w, prev.physical, edges)
            d_phys = _carry(w, pair_llr, edges)
            has = c_count > 0
            carried = int(has.sum())
            c_mean = np.where(has, c_sum / np.where(has, c_count, 1.0), a)
            # one-to-one correspondence: the carried mean is the previous one exactly
            weight = np.maximum(1.0 / (c_count + 1.0), self.current_weight)
            new_mean = c_mean + (a - c_mean) * weight
            new_phys = c_phys + d_phys
            motion_pairs = int(np.count_nonzero(d_phys))
            count[edges[:, 0], edges[:, 1]] = c_count + 1.0
        else:
            count[edges[:, 0], edges[:, 1]] = 1.0
        for m, v in ((mean, new_mean), (physical, new_phys)):
            m[edges[:, 0], edges[:, 1]] = v
            m[edges[:, 1], edges[:, 0]] = v
        count = np.maximum(count, count.T)
        self._prev = _Frame(graph, np.asarray(depth), mean, count, physical)
        logit = new_mean + new_phys
        if base is not None:
            tracked = self._tracked_belief(base, seed, edges, a, logit)
        else:
            tgraph = _tracked_graph(graph, edges, a, logit)
            tracked = self.pipeline.compose(tgraph, frame, info or {}, seed, timings)
        discounted = 0
        if self._failed:
            tracked, discounted = _discount(tracked, self._failed)
        stats = TrackStats(
            self._step, carried, motion_pairs, outcome_pairs, discounted,
            np.array(self._failed).reshape(-1, 4), n_moved, n_still, time.perf_counter() - t0,
            np.asarray(new_mean), np.asarray(new_phys),
        )  # fmt: skip
        self.history.append(stats)
        self._step += 1
        self._awaiting = True
        self._outcome = None
        own = tracked if base is None else base
        fields = {f.name: getattr(own, f.name) for f in dataclasses.fields(Belief)}
        return TrackedBelief(**fields, tracked=tracked, track=stats)

    def _hindsight(self, prev: _Frame, motion: _Motion) -> int:
        """Previous edges settled by the last outcome: both patches left with a success."""
        outcome = self._outcome
        if outcome is None or outcome.decision.stop or not outcome.reward > 0:
            return 0
        gone = motion.moved & np.array([s is None for s in motion.shift], dtype=bool)
        settled = 0
        for j, l in np.asarray(prev.graph.edges, dtype=np.int64).reshape(-1, 2).tolist():
            if gone[j] and gone[l]:
                prev.physical[j, l] = prev.physical[l, j] = prev.physical[j, l] + LLR_LEFT_TOGETHER
                settled += 1
        return settled

    def _tracked_belief(
        self, base: Belief, seed: int, edges: np.ndarray, a: np.ndarray, logit: np.ndarray
    ) -> Belief:
        """The belief sampled from the tracked pair log-odds (``base`` when they are the
        segmenter's exactly), reusing ``base``'s plans of the objects both beliefs hold."""
        if np.array_equal(logit, a):
            return base
        tgraph = _tracked_graph(base.graph, edges, a, logit)
        return self.pipeline.compose(tgraph, base.frame, {}, seed, base.timings, reuse=base)


def _tracked_graph(
    graph: SegmentGraph, edges: np.ndarray, a: np.ndarray, logit: np.ndarray
) -> SegmentGraph:
    """``graph`` with the tracked pair log-odds ``logit`` on its edges (itself when they are
    the segmenter's ``a`` exactly; an edge whose log-odds are unchanged keeps its probability
    bit for bit, the others are clipped to [P_LIMIT, 1 - P_LIMIT])."""
    if np.array_equal(logit, a):
        return graph
    p = np.asarray(graph.prob, dtype=np.float64).copy()
    tracked_p = np.clip(1.0 / (1.0 + np.exp(-logit)), P_LIMIT, 1.0 - P_LIMIT)
    vals = np.where(logit == a, p[edges[:, 0], edges[:, 1]], tracked_p)
    p[edges[:, 0], edges[:, 1]] = vals
    p[edges[:, 1], edges[:, 0]] = vals
    return dataclasses.replace(graph, prob=p)


def _discount(belief: Belief, failed: list[np.ndarray]) -> tuple[Belief, int]:
    """Lower U of the hypotheses whose grasp repeats a failed one (:func:`failure_discount`)."""
    hyps: list[Hypothesis] = []
    changed = 0
    for h in belief.hypotheses:
        if h.grasp.valid:
            act = np.asarray(h.grasp.command, dtype=np.float64)
            k = sum(same_grasp(act, f) for f in failed)
            if k:
                h = dataclasses.replace(h, success=failure_discount(h.success, k))
                changed += 1
        hyps.append(h)
    if not changed:
        return belief, 0
    return dataclasses.replace(belief, hypotheses=tuple(hyps)), changed


def episode_pipeline(
    pipeline: BeliefPipeline | BeliefTracker, agents: Iterable[Any] = ()
) -> BeliefPipeline | BeliefTracker:
    """The pipeline of one episode: a fresh :class:`BeliefTracker` when ``pipeline`` is a
    tracker or any of ``agents`` decides on the tracked belief (``tracked = True``), else
    ``pipeline`` itself. A tracker made here skips the single-frame belief
    (``single_frame=False``) when every one of ``agents`` decides on the tracked belief."""
    if isinstance(pipeline, BeliefTracker):
        return pipeline.fresh()
    agents = list(agents)
    flags = [bool(getattr(a, "tracked", False)) for a in agents]
    if any(flags):
        return BeliefTracker(pipeline, single_frame=not all(flags))
    return pipeline
