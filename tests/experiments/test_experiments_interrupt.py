"""A parallel run stopped from outside: Ctrl-C and kill -9 of the parent, for real.

The run is ``experiments.compare`` in a subprocess with ``--jobs 2``, its episode function
swapped for :func:`fake_runs.stalling_episode` (scene 0 finishes at once, later scenes stall),
so the interruption always lands while both workers are busy.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments import store

ROOT = Path(__file__).resolve().parents[2]
# Seconds allowed for the run (and its workers) to be gone after the signal: well under the
# 60 s a stalled episode still has to go, far above the ~1-3 s they take on a quiet machine.
_EXIT_BOUND = 30

# A terminal's foreground job starts with SIGINT delivered and at its default, whatever the
# test process itself inherited (an ignored or blocked SIGINT would pass on through exec).
_SCRIPT = """
import functools, signal, sys
signal.pthread_sigmask(signal.SIG_UNBLOCK, {{signal.SIGINT}})
signal.signal(signal.SIGINT, signal.default_int_handler)
sys.path.insert(0, {testdir!r})
from fake_runs import stalling_episode
from experiments import compare
compare.run_episodes = functools.partial(compare.run_episodes, worker=stalling_episode)
sys.exit(compare.main(["--agents", "random,oracle", "--scenes", "3", "--jobs", {jobs!r},
                       "--out", {out!r}, "--quiet", "--no-figures"]))
"""


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (zombies count as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


def _start(tmp_path: Path, jobs: int = 2) -> tuple[subprocess.Popen, Path, Path]:
    out, pids = tmp_path / "run", tmp_path / "pids"
    pids.mkdir()
    script = _SCRIPT.format(testdir=str(Path(__file__).parent), out=str(out), jobs=str(jobs))
    proc = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=ROOT,
        env={**os.environ, "FAKE_RUNS_PIDS": str(pids), "MUJOCO_GL": "egl"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
    )
    # Wait until scene 0 of both agents is stored and the workers are busy on scene 1.
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        if len(store.finished_keys(out)) == 2 and len(list(pids.iterdir())) >= min(jobs, 2):
            break
        time.sleep(0.1)
    else:
        proc.kill()
        raise AssertionError("the run never reached two busy workers")
    time.sleep(0.5)  # both workers inside the stalling episode
    return proc, out, pids


def _signal_state(pid: int) -> str:
    """The signal masks of a live process (for a failure message)."""
    try:
        lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return "gone"
    return ", ".join(x for x in lines if x.startswith(("SigBlk", "SigIgn", "SigCgt", "State")))


def _workers(pids: Path) -> list[int]:
    return [int(p.name) for p in pids.iterdir()]


def _wait_gone(pids: list[int], seconds: float) -> list[int]:
    """The processes of ``pids`` still alive after ``seconds`` (then killed, not to leak)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.1)
    alive = [p for p in pids if _alive(p)]
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    return alive


@pytest.mark.parametrize("jobs", [1, 2])
def test_ctrl_c_stops_within_seconds_and_says_how_to_resume(tmp_path, jobs):
    proc, out, pids = _start(tmp_path, jobs)
    workers = [p for p in _workers(pids) if p != proc.pid]
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C sends: the whole foreground group
    # The stalled episodes have a minute to go: a run that waited for its workers cannot exit
    # within this bound, whatever the machine's load. How fast it exits on a quiet machine is a
    # measurement, not an assertion (no timed tests).
    try:
        _, err = proc.communicate(timeout=_EXIT_BOUND)
    except subprocess.TimeoutExpired:
        signals = _signal_state(proc.pid)
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"the run was still going {_EXIT_BOUND} s after SIGINT ({signals}); {err}")
    assert proc.returncode == 130
    assert "Traceback" not in err
    assert f"interrupted: 2 finished episode(s) are kept in {out}" in err
    assert "run the same command again to resume" in err
    assert _wait_gone(workers, _EXIT_BOUND) == []
    assert store.finished_keys(out) == {"oracle__s00000", "random__s00000"}


def test_workers_exit_when_the_parent_is_killed(tmp_path):
    proc, out, pids = _start(tmp_path)
    workers = _workers(pids)
    assert all(_alive(p) for p in workers)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=_EXIT_BOUND)
    # The workers were mid-episode with a minute to go; they must not outlive the parent.
    assert _wait_gone(workers, _EXIT_BOUND) == []
    assert store.finished_keys(out) == {"oracle__s00000", "random__s00000"}
