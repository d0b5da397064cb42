"""Sweep throughput: the same small sweep on 1 local worker (baseline), 2, and optionally Ray.

    python -m experiments.bench.bench_sweep              # 2 conditions x 3 scenes x 2 agents
    python -m experiments.bench.bench_sweep --scenes 5 --ray

Each run goes into a fresh temporary directory through ``experiments.sweep.main`` (the real
pipeline, the paper's sampler settings, ``--max-moves`` moves per episode). Printed: wall
seconds, episodes per minute, the ratio to the 1-worker run, and whether every run produced
the same tables (timings aside).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from experiments import store, sweep

CONDITIONS = ('name = "default"', 'name = "one-colour"\nenv = { palette = 1 }')


def _config(scenes: int, max_moves: int) -> str:
    head = (
        'agents = ["best-object", "best-composition"]\n'
        f"scenes = {scenes}\nseed = 0\nmax_moves = {max_moves}\n"
    )
    return head + "".join(f"\n[[condition]]\n{c}\n" for c in CONDITIONS)


TABLE_NAMES = tuple(
    f"{c}/{t}" for c in ("default", "one-colour") for t in ("episodes.csv", "decisions.csv")
)


def _first_difference(a: pd.DataFrame, b: pd.DataFrame) -> str:
    """Where two tables first differ: shape, columns, or (row, column, values)."""
    if a.shape != b.shape or list(a.columns) != list(b.columns):
        return f"shapes {a.shape} / {b.shape}, columns differ: {set(a.columns) ^ set(b.columns)}"
    for col in a.columns:
        differ = ~((a[col] == b[col]) | (a[col].isna() & b[col].isna()))
        if differ.any():
            i = int(np.flatnonzero(differ.to_numpy())[0])
            keys = ", ".join(f"{k}={a[k].iloc[i]}" for k in ("agent", "scene", "step") if k in a)
            return f"{keys}: {col} = {a[col].iloc[i]!r} / {b[col].iloc[i]!r}"
    return "dtypes differ"


def _tables(out: Path) -> list[pd.DataFrame]:
    frames = []
    for name in ("default", "one-colour"):
        for df in store.read_tables(out / name):
            frames.append(df[[c for c in df.columns if not c.startswith("t_")]])
    return frames


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark and print its figures (Markdown, for BENCHMARKS.md)."""
    p = argparse.ArgumentParser(
        prog="python -m experiments.bench.bench_sweep",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenes", type=int, default=3, help="scenes per condition (default: 3)")
    p.add_argument("--max-moves", type=int, default=3, help="moves per episode (default: 3)")
    p.add_argument("--ray", action="store_true", help="also run on a local Ray with 2 CPUs")
    args = p.parse_args(argv)
    runs = [("local, 1 worker (baseline)", ["--jobs", "1"]), ("local, 2 workers", ["--jobs", "2"])]
    if args.ray:
        runs.append(("Ray, 2 CPUs", ["--backend", "ray", "--jobs", "2"]))
    n_episodes = len(CONDITIONS) * args.scenes * 2
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, load average {os.getloadavg()[0]:.1f} at start"
    )
    print(
        f"sweep: {len(CONDITIONS)} conditions x {args.scenes} scenes x 2 agents = {n_episodes} "
        f"episodes of <= {args.max_moves} moves, paper sampler settings"
    )
    print("| run | wall s | episodes / min | vs 1 worker |")
    print("|---|---:|---:|---:|")
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        config = Path(tmp) / "sweep.toml"
        config.write_text(_config(args.scenes, args.max_moves))
        for i, (label, extra) in enumerate(runs):
            out = Path(tmp) / f"run{i}"
            t0 = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):  # the sweep's own table
                code = sweep.main(
                    [str(config), "--out", str(out), "--quiet", "--no-figures", *extra]
                )
            seconds = time.perf_counter() - t0
            if code != 0:
                print(f"{label}: the sweep failed (exit {code})")
                return 1
            results.append((label, seconds, _tables(out)))
            base = results[0][1]
            print(
                f"| {label} | {seconds:.1f} | {60 * n_episodes / seconds:.1f} "
                f"| {base / seconds:.2f}x |",
                flush=True,
            )
    same = True
    for label, _, tables in results[1:]:
        for name, a, b in zip(TABLE_NAMES, results[0][2], tables, strict=True):
            if not a.equals(b):
                same = False
                print(f"{label}: {name} differs from the 1-worker run: {_first_difference(a, b)}")
    print(f"load average {os.getloadavg()[0]:.1f} at the end; identical tables: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
