"""What a failed grasp tells about trying it again: the success of repeated grasps.

    python -m experiments.bench.bench_repeat                    # 8 scenes per condition
    python -m experiments.bench.bench_repeat --scenes 16 --conditions one-colour-bin

``best-object-tracked`` plays each scene (seeds from the name :data:`SEED_NAME`, disjoint from
the shipped results' root seed 0). After each of its failed grasps the next decision is a
*probe*: of the new frame's hypotheses whose freshly planned grasp repeats the failed one
(``agents.tracking.same_grasp``: within 1 cm and 0.15 rad), the one of highest expected utility
is grasped -- exactly the grasps the tracker's failure discount applies to, without the
selection of an agent that repeats only when the repeat still looks best. Reported per
condition and pooled: probes, successes with the Wilson 95% interval, the mean planned U of the
probed grasps, the Beta concentration kappa the rate implies (rate = kappa U / (kappa + 1) at
the mean U; ``agents.tracking.FAILURE_CONCENTRATION``), and the failures no current hypothesis
repeats (the replanned grasps all differ). A probe's own failure is not probed again.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import BeliefTracker, make_agent
from agents.episode import Outcome, Turn, episode_steps, for_each_turn
from agents.rules import Decision
from agents.tracking import same_grasp
from experiments.bench.bench_physics import wilson
from experiments.bench.bench_tracking import name_seed
from experiments.protocol import ENV_ID, LEGACY_PROTOCOL, RunConfig

SEED_NAME = "bench-repeat-probes"
"""Name the run's root seed is drawn from (held out: the shipped results use root seed 0)."""

CONDITIONS: dict[str, dict[str, Any]] = {
    "default": {},
    "one-colour-bin": {"palette": 1, "layout": "bin"},
}
"""Env settings of the conditions (as in the regime sweep)."""


def episode_probes(config: RunConfig, scene: int) -> tuple[list[dict[str, Any]], int]:
    """Play one scene, probing every failed grasp of the agent once: one row per probe, and
    how many failures had no current hypothesis repeating them."""
    env = gymnasium.make(ENV_ID, **config.env_options())
    agent = make_agent("best-object-tracked")
    probes: list[dict[str, Any]] = []
    skipped: list[int] = []  # failures no current hypothesis repeats (nothing to probe)
    state: dict[str, Any] = {"failed": None, "probe": None}

    def on_turn(turn: Turn) -> Decision:
        failed, state["failed"] = state["failed"], None
        state["probe"] = None
        if failed is not None:
            belief = turn.belief  # single frame: U as planned, not discounted
            same = [
                i
                for i, h in enumerate(belief.hypotheses)
                if h.grasp.valid and same_grasp(h.grasp.command, failed.action)
            ]
            if same:
                i = max(same, key=lambda k: belief.hypotheses[k].expected_utility)
                h = belief.hypotheses[i]
                probes.append(
                    {"scene": scene, "step": turn.step, "U": h.success, "existence": h.probability}
                )
                state["probe"] = Decision.grasp("probe", belief.hypotheses, i)
                return state["probe"]
            skipped.append(turn.step)
        return agent.decide(turn.belief)

    def on_outcome(outcome: Outcome) -> None:
        d = outcome.decision
        if state["probe"] is not None:
            probes[-1]["success"] = bool(outcome.reward > 0)
            probes[-1]["outcome"] = str(outcome.info.get("outcome", ""))
        elif not d.stop and not outcome.reward > 0 and not outcome.ends:
            state["failed"] = d

    try:
        steps = episode_steps(
            env,
            BeliefTracker(config.pipeline()),
            seed=config.scene_seed(scene),
            belief_seed=lambda step: config.belief_seed(scene, agent.name, step),
            max_moves=config.max_moves,
        )
        for_each_turn(steps, on_turn, on_outcome)
    finally:
        env.close()
    done = [p for p in probes if "success" in p]
    return done, len(skipped)


def summarise(name: str, probes: Sequence[dict[str, Any]], unprobed: int) -> dict[str, Any]:
    """Success of the probes, the kappa it implies, and the failures not probed."""
    n = len(probes)
    k = int(sum(p["success"] for p in probes))
    u = float(np.mean([p["U"] for p in probes])) if probes else float("nan")
    rate = k / n if n else float("nan")
    return {
        "condition": name,
        "probes": n,
        "successes": k,
        "ci": wilson(k, n) if n else [float("nan")] * 2,
        "mean_U": u,
        "kappa": rate / (u - rate) if n and rate < u else None,
        "unprobed": unprobed,
    }


def markdown(s: dict[str, Any]) -> str:
    rate = s["successes"] / s["probes"] if s["probes"] else float("nan")
    kappa = "-" if s["kappa"] is None else f"{s['kappa']:.2f}"
    return (
        f"| {s['condition']} | {s['probes']} | {s['successes']} | {rate:.2f} "
        f"[{s['ci'][0]:.2f}, {s['ci'][1]:.2f}] | {s['mean_U']:.2f} | {kappa} | {s['unprobed']} |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=8, help="scenes per condition (8)")
    parser.add_argument("--conditions", default=",".join(CONDITIONS), help="comma-separated")
    parser.add_argument("--json", default=None, help="also write the figures to this file")
    args = parser.parse_args(argv)
    names = [c for c in args.conditions.split(",") if c]
    unknown = sorted(set(names) - set(CONDITIONS))
    if unknown or args.scenes < 1:
        raise SystemExit(f"unknown conditions {unknown} or --scenes < 1")
    print(f"# bench_repeat on {platform.node()} ({os.cpu_count()} cores, shared)")
    print("| condition | probes | successes | rate [95% CI] | mean planned U | kappa | unprobed |")
    print("|---|---:|---:|---|---:|---:|---:|")
    pooled: list[dict[str, Any]] = []
    total_unprobed = 0
    out = []
    for name in names:
        config = RunConfig(
            seed=name_seed(f"{SEED_NAME}/{name}"),
            env_kwargs=CONDITIONS[name],
            protocol=LEGACY_PROTOCOL,  # the keying BENCHMARKS.md's figures were measured with
        )
        t0 = time.perf_counter()
        runs = [episode_probes(config, scene) for scene in range(args.scenes)]
        probes = [p for rows, _ in runs for p in rows]
        unprobed = sum(n for _, n in runs)
        total_unprobed += unprobed
        summary = summarise(name, probes, unprobed)
        summary["seconds"] = time.perf_counter() - t0
        out.append(summary)
        pooled.extend(probes)
        print(markdown(summary), flush=True)
    if len(names) > 1:
        out.append(summarise("pooled", pooled, total_unprobed))
        print(markdown(out[-1]), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"summaries": out, "probes": pooled}, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
