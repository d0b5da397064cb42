"""Fitting and checking what the belief tracker learns from a push (BrickPile-v1).

    python -m experiments.train.push_evidence --scenes 8 --seed-name push-evidence-fit  # the fit
    python -m experiments.train.push_evidence --scenes 8                                # the check

``push-widest`` plays each scene of ``BrickPile-v1`` (its pushes alternate with ``best-grasp``'s
grasps; seeds from ``--seed-name``, disjoint from the shipped results' root seed 0 and from the
grasp episodes ``experiments.train.tracking`` fits on), with an ``agents.BeliefTracker``
beside it. After every push, each candidate connection (j, l) of the frame before it is given
its motion event (``agents.correspondence.EVENTS``: one patch moved while its neighbour stayed,
both moved with one translation, both moved differently, none) and its truth: whether the two
patches' majority true objects (that frame's ``info["segmentation"]``, read here and only here)
are one. Reported per condition and pooled:

* per event, the pairs, the share that were one object, and the log likelihood ratio that
  share implies against all pairs' (logit P(one | event) - logit P(one)): what
  ``agents.correspondence.PUSH_LLRS`` should hold (fit on ``--seed-name push-evidence-fit``,
  check on the default name);
* calibration on the pairs the push moved (an event other than none): the Brier score of the
  tracked P(c_jl) the agent held before the push and of the same pairs' P after it (the
  tracker's hindsight: the prior log-odds plus the push's motion ratio, ``PUSH_LLRS``), and
  their paired difference with a 95% bootstrap interval over pushes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

import envs  # noqa: F401  (registers BrickPile-v1)
from agents import BeliefTracker, make_agent
from agents.correspondence import EVENTS, PUSH_LLRS
from agents.episode import episode_steps, for_each_turn
from experiments.protocol import RunConfig, name_seed
from experiments.train.tracking import edge_truth

SEED_NAME = "push-evidence-check"
"""Name the check's root seed is drawn from (the fit's: ``push-evidence-fit``)."""

CONDITIONS: dict[str, dict[str, Any]] = {
    "default": {},
    "paper": {"palette": 1, "layout": "bin", "perception": "osd"},
}
"""Env settings (and the segmenter) of the conditions: the default one, and the paper's (one
colour, the bin, the pair model of household scenes: the confidently wrong segmenter)."""

N_BOOT = 2000
"""Bootstrap resamples (pushes) of the Brier difference's interval."""


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def push_pairs(config: RunConfig, scene: int) -> list[dict[str, np.ndarray]]:
    """Play one scene with ``push-widest``; per push, its previous-frame pairs' event codes,
    truth, and P(c) before and after the push."""
    env = gymnasium.make(config.env_id, **config.env_options())
    agent = make_agent("push-widest", seed=config.agent_seed(scene, "push-widest", "push-widest"))
    tracker = BeliefTracker(config.pipeline())
    previous: dict[str, Any] = {}
    pushes: list[dict[str, np.ndarray]] = []

    def on_turn(turn):
        codes = tracker.motion_codes
        if turn.step >= 1 and codes is not None and codes[2]:
            graph, code, _ = codes
            _, after = tracker.hindsight
            _, llr = tracker.motion_evidence
            ok, same = edge_truth(graph, previous["truth"])
            e = np.asarray(graph.edges, dtype=np.int64).reshape(-1, 2)[ok]
            logit = after[e[:, 0], e[:, 1]]
            pushes.append(
                {
                    "code": code[e[:, 0], e[:, 1]],
                    "same": same,
                    "before": _sigmoid(logit - llr[e[:, 0], e[:, 1]]),
                    "after": _sigmoid(logit),
                }
            )
        previous["truth"] = turn.info["segmentation"]
        return agent.decide(turn.belief)

    try:
        steps = episode_steps(
            env,
            tracker,
            seed=config.scene_seed(scene),
            belief_seed=lambda step: config.belief_seed(scene, agent.name, step),
            max_moves=config.max_moves,
        )
        for_each_turn(steps, on_turn)
    finally:
        env.close()
    return pushes


