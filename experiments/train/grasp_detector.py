"""Train ``learned-grasp``'s detector: collect its own attempts, fit the CNN, choose the stop.

``python -m experiments.train.grasp_detector`` reproduces the shipped ``agents/grasp_detector.json``
and its weights (:data:`SHIPPED_SCENES` scenes; ``--shard K/N --collect-only`` in N processes
first collects the same scenes side by side; ``--data DIR`` keeps them, resumably):

1. **Collect** (resumable, shardable: ``experiments.train.grasp_data.collect``) scenes of 12
   bricks seeded ``grasp_data.scene_seed("grasp-detector", i)`` -- SHA-256 of the name, never
   equal to a comparison's scene seed (``experiments.protocol.derive_seed``; checked for the
   first :data:`_CHECKED_SCENES` scenes of ``--seed 0``). At every step the agent's own
   candidates are made from the depth image (``agents.detector.score_frame``) and
   :data:`EXPLORE` + 1 of them are tried from the same simulation state as float64 commands:
   :data:`EXPLORE` drawn uniformly (failures and successes of every kind of candidate) and last
   the greedy one, the largest finger clearance (min of both clearances, as the planner ranks).
   The episode goes on from one of the attempts that moved a brick
   (``grasp_data.continuation``).
2. **Train** the network (torch, CPU, one thread, seeded; mirror augmentation across the
   closing line) on the scenes with ``index % 5 != 4``; the other fifth is held out.
3. **Choose the threshold** on the training scenes: the largest predicted success below which
   at most :data:`STOP_RATE` of the training attempts succeeded, with each training scene
   predicted by a network trained on the other folds (:data:`THRESHOLD_FOLDS`).
4. **Report** held-out ROC AUC, Brier score (and the base rate's), a reliability table, and
   the same for a logistic model on the scalars alone; write the weights (``.npz``), the
   metadata (``.json``, with the weights' SHA-256) and print the report.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.detector import (
    _CONV,
    _HIDDEN,
    CROP_CELL,
    CROP_CHANNELS,
    CROP_SCALE,
    CROP_SIZE,
    DEFAULT_MODEL_FILE,
    FORMAT,
    HEIGHT_CELL,
    SCALAR_NAMES,
    file_digest,
    frame_from,
    score_frame,
    weight_shapes,
)
from experiments.train import grasp_data
from experiments.train.torch_fit import fit_binary

SHIPPED_SCENES = 200
"""Scenes of the shipped weights' collection (``grasp-detector/0..199``, 4,772 attempts)."""

NAME = "grasp-detector"
"""Name of the collection's scene seeds."""

EXPLORE = 3
"""Uniformly drawn candidates tried per state, besides the greedy one."""

SELECTORS = ("explore", "greedy")

STOP_RATE = 0.05
"""The stop threshold leaves out attempts whose training-scene success rate is at most this."""

THRESHOLD_FOLDS = 4
"""The stop threshold is chosen on cross-fitted predictions: the training scenes in this many
folds (by scene index), each predicted by a network trained on the others."""

HELD_OUT_EVERY = 5
"""Scenes with index % HELD_OUT_EVERY == HELD_OUT_EVERY - 1 are held out."""

TRAINED_IMAGE_SIZE = (480, 640)
"""Depth image size of the collection (``BrickPileEnv``'s default, which ``grasp_data.collect``
builds): the height map's cells hold about one pixel each at this size, fewer at smaller ones."""

_EPOCHS = 12
_BATCH = 64
_LR = 2e-3
_WEIGHT_DECAY = 1e-3
_CHECKED_SCENES = 1000
_RELIABILITY_BINS = 5


