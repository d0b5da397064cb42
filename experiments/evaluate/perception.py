"""Quality of the shipped pipeline on brick piles and real frames the classifiers never saw.

Runs ``segment`` on ``BrickPile-v0`` scenes with ``objects="bricks"`` and reports patch purity,
spanning patches, patches per brick, coverage, and ROC AUC, Brier score, expected calibration
error and a reliability table of P(c_ij) on touching pairs (and on non-touching same-group
pairs); with ``--osd DIR``, runs the whole pipeline on the labelled real frames of an OSD folder
instead (see :mod:`experiments.evaluate.osd`: patches, P(c_ij), sampler convergence, times,
hypotheses matching the objects)::

    python -m experiments.evaluate.perception --scenes 50 --first-seed 100000
    python -m experiments.evaluate.perception --osd ../shared/data/osd/test --first 0 --count 40
    python -m experiments.evaluate.perception --osd ../shared/data/osd/test --count 40 --config osd
    python -m experiments.evaluate.perception --osd ../shared/data/osd/test --count 40 --decisions

``--config`` names the settings (``sim``: ``DEFAULT_CONFIG`` with the simulated pair model;
``real``: ``REAL_CONFIG``, ``osd``: the metric ``OSD_CONFIG``, both with the real pair model);
``--decisions`` runs the best-object and best-composition rules on every OSD frame
(:func:`experiments.evaluate.osd.evaluate_decisions`, ``osd`` settings unless given).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from experiments.evaluate.quality import (  # noqa: F401  (PairRecord, pair_outcomes: re-exported)
    PairRecord,
    PatchQuality,
    pair_outcomes,
    pair_truth,
    patch_quality,
    patch_shares,
    probability_quality,
    reliability_table,
)
from perception.config import DEFAULT_CONFIG, SegmentConfig
from perception.model import PairModel, load_default_model, load_model
from perception.pipeline import segment
from perception.segmenters import PRESETS
from sampler import sample_compositions

if TYPE_CHECKING:
    from brickpile.interface import CameraInfo

EVAL_FIRST_SEED = 100_000  # training uses seeds 0.. with objects="training"

SETTINGS: dict[str, tuple[SegmentConfig, str]] = {
    name: (preset.config, preset.model_domain) for name, preset in PRESETS.items()
}
"""``--config`` names: the perception presets' settings and the domain of their pair model."""


def named_seeds(name: str, count: int) -> list[int]:
    """``count`` reset seeds derived from a name (the first 31 bits of SHA-256 of
    ``"name/i"``: :func:`experiments.protocol.name_seed`), so that a set of evaluation scenes is
    named rather than numbered."""
    from experiments.protocol import name_seed

    return [name_seed(name, i) for i in range(count)]


@dataclass
class Evaluation(PairRecord):
    """Accumulated per-scene results on simulated brick piles (``seeds``: scene seeds)."""

    seeds: list[int] = field(default_factory=list)
    coalesced: list[bool] = field(default_factory=list)
    ess_min: list[float] = field(default_factory=list)
    sampler_seconds: list[float] = field(default_factory=list)

    def add(
        self,
        seed: int,
        rgb: np.ndarray,
        depth: np.ndarray,
        truth: np.ndarray,
        camera: CameraInfo,
        model: PairModel,
        config: SegmentConfig = DEFAULT_CONFIG,
        sampler: bool = False,
    ) -> None:
        """Segments one frame and records its quality against ``truth``; with ``sampler``,
        also runs Algorithm 2 (the paper's settings) and records its convergence."""
        self.seeds.append(int(seed))
        g = segment(rgb, depth, camera, model, config)
        self.record(g, truth)
        if sampler:
            t0 = time.perf_counter()
            dist = sample_compositions(g.n_segments, g.edges, g.prob, seed=0)
            self.sampler_seconds.append(time.perf_counter() - t0)
            self.coalesced.append(bool(dist.cftp_coalesced))
            self.ess_min.append(float(dist.ess_min))

    def summary(self) -> dict[str, Any]:
        """Pooled and worst-scene figures as a JSON-serialisable dict."""
        out = self.pooled()
        per_scene = [p.purity for p in self.patches]
        out["seeds"] = [min(self.seeds), max(self.seeds)] if self.seeds else []
        out["purity_worst_scene"] = min(per_scene) if per_scene else float("nan")
        out["worst_scene_seed"] = self.seeds[int(np.argmin(per_scene))] if per_scene else None
        out["patches_per_brick"] = out["patches_per_object_pooled"]
        if self.coalesced:
            ess = np.array(self.ess_min)
            out["cftp_coalesced_fraction"] = float(np.mean(self.coalesced))
            out["ess_min_at_least_200_fraction"] = float(np.mean(ess >= 200))
            out["ess_min_median"] = float(np.median(ess))
            out["sampler_ms_p90"] = 1e3 * float(np.percentile(self.sampler_seconds, 90))
        return out


