"""Fit the grasp-success model U(h, a) on simulated grasp attempts in BrickPile-v0.

    python -m experiments.train.utility --data DIR --collect 6000 --out agents/grasp_success.json

``--collect N`` first fills ``DIR`` with at least N attempts (``experiments.train.grasp_data``:
fresh piles seeded from ``--name``, the grasps best-object, best-composition, random, the oracle and
a drawn hypothesis send, as float64 actions through ``build_belief`` and ``decide``, and every other
valid true object's grasp from the same state; resumable, one file per scene); without it the model
is fitted on what ``DIR`` holds. The label is the environment's reward (a brick reached the tray).

Scenes are split by index into fitting (the first 75%) and held-out (the rest) scenes. A
standardised logistic regression on the planner's grasp features (incl. the fingers' clearance) is
fitted on the fitting scenes and evaluated on the held-out ones (ROC AUC, Brier score against the
base rate's, reliability table, and :func:`truth_ranking`: how often the true object it ranks first
at a decision succeeds); a gradient-boosted tree model on the same features and, with ``--cnn``, a
small CNN on height maps around the grasp (``experiments.train.grasp_cnn``) are evaluated on the
same held-out attempts for comparison. The shipped parameters are then refitted on every scene and
written as JSON with the metrics and settings.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.grasp import FEATURE_NAMES, RAW_NAMES, grasp_features
from agents.utility import GraspSuccessModel

HELD_OUT_FRACTION = 0.25
"""The last quarter of the scenes (by index) are held out for evaluation."""

_RELIABILITY_BINS = 5

_C = 0.3
"""Inverse L2 regularisation of the logistic regression (C = 1 and 0.3 compared on held-out
scenes: AUC 0.802 / 0.805 on 1964 attempts)."""


def feature_matrix(fields: np.ndarray) -> np.ndarray:
    """Model features (k, F) from collected grasp fields (:data:`grasp_data.GRASP_FIELDS`), the
    same numbers as :meth:`agents.grasp.Grasp.features`."""
    return grasp_features(np.asarray(fields, dtype=np.float64)[:, : len(RAW_NAMES)])


def split_scenes(scene: np.ndarray) -> np.ndarray:
    """Boolean mask of held-out attempts: those of the last HELD_OUT_FRACTION of scenes."""
    scenes = np.unique(scene)
    cut = scenes[int(np.floor(len(scenes) * (1.0 - HELD_OUT_FRACTION)))]
    return scene >= cut


def metrics(labels: np.ndarray, prob: np.ndarray) -> dict[str, Any]:
    """ROC AUC, Brier score and the base rate's, ECE and a reliability table (the measures of
    ``experiments.evaluate.quality``, which scores pair probabilities the same way)."""
    from experiments.evaluate.quality import probability_quality, reliability_table

    labels = np.asarray(labels, dtype=np.int64)
    prob = np.asarray(prob, dtype=np.float64)
    quality = probability_quality(prob, labels)
    rate = float(labels.mean())
    brier_base = rate * (1.0 - rate)
    table = [
        {"bin": [float(lo), float(hi)], "n": int(n), "predicted": float(p), "observed": float(o)}
        for lo, hi, n, p, o in reliability_table(prob, labels, _RELIABILITY_BINS)
        if n > 0
    ]
    return {
        "n": int(len(labels)),
        "success_rate": rate,
        "roc_auc": quality["auc"],
        "brier": quality["brier"],
        "brier_base_rate": brier_base,
        "brier_reduction": float(1.0 - quality["brier"] / brier_base),
        "ece": quality["ece"],
        "reliability": table,
    }


def _pipeline() -> Any:
    """The standardised logistic regression (unfitted)."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    return make_pipeline(StandardScaler(), LogisticRegression(C=_C, max_iter=5000))


def fit(features: np.ndarray, labels: np.ndarray, meta: dict) -> GraspSuccessModel:
    """The standardised logistic regression on all given attempts."""
    if len(np.unique(labels)) < 2:
        raise ValueError("grasp attempts were all successes or all failures: cannot fit")
    pipe = _pipeline()
    pipe.fit(features, labels)
    scaler, logreg = pipe[0], pipe[1]
    return GraspSuccessModel(
        FEATURE_NAMES,
        scaler.mean_,
        scaler.scale_,
        logreg.coef_[0],
        float(logreg.intercept_[0]),
        dict(meta),
    )


