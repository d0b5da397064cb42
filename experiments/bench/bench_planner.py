"""Cost of the grasp planner's turned candidates (``agents.grasp.TURNS``), as a same-run ratio.

    python -m experiments.bench.bench_planner [--scenes 6] [--repeats 5]

Each of ``--scenes`` fresh 12-brick piles is reset once and one belief is built at the paper's
sampler settings (not timed). Then ``plan_grasps`` replans every hypothesis of every belief with
the shipped turns and with none (``turns=()``), alternating, ``--repeats`` times. Reported: the
median time per belief of each, their ratio (the machine's load affects both alike), and how
many of the grasps the planner turned. Then the finger-path lookup itself: for every planned
grasp, the clearance of all other points from its path, by the numba kernel
(``FingerSweep.min_clearance``) and by the numpy path (``grasp_frame``, ``clearance_where``, a
minimum), alternating; both must agree exactly.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from agents import build_belief
from agents.belief import fixture_surface
from agents.grasp import TURNS, plan_grasps
from agents.hand import CLEARANCE_CAP, finger_sweep, grasp_frame
from envs import BrickPileEnv
from sampler import SamplerConfig


def _flat(grasp, segments, graph) -> float:
    """The belief's utilities are not timed here: a constant keeps the build cheap."""
    return 0.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.scenes < 1 or args.repeats < 1:
        parser.error("--scenes and --repeats must be at least 1")

    env = BrickPileEnv(n_bricks=12)
    jobs = []
    for s in range(args.scenes):
        obs, info = env.reset(seed=args.seed + s)
        belief = build_belief(obs, info, SamplerConfig(), seed=s, utility=_flat)
        hyps = [h.segments for h in belief.hypotheses]
        graph = belief.graph
        jobs.append((graph.points, hyps, graph.normals, fixture_surface(info.get("fixtures"))))
    env.close()

    times: dict[str, list[float]] = {"turns": [], "straight": []}
    planned: list[list] = []
    for _ in range(args.repeats):
        for key, turns in (("turns", TURNS), ("straight", ())):
            t0 = time.perf_counter()
            for points, hyps, normals, walls in jobs:
                obstacles = walls if len(walls) else None
                grasps = plan_grasps(
                    points, hyps, normals=normals, obstacles=obstacles, turns=turns
                )
                if key == "turns" and not times[key]:
                    planned.append(grasps)  # the first pass's grasps, for the lookups below
            times[key].append((time.perf_counter() - t0) / len(jobs))
    n_hyp = sum(len(job[1]) for job in jobs)
    turned = sum(g.turn != 0.0 for grasps in planned for g in grasps)
    lookups = []
    for (points, hyps, _, _), grasps in zip(jobs, planned, strict=True):
        everything = np.concatenate(points)
        owner = np.repeat(np.arange(len(points)), [len(p) for p in points])
        for hyp, g in zip(hyps, grasps, strict=True):
            others = everything[~np.isin(owner, sorted(hyp))]
            lookups.append((finger_sweep(g.opening), others, g.command, g.spread))
    kernel, numpy_path = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        fast = [sweep.min_clearance(p, a, spread) for sweep, p, a, spread in lookups]
        t1 = time.perf_counter()
        slow = []
        for sweep, p, a, spread in lookups:
            local = grasp_frame(p, a)
            values = sweep.clearance_where(local, np.abs(local[:, 0]) < spread / 2.0)
            slow.append(float(values.min()) if len(values) else CLEARANCE_CAP)
        t2 = time.perf_counter()
        if fast != slow:
            raise AssertionError("the kernel and the numpy path disagree")
        kernel.append((t1 - t0) / len(lookups))
        numpy_path.append((t2 - t1) / len(lookups))
    with_turns, straight = (float(np.median(times[k])) for k in ("turns", "straight"))
    print(
        f"machine: {platform.machine()}, {platform.processor() or 'cpu'}; "
        f"{args.scenes} beliefs, {n_hyp} hypotheses, {args.repeats} repeats"
    )
    print(f"with turns {with_turns * 1e3:.1f} ms per belief, straight only {straight * 1e3:.1f} ms")
    print(f"ratio {with_turns / straight:.2f}; {turned} of {n_hyp} grasps turned")
    k, n = float(np.median(kernel)), float(np.median(numpy_path))
    points = np.mean([len(p) for _, p, _, _ in lookups])
    print(
        f"path lookup of {points:.0f} points: kernel {k * 1e6:.0f} us, numpy {n * 1e6:.0f} us, "
        f"ratio {n / k:.1f} (identical values)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
