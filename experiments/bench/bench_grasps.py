"""Grasp success of the agents on fresh piles and on isolated bricks, against their targets.

Run ``python -m experiments.bench.bench_grasps [--piles 30] [--agents oracle,best-object]
[--isolated 8] [--out grasps.json]``:

* piles: for each agent, one episode (``--max-moves``, default 6) on each of ``--piles`` fresh
  12-brick piles whose seeds are derived from ``--name``; every step runs the real pipeline
  (``agents.build_belief`` with ``--sampler`` settings, the agent's ``decide``) and sends the
  float64 action it returns. Reported: share of attempts that moved a brick (95% Wilson
  interval), bricks moved per pile, the outcome counts;
* isolated: ``--isolated`` scattered layouts of 4 bricks (one of each Duplo type), the oracle
  agent until the table is clear or 6 moves;
* ``--alternatives``: at each of the oracle's pile decisions, every other valid true object's
  grasp is also tried from the same simulation state (``snapshot`` / ``restore``) before the
  oracle's own is executed, so the episodes are the same; reported: decisions where some true
  object's grasp succeeds (what a perfect ranking of true objects would reach), failed oracle
  decisions another object would have rescued, and the mean share of valid grasps that succeed.

Targets: oracle >= 85% of pile attempts, best-object >= 70%, isolated bricks 100%.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents import build_belief, make_agent
from envs import BrickPileEnv
from experiments.analysis.statistics import wilson_interval
from experiments.protocol import name_seed
from sampler import SamplerConfig


def episode(
    env: BrickPileEnv,
    agent: str,
    seed: int,
    config: SamplerConfig | None,
    options: dict[str, Any] | None = None,
    alternatives: list[dict[str, Any]] | None = None,
) -> list[str]:
    """Outcomes of one agent's episode on the scene of ``seed``.

    With ``alternatives`` (a list to append to; the oracle only), every other valid true
    object's grasp is tried from the same state first, one record per decision.
    """
    obs, info = env.reset(seed=seed, options=options)
    rule = make_agent(agent, seed=seed)
    rng = np.random.default_rng(seed)
    outcomes = []
    done = False
    while not done:
        belief = build_belief(obs, info, config, seed=int(rng.integers(2**31 - 1)))
        decision = rule.decide(belief)
        if decision.stop:
            break
        others = {}
        if alternatives is not None and belief.truth is not None:
            snap = env.snapshot()
            for j, h in enumerate(belief.truth):
                if h.grasp.valid and j != decision.hypothesis:
                    env.restore(snap)
                    others[j] = (str(env.step(h.grasp.command)[4]["outcome"]), h.success)
            env.restore(snap)
        obs, _, terminated, truncated, info = env.step(decision.action)
        outcomes.append(str(info["outcome"]))
        if alternatives is not None:
            others[decision.hypothesis] = (outcomes[-1], decision.success)
            alternatives.append({"chosen": decision.hypothesis, "tried": others})
        done = terminated or truncated
    return outcomes


def summarise_alternatives(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Upper bound of a perfect ranking of true objects, from :func:`episode`'s records."""
    won = [[o == "success" for o, _ in r["tried"].values()] for r in records]
    failed = [
        r for r, w in zip(records, won, strict=True) if r["tried"][r["chosen"]][0] != "success"
    ]
    rescued = [r for r in failed if any(o == "success" for o, _ in r["tried"].values())]
    gaps = [
        r["tried"][r["chosen"]][1] - max(u for o, u in r["tried"].values() if o == "success")
        for r in rescued
    ]
    return {
        "decisions": len(records),
        "some_true_object_succeeds": sum(any(w) for w in won),
        "oracle_failed": len(failed),
        "another_object_would_have_succeeded": len(rescued),
        "mean_share_of_valid_grasps_succeeding": float(np.mean([np.mean(w) for w in won]))
        if won
        else float("nan"),
        "median_U_gap_chosen_minus_best_succeeding": float(np.median(gaps)) if gaps else None,
    }


def summarise(runs: list[list[str]]) -> dict[str, Any]:
    flat = [o for run in runs for o in run]
    wins = flat.count("success")
    ci = wilson_interval(wins, len(flat))
    return {
        "attempts": len(flat),
        "successes": wins,
        "rate": wins / max(1, len(flat)),
        "ci95": None if ci is None else list(ci),
        "moved_per_scene": wins / max(1, len(runs)),
        "outcomes": dict(collections.Counter(flat)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--piles", type=int, default=30)
    parser.add_argument("--agents", default="oracle,best-object")
    parser.add_argument("--isolated", type=int, default=8)
    parser.add_argument("--max-moves", type=int, default=6)
    parser.add_argument("--name", default="grasp-targets")
    parser.add_argument("--sampler", default="", help="e.g. n_ess=200,n_start=100")
    parser.add_argument("--out", type=Path)
    parser.add_argument(
        "--alternatives",
        action="store_true",
        help="at the oracle's decisions, also try every other valid true object's grasp",
    )
    args = parser.parse_args(argv)
    try:
        config = SamplerConfig.from_string(args.sampler) if args.sampler else None
    except ValueError as err:
        parser.error(str(err))
    t0 = time.perf_counter()
    report: dict[str, Any] = {
        "command": "python -m experiments.bench.bench_grasps "
        + " ".join(argv if argv is not None else sys.argv[1:])
    }
    env = BrickPileEnv(max_moves=args.max_moves)
    for agent in args.agents.split(","):
        records: list[dict[str, Any]] | None = (
            [] if args.alternatives and agent == "oracle" else None
        )
        runs = [
            episode(env, agent, name_seed(args.name, i), config, alternatives=records)
            for i in range(args.piles)
        ]
        report[agent] = summarise(runs)
        print(agent, json.dumps(report[agent]), flush=True)
        if records is not None:
            report["oracle_alternatives"] = summarise_alternatives(records)
            print("oracle alternatives", json.dumps(report["oracle_alternatives"]), flush=True)
    env.close()
    if args.isolated:
        env = BrickPileEnv(n_bricks=4, max_moves=6)
        runs = [
            episode(
                env,
                "oracle",
                name_seed(args.name + "/isolated", i),
                config,
                {"layout": "scattered"},
            )
            for i in range(args.isolated)
        ]
        env.close()
        report["isolated_oracle"] = summarise(runs)
        print("isolated oracle", json.dumps(report["isolated_oracle"]), flush=True)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    if args.out:
        args.out.write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
