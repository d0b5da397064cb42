"""Benchmark ``best-grasp``'s decision (candidate poses and their valuation) against best-object's.

    python -m experiments.bench.bench_poses                      # 8 default scenes
    python -m experiments.bench.bench_poses --perception osd --env palette=1 layout=bin

Each scene is reset once and one belief is built at the paper's sampler settings (not timed);
then, on that belief, best-object decides, :func:`agents.poses.pose_candidates` ("framing") and
:func:`agents.poses.pose_values` run, and best-grasp decides (each ``--repeats`` times, the
fastest kept). Reported: the medians over the scenes, and best-grasp's decision as a ratio of
best-object's in the same run.
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import BeliefPipeline, make_agent
from agents.poses import candidate_summary, pose_candidates, pose_values
from experiments.compare import parse_literal


def _fastest(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--seed", type=int, default=7300, help="reset seeds seed, seed + 1, ...")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--perception", default="sim")
    parser.add_argument("--env", nargs="*", default=[], help="KEY=VALUE env options")
    args = parser.parse_args(argv)
    options = {}
    for item in args.env:
        key, _, value = item.partition("=")
        options[key] = parse_literal(value)
    env = gym.make("BrickPile-v0", **options)
    pipeline = BeliefPipeline(segmenter=args.perception)
    best_object, best_grasp = make_agent("best-object"), make_agent("best-grasp")
    obs, info = env.reset(seed=args.seed - 1)  # warm-up: numba kernels, finger tables
    best_grasp.decide(pipeline.build(obs, info, 0))
    rows = []
    for s in range(args.scenes):
        obs, info = env.reset(seed=args.seed + s)
        belief = pipeline.build(obs, info, s)
        cands = pose_candidates(belief)
        rows.append(
            {
                "best_object": _fastest(lambda b=belief: best_object.decide(b), args.repeats),
                "framing": _fastest(lambda b=belief: pose_candidates(b), args.repeats),
                "values": _fastest(lambda b=belief, c=cands: pose_values(b, c), args.repeats),
                "best_grasp": _fastest(lambda b=belief: best_grasp.decide(b), args.repeats),
                "hypotheses": len(belief.hypotheses),
                "segments": belief.graph.n_segments,
                **candidate_summary(cands),
            }
        )
    env.close()
    med = {k: float(np.median([r[k] for r in rows])) for k in rows[0]}
    print(f"# {platform.processor() or platform.machine()}, {args.scenes} scenes, {args.env}")
    print(
        f"median per belief: {med['segments']:.0f} segments, {med['hypotheses']:.0f} hypotheses, "
        f"{med['poses']:.0f} poses ({med['part_poses']:.0f} on parts), "
        f"{med['candidates']:.0f} candidates"
    )
    print("| stage | median ms | max ms |")
    print("|---|---:|---:|")
    for key in ("best_object", "framing", "values", "best_grasp"):
        print(f"| {key} | {1e3 * med[key]:.2f} | {1e3 * max(r[key] for r in rows):.2f} |")
    ratio = med["best_grasp"] / med["best_object"]
    print(f"best-grasp / best-object decision (medians): {ratio:.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
