"""Trains the pair classifiers on real household-object frames or on simulated piles.

As in the paper, the classifiers never see the test objects: training frames are the OSD learn
scenes (real Kinect frames of boxes, cylinders and bowls, the kind of data the paper's
classifier was trained on; patches with :data:`perception.config.REAL_CONFIG`) and
``BrickPile-v0`` frames with ``objects="training"`` (boxes, cylinders and flat blocks of other
sizes and colours than the bricks; patches with :data:`perception.config.DEFAULT_CONFIG`).
Patch pairs are labelled from the ground-truth objects. The Platt calibration is fitted on
decision values cross-validated with folds grouped by scene (pairs of one scene are never on
both sides of a fold). ``val_fraction`` optionally holds out the last scenes of each domain for
the metrics stored in the model.

One classifier pair trained on both domains served the real frames worse than one trained on
OSD alone (grouped cross-validation on OSD learn, ``BENCHMARKS.md``), so each domain has its own
model. Reproduce the shipped models (OSD at ``../shared/data/osd`` from the repository root, or
``--osd DIR``)::

    python -m experiments.train.pair_model --domain sim --out perception/pair_model.npz
    python -m experiments.train.pair_model --domain real --out perception/pair_model_real.npz
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from sklearn.calibration import CalibratedClassifierCV
from sklearn.model_selection import GroupKFold
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import MinMaxScaler
from sklearn.svm import SVC

from experiments.evaluate.frames import simulated_frames
from experiments.evaluate.osd_scenes import default_osd_root, load_scene, scene_names
from experiments.evaluate.quality import pair_truth, patch_shares, probability_quality
from perception.config import DEFAULT_CONFIG, REAL_CONFIG, SegmentConfig
from perception.features import NEIGHBOUR_FEATURES, NON_NEIGHBOUR_FEATURES
from perception.model import PairModel, RbfSvm
from perception.pipeline import analyse

if TYPE_CHECKING:
    from brickpile.interface import CameraInfo


@dataclass(frozen=True)
class TrainConfig:
    """Settings of a training run (stored in the model file).

    Attributes:
        scenes: Number of simulated scenes (one frame each).
        seed: First scene seed (scenes use seed, seed + 1, ...) and the subsampling seed.
        objects: ``BrickPile-v0`` object set.
        n_bricks: Objects per pile.
        depth_noise: Simulated Kinect depth noise.
        val_fraction: Share of each domain's scenes (the last ones) held out for the stored
            metrics.
        osd_split: OSD folder of real training scenes (``"learn"``); the OSD root is an
            argument of :func:`collect_osd`.
        cv_folds: Folds (grouped by scene) of the calibration's cross-validation.
        min_share: Pairs are used only when both patches have at least this share of their
            pixels on one object (labels from impure patches are noise).
        max_neighbour: Cap on touching-pair training samples (uniform subsample).
        max_non_neighbour: Cap on non-touching-pair training samples.
        c: SVM regularisation C ([11]: 1).
        gamma: RBF width on features scaled to [-1, 1]; ``None`` means 1 / #features ([11]).
        recolour_fraction: Share of training scenes whose objects are repainted from a small
            random palette (see :func:`recolour`), so that touching objects of one colour,
            common among the bricks but rare among the environment's training objects (each
            of a random hue), appear in training. Which scenes, and their palettes, follow
            from the scene seed alone. 0.75 with ``one_colour_fraction`` 0.67 (half of all
            scenes in one colour) was chosen on brick seeds 100000-100029 against 0.5 / 0: on
            one-colour piles it raised the touching-pair AUC from 0.934 to 0.946 and lowered
            the Brier score from 0.070 to 0.055, and it helped four-colour piles too.
        palette_size: Number of colours of such a palette.
        one_colour_fraction: Share of the repainted scenes painted in a single colour (every
            object alike, as bricks with ``palette=1``), drawn from the scene seed too.
        workers: Processes rendering scenes ("spawn" context; rendering and fork deadlock).
    """

    scenes: int = 160
    seed: int = 0
    objects: str = "training"
    n_bricks: int = 12
    depth_noise: bool = True
    val_fraction: float = 0.0
    osd_split: str = "learn"
    cv_folds: int = 5
    min_share: float = 0.8
    max_neighbour: int = 6000
    max_non_neighbour: int = 4000
    c: float = 1.0
    gamma: float | None = None
    recolour_fraction: float = 0.75
    palette_size: int = 4
    one_colour_fraction: float = 0.67
    workers: int = 1


@dataclass(frozen=True)
class LabelledPairs:
    """Pair features and same-object labels of one frame (``domain``: "sim" or "real")."""

    neighbour: np.ndarray
    neighbour_y: np.ndarray
    non_neighbour: np.ndarray
    non_neighbour_y: np.ndarray
    domain: str = "sim"


def labelled_pairs(
    rgb: np.ndarray,
    depth: np.ndarray,
    truth: np.ndarray,
    camera: CameraInfo,
    config: SegmentConfig = DEFAULT_CONFIG,
    min_share: float = 0.0,
    domain: str = "sim",
) -> LabelledPairs:
    """Features of every scored pair of a frame with its ground-truth label.

    Args:
        rgb, depth, camera: The frame, as for :func:`perception.segment`.
        truth: (H, W) int object index per pixel, -1 elsewhere.
        config: Pipeline settings.
        min_share: Drop pairs whose patches are not at least this pure.
        domain: Recorded in the result.
    """
    frame = analyse(rgb, depth, camera, config)
    nf, mf = len(NEIGHBOUR_FEATURES), len(NON_NEIGHBOUR_FEATURES)
    if frame.cloud is None or frame.patches.n == 0:
        return LabelledPairs(
            np.zeros((0, nf)), np.zeros(0, bool), np.zeros((0, mf)), np.zeros(0, bool), domain
        )
    majority, shares = patch_shares(frame.segment_map(), np.asarray(truth))
    good = (shares[:, 0] >= min_share) & (majority >= 0)
    f = frame.features
    keep_e = good[f.edges[:, 0]] & good[f.edges[:, 1]]
    keep_o = good[f.others[:, 0]] & good[f.others[:, 1]]
    return LabelledPairs(
        f.neighbour[keep_e],
        pair_truth(majority, f.edges[keep_e]),
        f.non_neighbour[keep_o],
        pair_truth(majority, f.others[keep_o]),
        domain,
    )


def recolour(
    rgb: np.ndarray, truth: np.ndarray, rng: np.random.Generator, palette_size: int
) -> np.ndarray:
    """Repaints every object from a random palette of ``palette_size`` saturated colours.

    Each pixel keeps its shading: its colour becomes ``palette colour * brightness``, with
    the brightness measured against the median colour of its object. Pixels of no object are
    unchanged.

    Args:
        rgb: (H, W, 3) uint8 image.
        truth: (H, W) int object index per pixel, -1 elsewhere.
        rng: Source of the palette and of each object's choice from it.
        palette_size: Number of colours.

    Returns:
        The repainted (H, W, 3) uint8 image.
    """
    hue = rng.uniform(size=palette_size)
    sat = rng.uniform(0.6, 1.0, size=palette_size)
    val = rng.uniform(0.6, 1.0, size=palette_size)
    palette = np.array([_hsv_to_rgb(*c) for c in zip(hue, sat, val, strict=True)])
    out = rgb.astype(np.float64)
    ids = np.unique(truth[truth >= 0])
    choice = rng.integers(palette_size, size=len(ids))
    for obj, c in zip(ids, choice, strict=True):
        mask = truth == obj
        base = np.median(out[mask], axis=0).mean()
        bright = out[mask].mean(axis=1, keepdims=True) / max(base, 1.0)
        out[mask] = bright * palette[c] * 255.0
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _hsv_to_rgb(h: float, s: float, v: float) -> tuple[float, float, float]:
    i = int(h * 6.0) % 6
    f = h * 6.0 - int(h * 6.0)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    return [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i]


_RECOLOUR_STREAM = 0x5EED  # separates the recolouring generator from the scene's own seed


def _collect_chunk(args: tuple) -> list[LabelledPairs]:
    seeds, tc, config = args
    out = []
    frames = simulated_frames(seeds, tc.objects, tc.n_bricks, tc.depth_noise)
    for seed, (rgb, depth, seg, cam) in zip(seeds, frames, strict=True):
        rng = np.random.default_rng([_RECOLOUR_STREAM, int(seed)])
        if rng.uniform() < tc.recolour_fraction:
            one = rng.uniform() < tc.one_colour_fraction
            rgb = recolour(rgb, seg, rng, 1 if one else tc.palette_size)
        out.append(labelled_pairs(rgb, depth, seg, cam, config, tc.min_share))
    return out


def collect(
    seeds: list[int], tc: TrainConfig, config: SegmentConfig = DEFAULT_CONFIG
) -> list[LabelledPairs]:
    """Labelled pairs of the scenes ``seeds`` (in seed order), rendered by ``tc.workers``."""
    if tc.workers <= 1:
        return _collect_chunk((seeds, tc, config))
    chunks = [seeds[i :: tc.workers] for i in range(tc.workers)]
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(tc.workers) as pool:
        parts = pool.map(_collect_chunk, [(c, tc, config) for c in chunks])
    by_seed = {
        s: r for c, part in zip(chunks, parts, strict=True) for s, r in zip(c, part, strict=True)
    }
    return [by_seed[s] for s in seeds]


def collect_osd(root: str | Path, tc: TrainConfig) -> list[LabelledPairs]:
    """Labelled pairs of every scene of ``root/tc.osd_split`` (patches of ``REAL_CONFIG``)."""
    folder = Path(root) / tc.osd_split
    names = scene_names(folder)
    if not names:
        raise ValueError(f"no OSD scenes (*_rgb.png) in {folder}")
    out = []
    for name in names:
        sc = load_scene(folder, name)
        out.append(
            labelled_pairs(sc.rgb, sc.depth, sc.truth, sc.camera, REAL_CONFIG, tc.min_share, "real")
        )
    return out


def _stack(parts: list[LabelledPairs], which: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(features, labels, scene index of every pair)."""
    x = np.concatenate([getattr(p, which) for p in parts])
    y = np.concatenate([getattr(p, which + "_y") for p in parts])
    g = np.concatenate([np.full(len(getattr(p, which + "_y")), i) for i, p in enumerate(parts)])
    return x, y, g


