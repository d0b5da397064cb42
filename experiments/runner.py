"""Run sets of episodes into run directories: resumable, over processes or a Ray cluster.

Local workers play one episode each and store it atomically themselves (so a finished episode
survives whatever happens to the parent). Episodes already stored are skipped, which makes a
rerun with the same ``--out`` resume an interrupted run. Processes are started with ``spawn``:
forking a process that has rendered with OpenGL deadlocks. Every worker watches its parent and
exits as soon as the parent dies (even by ``kill -9``); workers ignore Ctrl-C, and the parent
stops them at once on it, so an interrupted run ends within seconds with what it stored.

With ``backend="ray"`` the episodes run as Ray tasks (one CPU each) and the driver stores
their results as they arrive; ``ray.init()`` starts a local Ray, ``address`` joins a cluster
(whose nodes need brickpile installed).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from experiments import store
from experiments.episode import agents_record, run_episode
from experiments.protocol import EpisodeSpec, RunConfig

Worker = Callable[[RunConfig, EpisodeSpec], tuple[dict[str, Any], dict[str, np.ndarray]]]
"""Plays one episode: returns its record and the arrays to store with it."""

BACKENDS = ("local", "ray")

RAY_CONNECT_SECONDS = 10.0
"""How long :func:`check_ray_address` waits for a TCP connection to a Ray address. Joining a
cluster at an address where nothing listens can keep ``ray.init`` retrying for minutes (it has
no timeout of its own; over 95 s here for 127.0.0.1:1 without token authentication), so the
address is tried first; a reachable head answers in milliseconds, 10 s allows a slow network."""

WORKER_THREADS = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
    "LP_NUM_THREADS",
    "OPENCV_FOR_THREADS_NUM",
)
"""Thread-pool sizes set to 1 in spawned workers and Ray tasks (unless already set): each
worker is one CPU's worth of work, so N workers on N cores do not oversubscribe. Besides the
BLAS/OpenMP/numba pools, Mesa's llvmpipe (the EGL renderer) starts one rasterizer thread per
core and OpenCV a pool thread: on 2 cores a worker had 7 threads (main, the parent watch,
2 llvmpipe rasterizers, OpenCV's pool, 2 of Mesa's: EGL and the shader cache), now 5 (one
rasterizer, which the main thread waits for, and no OpenCV pool). Results do not
change: renders are bit-identical with any llvmpipe thread count, BLAS runs one thread in
every episode (``experiments.episode.EPISODE_BLAS_THREADS``) and no kernel an episode runs
uses numba's or OpenCV's pool."""


def worker_thread_env() -> dict[str, str]:
    """The :data:`WORKER_THREADS` variables this process has not set, each ``"1"``."""
    return {k: "1" for k in WORKER_THREADS if k not in os.environ}


@contextlib.contextmanager
def worker_threads() -> Iterator[None]:
    """Set :func:`worker_thread_env` in this process's environment while worker processes are
    started inside the block (they read it as they start), and unset it again after."""
    unset = worker_thread_env()
    os.environ.update(unset)
    try:
        yield
    finally:
        for k in unset:
            del os.environ[k]


@dataclass(frozen=True)
class Task:
    """One episode to play and the run directory it belongs to."""

    config: RunConfig
    spec: EpisodeSpec
    out: Path


@dataclass(frozen=True)
class RunReport:
    """What :func:`run_episodes` did.

    Attributes:
        episodes: The episode table of the run directory (every stored episode).
        decisions: Its decision table.
        ran: Keys of the episodes played by this call.
        skipped: Keys of the requested episodes that were already stored.
        seconds: Wall time of this call.
        repaired: Keys of damaged episodes moved aside by ``repair=True``.
    """

    episodes: pd.DataFrame
    decisions: pd.DataFrame
    ran: tuple[str, ...]
    skipped: tuple[str, ...]
    seconds: float
    repaired: tuple[str, ...] = ()


class EpisodeFailed(RuntimeError):
    """An episode raised; the finished ones stay stored.

    Attributes:
        traceback_file: Where the episode's traceback is kept (``store.failure_path``), or
            ``None`` if it could not be written.
    """

    def __init__(self, message: str, traceback_file: Path | None = None) -> None:
        super().__init__(message)
        self.traceback_file = traceback_file


def _failure(task: Task, exc: BaseException) -> str:
    """The error text of a failed episode; its traceback is kept in the run directory."""
    text = "".join(traceback.format_exception(exc))
    try:
        path = store.save_failure(task.out, task.spec.key, text)
    except OSError:
        return f"{exc} ({type(exc).__name__})"
    return f"{exc} ({type(exc).__name__}; traceback in {path})"


def _play(worker: Worker | None, config: RunConfig, spec: EpisodeSpec) -> tuple[dict, dict]:
    play = worker if worker is not None else run_episode
    return play(config, spec)


def _play_and_store(worker: Worker | None, task: Task) -> tuple[str, int]:
    """Play and store one episode (runs in a worker process)."""
    record, arrays = _play(worker, task.config, task.spec)
    _store(task, record, arrays)
    return task.spec.key, int(record["episode"]["successes"])


def _store(task: Task, record: dict, arrays: dict) -> None:
    """Store a finished episode; an earlier failure's traceback of it is then removed."""
    store.save_episode(task.out, task.spec.key, record, arrays)
    store.failure_path(task.out, task.spec.key).unlink(missing_ok=True)