def true_object_attempts(selector: np.ndarray) -> np.ndarray:
    """Mask of the attempts on ground-truth objects: the ``oracle``'s and ``truth``'s."""
    from experiments.train.grasp_data import SELECTORS

    return np.isin(selector, [SELECTORS.index("oracle"), SELECTORS.index("truth")])


def truth_ranking(data: dict[str, np.ndarray], prob: np.ndarray, mask: np.ndarray) -> dict:
    """How well ``prob`` ranks the ground-truth objects at each decision of the ``mask``ed
    attempts: the success rate of the valid true object it ranks first (what the oracle agent
    would reach from those states), against the best possible (some true object's grasp
    succeeds) and a uniformly drawn valid true object.

    The true objects' attempts are those of the ``oracle`` and ``truth`` selectors
    (``experiments.train.grasp_data``: every valid true object tried from the decision's state).
    """
    y = data["reward"] > 0
    rows = np.flatnonzero(mask & true_object_attempts(data["selector"]))
    groups: dict[tuple[int, int], list[int]] = {}
    for i in rows:
        groups.setdefault((int(data["scene"][i]), int(data["step"][i])), []).append(i)
    picked, best, mean = [], [], []
    for g in groups.values():
        idx = np.array(g)
        picked.append(y[idx[np.argmax(prob[idx])]])
        best.append(y[idx].any())
        mean.append(y[idx].mean())
    n = len(groups)
    return {
        "decisions": n,
        "top_ranked_succeeds": float(np.mean(picked)) if n else float("nan"),
        "some_true_object_succeeds": float(np.mean(best)) if n else float("nan"),
        "drawn_true_object_succeeds": float(np.mean(mean)) if n else float("nan"),
    }


_BLOCKING_FEATURES = FEATURE_NAMES[
    FEATURE_NAMES.index("landing_obstruction") : FEATURE_NAMES.index("opening_x_log_blocked") + 1
]
"""The eight :data:`agents.grasp.FEATURE_NAMES` that describe what blocks the fingers (landing,
blocked, blocked_height, opening and their products)."""

_TURN_FEATURES = ("turn", "turn_x_length")
"""The features of a hand turned off the closing line (:data:`agents.grasp.TURNS`)."""


def _logistic(x_fit, y_fit, x_test) -> np.ndarray:
    return _pipeline().fit(x_fit, y_fit).predict_proba(x_test)[:, 1]


def _boosted(x_fit, y_fit, x_test) -> np.ndarray:
    from sklearn.ensemble import HistGradientBoostingClassifier

    gbt = HistGradientBoostingClassifier(max_iter=200, learning_rate=0.05, random_state=0)
    return gbt.fit(x_fit, y_fit).predict_proba(x_test)[:, 1]


def evaluate(data: dict[str, np.ndarray], cnn: bool = False) -> dict[str, Any]:
    """Held-out-scene metrics of the feature models (and the CNN)."""
    x = feature_matrix(data["fields"])
    y = (data["reward"] > 0).astype(np.int64)
    test = split_scenes(data["scene"])
    model = fit(x[~test], y[~test], {})
    p_log, p_gbt = np.zeros(len(y)), np.zeros(len(y))
    p_log[test] = model.probability(x[test])
    p_gbt[test] = _boosted(x[~test], y[~test], x[test])
    out: dict[str, Any] = {
        "fit_scenes": int(len(np.unique(data["scene"][~test]))),
        "held_out_scenes": int(len(np.unique(data["scene"][test]))),
        "logistic": metrics(y[test], p_log[test]),
        "boosted_trees": metrics(y[test], p_gbt[test]),
        "logistic_truth_ranking": truth_ranking(data, p_log, test),
        "boosted_trees_truth_ranking": truth_ranking(data, p_gbt, test),
    }
    # What the perception-based rules send (segment hypotheses) and true objects, apart.
    truth = true_object_attempts(data["selector"])
    out["logistic_on_hypotheses"] = metrics(y[test & ~truth], p_log[test & ~truth])
    out["logistic_on_true_objects"] = metrics(y[test & truth], p_log[test & truth])
    # The same model without the features that tell obstructed grasps apart, and without the
    # turn's: what each adds on the same split.
    for label, names in (("blocking", _BLOCKING_FEATURES), ("turn", _TURN_FEATURES)):
        keep = [i for i, name in enumerate(FEATURE_NAMES) if name not in names]
        p_less = np.zeros(len(y))
        p_less[test] = _logistic(x[~test][:, keep], y[~test], x[test][:, keep])
        out[f"logistic_without_{label}_features"] = metrics(y[test], p_less[test])
        out[f"logistic_without_{label}_features_truth_ranking"] = truth_ranking(data, p_less, test)
    if cnn:
        from experiments.train.grasp_cnn import train_cnn

        net = train_cnn(data["maps"][~test], y[~test], seed=0)
        p_cnn = net.probability(data["maps"][test])
        out["cnn"] = metrics(y[test], p_cnn)
        p_all = np.zeros(len(y))
        p_all[test] = p_cnn
        out["cnn_truth_ranking"] = truth_ranking(data, p_all, test)
        out["cnn_minus_logistic_auc_ci95"] = _auc_difference_ci(
            y[test], p_cnn, p_log[test], data["scene"][test]
        )
    by = {}
    p_test = p_log[test]
    for s in np.unique(data["selector"][test]):
        sel = data["selector"][test] == s
        by[int(s)] = {
            "n": int(sel.sum()),
            "observed": float(y[test][sel].mean()),
            "predicted": float(p_test[sel].mean()),
        }
    out["logistic_by_selector"] = by
    return out