def fit_svm(
    x: np.ndarray,
    y: np.ndarray,
    tc: TrainConfig,
    rng: np.random.Generator,
    cap: int,
    groups: np.ndarray | None = None,
) -> tuple[RbfSvm, Pipeline]:
    """Fits ``MinMaxScaler(-1, 1) -> sigmoid-calibrated SVC(rbf)`` on at most ``cap`` samples.

    The Platt sigmoid is fitted on cross-validated decision values: ``tc.cv_folds`` folds
    grouped by ``groups`` (the scene of each sample) when given (at most one fold per group),
    stratified folds otherwise.

    Raises:
        ValueError: If the samples hold only one class.
    """
    if len(x) > cap:
        pick = np.sort(rng.choice(len(x), size=cap, replace=False))
        x, y = x[pick], y[pick]
        groups = None if groups is None else groups[pick]
    if y.all() or not y.any():
        raise ValueError(f"training pairs hold one class only ({len(y)} samples)")
    cv: Any = tc.cv_folds
    if groups is not None and len(np.unique(groups)) >= 2:
        folds = min(tc.cv_folds, len(np.unique(groups)))
        cv = list(GroupKFold(n_splits=folds).split(x, y, groups))
    gamma = tc.gamma if tc.gamma is not None else 1.0 / x.shape[1]
    pipe = Pipeline(
        [
            ("scale", MinMaxScaler(feature_range=(-1, 1))),
            (
                "svm",
                CalibratedClassifierCV(
                    SVC(kernel="rbf", C=tc.c, gamma=gamma), method="sigmoid", ensemble=False, cv=cv
                ),
            ),
        ]
    )
    pipe.fit(x, y.astype(np.int64))
    return RbfSvm.from_pipeline(pipe), pipe