def _guarded(worker: Worker | None, task: Task) -> tuple[Task, str, int, str | None]:
    """:func:`_play_and_store` returning the error text instead of raising."""
    try:
        key, successes = _play_and_store(worker, task)
    except Exception as exc:  # reported in the parent with the episode's key
        return task, task.spec.key, -1, _failure(task, exc)
    return task, key, successes, None


def _exit_with_parent() -> None:
    """Worker initializer: ignore Ctrl-C (the parent handles it) and die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _local(worker: Worker | None, tasks: Sequence[Task], jobs: int) -> Iterator[tuple]:
    """Play ``tasks`` here (``jobs == 1``) or on ``jobs`` spawned processes, as they finish."""
    if jobs == 1 or len(tasks) <= 1:
        for task in tasks:
            yield _guarded(worker, task)
        return
    context = multiprocessing.get_context("spawn")
    # Children inherit an ignored SIGINT through exec, so a Ctrl-C while they start up
    # cannot print their tracebacks either.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with worker_threads():  # read by the children as they start
            pool = context.Pool(min(jobs, len(tasks)), initializer=_exit_with_parent)
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        jobs_args = [(worker, task) for task in tasks]
        yield from pool.imap_unordered(_star_guarded, jobs_args)
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def _star_guarded(args: tuple[Worker | None, Task]) -> tuple[Task, str, int, str | None]:
    return _guarded(*args)


def check_ray_address(address: str, timeout: float = RAY_CONNECT_SECONDS) -> None:
    """Check that something listens at a Ray cluster address before joining it.

    ``host:port`` (the GCS address ``ray start --head`` prints) and ``ray://host:port`` (Ray
    Client) are tried with a TCP connection of at most ``timeout`` seconds; ``auto`` and
    ``local`` are left to Ray (it finds, or says it cannot find, a cluster on this machine).

    Raises:
        ValueError: For an address that is not ``host:port``, or one where no connection can
            be made in ``timeout`` seconds, naming it.
    """
    if address in ("auto", "local"):
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(
            f"--address {address!r} is not host:port (e.g. 10.0.0.5:6379, the address "
            "'ray start --head' prints) or ray://host:port"
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise ValueError(
            f"no Ray cluster at --address {address}: a connection to it failed ({reason}, "
            f"within {timeout:g} s); start one with 'ray start --head' and pass the address "
            "it prints, or leave --address out for a local Ray"
        ) from None


def _ray(
    worker: Worker | None, tasks: Sequence[Task], address: str | None, jobs: int | None
) -> Iterator[tuple]:
    """Play ``tasks`` as Ray tasks; the driver stores each result as it arrives."""
    try:
        import ray  # only the Ray backend needs it (the "ray" extra)
    except ImportError:
        raise ValueError(
            "--backend ray needs Ray: pip install 'ray>=2.40' (or the package's [ray] extra)"
        ) from None

    env_vars = {k: os.environ[k] for k in ("MUJOCO_GL", "PYOPENGL_PLATFORM") if k in os.environ}
    env_vars.update(worker_thread_env())
    started = not ray.is_initialized()
    if started:
        kwargs: dict[str, Any] = {"runtime_env": {"env_vars": env_vars}, "log_to_driver": False}
        if address:
            check_ray_address(address)
            kwargs["address"] = address
        else:
            kwargs["include_dashboard"] = False
            if jobs:
                kwargs["num_cpus"] = jobs
        try:
            ray.init(**kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"the Ray cluster at {address}" if address else "a local Ray"
            raise ValueError(f"cannot start or join {where}: {exc}") from None
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_play)
        refs = {remote.remote(worker, t.config, t.spec): t for t in tasks}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            task = refs[done[0]]
            try:
                record, arrays = ray.get(done[0])
            except Exception as exc:
                for ref in pending:
                    ray.cancel(ref, force=True)
                yield task, task.spec.key, -1, _failure(task, exc)
                return
            _store(task, record, arrays)
            yield task, task.spec.key, int(record["episode"]["successes"]), None
    finally:
        if started:
            ray.shutdown()


def play_tasks(
    tasks: Sequence[Task],
    *,
    jobs: int | None = 1,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    worker: Worker | None = None,
    initial: int = 0,
) -> list[str]:
    """Play and store ``tasks`` (of one or several run directories); stop at the first failure.

    Args:
        tasks: The episodes to play (none of them stored yet).
        jobs: Local worker processes, or the CPUs of a local Ray (``None``: all of them).
        backend: ``"local"`` or ``"ray"``.
        address: Ray cluster address (``None``: start a local Ray).
        progress: Show a tqdm progress bar with ETA.
        worker: The episode function (``None``: :func:`experiments.episode.run_episode`); a
            module-level function when run in other processes.
        initial: Episodes already done, for the progress bar.

    Returns:
        The keys played, in the order they finished.

    Raises:
        EpisodeFailed: If an episode raised (the finished ones stay stored).
        KeyboardInterrupt: On Ctrl-C, after the workers were stopped.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} must be one of {', '.join(BACKENDS)}")
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs={jobs} must be at least 1")
    if jobs is None and backend == "local":
        jobs = 1
    ran: list[str] = []
    bar = tqdm(
        total=initial + len(tasks),
        initial=initial,
        unit="episode",
        desc="episodes",
        disable=not progress,
        dynamic_ncols=True,
    )
    results = (
        _local(worker, tasks, jobs) if backend == "local" else _ray(worker, tasks, address, jobs)
    )
    try:
        for task, key, successes, error in results:
            if error is not None:
                path = store.failure_path(task.out, key)
                raise EpisodeFailed(
                    f"episode {key} failed: {error} (run directory {task.out})",
                    path if path.exists() else None,
                )
            ran.append(key)
            bar.set_postfix_str(f"{key}: {successes} moved")
            bar.update(1)
    finally:
        results.close()
        bar.close()
    return ran