def collect_scene(env: Any, name: str, index: int, max_moves: int) -> dict[str, np.ndarray]:
    """One scene's attempts: per step, :data:`EXPLORE` random and one greedy candidate tried
    from the same state; arrays per attempt."""
    seed = grasp_data.scene_seed(name, index)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    rows: list[dict[str, Any]] = []
    for step in range(max_moves):
        scored = score_frame(frame_from(obs, info), None)
        cands = scored.candidates
        if not len(cands):
            break
        greedy = int(np.argmax(np.minimum(cands.scalars[:, 0], cands.scalars[:, 1])))
        others = np.setdiff1d(np.arange(len(cands)), [greedy])
        explore = rng.choice(others, size=min(EXPLORE, len(others)), replace=False)
        picks = [(0, int(c)) for c in explore] + [(1, greedy)]
        results, j = grasp_data.try_each(env, [cands.commands[c] for _, c in picks], rng)
        for (selector, c), result in zip(picks, results, strict=True):
            rows.append(
                {
                    "step": step,
                    "selector": selector,
                    "command": cands.commands[c],
                    "crop": scored.crops[cands.pose[c]].astype(np.float16),
                    "scalars": cands.scalars[c],
                    "reward": float(result[1]),
                    "outcome": result[4]["outcome"],
                    "n_candidates": len(cands),
                    "continued": False,
                }
            )
        rows[len(rows) - len(picks) + j]["continued"] = True
        obs, _, terminated, truncated, info = results[j]
        if terminated or truncated:
            break
    seconds = time.perf_counter() - t0
    n = len(rows)
    shape = (len(CROP_CHANNELS), CROP_SIZE, CROP_SIZE)
    return {
        "scene": np.full(n, index, np.int64),
        "seed": np.full(n, seed, np.int64),
        "step": np.array([r["step"] for r in rows], np.int64),
        "selector": np.array([r["selector"] for r in rows], np.int64),
        "command": np.array([r["command"] for r in rows], np.float64).reshape(-1, 5),
        "crop": np.array([r["crop"] for r in rows], np.float16).reshape(-1, *shape),
        "scalars": np.array([r["scalars"] for r in rows], np.float64).reshape(
            -1, len(SCALAR_NAMES)
        ),
        "reward": np.array([r["reward"] for r in rows], np.float64),
        "outcome": np.array([r["outcome"] for r in rows], dtype="U16"),
        "n_candidates": np.array([r["n_candidates"] for r in rows], np.int64),
        "continued": np.array([r["continued"] for r in rows], bool),
        "scene_seconds": np.full(n, seconds / max(n, 1)),
    }


def check_disjoint(name: str = NAME, scenes: int = _CHECKED_SCENES) -> None:
    """Raise if a collection seed equals a comparison scene seed of ``--seed 0``.

    Raises:
        ValueError: Naming the colliding indices.
    """
    from experiments.protocol import _SCENE, derive_seed

    ours = {grasp_data.scene_seed(name, i): i for i in range(scenes)}
    theirs = {derive_seed(0, _SCENE, i): i for i in range(scenes)}
    both = sorted(set(ours) & set(theirs))
    if both:
        pairs = ", ".join(f"{ours[s]}~{theirs[s]}" for s in both)
        raise ValueError(f"collection {name!r} shares scene seeds with the comparison: {pairs}")


