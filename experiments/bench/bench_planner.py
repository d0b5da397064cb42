"""Grasp planning per belief, against the rest of the belief's build, and a new process's
first belief.

    python -m experiments.bench.bench_planner [--scenes 5] [--bin-scenes 2] [--repeats 5]
    python -m experiments.bench.bench_planner --first-belief [--runs 3] [--cold-numba]

Planning: each of ``--scenes`` fresh 12-brick piles (and ``--bin-scenes`` in the bin layout,
whose walls are obstacles of every grasp) is reset once and one belief is built at the paper's
sampler settings (not timed). Then ``plan_grasps`` replans every hypothesis of every belief,
``--repeats`` times after one untimed pass (which loads the finger-sweep tables); reported is
the median time per belief, and beside it (the baseline of the same run) the median time the
same beliefs' perception and sampler took when they were built.

First belief: one observation is stored, then new processes each import ``agents`` and run
``build_belief`` on it (the paper's settings, the shipped models); reported is the wall time
from starting the process to its first belief, its import and ``build_belief`` shares, and the
second belief in the same process. Runs are made with the finger-sweep tables stored (the
usual case), with an empty table cache (``BRICKPILE_CACHE``: the tables built once), and with
``--cold-numba`` also with an empty numba cache (``NUMBA_CACHE_DIR``: a new machine's first
run).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pickle
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parents[2]


def _flat(grasp, segments, graph) -> float:
    """The belief's utilities are not timed here: a constant keeps the build cheap."""
    return 0.0


def _jobs(scenes: int, bin_scenes: int, seed: int) -> list[tuple]:
    """(layout, points, hypotheses, normals, obstacles, perception and sampler seconds) of one
    belief per scene."""
    from agents import build_belief
    from agents.fixtures import fixture_surface
    from envs import BrickPileEnv
    from sampler import SamplerConfig

    jobs = []
    for layout, count in (("pile", scenes), ("bin", bin_scenes)):
        if not count:
            continue
        env = BrickPileEnv(n_bricks=12, layout=layout)
        for s in range(count):
            obs, info = env.reset(seed=seed + s)
            belief = build_belief(obs, info, SamplerConfig(), seed=s, utility=_flat)
            walls = fixture_surface(info.get("fixtures"))
            hyps = [h.segments for h in belief.hypotheses]
            graph = belief.graph
            rest = belief.timings.get("perception", 0.0) + belief.timings.get("sampler", 0.0)
            jobs.append(
                (layout, graph.points, hyps, graph.normals, walls if len(walls) else None, rest)
            )
        env.close()
    return jobs


def _plan_pass(jobs: list[tuple]) -> tuple[list[list[float]], list[list[dict]]]:
    """One planning pass over every belief: [wall, CPU] seconds per belief and the grasps'
    fields (CPU time is what a loaded machine distorts least)."""
    from agents.grasp import plan_grasps

    times, grasps = [], []
    for _, points, hyps, normals, obstacles, _ in jobs:
        t0, c0 = time.perf_counter(), time.process_time()
        planned = plan_grasps(points, hyps, normals=normals, obstacles=obstacles)
        times.append([time.perf_counter() - t0, time.process_time() - c0])
        grasps.append([dataclasses.asdict(g) for g in planned])
    return times, grasps


def _planning(args: argparse.Namespace) -> int:
    jobs = _jobs(args.scenes, args.bin_scenes, args.seed)
    _, grasps = _plan_pass(jobs)  # loads the tables
    ours = [_plan_pass(jobs)[0] for _ in range(args.repeats)]
    n_hyp = sum(len(job[2]) for job in jobs)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, load {os.getloadavg()[0]:.1f}; "
        f"{len(jobs)} beliefs, {n_hyp} hypotheses, {args.repeats} repeats"
    )
    layouts = [job[0] for job in jobs]
    for layout in dict.fromkeys(layouts):
        rows = [i for i, name in enumerate(layouts) if name == layout]
        rest = float(np.median([jobs[i][5] for i in rows]))
        for k, clock in enumerate(("wall", "CPU")):
            mine = float(np.mean(np.median(np.array(ours)[:, rows, k], axis=0)))
            print(
                f"{layout} ({len(rows)} beliefs), {clock}: planning {mine * 1e3:.1f} ms per belief"
            )
        print(f"  perception + sampler of the same beliefs (wall, as built): {rest * 1e3:.1f} ms")
    turned = sum(g["turn"] != 0.0 for planned in grasps for g in planned)
    print(f"{turned} of {n_hyp} grasps turned")
    return 0


