"""Benchmark of the paper's protocol: scenes x 2 agents x 6 moves, with the time split per stage.

    python -m experiments.bench.bench_protocol          # 2 scenes (a quick check)
    python -m experiments.bench.bench_protocol --full   # 10 scenes x 2 agents x 6 moves
    python -m experiments.bench.bench_protocol --scenes 4 --physics full,sleep --jobs 1

The protocol is run twice into fresh temporary directories with the same seeds: serially
(``--jobs 1``, the baseline, whose per-stage times are free of contention) and with ``--jobs``
worker processes. It prints the wall times, their ratio, the mean seconds per decision of every
stage and the sampler's share of the cycle (the paper: 8.8 s of MCMC in a 79.9 s cycle, 11%),
and checks that both runs produced the same tables. ``--physics full,sleep`` runs the serial
protocol once per ``physics`` mode of ``BrickPile-v0`` (same seeds, back to back), each with its
own stage table and the median whole cycle per decision (``--jobs 1``: no parallel run).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from envs.conditions import physics_modes
from experiments.analysis.statistics import TIMING_COLUMNS, timing_summary
from experiments.protocol import RunConfig, episode_specs
from experiments.runner import run_episodes

PAPER_CYCLE_SECONDS = 79.9
PAPER_MCMC_SECONDS = 8.8
AGENTS = ("best-object", "best-composition")


def _stable(df: pd.DataFrame) -> pd.DataFrame:
    return df[[c for c in df.columns if not c.startswith("t_")]]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print its figures (Markdown, for BENCHMARKS.md)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    p = argparse.ArgumentParser(
        prog="python -m experiments.bench.bench_protocol",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--full", action="store_true", help="the paper's 10 scenes (default: 2)")
    p.add_argument("--scenes", type=int, default=None, help="override the number of scenes")
    p.add_argument("--jobs", type=int, default=2, help="processes of the parallel run")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--sampler", default="", help="sampler settings (default: the paper's)")
    p.add_argument(
        "--physics",
        default="full",
        help="BrickPile-v0 physics mode(s), comma-separated (default: full); see envs.grasp",
    )
    args = p.parse_args(argv)
    scenes = args.scenes or (10 if args.full else 2)
    if scenes < 1 or args.jobs < 1:
        p.error("--scenes and --jobs must be at least 1")
    try:
        modes = physics_modes(args.physics)
    except ValueError as err:
        p.error(str(err))
    if len(modes) > 1:
        if args.jobs != 1:
            p.error("--physics with several modes runs serially only: give --jobs 1")
        return _by_physics(args, modes, scenes)
    return _serial_and_parallel(args, modes[0], scenes)


def _by_physics(args: argparse.Namespace, modes: list[str], scenes: int) -> int:
    """The serial protocol once per physics mode, back to back: one table row each."""
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, load "
        f"{os.getloadavg()[0]:.1f}; {scenes} scenes x {len(AGENTS)} agents x <= 6 moves"
    )
    print(
        "| physics | decisions | wall s | median cycle s | "
        + " | ".join(c[2:] for c in TIMING_COLUMNS)
        + " |"
    )
    print("|---|---:|---:|---:|" + "---:|" * len(TIMING_COLUMNS))
    for mode in modes:
        config = RunConfig(
            seed=args.seed, max_moves=6, sampler=args.sampler, env_kwargs={"physics": mode}
        )
        with tempfile.TemporaryDirectory(prefix="bench_protocol_") as tmp:
            t0 = time.perf_counter()
            run = run_episodes(
                config, episode_specs(AGENTS, scenes), Path(tmp), jobs=1, progress=False
            )
            wall = time.perf_counter() - t0
        d = run.decisions
        cols = [c for c in TIMING_COLUMNS if c in d.columns]
        cycle = d[cols].fillna(0.0).sum(axis=1)
        t = timing_summary(d)
        shares = " | ".join(
            f"{t['mean_seconds'].get(c[2:], 0.0):.3f} ({100 * (t['share'].get(c[2:]) or 0):.0f}%)"
            for c in TIMING_COLUMNS
        )
        print(
            f"| {mode} | {len(d)} | {wall:.1f} | {float(cycle.median()):.3f} | {shares} |",
            flush=True,
        )
    print(
        f"stage columns: mean s per decision (share of the mean cycle); load at the end "
        f"{os.getloadavg()[0]:.1f}"
    )
    return 0


def _serial_and_parallel(args: argparse.Namespace, mode: str, scenes: int) -> int:
    """The protocol serially (the baseline) and with ``--jobs`` workers; 1 if their tables
    differ."""
    config = RunConfig(
        seed=args.seed, max_moves=6, sampler=args.sampler, env_kwargs={"physics": mode}
    )
    specs = episode_specs(AGENTS, scenes)
    with tempfile.TemporaryDirectory(prefix="bench_protocol_") as tmp:
        t0 = time.perf_counter()
        serial = run_episodes(config, specs, Path(tmp) / "serial", jobs=1, progress=False)
        t_serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        par = run_episodes(config, specs, Path(tmp) / "parallel", jobs=args.jobs, progress=False)
        t_par = time.perf_counter() - t0
    same = _stable(serial.episodes).equals(_stable(par.episodes)) and _stable(
        serial.decisions
    ).equals(_stable(par.decisions))
    moves = int(serial.episodes["attempts"].sum())
    decisions = len(serial.decisions)
    t = timing_summary(serial.decisions)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}")
    print(
        f"protocol: {scenes} scenes x {len(AGENTS)} agents x <= 6 moves: {decisions} "
        f"decisions, {moves} moves, sampler '{args.sampler or 'paper defaults'}'"
    )
    print("| run | wall s | s per decision | vs serial |")
    print("|---|---:|---:|---:|")
    print(f"| serial (jobs 1, baseline) | {t_serial:.1f} | {t_serial / decisions:.2f} | 1.00 |")
    print(
        f"| jobs {args.jobs} | {t_par:.1f} | {t_par / decisions:.2f} "
        f"| speed-up {t_serial / t_par:.2f}x |"
    )
    print(
        f"| paper (robot, {PAPER_CYCLE_SECONDS} s per move) | "
        f"{PAPER_CYCLE_SECONDS * moves:.0f} | {PAPER_CYCLE_SECONDS:.1f} | "
        f"{t_serial / (PAPER_CYCLE_SECONDS * moves):.4f} |"
    )
    print()
    print("| stage (serial run) | mean s per decision | share |")
    print("|---|---:|---:|")
    for k, v in t["mean_seconds"].items():
        print(f"| {k} | {v:.3f} | {100 * (t['share'][k] or 0):.1f}% |")
    print(f"| cycle | {t['cycle_seconds']:.3f} | 100% |")
    print(
        f"sampler share: {100 * (t['share'].get('sampler') or 0):.1f}% "
        f"(paper: MCMC {PAPER_MCMC_SECONDS} s of {PAPER_CYCLE_SECONDS} s = "
        f"{100 * PAPER_MCMC_SECONDS / PAPER_CYCLE_SECONDS:.0f}%)"
    )
    print(f"serial and parallel tables identical (timings excluded): {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