def _torch_net(n_scalars: int):
    import torch
    from torch import nn

    c1, c2, c3 = _CONV
    flat = c3 * (CROP_SIZE // 8) ** 2

    class Net(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.c1 = nn.Conv2d(len(CROP_CHANNELS), c1, 3, padding=1)
            self.c2 = nn.Conv2d(c1, c2, 3, padding=1)
            self.c3 = nn.Conv2d(c2, c3, 3, padding=1)
            self.f1 = nn.Linear(flat + n_scalars, _HIDDEN)
            self.f2 = nn.Linear(_HIDDEN, 1)

        def forward(self, x: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
            for conv in (self.c1, self.c2, self.c3):
                x = torch.max_pool2d(torch.relu(conv(x)), 2)
            h = torch.relu(self.f1(torch.cat([x.flatten(1), s], dim=1)))
            return self.f2(h)[:, 0]

    return Net()


def train(
    crops: np.ndarray, scalars: np.ndarray, labels: np.ndarray, seed: int = 0, epochs: int = _EPOCHS
) -> dict[str, np.ndarray]:
    """Weights (:func:`agents.detector.weight_shapes`) trained on crops (k, C, S, S), scalars
    (k, len(SCALAR_NAMES)) and 0/1 labels (:func:`experiments.train.torch_fit.fit_binary`: CPU,
    one thread, deterministic for a seed)."""
    mean = scalars.mean(axis=0)
    scale = np.maximum(scalars.std(axis=0), 1e-6)
    x = np.asarray(crops, dtype=np.float32).copy()
    x[:, 0] *= CROP_SCALE
    s = ((scalars - mean) / scale).astype(np.float32)
    weights = fit_binary(
        lambda: _torch_net(scalars.shape[1]), [x, s], labels, seed=seed, epochs=epochs,
        batch=_BATCH, lr=_LR, weight_decay=_WEIGHT_DECAY,
    )  # fmt: skip
    weights["scalar_mean"] = mean.astype(np.float32)
    weights["scalar_scale"] = scale.astype(np.float32)
    return weights


def choose_threshold(prob: np.ndarray, labels: np.ndarray, rate: float = STOP_RATE) -> float:
    """The largest predicted success t such that the attempts predicted at most t succeeded
    in at most ``rate`` of cases (0 when even the lowest prediction's attempts exceed it)."""
    order = np.argsort(prob, kind="stable")
    p, y = np.asarray(prob)[order], np.asarray(labels, dtype=np.float64)[order]
    share = np.cumsum(y) / np.arange(1, len(y) + 1)
    ok = np.flatnonzero(share <= rate)
    return float(p[ok[-1]]) if len(ok) else 0.0


def reliability(
    prob: np.ndarray, labels: np.ndarray, bins: int = _RELIABILITY_BINS
) -> list[dict[str, float]]:
    """Equal-width bins of predicted success: count, mean prediction, observed success share."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.digitize(prob, edges[1:-1]), 0, bins - 1)
    rows = []
    for b in range(bins):
        m = which == b
        rows.append(
            {
                "low": float(edges[b]),
                "high": float(edges[b + 1]),
                "n": int(m.sum()),
                "predicted": float(prob[m].mean()) if m.any() else float("nan"),
                "observed": float(labels[m].mean()) if m.any() else float("nan"),
            }
        )
    return rows


def metrics(prob: np.ndarray, labels: np.ndarray) -> dict[str, Any]:
    """ROC AUC, Brier score, the base rate's Brier score and the reliability table."""
    from sklearn.metrics import roc_auc_score

    y = np.asarray(labels, dtype=np.float64)
    base = float(y.mean())
    return {
        "n": int(len(y)),
        "success_share": base,
        "auc": float(roc_auc_score(y, prob)) if 0 < y.sum() < len(y) else float("nan"),
        "brier": float(np.mean((prob - y) ** 2)),
        "brier_base_rate": float(np.mean((base - y) ** 2)),
        "reliability": reliability(np.asarray(prob), y),
    }


def fit_and_report(
    data: dict[str, np.ndarray], seed: int = 0, epochs: int = _EPOCHS
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Train on the training scenes, choose the threshold there, measure on the held-out ones."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from agents.detector import DetectorModel

    held = data["scene"] % HELD_OUT_EVERY == HELD_OUT_EVERY - 1
    y = (data["reward"] > 0).astype(np.float64)
    crops = data["crop"].astype(np.float32)
    weights = train(crops[~held], data["scalars"][~held], y[~held], seed, epochs)
    model = DetectorModel(weights, 0.0)
    prob = model.probability(crops, data["scalars"])
    # The threshold from predictions on training scenes a network did not see: the shipped
    # network's own predictions there are overconfident (it fits its training attempts).
    fold = data["scene"] % THRESHOLD_FOLDS
    cross = np.zeros(len(y))
    for k in range(THRESHOLD_FOLDS):
        fit, out = ~held & (fold != k), ~held & (fold == k)
        if out.any():
            w_k = train(crops[fit], data["scalars"][fit], y[fit], seed, epochs)
            cross[out] = DetectorModel(w_k, 0.0).probability(crops[out], data["scalars"][out])
    threshold = choose_threshold(cross[~held], y[~held])
    logistic = make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000))
    logistic.fit(data["scalars"][~held], y[~held])
    prob_logistic = logistic.predict_proba(data["scalars"][held])[:, 1]
    seconds = data["scene_seconds"]
    report = {
        "attempts": int(len(y)),
        "scenes": int(len(np.unique(data["scene"]))),
        "held_out_scenes": int(len(np.unique(data["scene"][held]))),
        "success_share": float(y.mean()),
        "success_share_by_selector": {
            name: float(y[data["selector"] == k].mean())
            for k, name in enumerate(SELECTORS)
            if np.any(data["selector"] == k)
        },
        "seconds_per_attempt": float(seconds.mean()),
        "threshold": threshold,
        "train": metrics(prob[~held], y[~held]),
        "train_cross_fitted": metrics(cross[~held], y[~held]),
        "held_out": metrics(prob[held], y[held]),
        "held_out_logistic_scalars": metrics(prob_logistic, y[held]),
        "held_out_greedy_only": metrics(
            prob[held & (data["selector"] == 1)], y[held & (data["selector"] == 1)]
        ),
    }
    return weights, report


def write_model(
    out: Path, weights: dict[str, np.ndarray], report: dict[str, Any], command: str
) -> None:
    """Write the weights (``<out stem>.npz``) and the metadata ``out`` with their digest."""
    shapes = weight_shapes()
    if {k: tuple(v.shape) for k, v in weights.items()} != shapes:
        raise ValueError("trained weights do not have the agent's shapes")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    npz = out.with_suffix(".npz")
    np.savez_compressed(npz, **{k: weights[k] for k in shapes})
    meta = {
        "format": FORMAT,
        "weights": npz.name,
        "sha256": file_digest(npz),
        "crop_size": CROP_SIZE,
        "crop_cell": CROP_CELL,
        "height_cell": HEIGHT_CELL,
        "channels": list(CROP_CHANNELS),
        "scalars": list(SCALAR_NAMES),
        "image_size": list(TRAINED_IMAGE_SIZE),
        "threshold": report["threshold"],
        "command": command,
        "report": report,
    }
    out.write_text(json.dumps(meta, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("runs/grasp_detector"))
    parser.add_argument(
        "--scenes",
        type=int,
        default=None,
        help=f"collect and fit exactly the scenes 0..S-1 (default {SHIPPED_SCENES}, the shipped "
        "weights'; any sharding collects the same)",
    )
    parser.add_argument(
        "--attempts", type=int, default=None, help="instead: collect until this many, fit all held"
    )
    parser.add_argument("--shard", default="0/1", help="K/N: this process's share of scenes")
    parser.add_argument("--collect-only", action="store_true")
    parser.add_argument("--no-collect", action="store_true", help="train on what is held")
    parser.add_argument("--epochs", type=int, default=_EPOCHS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", type=Path, default=Path("agents") / DEFAULT_MODEL_FILE, help="metadata file"
    )
    args = parser.parse_args(argv)
    if args.scenes is not None and args.attempts is not None:
        parser.error("give --scenes or --attempts, not both")
    for flag in ("scenes", "attempts", "epochs"):
        value = getattr(args, flag)
        if value is not None and value < 1:
            parser.error(f"--{flag}={value} must be at least 1")
    try:
        shard = grasp_data.parse_shard(args.shard)
    except ValueError as err:
        parser.error(str(err))
    if args.attempts is None and args.scenes is None:
        args.scenes = SHIPPED_SCENES
    check_disjoint()
    if not args.no_collect:
        grasp_data.collect(
            args.data, args.attempts or 0, NAME, log=sys.stderr, shard=shard,
            scene=collect_scene, scenes=args.scenes,
        )  # fmt: skip
    if args.collect_only:
        return 0
    data = grasp_data.load(args.data, args.scenes)
    weights, report = fit_and_report(data, args.seed, args.epochs)
    command = "python -m experiments.train.grasp_detector " + " ".join(argv or sys.argv[1:])
    write_model(args.out, weights, report, command.strip())
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
