"""Benchmark the whole decision cycle: observation -> perception -> sampler -> planning -> decision.

    python -m experiments.bench.bench_agents            # 8 scenes, the paper's sampler settings
    python -m experiments.bench.bench_agents --scenes 20

Each scene is reset once (not timed), then one belief is built at the paper's sampler settings
and every rule decides on it. Reported: median and 90th percentile per stage, and the share of
the cycle each stage takes. The paper's figure for comparison: 8.8 s of MCMC in a 79.9 s cycle.
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import build_belief, load_grasp_model, make_agent
from perception import load_default_model
from sampler import SamplerConfig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bricks", type=int, default=12)
    args = parser.parse_args(argv)

    config = SamplerConfig()
    model, utility = load_default_model(), load_grasp_model()
    names = ("best-object", "best-composition", "random", "oracle")
    env = gym.make("BrickPile-v0", n_bricks=args.bricks)
    # Warm-up: compile numba kernels and load everything once.
    obs, info = env.reset(seed=10_000)
    build_belief(obs, info, config, seed=0, perception_model=model, utility=utility)
    rows = []
    for s in range(args.scenes):
        obs, info = env.reset(seed=args.seed + s)
        t0 = time.perf_counter()
        belief = build_belief(obs, info, config, seed=s, perception_model=model, utility=utility)
        t1 = time.perf_counter()
        for name in names:
            make_agent(name, seed=s).decide(belief)
        t2 = time.perf_counter()
        rows.append(
            {
                **belief.timings,
                "decision": (t2 - t1) / len(names),
                "cycle": (t1 - t0) + (t2 - t1) / len(names),
                "segments": belief.graph.n_segments,
                "hypotheses": len(belief.hypotheses),
                "cftp_horizon": belief.distribution.cftp_horizon,
                "n_generated": belief.distribution.n_generated,
            }
        )
    env.close()
    print(
        f"machine: {platform.machine()}, {platform.processor() or 'cpu'}; "
        f"scenes={args.scenes}, bricks={args.bricks}, sampler={config}"
    )
    cycle = np.median([r["cycle"] for r in rows])
    print(f"{'stage':<12}{'median ms':>11}{'p90 ms':>9}{'share':>8}")
    for key in ("perception", "sampler", "planning", "decision", "cycle"):
        vals = np.array([r[key] for r in rows]) * 1e3
        print(
            f"{key:<12}{np.median(vals):>11.1f}{np.percentile(vals, 90):>9.1f}"
            f"{np.median(vals) / (cycle * 1e3):>8.0%}"
        )
    for key in ("segments", "hypotheses", "cftp_horizon", "n_generated"):
        vals = np.array([r[key] for r in rows])
        print(f"{key:<12} median {np.median(vals):.0f}, max {vals.max():.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
