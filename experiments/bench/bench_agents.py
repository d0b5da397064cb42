"""Benchmark the whole decision cycle: observation -> perception -> sampler -> planning -> decision.

    python -m experiments.bench.bench_agents            # 8 scenes, the paper's sampler settings
    python -m experiments.bench.bench_agents --scenes 20
    python -m experiments.bench.bench_agents --poses --scenes 8     # best-grasp's decision
    python -m experiments.bench.bench_agents --poses --perception osd --env palette=1 layout=bin

``--poses``: on each belief (the paper's sampler settings, not timed) best-object decides,
``agents.poses.pose_candidates`` ("framing") and ``agents.poses.pose_values`` run, and
best-grasp, best-grasp-push and best-grasp-push-held (12 moves left, their pushes valued)
decide, each ``--repeats`` times (the fastest kept); the medians over the scenes and each
decision as a ratio of best-object's in the same run, with the CPU time (process time, what
other processes' load changes least) beside the wall time; then best-grasp's stages: its pairs
(``agents.poses.pose_pairs``) and its seeing utility's height map, scalars and crops + CNN.
All with the BLAS threads episodes play with (``experiments.episode.EPISODE_BLAS_THREADS``);
the load average is printed beside the figures.

Each scene is reset once (not timed), then one belief is built at the paper's sampler settings
and every rule decides on it. Reported: median and 90th percentile per stage, and the share of
the cycle each stage takes. The paper's figure for comparison: 8.8 s of MCMC in a 79.9 s cycle.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np
from threadpoolctl import threadpool_limits

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import BeliefPipeline, build_belief, load_grasp_model, make_agent
from agents.poses import candidate_summary, pose_candidates, pose_pairs, pose_values
from experiments.compare import parse_literal
from experiments.episode import EPISODE_BLAS_THREADS
from perception import load_default_model
from sampler import SamplerConfig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bricks", type=int, default=12)
    parser.add_argument("--poses", action="store_true", help="time best-grasp (see above)")
    parser.add_argument("--repeats", type=int, default=3, help="--poses: repeats per belief")
    parser.add_argument("--perception", default="sim", help="--poses: the segmenter")
    parser.add_argument("--env", nargs="*", default=[], help="--poses: KEY=VALUE env options")
    args = parser.parse_args(argv)
    if args.poses:
        return poses(args)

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


def _fastest(fn, repeats: int) -> tuple[float, float]:
    """The shortest wall time and the shortest CPU time (process time) of ``repeats`` calls."""
    wall, cpu = np.inf, np.inf
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def poses(args: argparse.Namespace) -> int:
    """``--poses``: best-grasp's decision against best-object's on the same beliefs."""
    options = {}
    for item in args.env:
        key, _, value = item.partition("=")
        options[key] = parse_literal(value)
    env = gym.make("BrickPile-v0", **options)
    pipeline = BeliefPipeline(segmenter=args.perception)
    with threadpool_limits(limits=EPISODE_BLAS_THREADS):
        rows = _time_poses(args, env, pipeline)
    env.close()
    _print_poses(args, rows)
    return 0


def _time_poses(args: argparse.Namespace, env, pipeline: BeliefPipeline) -> list[dict]:
    from agents.poses import forget

    best_object = make_agent("best-object")
    geometry, seeing = make_agent("best-grasp", utility="geometry"), make_agent("best-grasp")
    obs, info = env.reset(seed=10_000)  # warm-up: numba kernels, finger tables
    seeing.decide(pipeline.build(obs, info, 0))

    def fresh(agent):  # a decision without what the last one kept (candidates, logits)
        return lambda b: (forget(), agent.decide(b))

    rows = []
    for s in range(args.scenes):
        obs, info = env.reset(seed=args.seed + s)
        belief = pipeline.build(obs, info, s)
        cands = pose_candidates(belief)
        timed = {
            "best_object": best_object.decide,
            "framing": pose_candidates,
            "values_geometry": lambda b, c=cands: (forget(), pose_values(b, c, geometry.utility)),
            "best_grasp_geometry": fresh(geometry),
            "best_grasp": fresh(seeing),
            # made per decision: it counts its decisions (moves left) and its last push
            "best_grasp_push": lambda b: (
                forget(),
                make_agent("best-grasp-push", max_moves=12).decide(b),
            ),
            "best_grasp_push_held": lambda b: (
                forget(),
                make_agent("best-grasp-push-held", max_moves=12).decide(b),
            ),
            "pairs": lambda b, c=cands: (forget(), pose_pairs(b, c)),
            **_seeing_stages(belief, cands, seeing.utility.detector),
        }
        times = {k: _fastest(lambda f=f, b=belief: f(b), args.repeats) for k, f in timed.items()}
        rows.append(
            {
                **{k: wall for k, (wall, _) in times.items()},
                **{f"{k}_cpu": cpu for k, (_, cpu) in times.items()},
                "hypotheses": len(belief.hypotheses),
                "segments": belief.graph.n_segments,
                **candidate_summary(cands),
            }
        )
    return rows


def _seeing_stages(belief, cands, detector) -> dict:
    """The seeing utility's detector logits (``agents.pose_utility.pose_detector_logits``) in
    its stages: the height map and its top surfaces, the scalars, the crops and the network."""
    from agents.detector import grasp_crops, height_map, top_surfaces
    from agents.pose_utility import pose_scalars

    frame = belief.frame
    hmap = height_map(frame.depth, frame.camera)
    labels, _ = top_surfaces(hmap)
    fixed = np.zeros((0, 3)) if frame.obstacles is None else np.asarray(frame.obstacles, float)
    args = (hmap, labels, cands.poses, cands.pose, cands.opening, fixed)
    scalars, lab_of = pose_scalars(*args)
    return {
        "height_map": lambda b: top_surfaces(height_map(b.frame.depth, b.frame.camera)),
        "scalars": lambda b: pose_scalars(*args),
        "crops_cnn": lambda b: detector.logit(
            detector.trunk(grasp_crops(hmap, labels, cands.poses, lab_of))[cands.pose], scalars
        ),
    }


def _print_poses(args: argparse.Namespace, rows: list[dict]) -> None:
    med = {k: float(np.median([r[k] for r in rows])) for k in rows[0]}
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(
        f"# {platform.processor() or platform.machine()}, {args.scenes} scenes, {args.env}, "
        f"{EPISODE_BLAS_THREADS} BLAS thread(s), load average {load}"
    )
    print(
        f"median per belief: {med['segments']:.0f} segments, {med['hypotheses']:.0f} hypotheses, "
        f"{med['poses']:.0f} poses ({med['part_poses']:.0f} on parts), "
        f"{med['candidates']:.0f} candidates"
    )
    print("| stage | median ms | max ms | median CPU ms | median / best-object's |")
    print("|---|---:|---:|---:|---:|")
    for key in [k for k in rows[0] if f"{k}_cpu" in rows[0]]:
        ratio = med[key] / med["best_object"]
        print(
            f"| {key} | {1e3 * med[key]:.2f} | {1e3 * max(r[key] for r in rows):.2f} "
            f"| {1e3 * med[f'{key}_cpu']:.2f} | {ratio:.0f} |"
        )


if __name__ == "__main__":
    raise SystemExit(main())