def pending_tasks(
    config: RunConfig,
    specs: Sequence[EpisodeSpec],
    out: Path,
    *,
    repair: bool = False,
    agents: dict[str, Any] | None = None,
) -> tuple[list[Task], tuple[str, ...], tuple[str, ...]]:
    """Prepare ``out`` for ``specs`` and split them into what to play and what is stored.

    ``agents`` is the run's ``agents.json`` record (:func:`experiments.episode.agents_record`;
    ``None``: none is written or checked, for episode functions that make no agents).

    Raises:
        ValueError: For repeated episodes; ``store.RunRefused`` for an ``out`` made with other
            settings, perception, agents or environment.
        store.DamagedRunError: For damaged episode files (``repair=False``), naming them.

    Returns:
        The tasks to play, the keys already stored, and the keys repaired (moved aside).
    """
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        raise ValueError("the same episode is requested twice")
    out = Path(out)
    store.prepare_out(out, config, agents)
    repaired: tuple[str, ...] = ()
    if repair:
        repaired = tuple(store.repair(out))
    else:
        store.check_episodes(out)
    done = store.done_keys(out)
    todo = [Task(config, s, out) for s in specs if s.key not in done]
    skipped = tuple(s.key for s in specs if s.key in done)
    return todo, skipped, repaired


def run_episodes(
    config: RunConfig,
    specs: Sequence[EpisodeSpec],
    out: Path,
    *,
    jobs: int | None = 1,
    progress: bool = True,
    worker: Worker | None = None,
    backend: str = "local",
    address: str | None = None,
    repair: bool = False,
) -> RunReport:
    """Play every episode of ``specs`` not yet stored in ``out``, then assemble the tables.

    Args:
        config: The run's settings (checked against ``out/config.json`` when resuming).
        specs: The episodes wanted.
        out: The run directory.
        jobs: Worker processes (1: play in this process; with Ray, its CPUs).
        progress: Show a tqdm progress bar with ETA.
        worker: The episode function (``None``: :func:`experiments.episode.run_episode`); it
            must be a module-level function when ``jobs > 1``.
        backend: ``"local"`` processes or ``"ray"`` tasks.
        address: Ray cluster address (``None``: a local Ray).
        repair: Move damaged episode files aside first and play those episodes again.

    Returns:
        A :class:`RunReport` whose tables cover every episode stored in ``out``.

    Raises:
        ValueError: For ``jobs < 1``, repeated episodes, or an ``out`` made with other settings
            (``store.RunRefused``; with the run's own episode function, also other agents:
            ``agents.json``).
        store.DamagedRunError: For damaged episode files without ``repair``.
        EpisodeFailed: If an episode failed (the finished ones stay stored).
    """
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs={jobs} must be at least 1")
    t0 = time.perf_counter()
    agents = agents_record(config, specs) if worker is None else None
    todo, skipped, repaired = pending_tasks(config, specs, out, repair=repair, agents=agents)
    ran = play_tasks(
        todo,
        jobs=jobs,
        backend=backend,
        address=address,
        progress=progress,
        worker=worker,
        initial=len(skipped),
    )
    episodes, decisions = store.assemble_tables(Path(out))
    return RunReport(
        episodes, decisions, tuple(sorted(ran)), skipped, time.perf_counter() - t0, repaired
    )