def fit_pair_model(
    parts: list[LabelledPairs], tc: TrainConfig, config: SegmentConfig = DEFAULT_CONFIG
) -> PairModel:
    """Trains both classifiers on the scenes ``parts`` (one per scene; calibration folds are
    grouped by scene) and scores them on the held-out last ``val_fraction`` of each domain."""
    rng = np.random.default_rng(tc.seed)
    train, val = [], []
    for domain in sorted({p.domain for p in parts}):
        mine = [p for p in parts if p.domain == domain]
        n_val = int(round(tc.val_fraction * len(mine)))
        train += mine[: len(mine) - n_val]
        val += mine[len(mine) - n_val :]
    info: dict[str, Any] = {
        "train_config": asdict(tc),
        "segment_config": config.to_dict(),
    }
    models = {}
    for which, cap in (("neighbour", tc.max_neighbour), ("non_neighbour", tc.max_non_neighbour)):
        x, y, g = _stack(train, which)
        svm, _ = fit_svm(x, y, tc, rng, cap, g)
        models[which] = svm
        summary: dict[str, Any] = {
            "train_pairs": int(len(y)),
            "train_positive_rate": float(y.mean()),
            "support_vectors": int(len(svm.support)),
        }
        for domain in sorted({p.domain for p in val}):
            xv, yv, _ = _stack([p for p in val if p.domain == domain], which)
            if len(yv):
                summary[f"validation_{domain}"] = probability_quality(svm.predict_proba(xv), yv)
        info[which] = summary
    info["scenes"] = {
        "train": {d: sum(p.domain == d for p in train) for d in sorted({p.domain for p in parts})},
        "validation": len(val),
    }
    return PairModel(models["neighbour"], models["non_neighbour"], info)