def _first_belief_worker(obs_path: str) -> int:
    t0 = time.perf_counter()
    from agents import build_belief

    t1 = time.perf_counter()
    with open(obs_path, "rb") as fh:
        obs, info = pickle.load(fh)
    t2 = time.perf_counter()
    belief = build_belief(obs, info, seed=0)
    t3 = time.perf_counter()
    done, cpu = time.time(), time.process_time()
    build_belief(obs, info, seed=0)
    t4 = time.perf_counter()
    shares = {"import": t1 - t0, "first": t3 - t2, "second": t4 - t3, "done": done, "cpu": cpu}
    print(json.dumps({**shares, "timings": belief.timings}), flush=True)
    return 0


def _first_belief(args: argparse.Namespace) -> int:
    from envs import BrickPileEnv

    env = BrickPileEnv(n_bricks=12)
    obs, info = env.reset(seed=args.seed)
    env.close()
    cases = [("tables stored", {}), ("empty table cache", {"tables": True})]
    if args.cold_numba:
        cases.append(("empty table and numba caches", {"tables": True, "numba": True}))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cpus; {args.runs} runs per case")
    with tempfile.TemporaryDirectory() as tmp:
        obs_path = Path(tmp) / "obs.pkl"
        obs_path.write_bytes(pickle.dumps((obs, info)))
        for name, cold in cases:
            runs = []
            for _ in range(args.runs):
                env = {**os.environ, "PYTHONPATH": str(_ROOT)}
                if cold.get("tables"):
                    env["BRICKPILE_CACHE"] = tempfile.mkdtemp(dir=tmp)
                if cold.get("numba"):
                    env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(dir=tmp)
                start = time.time()
                out = subprocess.run(
                    [sys.executable, "-m", "experiments.bench.bench_planner"]
                    + ["--first-belief-worker", str(obs_path)],
                    cwd=_ROOT,
                    env=env,
                    capture_output=True,
                    text=True,
                    check=True,
                )
                row = json.loads(out.stdout.strip().splitlines()[-1])
                runs.append({**row, "wall": row["done"] - start})
            keys = ("wall", "cpu", "import", "first")
            med = {k: float(np.median([r[k] for r in runs])) for k in keys}
            second = float(np.median([r["second"] for r in runs]))
            plan = float(np.median([r["timings"].get("planning", np.nan) for r in runs]))
            print(
                f"{name}: first belief {med['wall']:.2f} s after the process started, "
                f"{med['cpu']:.2f} s of its CPU time (import {med['import']:.2f} s, "
                f"build_belief {med['first']:.2f} s, of it "
                f"planning {plan:.2f} s); second belief {second:.2f} s; "
                f"load {os.getloadavg()[0]:.1f}"
            )
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=5)
    parser.add_argument("--bin-scenes", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--first-belief", action="store_true")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--cold-numba", action="store_true")
    parser.add_argument("--first-belief-worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.first_belief_worker:
        return _first_belief_worker(args.first_belief_worker)
    if args.scenes < 0 or args.bin_scenes < 0 or args.scenes + args.bin_scenes < 1:
        parser.error("--scenes and --bin-scenes must be >= 0, and not both 0")
    if args.repeats < 1 or args.runs < 1:
        parser.error("--repeats and --runs must be at least 1")
    return _first_belief(args) if args.first_belief else _planning(args)


if __name__ == "__main__":
    raise SystemExit(main())
