"""Grasp outcomes on BrickPile-v0: how sparse the reward is, and how reachable a layout is.

Run ``python -m experiments.bench.bench_outcomes [--steps 300] [--layout pile] [--oracle]``:

* default: episodes of ``--steps`` poses ``[x, y, z, yaw]`` drawn uniformly from the action
  space's first four bounds (seeded; the env's default opening), the default 12 bricks and
  6 moves: the reward an untrained RL agent sees;
* ``--oracle``: one oracle grasp (``envs.oracle.oracle_grasp``) of the highest graspable
  brick (closing width <= 4 cm) in each of ``--steps`` fresh scenes: what the arm can do in
  the layout (e.g. ``--layout bin``: whether the bin's walls leave its bricks reachable).

Both run without the sensor render (outcomes do not depend on it) and print the share of each
outcome with a 95% Wilson interval.
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np
from gymnasium import spaces
from scipy.stats import binomtest

from brickpile.interface import ACTION_HIGH, ACTION_LOW
from envs import BrickPileEnv
from envs.oracle import oracle_grasp


def random_outcomes(steps: int, layout: str, seed: int = 0) -> collections.Counter[str]:
    """Outcome counts of ``steps`` uniformly random actions in fresh 6-move episodes."""
    env = BrickPileEnv(render_sensor=False, layout=layout)
    # The pose part of the space, float32 as the whole space was before the opening joined it:
    # the same draws as the figures in BENCHMARKS.md.
    poses = spaces.Box(ACTION_LOW[:4].astype(np.float32), ACTION_HIGH[:4].astype(np.float32))
    poses.seed(seed)
    counts: collections.Counter[str] = collections.Counter()
    episode = 0
    while sum(counts.values()) < steps:
        env.reset(seed=seed * 100_000 + episode)
        episode += 1
        done = False
        while not done and sum(counts.values()) < steps:
            _, _, terminated, truncated, info = env.step(poses.sample())
            counts[info["outcome"]] += 1
            done = terminated or truncated
    env.close()
    return counts


def oracle_outcomes(scenes: int, layout: str, seed: int = 0) -> collections.Counter[str]:
    """Outcome counts of one oracle grasp of the highest graspable brick per fresh scene."""
    env = BrickPileEnv(render_sensor=False, layout=layout)
    counts: collections.Counter[str] = collections.Counter()
    for scene in range(scenes):
        _, info = env.reset(seed=seed * 100_000 + scene)
        o = info["objects"]
        graspable = [i for i in range(len(o["pos"])) if oracle_grasp(o, i)[1] <= 0.04]
        if not graspable:
            counts["none graspable"] += 1
            continue
        i = max(graspable, key=lambda k: o["pos"][k, 2])
        counts[env.step(oracle_grasp(o, i)[0])[4]["outcome"]] += 1
    env.close()
    return counts


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--layout", default="pile")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--oracle", action="store_true", help="oracle grasps, one per scene")
    args = parser.parse_args(argv)
    t = time.perf_counter()
    run = oracle_outcomes if args.oracle else random_outcomes
    counts = run(args.steps, args.layout, args.seed)
    wall = time.perf_counter() - t
    n = sum(counts.values())
    what = "oracle grasps" if args.oracle else "random actions"
    print(f"{n} {what}, layout {args.layout}, {wall:.0f} s wall")
    for outcome, k in counts.most_common():
        lo, hi = binomtest(k, n).proportion_ci(method="wilson")
        print(f"  {outcome:12s} {k:4d}  {100 * k / n:5.1f}%  [{100 * lo:.1f}, {100 * hi:.1f}]")


if __name__ == "__main__":
    main()
