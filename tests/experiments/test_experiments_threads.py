"""Spawned workers run one thread's worth of work: every thread pool an episode touches is
limited to one thread (no oversubscription when N workers share N cores)."""

from __future__ import annotations

import os

import pytest
from thread_probe import probe_episode

from experiments.protocol import RunConfig, episode_specs
from experiments.runner import WORKER_THREADS, run_episodes, worker_thread_env, worker_threads


def test_worker_thread_env_sets_only_what_is_unset(monkeypatch):
    for k in WORKER_THREADS:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    env = worker_thread_env()
    assert "OMP_NUM_THREADS" not in env
    assert env == {k: "1" for k in WORKER_THREADS if k != "OMP_NUM_THREADS"}
    assert {"LP_NUM_THREADS", "OPENCV_FOR_THREADS_NUM", "NUMBA_NUM_THREADS"} <= set(env)


def test_worker_threads_sets_the_limits_for_the_block_only(monkeypatch):
    for k in WORKER_THREADS:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    with pytest.raises(RuntimeError):  # unset again even when the block fails
        with worker_threads():
            assert os.environ["LP_NUM_THREADS"] == "1" and os.environ["OMP_NUM_THREADS"] == "3"
            raise RuntimeError
    assert [k for k in WORKER_THREADS if k in os.environ] == ["OMP_NUM_THREADS"]
    assert os.environ["OMP_NUM_THREADS"] == "3"


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="counts threads in /proc")
def test_spawned_workers_have_one_rasterizer_and_no_pool_threads(tmp_path, monkeypatch):
    for k in WORKER_THREADS:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    specs = episode_specs(("a",), 2)
    report = run_episodes(
        RunConfig(seed=3, max_moves=1),
        specs,
        tmp_path,
        jobs=2,
        progress=False,
        worker=probe_episode,
    )
    rows = report.episodes
    assert rows["lp"].astype(str).tolist() == ["1", "1"]
    assert rows["opencv"].astype(str).tolist() == ["1", "1"]
    assert rows["numba"].astype(str).tolist() == ["1", "1"]
    # One llvmpipe rasterizer (without the limit one per core: 2 here), no OpenCV pool
    # thread: main, the parent watch, the rasterizer and Mesa's two (EGL, shader cache).
    assert rows["rasterizers"].tolist() == [1, 1]
    assert (rows["threads"] <= 5).all(), rows["names"].tolist()
    # The parent's environment is left as it was.
    assert all(k not in os.environ for k in WORKER_THREADS)
