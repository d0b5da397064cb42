"""The whole pipeline on real labelled frames (OSD): patches, P(c_ij), sampler, hypotheses.

Per scene: :func:`perception.segment` with the real-frame settings (:data:`REAL_CONFIG`, or
the metric :data:`OSD_CONFIG`) and the real pair model on the frame and the camera dict of
:func:`perception.camera_from_table`; patch quality against the labelled objects; the pair
probabilities of touching and of non-touching same-group pairs against the truth; Algorithm 2
(:func:`sampler.sample_compositions`, the paper's settings) with its convergence diagnostics;
and the downstream quality the agents rely on: does the most likely composition contain each
labelled object (IoU >= 0.8), and does some hypothesis of existence >= 0.5 match it.

:func:`evaluate_decisions` asks the paper's question on the same frames: which true objects
does the most likely composition h* miss although some composition holds them, and do the
best-object (Eq. 3) and best-composition (Eq. 2) rules choose a true object.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments.evaluate.osd_scenes import OsdScene, load_scene, scene_names
from experiments.evaluate.quality import PURE_SHARE, PairRecord
from perception.config import OSD_CONFIG, REAL_CONFIG, SegmentConfig
from perception.model import PairModel, load_default_model
from perception.pipeline import segment
from sampler import SamplerConfig, sample_compositions

MATCH_IOU = 0.8
"""A hypothesis matches a labelled object when their pixel sets have IoU >= 0.8."""


def object_overlap(segment_map: np.ndarray, truth: np.ndarray, n: int) -> np.ndarray:
    """(n, m) int64 pixel counts of patch i on object o (m = truth.max() + 1)."""
    m = int(truth.max()) + 1 if truth.size else 0
    both = (segment_map >= 0) & (truth >= 0)
    flat = segment_map[both].astype(np.int64) * max(m, 1) + truth[both]
    return np.bincount(flat, minlength=n * m).reshape(n, m)


def matched_objects(
    hypotheses: list[frozenset[int]] | list[tuple[int, ...]],
    overlap: np.ndarray,
    patch_sizes: np.ndarray,
    object_sizes: np.ndarray,
) -> np.ndarray:
    """(m,) bool: objects with IoU >= :data:`MATCH_IOU` with one of the hypotheses.

    Args:
        hypotheses: Patch sets.
        overlap: (n, m) patch-object pixel counts (:func:`object_overlap`).
        patch_sizes: (n,) pixels per patch.
        object_sizes: (m,) visible pixels per object.
    """
    hit = np.zeros(len(object_sizes), dtype=bool)
    for h in hypotheses:
        idx = np.fromiter(h, dtype=np.int64)
        inter = overlap[idx].sum(axis=0)
        union = object_sizes + patch_sizes[idx].sum() - inter
        with np.errstate(invalid="ignore", divide="ignore"):
            hit |= (inter / np.maximum(union, 1)) >= MATCH_IOU
    return hit


@dataclass
class OsdEvaluation(PairRecord):
    """Accumulated per-scene results of :func:`evaluate_osd`.

    Times are wall seconds (``*_seconds``) and CPU seconds of this process (``*_cpu``: less
    sensitive to other jobs on a shared machine; the pipeline is single-threaded except for
    NumPy's matrix products).
    """

    names: list[str] = field(default_factory=list)
    segment_seconds: list[float] = field(default_factory=list)
    sampler_seconds: list[float] = field(default_factory=list)
    segment_cpu: list[float] = field(default_factory=list)
    sampler_cpu: list[float] = field(default_factory=list)
    coalesced: list[bool] = field(default_factory=list)
    ess_min: list[float] = field(default_factory=list)
    largest_group: list[int] = field(default_factory=list)
    objects: list[int] = field(default_factory=list)
    ml_matched: list[int] = field(default_factory=list)
    hyp_matched: list[int] = field(default_factory=list)

    def add(
        self,
        scene: OsdScene,
        model: PairModel,
        config: SegmentConfig = REAL_CONFIG,
        sampler_config: SamplerConfig | None = None,
        seed: int = 0,
    ) -> None:
        """Runs the pipeline on one scene and records every measure."""
        c0, t0 = time.process_time(), time.perf_counter()
        g = segment(scene.rgb, scene.depth, scene.camera, model, config)
        c1, t1 = time.process_time(), time.perf_counter()
        dist = sample_compositions(g.n_segments, g.edges, g.prob, sampler_config, seed)
        c2, t2 = time.process_time(), time.perf_counter()
        self.segment_cpu.append(c1 - c0)
        self.sampler_cpu.append(c2 - c1)
        truth = scene.truth
        self.names.append(scene.name)
        self.segment_seconds.append(t1 - t0)
        self.sampler_seconds.append(t2 - t1)
        self.coalesced.append(bool(dist.cftp_coalesced))
        self.ess_min.append(float(dist.ess_min))
        self.largest_group.append(max((len(x) for x in g.groups), default=0))
        self.record(g, truth)
        visible = np.bincount(truth[truth >= 0], minlength=int(truth.max()) + 1)
        present = visible > 0
        self.objects.append(int(present.sum()))
        if g.n_segments == 0:
            self.ml_matched.append(0)
            self.hyp_matched.append(0)
            return
        overlap = object_overlap(g.segment_map, truth, g.n_segments)
        sizes = np.bincount(g.segment_map[g.segment_map >= 0], minlength=g.n_segments)
        labels = dist.most_likely()
        ml = [tuple(np.flatnonzero(labels == lab)) for lab in np.unique(labels)]
        likely = [h for h, p in dist.objects().items() if p >= 0.5]
        self.ml_matched.append(int(matched_objects(ml, overlap, sizes, visible)[present].sum()))
        self.hyp_matched.append(
            int(matched_objects(likely, overlap, sizes, visible)[present].sum())
        )

    def summary(self) -> dict[str, Any]:
        """Pooled figures as a JSON-serialisable dict."""
        ess = np.array(self.ess_min)
        n_obj = max(sum(self.objects), 1)
        return {
            **self.pooled(),
            "objects": sum(self.objects),
            "largest_group_median": float(np.median(self.largest_group)),
            "cftp_coalesced_fraction": float(np.mean(self.coalesced)),
            "ess_min_at_least_200_fraction": float(np.mean(ess >= 200)),
            "ess_min_median": float(np.median(ess)),
            "segment_ms_p50": 1e3 * float(np.percentile(self.segment_seconds, 50)),
            "segment_ms_p90": 1e3 * float(np.percentile(self.segment_seconds, 90)),
            "sampler_ms_p50": 1e3 * float(np.percentile(self.sampler_seconds, 50)),
            "sampler_ms_p90": 1e3 * float(np.percentile(self.sampler_seconds, 90)),
            "segment_cpu_ms_p90": 1e3 * float(np.percentile(self.segment_cpu, 90)),
            "sampler_cpu_ms_p90": 1e3 * float(np.percentile(self.sampler_cpu, 90)),
            "most_likely_matches_object": sum(self.ml_matched) / n_obj,
            "likely_hypothesis_matches_object": sum(self.hyp_matched) / n_obj,
        }


def evaluate_osd(
    folder: str | Path,
    model: PairModel | None = None,
    config: SegmentConfig = REAL_CONFIG,
    sampler_config: SamplerConfig | None = None,
    names: list[str] | None = None,
    warm_up: bool = True,
) -> OsdEvaluation:
    """Evaluates the pipeline on the OSD scenes of ``folder`` (all, in numeric order, or
    ``names``). With ``warm_up``, the first scene is run once untimed (numba compilation)."""
    model = load_default_model("real") if model is None else model
    names = scene_names(folder) if names is None else names
    if not names:
        raise ValueError(f"no OSD scenes (*_rgb.png) in {folder}")
    ev = OsdEvaluation()
    if warm_up:
        OsdEvaluation().add(load_scene(folder, names[0]), model, config, sampler_config)
    for name in names:
        ev.add(load_scene(folder, name), model, config, sampler_config)
    return ev


HELD_EXISTENCE = 0.1
"""Issue 19's threshold: a true object is *held* by the distribution when a hypothesis of
existence >= 0.1 matches it (IoU >= :data:`MATCH_IOU`)."""


def missed_by_hstar(
    hypotheses: list[frozenset[int]] | list[tuple[int, ...]],
    existence: np.ndarray,
    most_likely: list[frozenset[int]] | list[tuple[int, ...]],
    overlap: np.ndarray,
    patch_sizes: np.ndarray,
    object_sizes: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Which true objects the distribution holds, and which of those h* misses.

    Args:
        hypotheses: Every object hypothesis (patch sets) of the distribution.
        existence: (len(hypotheses),) their existence probabilities.
        most_likely: The objects of the most likely composition h*.
        overlap, patch_sizes, object_sizes: As for :func:`matched_objects`.

    Returns:
        (held, missed): (m,) bool; ``held[o]`` when a hypothesis of existence >=
        :data:`HELD_EXISTENCE` matches object o, ``missed[o]`` when o is held and no object of
        h* matches it. Objects without visible pixels are neither.
    """
    existence = np.asarray(existence, dtype=np.float64)
    if len(existence) != len(hypotheses):
        raise ValueError(f"{len(existence)} existence values for {len(hypotheses)} hypotheses")
    visible = np.asarray(object_sizes) > 0
    likely = [h for h, p in zip(hypotheses, existence, strict=True) if p >= HELD_EXISTENCE]
    held = matched_objects(likely, overlap, patch_sizes, object_sizes) & visible
    in_hstar = matched_objects(most_likely, overlap, patch_sizes, object_sizes)
    return held, held & ~in_hstar


def is_true_object(
    segments: frozenset[int] | tuple[int, ...],
    overlap: np.ndarray,
    patch_sizes: np.ndarray,
    object_sizes: np.ndarray,
) -> bool:
    """Whether a hypothesis matches a labelled object (IoU >= :data:`MATCH_IOU`)."""
    if not len(segments):
        return False
    return bool(matched_objects([segments], overlap, patch_sizes, object_sizes).any())


def within_one_object(
    segments: frozenset[int] | tuple[int, ...], overlap: np.ndarray, patch_sizes: np.ndarray
) -> bool:
    """Whether at least :data:`experiments.evaluate.quality.PURE_SHARE` (95%) of a hypothesis'
    pixels lie on one labelled object (a part of it, e.g. its top face, or all of it)."""
    if not len(segments):
        return False
    idx = np.fromiter(segments, dtype=np.int64)
    size = patch_sizes[idx].sum()
    return bool(size > 0 and overlap[idx].sum(axis=0).max(initial=0) >= PURE_SHARE * size)


DECISION_RULES = ("best-object", "best-composition")
"""The rules :func:`evaluate_decisions` runs (``agents.BestObject``, ``agents.BestComposition``)."""


@dataclass(frozen=True)
class FrameDecisions:
    """The paper's mechanism on one labelled frame.

    Attributes:
        name: Scene name.
        objects: Labelled objects with visible pixels.
        held: Objects matched by a hypothesis of existence >= :data:`HELD_EXISTENCE`.
        missed: Held objects that no object of h* matches.
        hypotheses: Object hypotheses in the distribution.
        valid: Hypotheses with a valid grasp (spread within the paper's 4 cm).
        chosen: Per rule, the chosen hypothesis' sorted segment ids, ``None`` when it stopped.
        true_object: Per rule, whether the choice matches a labelled object (``None``: stopped).
        within_object: Per rule, whether the choice lies on one labelled object
            (:func:`within_one_object`; ``None``: stopped).
    """

    name: str
    objects: int
    held: int
    missed: int
    hypotheses: int
    valid: int
    chosen: dict[str, tuple[int, ...] | None]
    true_object: dict[str, bool | None]
    within_object: dict[str, bool | None]


def frame_decisions(
    scene: OsdScene,
    model: PairModel,
    utility: Any,
    config: SegmentConfig = OSD_CONFIG,
    sampler_config: SamplerConfig | None = None,
    seed: int = 0,
) -> FrameDecisions:
    """Perception, Algorithm 2, grasp planning and both rules on one labelled frame.

    ``utility``: U(h, a) (``agents.utility.load_grasp_model()``). The belief is built from the
    public pieces of ``agents`` (``hypotheses_from``, ``Belief``) as ``agents.build_belief``
    does, without the simulator-only steps (fixtures, ground-truth hypotheses).
    """
    from agents import Belief, BestComposition, BestObject
    from agents.planning import hypotheses_from

    g = segment(scene.rgb, scene.depth, scene.camera, model, config)
    dist = sample_compositions(g.n_segments, g.edges, g.prob, sampler_config, seed)
    hyps, index, most_likely = hypotheses_from(g, dist, utility)
    belief = Belief(
        graph=g,
        distribution=dist,
        hypotheses=hyps,
        index=index,
        most_likely=most_likely,
        truth=None,
        seed=int(seed),
    )
    truth = scene.truth
    visible = np.bincount(truth[truth >= 0], minlength=int(truth.max()) + 1)
    overlap = object_overlap(g.segment_map, truth, g.n_segments)
    sizes = np.bincount(g.segment_map[g.segment_map >= 0], minlength=g.n_segments)
    held, missed = missed_by_hstar(
        [h.segments for h in hyps],
        np.array([h.probability for h in hyps]),
        [hyps[i].segments for i in most_likely],
        overlap,
        sizes,
        visible,
    )
    chosen: dict[str, tuple[int, ...] | None] = {}
    true_object: dict[str, bool | None] = {}
    within: dict[str, bool | None] = {}
    for rule in (BestObject(), BestComposition()):
        d = rule.decide(belief)
        chosen[rule.name] = None if d.stop else tuple(sorted(d.segments))
        true_object[rule.name] = (
            None if d.stop else is_true_object(d.segments, overlap, sizes, visible)
        )
        within[rule.name] = None if d.stop else within_one_object(d.segments, overlap, sizes)
    return FrameDecisions(
        name=scene.name,
        objects=int((visible > 0).sum()),
        held=int(held.sum()),
        missed=int(missed.sum()),
        hypotheses=len(hyps),
        valid=sum(h.grasp.valid for h in hyps),
        chosen=chosen,
        true_object=true_object,
        within_object=within,
    )


def decisions_summary(frames: list[FrameDecisions]) -> dict[str, Any]:
    """Pooled figures of :func:`frame_decisions` results (JSON-serialisable, with every frame).

    ``missed_share``: missed objects over all labelled objects; ``missed_share_of_held``: over
    the held ones; per rule, the frames where it grasped, where it stopped, and the share of
    its grasps that target a true object, and the share that target one object (all or part).
    """
    objects = sum(f.objects for f in frames)
    held = sum(f.held for f in frames)
    missed = sum(f.missed for f in frames)
    out: dict[str, Any] = {
        "scenes": len(frames),
        "objects": objects,
        "held": held,
        "missed": missed,
        "missed_share": missed / max(objects, 1),
        "missed_share_of_held": missed / max(held, 1),
        "frames_with_missed": sum(f.missed > 0 for f in frames),
        "frames_with_valid_grasp": sum(f.valid > 0 for f in frames),
    }
    for rule in DECISION_RULES:
        outcomes = [f.true_object[rule] for f in frames]
        grasps = [o for o in outcomes if o is not None]
        within = [f.within_object[rule] for f in frames if f.within_object[rule] is not None]
        out[rule] = {
            "grasps": len(grasps),
            "stops": len(outcomes) - len(grasps),
            "true_object": sum(grasps),
            "true_object_share": sum(grasps) / len(grasps) if grasps else float("nan"),
            "within_object": sum(within),
            "within_object_share": sum(within) / len(within) if within else float("nan"),
        }
    out["frames"] = [dataclasses.asdict(f) for f in frames]
    return out


def evaluate_decisions(
    folder: str | Path,
    model: PairModel | None = None,
    config: SegmentConfig = OSD_CONFIG,
    sampler_config: SamplerConfig | None = None,
    names: list[str] | None = None,
    utility: Any = None,
) -> list[FrameDecisions]:
    """:func:`frame_decisions` on the OSD scenes of ``folder`` (all, or ``names``), with the
    real pair model and the shipped grasp-success model unless given."""
    from agents.utility import load_grasp_model

    model = load_default_model("real") if model is None else model
    utility = load_grasp_model() if utility is None else utility
    names = scene_names(folder) if names is None else names
    if not names:
        raise ValueError(f"no OSD scenes (*_rgb.png) in {folder}")
    return [
        frame_decisions(load_scene(folder, name), model, utility, config, sampler_config)
        for name in names
    ]