def brick_frames(
    seeds: Iterable[int],
    n_bricks: int = 12,
    depth_noise: bool = True,
    env_kwargs: dict[str, Any] | None = None,
):
    """(rgb, depth, segmentation, camera) of ``BrickPile-v0`` brick scenes (``env_kwargs``: more
    environment arguments, e.g. ``palette=1, sensor="kinect"``)."""
    from experiments.evaluate.frames import simulated_frames

    return simulated_frames(seeds, "bricks", n_bricks, depth_noise, env_kwargs)


def evaluate(
    seeds: Iterable[int],
    model: PairModel | None = None,
    n_bricks: int = 12,
    depth_noise: bool = True,
    config: SegmentConfig = DEFAULT_CONFIG,
    env_kwargs: dict[str, Any] | None = None,
    sampler: bool = False,
) -> Evaluation:
    """Evaluates the pipeline (``config``, ``model``: default when ``None``) on brick scenes."""
    model = load_default_model() if model is None else model
    ev = Evaluation()
    seeds = list(seeds)
    frames = brick_frames(seeds, n_bricks, depth_noise, env_kwargs)
    for seed, (rgb, depth, seg, cam) in zip(seeds, frames, strict=True):
        ev.add(seed, rgb, depth, seg, cam, model, config, sampler)
    return ev


def _env_argument(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` -> (key, value), the value read as JSON when it parses (1, true, [..])."""
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise SystemExit(f"--env {text!r} is not KEY=VALUE")
    try:
        return key, json.loads(raw)
    except json.JSONDecodeError:
        return key, raw


def _print_summary(summary: dict[str, Any], reliability: str | None) -> None:
    print(json.dumps(summary, indent=1))
    if reliability:
        from experiments.evaluate.plot import reliability_figure

        reliability_figure(summary, reliability)
        print(f"reliability diagram: {reliability}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=50)
    parser.add_argument("--first-seed", type=int, default=EVAL_FIRST_SEED)
    parser.add_argument("--clean", action="store_true", help="no simulated depth noise")
    parser.add_argument(
        "--model",
        help="model file (default: the shipped one of the domain); a file from "
        "elsewhere is read as numbers only (no pickle)",
    )
    parser.add_argument("--osd", help="folder of OSD scenes (e.g. ../shared/data/osd/test)")
    parser.add_argument("--first", type=int, default=0, help="with --osd: first scene number")
    parser.add_argument("--count", type=int, default=None, help="with --osd: number of scenes")
    parser.add_argument("--reliability", help="write a reliability diagram (PNG) here")
    parser.add_argument(
        "--config",
        choices=sorted(SETTINGS),
        help="settings and pair model (default: sim for brick scenes, real for --osd, "
        "osd for --decisions)",
    )
    parser.add_argument(
        "--decisions",
        action="store_true",
        help="with --osd: the paper's mechanism per frame (h* misses, rules' choices)",
    )
    parser.add_argument(
        "--seed-name",
        help="brick scenes with reset seeds derived from this name (see named_seeds) "
        "instead of --first-seed",
    )
    parser.add_argument(
        "--sampler", action="store_true", help="also run Algorithm 2 on every brick scene"
    )
    parser.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="more BrickPile-v0 arguments, e.g. --env palette=1 --env sensor=kinect",
    )
    args = parser.parse_args(argv)
    if args.decisions and not args.osd:
        raise SystemExit("--decisions needs --osd DIR")
    default = "osd" if args.decisions else "real" if args.osd else "sim"
    config, domain = SETTINGS[args.config or default]
    model = load_model(args.model) if args.model else load_default_model(domain)
    if args.osd:
        from experiments.evaluate.osd import decisions_summary, evaluate_decisions, evaluate_osd
        from experiments.evaluate.osd_scenes import scene_names

        names = scene_names(args.osd)
        stop = None if args.count is None else args.first + args.count
        names = names[args.first : stop]
        if args.decisions:
            frames = evaluate_decisions(args.osd, model=model, config=config, names=names)
            print(json.dumps(decisions_summary(frames), indent=1))
            return
        ev = evaluate_osd(args.osd, model=model, config=config, names=names)
        _print_summary(ev.summary(), args.reliability)
        return
    if args.seed_name:
        seeds = named_seeds(args.seed_name, args.scenes)
    else:
        seeds = range(args.first_seed, args.first_seed + args.scenes)
    env_kwargs = dict(_env_argument(text) for text in args.env)
    ev = evaluate(
        seeds,
        model=model,
        depth_noise=not args.clean,
        config=config,
        env_kwargs=env_kwargs,
        sampler=args.sampler,
    )
    _print_summary(ev.summary(), args.reliability)


if __name__ == "__main__":
    main()
