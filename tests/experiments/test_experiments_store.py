"""Atomic episode files, resumable runs and deterministic tables (with a pure episode function)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from fake_runs import CONFIG, pure_episode

from experiments import store
from experiments.protocol import EpisodeSpec, RunConfig, episode_specs
from experiments.runner import run_episodes


def _stable(df: pd.DataFrame) -> pd.DataFrame:
    return df[[c for c in df.columns if not c.startswith("t_")]]


def test_save_episode_is_atomic_and_marks_done(tmp_path):
    store.prepare_out(tmp_path, CONFIG)
    # A crashed writer leaves only a hidden temporary file: not a finished episode.
    (tmp_path / store.EPISODES_DIR / ".x__s00000.json.abc.tmp").write_text("{")
    assert store.finished_keys(tmp_path) == set()
    record = {"episode": {"agent": "x", "scene": 0, "successes": np.int64(2)}, "decisions": []}
    store.save_episode(tmp_path, "x__s00000", record, {"a": np.arange(3)})
    assert store.finished_keys(tmp_path) == {"x__s00000"}
    assert store.load_records(tmp_path)[0]["episode"]["successes"] == 2
    assert store.load_arrays(tmp_path, "x__s00000")["a"].tolist() == [0, 1, 2]
    assert store.load_arrays(tmp_path, "y__s00000") is None
    leftovers = [p for p in (tmp_path / store.EPISODES_DIR).iterdir() if p.suffix == ".tmp"]
    assert len(leftovers) == 1  # only the one planted above


def test_prepare_out_refuses_other_settings(tmp_path):
    store.prepare_out(tmp_path, CONFIG)
    store.prepare_out(tmp_path, CONFIG)
    with pytest.raises(ValueError, match="other settings"):
        store.prepare_out(tmp_path, RunConfig(seed=12, max_moves=3))
    assert store.load_config(tmp_path) == CONFIG


def test_tables_are_sorted_whatever_the_record_order():
    recs = [
        {
            "episode": {"agent": a, "scene": s, "successes": s},
            "decisions": [{"agent": a, "scene": s, "step": k} for k in (1, 0)],
        }
        for a, s in [("b", 1), ("a", 2), ("a", 0), ("b", 0)]
    ]
    e1, d1 = store.tables_from_records(recs)
    e2, d2 = store.tables_from_records(sorted(recs, key=lambda r: r["episode"]["scene"]))
    assert list(zip(e1["agent"], e1["scene"], strict=True)) == [
        ("a", 0),
        ("a", 2),
        ("b", 0),
        ("b", 1),
    ]
    assert d1["step"].tolist() == [0, 1] * 4
    pd.testing.assert_frame_equal(e1, e2)
    pd.testing.assert_frame_equal(d1, d2)


def test_resumed_run_equals_uninterrupted_run(tmp_path):
    specs = episode_specs(("a", "b", "c"), 3)
    full = run_episodes(CONFIG, specs, tmp_path / "full", progress=False, worker=pure_episode)
    assert len(full.ran) == 9 and full.skipped == ()
    part = tmp_path / "part"
    # An interrupted run: a subset finished, one of them not stored (killed before it wrote
    # its file, and before the tables were written).
    run_episodes(CONFIG, specs[:5], part, progress=False, worker=pure_episode)
    (part / store.EPISODES_DIR / f"{specs[2].key}.json").unlink()
    for name in (store.EPISODES_CSV, store.DECISIONS_CSV):
        (part / name).unlink()
    resumed = run_episodes(CONFIG, specs, part, progress=False, worker=pure_episode)
    assert set(resumed.ran) == {s.key for s in specs[5:]} | {specs[2].key}
    assert len(resumed.skipped) == 4
    for name in (store.EPISODES_CSV, store.DECISIONS_CSV):
        assert (part / name).read_text() == (tmp_path / "full" / name).read_text()
    episodes, decisions = store.read_tables(part)
    assert len(episodes) == 9 and len(decisions) == 27
    # A rerun with a subset still tables every stored episode.
    sub = run_episodes(CONFIG, specs[:2], part, progress=False, worker=pure_episode)
    assert sub.ran == () and len(sub.episodes) == 9 and len(sub.decisions) == 27
    for name in (store.EPISODES_CSV, store.DECISIONS_CSV):
        assert (part / name).read_text() == (tmp_path / "full" / name).read_text()


def test_parallel_spawn_run_equals_serial_run(tmp_path):
    specs = episode_specs(("a", "b"), 2)
    serial = run_episodes(CONFIG, specs, tmp_path / "s", progress=False, worker=pure_episode)
    par = run_episodes(CONFIG, specs, tmp_path / "p", jobs=2, progress=False, worker=pure_episode)
    pd.testing.assert_frame_equal(_stable(serial.episodes), _stable(par.episodes))
    pd.testing.assert_frame_equal(serial.decisions, par.decisions)
    assert json.loads((tmp_path / "p" / "config.json").read_text())["seed"] == 11


def failing_episode(config: RunConfig, spec: EpisodeSpec):
    if spec.scene == 1:
        raise ValueError("boom")
    return pure_episode(config, spec)


def test_failed_episode_keeps_the_finished_ones(tmp_path):
    specs = episode_specs(("a",), 3)
    with pytest.raises(RuntimeError, match=r"a__s00001 failed: boom \(ValueError\)"):
        run_episodes(CONFIG, specs, tmp_path, progress=False, worker=failing_episode)
    assert store.finished_keys(tmp_path) == {"a__s00000"}
    with pytest.raises(ValueError, match="jobs=0"):
        run_episodes(CONFIG, specs, tmp_path, jobs=0, progress=False, worker=pure_episode)


_KILLED_RUN = """
import sys, time
sys.path.insert(0, {testdir!r})
from pathlib import Path
from fake_runs import CONFIG, pure_episode
from experiments.protocol import episode_specs
from experiments.runner import run_episodes

def slow(config, spec):
    time.sleep(0.4)
    return pure_episode(config, spec)

run_episodes(CONFIG, episode_specs(("a", "b"), 4), Path({out!r}), progress=False, worker=slow)
"""


def test_kill_9_loses_only_the_episode_in_flight(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "killed"
    script = _KILLED_RUN.format(testdir=str(Path(__file__).parent), out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=root)
    try:
        deadline = time.monotonic() + 60
        while len(store.finished_keys(out)) < 3 and time.monotonic() < deadline:
            assert proc.poll() is None, "the run ended before it could be killed"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    stored = store.finished_keys(out)
    assert 3 <= len(stored) < 8
    for key in stored:  # every stored episode is whole
        assert json.loads((out / store.EPISODES_DIR / f"{key}.json").read_text())["decisions"]
    specs = episode_specs(("a", "b"), 4)
    resumed = run_episodes(CONFIG, specs, out, progress=False, worker=pure_episode)
    assert set(resumed.skipped) == stored
    full = run_episodes(CONFIG, specs, tmp_path / "full", progress=False, worker=pure_episode)
    pd.testing.assert_frame_equal(_stable(resumed.episodes), _stable(full.episodes))
    pd.testing.assert_frame_equal(_stable(resumed.decisions), _stable(full.decisions))