def source_version() -> dict[str, Any]:
    """The git commit of the checkout and whether ``envs/`` or ``perception/`` differ from it.

    The training scenes depend on the environment's code, so the model records which one made
    them. Without git or the repository (an installed copy): :func:`installed_version`.
    """
    root = Path(__file__).resolve().parents[2]

    def git(*args: str) -> str:
        run = subprocess.run(
            ["git", *args], cwd=root, capture_output=True, text=True, timeout=10, check=True
        )
        return run.stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--", "envs", "perception")
    except (OSError, subprocess.SubprocessError):
        return installed_version()
    return {"commit": commit, "uncommitted_changes": bool(dirty)}


def installed_version() -> dict[str, Any]:
    """What is known of code installed without its git checkout (a wheel, a non-editable
    install): the distribution's version and, when pip recorded one (PEP 610), the commit or
    URL it was installed from; empty when brickpile is not an installed distribution."""
    import json
    from importlib import metadata

    try:
        dist = metadata.distribution("brickpile")
    except metadata.PackageNotFoundError:
        return {}
    out: dict[str, Any] = {"version": dist.version}
    try:
        direct = json.loads(dist.read_text("direct_url.json") or "{}")
    except ValueError:
        direct = {}
    commit = direct.get("vcs_info", {}).get("commit_id")
    if commit:
        out["commit"] = commit
    elif direct.get("url"):
        out["url"] = direct["url"]
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="model file to write (.npz)")
    parser.add_argument(
        "--domain",
        choices=("sim", "real"),
        default="sim",
        help="sim: simulated training scenes (the environment's model); real: OSD learn scenes",
    )
    parser.add_argument("--scenes", type=int, default=TrainConfig.scenes, help="simulated scenes")
    parser.add_argument("--seed", type=int, default=TrainConfig.seed)
    parser.add_argument("--workers", type=int, default=TrainConfig.workers)
    parser.add_argument(
        "--osd", default=None, help="OSD root with learn/ (default: ../shared/data/osd)"
    )
    args = parser.parse_args(argv)
    tc = TrainConfig(scenes=args.scenes, seed=args.seed, workers=args.workers)
    start = time.perf_counter()
    if args.domain == "sim":
        parts, config = collect(list(range(tc.seed, tc.seed + tc.scenes)), tc), DEFAULT_CONFIG
    else:
        parts, config = collect_osd(args.osd or default_osd_root(), tc), REAL_CONFIG
    rendered = time.perf_counter()
    model = fit_pair_model(parts, tc, config)
    model.info["domain"] = args.domain
    model.info["source"] = source_version()
    model.info["seconds"] = {
        "data": round(rendered - start, 1),
        "fit": round(time.perf_counter() - rendered, 1),
    }
    model.save(args.out)
    print(json.dumps(model.info, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