def event_table(pushes: list[dict[str, np.ndarray]]) -> list[dict[str, Any]]:
    """Per motion event: pairs, share one object, and the fitted log likelihood ratio."""
    if not pushes:
        return []
    code = np.concatenate([p["code"] for p in pushes])
    same = np.concatenate([p["same"] for p in pushes])
    base = float(same.mean()) if len(same) else float("nan")
    out = []
    for k, name in enumerate(EVENTS):
        m = code == k
        share = float(same[m].mean()) if m.any() else None
        fit = None
        if share is not None and 0.0 < share < 1.0 and 0.0 < base < 1.0:
            fit = float(np.log(share / (1 - share)) - np.log(base / (1 - base)))
        out.append({"event": name, "pairs": int(m.sum()), "one_object": share, "fitted_llr": fit})
    return out


def brier(pushes: list[dict[str, np.ndarray]], rng: np.random.Generator) -> dict[str, Any]:
    """Brier before and after on the pairs the pushes moved, with the paired difference's
    bootstrap interval over pushes."""
    moved = [
        (p["before"][m], p["after"][m], p["same"][m]) for p in pushes if (m := p["code"] > 0).any()
    ]
    if not moved:
        return {"pushes": 0, "pairs": 0}
    sq = [(((b - y) ** 2).sum(), ((a - y) ** 2).sum(), len(y)) for b, a, y in moved]
    arr = np.array(sq, dtype=np.float64)
    n = arr[:, 2].sum()
    before, after = arr[:, 0].sum() / n, arr[:, 1].sum() / n
    idx = rng.integers(0, len(arr), (N_BOOT, len(arr)))
    boot = (arr[idx, 1].sum(1) - arr[idx, 0].sum(1)) / arr[idx, 2].sum(1)
    return {
        "pushes": len(moved),
        "pairs": int(n),
        "brier_before": round(float(before), 4),
        "brier_after": round(float(after), 4),
        "after_over_before": round(float(after / before), 3) if before > 0 else None,
        "difference_95": [round(float(x), 4) for x in np.percentile(boot, [2.5, 97.5])],
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m experiments.train.push_evidence", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--scenes", type=int, default=4, help="scenes per condition")
    parser.add_argument("--max-moves", type=int, default=6)
    parser.add_argument("--seed-name", default=SEED_NAME)
    parser.add_argument(
        "--conditions",
        default=",".join(CONDITIONS),
        help="comma-separated, of " + ", ".join(CONDITIONS),
    )
    parser.add_argument("--out", default=None, help="write the report (JSON) here")
    args = parser.parse_args(argv)
    names = [c.strip() for c in args.conditions.split(",") if c.strip()]
    if args.scenes < 1 or args.max_moves < 2 or not names or set(names) - set(CONDITIONS):
        parser.error("--scenes >= 1, --max-moves >= 2 and known --conditions are needed")
    t0 = time.perf_counter()
    seed = name_seed(args.seed_name)
    report: dict[str, Any] = {
        "command": "python -m experiments.train.push_evidence "
        + " ".join(sys.argv[1:] if argv is None else argv),
        "push_llrs_used": list(PUSH_LLRS),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}",
    }
    pooled: list[dict[str, np.ndarray]] = []
    for name in names:
        env = dict(CONDITIONS[name])
        perception = env.pop("perception", "sim")
        config = RunConfig(
            seed=seed,
            max_moves=args.max_moves,
            env_kwargs=env,
            env_id="BrickPile-v1",
            perception=perception,
        )
        pushes = [p for s in range(args.scenes) for p in push_pairs(config, s)]
        pooled += pushes
        report[name] = {
            "events": event_table(pushes),
            "calibration": brier(pushes, np.random.default_rng(0)),
        }
        print(name, json.dumps(report[name]), flush=True)
    report["pooled"] = {
        "events": event_table(pooled),
        "calibration": brier(pooled, np.random.default_rng(0)),
    }
    report["seconds"] = round(time.perf_counter() - t0, 1)
    text = json.dumps(report, indent=1)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
