"""Fit the grasp-success model U(h, a) on simulated grasp attempts in BrickPile-v0.

    python -m agents.fit_utility --out agents/grasp_success.json --attempts 400 --seed 0

Attempts come from the real pipeline: each step builds a belief (perception + a small sampler)
and grasps a hypothesis drawn uniformly from those with a valid grasp, so the data covers the
hypotheses the agents will meet (true bricks, merged bricks, fragments). The label is the
environment's reward (a brick reached the drop zone). The model is a standardised logistic
regression; calibration is reported from 5-fold cross-validated predictions (Brier score and a
reliability table), and everything — settings, seeds, data summary, metrics — is stored with the
parameters in a JSON file.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from agents.grasp import FEATURE_NAMES
from agents.utility import GraspSuccessModel

# The seeds of the scenes used for fitting start here, far from the experiments' scene seeds
# (which are drawn from SeedSequence(--seed) and are < 2**31 but practically never this small).
_SCENE_SEED_BASE = 900_000


def collect(attempts: int, seed: int, n_bricks: int = 12, progress: bool = True):
    """Run grasp attempts and return (features (k, F), labels (k,), outcomes list)."""
    import gymnasium as gym

    import envs  # noqa: F401
    from agents.belief import build_belief
    from sampler import SamplerConfig

    # Planning only needs the features, not U: a flat placeholder utility avoids needing a model.
    flat = GraspSuccessModel(
        FEATURE_NAMES,
        np.zeros(len(FEATURE_NAMES)),
        np.ones(len(FEATURE_NAMES)),
        np.zeros(len(FEATURE_NAMES)),
        0.0,
    )
    config = SamplerConfig(n_ess=50, n_start=20, n_particles=500)
    rng = np.random.default_rng(seed)
    env = gym.make("BrickPile-v0", n_bricks=n_bricks, max_moves=6)
    feats, labels, outcomes = [], [], []
    scene = 0
    t0 = time.perf_counter()
    while len(labels) < attempts:
        obs, info = env.reset(seed=_SCENE_SEED_BASE + seed * 10_000 + scene)
        scene += 1
        done = False
        while not done and len(labels) < attempts:
            belief = build_belief(
                obs, info, config, seed=int(rng.integers(2**31 - 1)), utility=flat
            )
            valid = [h for h in belief.hypotheses if h.grasp.valid]
            if not valid:
                break
            h = valid[int(rng.integers(len(valid)))]
            obs, reward, terminated, truncated, info = env.step(h.grasp.action.astype(np.float32))
            feats.append(h.grasp.features())
            labels.append(int(reward > 0))
            outcomes.append(str(info.get("outcome", "")))
            done = terminated or truncated
        if progress:
            rate = np.mean(labels) if labels else 0.0
            print(
                f"\r{len(labels)}/{attempts} attempts, {scene} scenes, success {rate:.2f}, "
                f"{time.perf_counter() - t0:.0f} s",
                end="",
                file=sys.stderr,
            )
    env.close()
    if progress:
        print(file=sys.stderr)
    return np.array(feats), np.array(labels), outcomes, scene


def fit(features: np.ndarray, labels: np.ndarray, meta: dict) -> GraspSuccessModel:
    """Fit the standardised logistic regression and attach cross-validated calibration."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import brier_score_loss, roc_auc_score
    from sklearn.model_selection import StratifiedKFold, cross_val_predict
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    if len(np.unique(labels)) < 2:
        raise ValueError("grasp attempts were all successes or all failures: cannot fit")
    pipe = make_pipeline(StandardScaler(), LogisticRegression(C=1.0, max_iter=1000))
    cv = StratifiedKFold(n_splits=5, shuffle=True, random_state=0)
    p_cv = cross_val_predict(pipe, features, labels, cv=cv, method="predict_proba")[:, 1]
    pipe.fit(features, labels)
    scaler, logreg = pipe[0], pipe[1]
    bins = np.linspace(0, 1, 6)
    which = np.clip(np.digitize(p_cv, bins) - 1, 0, len(bins) - 2)
    table = []
    for b in range(len(bins) - 1):
        sel = which == b
        if sel.any():
            table.append(
                {
                    "bin": [float(bins[b]), float(bins[b + 1])],
                    "n": int(sel.sum()),
                    "predicted": float(p_cv[sel].mean()),
                    "observed": float(labels[sel].mean()),
                }
            )
    meta = dict(meta)
    meta["metrics"] = {
        "n": int(len(labels)),
        "success_rate": float(labels.mean()),
        "brier_cv": float(brier_score_loss(labels, p_cv)),
        "brier_base_rate": float(brier_score_loss(labels, np.full(len(labels), labels.mean()))),
        "roc_auc_cv": float(roc_auc_score(labels, p_cv)),
        "reliability_cv": table,
    }
    return GraspSuccessModel(
        FEATURE_NAMES,
        scaler.mean_,
        scaler.scale_,
        logreg.coef_[0],
        float(logreg.intercept_[0]),
        meta,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--attempts", type=int, default=400)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bricks", type=int, default=12)
    parser.add_argument("--data", type=Path, help="also save the raw attempts (.npz)")
    args = parser.parse_args(argv)
    if args.attempts < 20:
        parser.error("--attempts must be at least 20")
    t0 = time.perf_counter()
    x, y, outcomes, scenes = collect(args.attempts, args.seed, args.bricks)
    if args.data:
        np.savez_compressed(args.data, features=x, labels=y, outcomes=np.array(outcomes))
    meta = {
        "command": "python -m agents.fit_utility " + " ".join(argv or sys.argv[1:]),
        "attempts": args.attempts,
        "seed": args.seed,
        "bricks": args.bricks,
        "scenes": scenes,
        "scene_seed_base": _SCENE_SEED_BASE,
        "outcomes": {o: outcomes.count(o) for o in sorted(set(outcomes))},
        "seconds": round(time.perf_counter() - t0, 1),
    }
    model = fit(x, y, meta)
    model.save(args.out)
    print(json.dumps(model.meta["metrics"], indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
