"""The whole pipeline on real labelled frames (OSD): patches, P(c_ij), sampler, hypotheses.

Per scene: :func:`perception.segment` with ``domain="real"`` on the frame and the camera dict of
:func:`perception.camera_from_table`; patch quality against the labelled objects; the pair
probabilities of touching and of non-touching same-group pairs against the truth; Algorithm 2
(:func:`sampler.sample_compositions`, the paper's settings) with its convergence diagnostics;
and the downstream quality the agents rely on: does the most likely composition contain each
labelled object (IoU >= 0.8), and does some hypothesis of existence >= 0.5 match it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from perception.config import REAL_CONFIG, SegmentConfig
from perception.evaluate import PairRecord
from perception.model import PairModel, load_default_model
from perception.osd import OsdScene, load_scene, scene_names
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