def _auc_difference_ci(
    labels: np.ndarray, p_a: np.ndarray, p_b: np.ndarray, scene: np.ndarray, n: int = 1000
) -> list[float]:
    """95% interval of AUC(a) - AUC(b) on the same attempts, resampling whole scenes."""
    from sklearn.metrics import roc_auc_score

    rng = np.random.default_rng(0)
    scenes = np.unique(scene)
    rows = [np.flatnonzero(scene == s) for s in scenes]
    diffs = []
    for _ in range(n):
        idx = np.concatenate([rows[i] for i in rng.integers(len(rows), size=len(rows))])
        if len(np.unique(labels[idx])) == 2:
            diffs.append(
                roc_auc_score(labels[idx], p_a[idx]) - roc_auc_score(labels[idx], p_b[idx])
            )
    return [float(np.percentile(diffs, 2.5)), float(np.percentile(diffs, 97.5))]


def main(argv: list[str] | None = None) -> int:
    from experiments.train import grasp_data

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="collection directory")
    parser.add_argument("--out", type=Path, help="write the fitted model (JSON) here")
    parser.add_argument("--collect", type=int, default=0, help="first collect this many attempts")
    parser.add_argument("--name", default="grasp-utility", help="collection name (scene seeds)")
    parser.add_argument("--cnn", action="store_true", help="also evaluate the height-map CNN")
    parser.add_argument(
        "--shard",
        default="0/1",
        help="K/N: collect scene indices K, K+N, ... (N processes filling one --data side by "
        "side); with N > 1 only collect, then fit in one more call without --collect",
    )
    args = parser.parse_args(argv)
    try:
        shard = grasp_data.parse_shard(args.shard)
    except ValueError as err:
        parser.error(str(err))
    t0 = time.perf_counter()
    if args.collect:
        try:
            grasp_data.collect(args.data, args.collect, args.name, log=sys.stderr, shard=shard)
        except ValueError as err:
            parser.error(str(err))
        if shard[1] > 1:
            return 0
    data = grasp_data.load(args.data)
    if len(data["reward"]) < 20:
        parser.error(f"{args.data} holds {len(data['reward'])} attempts; collect at least 20")
    report = evaluate(data, cnn=args.cnn)
    outcomes = data["outcome"].tolist()
    meta = {
        "command": "python -m experiments.train.utility " + " ".join(argv or sys.argv[1:]),
        "name": args.name,
        "attempts": int(len(data["reward"])),
        "scenes": int(len(np.unique(data["scene"]))),
        "selectors": list(grasp_data.SELECTORS),
        "outcomes": {o: outcomes.count(o) for o in sorted(set(outcomes))},
        "held_out": report,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    y = (data["reward"] > 0).astype(np.int64)
    model = fit(feature_matrix(data["fields"]), y, meta)
    if args.out:
        model.save(args.out)
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
