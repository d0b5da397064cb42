"""Quality of the shipped pipeline on brick piles the classifiers never saw.

Runs ``segment`` on ``BrickPile-v0`` scenes with ``objects="bricks"`` and reports patch purity,
spanning patches, patches per brick, coverage, and ROC AUC, Brier score and a reliability
table of P(c_ij) on touching pairs (and on non-touching same-group pairs)::

    python -m perception.evaluate --scenes 50 --first-seed 100000
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from perception.config import DEFAULT_CONFIG, SegmentConfig
from perception.model import PairModel, load_default_model, load_model
from perception.quality import (
    PatchQuality,
    pair_truth,
    patch_quality,
    patch_shares,
    probability_quality,
    reliability_table,
)
from perception.segment import segment

if TYPE_CHECKING:
    from envs.camera import CameraInfo

EVAL_FIRST_SEED = 100_000  # training uses seeds 0.. with objects="training"


@dataclass
class Evaluation:
    """Accumulated per-scene results.

    Attributes:
        seeds: Scene seeds, in order.
        patches: Patch quality per scene.
        edge_prob, edge_truth: P(c_ij) and outcome of every touching pair.
        other_prob, other_truth: The same for non-touching pairs inside a group.
    """

    seeds: list[int] = field(default_factory=list)
    patches: list[PatchQuality] = field(default_factory=list)
    edge_prob: list[np.ndarray] = field(default_factory=list)
    edge_truth: list[np.ndarray] = field(default_factory=list)
    other_prob: list[np.ndarray] = field(default_factory=list)
    other_truth: list[np.ndarray] = field(default_factory=list)

    def add(
        self,
        seed: int,
        rgb: np.ndarray,
        depth: np.ndarray,
        truth: np.ndarray,
        camera: CameraInfo,
        model: PairModel,
        config: SegmentConfig = DEFAULT_CONFIG,
    ) -> None:
        """Segments one frame and records its quality against ``truth``."""
        g = segment(rgb, depth, camera, model, config)
        self.seeds.append(int(seed))
        self.patches.append(patch_quality(g.segment_map, truth))
        majority, _ = patch_shares(g.segment_map, truth)
        self.edge_prob.append(g.prob[g.edges[:, 0], g.edges[:, 1]])
        self.edge_truth.append(pair_truth(majority, g.edges))
        iu, ju = np.triu_indices(g.n_segments, k=1)
        group_of = g.group_of()
        same = group_of[iu] == group_of[ju]
        touching = np.zeros((g.n_segments, g.n_segments), dtype=bool)
        touching[g.edges[:, 0], g.edges[:, 1]] = True
        keep = same & ~touching[iu, ju]
        others = np.column_stack([iu[keep], ju[keep]])
        self.other_prob.append(g.prob[others[:, 0], others[:, 1]])
        self.other_truth.append(pair_truth(majority, others))

    def summary(self) -> dict[str, Any]:
        """Pooled and worst-scene figures as a JSON-serialisable dict."""
        q = self.patches
        n = sum(p.n_patches for p in q)
        per_scene = [p.purity for p in q]
        ep, et = np.concatenate(self.edge_prob), np.concatenate(self.edge_truth)
        op, ot = np.concatenate(self.other_prob), np.concatenate(self.other_truth)
        return {
            "scenes": len(q),
            "seeds": [min(self.seeds), max(self.seeds)] if self.seeds else [],
            "patches": n,
            "purity_pooled": sum(p.n_pure for p in q) / max(n, 1),
            "purity_worst_scene": min(per_scene) if per_scene else float("nan"),
            "worst_scene_seed": self.seeds[int(np.argmin(per_scene))] if per_scene else None,
            "spanning_pooled": sum(p.n_spanning for p in q) / max(n, 1),
            "pixel_purity": sum(p.pure_pixels for p in q) / max(sum(p.patch_pixels for p in q), 1),
            "patches_per_brick": n / max(sum(p.n_objects for p in q), 1),
            "coverage": sum(p.covered_pixels for p in q) / max(sum(p.object_pixels for p in q), 1),
            "touching_pairs": probability_quality(ep, et),
            "touching_reliability": reliability_table(ep, et).tolist(),
            "group_pairs": probability_quality(op, ot),
            "group_reliability": reliability_table(op, ot).tolist(),
        }


def brick_frames(seeds: Iterable[int], n_bricks: int = 12, depth_noise: bool = True):
    """(rgb, depth, segmentation, camera) of ``BrickPile-v0`` brick scenes."""
    from perception.train import simulated_frames

    return simulated_frames(seeds, "bricks", n_bricks, depth_noise)


def evaluate(
    seeds: Iterable[int],
    model: PairModel | None = None,
    n_bricks: int = 12,
    depth_noise: bool = True,
    config: SegmentConfig = DEFAULT_CONFIG,
) -> Evaluation:
    """Evaluates the pipeline (``config``, ``model``: default when ``None``) on brick scenes."""
    model = load_default_model() if model is None else model
    ev = Evaluation()
    seeds = list(seeds)
    for seed, (rgb, depth, seg, cam) in zip(
        seeds, brick_frames(seeds, n_bricks, depth_noise), strict=True
    ):
        ev.add(seed, rgb, depth, seg, cam, model, config)
    return ev


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=50)
    parser.add_argument("--first-seed", type=int, default=EVAL_FIRST_SEED)
    parser.add_argument("--clean", action="store_true", help="no simulated depth noise")
    parser.add_argument(
        "--model",
        help="model file (default: the shipped one); a file from "
        "elsewhere is read as numbers only (no pickle)",
    )
    args = parser.parse_args(argv)
    seeds = range(args.first_seed, args.first_seed + args.scenes)
    model = load_model(args.model) if args.model else None
    ev = evaluate(seeds, model=model, depth_noise=not args.clean)
    print(json.dumps(ev.summary(), indent=1))


if __name__ == "__main__":
    main()
