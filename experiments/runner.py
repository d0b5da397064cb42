"""Run a set of episodes into a run directory: resumable, optionally over several processes.

Each worker plays one episode and stores it atomically itself (so a finished episode survives
whatever happens to the parent). Episodes already stored are skipped, which makes a rerun with
the same ``--out`` resume an interrupted run. Processes are started with ``spawn``: forking a
process that has rendered with OpenGL deadlocks.
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments import store
from experiments.protocol import EpisodeSpec, RunConfig

Worker = Callable[[RunConfig, EpisodeSpec], tuple[dict[str, Any], dict[str, np.ndarray]]]
"""Plays one episode: returns its record and the arrays to store with it."""


@dataclass(frozen=True)
class RunReport:
    """What :func:`run_episodes` did.

    Attributes:
        episodes: The episode table of the requested episodes (sorted by agent, scene).
        decisions: Their decision table (sorted by agent, scene, step).
        ran: Keys of the episodes played by this call.
        skipped: Keys of the requested episodes that were already stored.
        seconds: Wall time of this call.
    """

    episodes: pd.DataFrame
    decisions: pd.DataFrame
    ran: tuple[str, ...]
    skipped: tuple[str, ...]
    seconds: float


def _default_worker() -> Worker:
    from experiments.episode import run_episode

    return run_episode


def _play(worker: Worker | None, config: RunConfig, spec: EpisodeSpec, out: str) -> tuple[str, int]:
    """Play and store one episode (runs in a worker process)."""
    play = worker if worker is not None else _default_worker()
    record, arrays = play(config, spec)
    store.save_episode(Path(out), spec.key, record, arrays)
    return spec.key, int(record["episode"]["successes"])


def run_episodes(
    config: RunConfig,
    specs: Sequence[EpisodeSpec],
    out: Path,
    *,
    jobs: int = 1,
    progress: bool = True,
    worker: Worker | None = None,
) -> RunReport:
    """Play every episode of ``specs`` not yet stored in ``out``, then assemble the tables.

    Args:
        config: The run's settings (checked against ``out/config.json`` when resuming).
        specs: The episodes wanted.
        out: The run directory.
        jobs: Worker processes (1: play in this process).
        progress: Show a tqdm progress bar with ETA.
        worker: The episode function (``None``: :func:`experiments.episode.run_episode`); it
            must be a module-level function when ``jobs > 1``.

    Returns:
        A :class:`RunReport` whose tables cover exactly ``specs``.

    Raises:
        ValueError: For ``jobs < 1``, repeated episodes, or an ``out`` made with other settings.
        RuntimeError: If an episode failed (the finished ones stay stored).
    """
    from tqdm.auto import tqdm

    if jobs < 1:
        raise ValueError(f"jobs={jobs} must be at least 1")
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        raise ValueError("the same episode is requested twice")
    out = Path(out)
    store.prepare_out(out, config)
    t0 = time.perf_counter()
    done = store.finished_keys(out)
    todo = [s for s in specs if s.key not in done]
    skipped = tuple(s.key for s in specs if s.key in done)
    ran: list[str] = []
    bar = tqdm(
        total=len(specs),
        initial=len(skipped),
        unit="episode",
        desc="episodes",
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        if jobs == 1 or len(todo) <= 1:
            for spec in todo:
                try:
                    key, successes = _play(worker, config, spec, str(out))
                except Exception as exc:
                    raise RuntimeError(f"episode {spec.key} failed: {exc}") from exc
                ran.append(key)
                bar.set_postfix_str(f"{key}: {successes} moved")
                bar.update(1)
        else:
            ran.extend(_run_parallel(worker, config, todo, out, jobs, bar))
    finally:
        bar.close()
    episodes, decisions = store.assemble_tables(out, set(keys))
    return RunReport(episodes, decisions, tuple(sorted(ran)), skipped, time.perf_counter() - t0)


def _run_parallel(
    worker: Worker | None,
    config: RunConfig,
    todo: Sequence[EpisodeSpec],
    out: Path,
    jobs: int,
    bar: Any,
) -> list[str]:
    """Play ``todo`` on ``jobs`` spawned processes; stop at the first failure."""
    ran: list[str] = []
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=context) as pool:
        futures = {pool.submit(_play, worker, config, spec, str(out)): spec for spec in todo}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                spec = futures[future]
                exc = future.exception()
                if exc is not None:
                    for other in pending:
                        other.cancel()
                    raise RuntimeError(f"episode {spec.key} failed: {exc}") from exc
                key, successes = future.result()
                ran.append(key)
                bar.set_postfix_str(f"{key}: {successes} moved")
                bar.update(1)
    return ran
