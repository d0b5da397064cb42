"""Atomic episode files, resumable runs and deterministic tables (with a pure episode function)."""

from __future__ import annotations

import json
import os
import shutil
import stat
import warnings
from pathlib import Path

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


def _played(out, config=CONFIG):
    """``out`` prepared for ``config`` and holding one finished episode."""
    store.prepare_out(out, config)
    record = {"episode": {"agent": "x", "scene": 0, "successes": 1}, "decisions": []}
    store.save_episode(out, "x__s00000", record)


def test_prepare_out_refuses_other_settings(tmp_path):
    _played(tmp_path)
    store.prepare_out(tmp_path, CONFIG)
    with pytest.raises(store.RunRefused, match="other settings"):
        store.prepare_out(tmp_path, RunConfig(seed=12, max_moves=3))
    assert store.load_config(tmp_path) == CONFIG


def test_a_run_directory_without_episodes_takes_other_settings(tmp_path):
    store.prepare_out(tmp_path, CONFIG)
    other = RunConfig(seed=12, max_moves=3, env_kwargs={"palette": 1})
    store.prepare_out(tmp_path, other)  # nothing played yet: a new run, every record anew
    assert store.load_config(tmp_path) == other
    assert json.loads((tmp_path / store.ENV_FILE).read_text())["kwargs"]["palette"] == 1
    (tmp_path / store.EPISODES_CSV).write_text("agent,scene\nx,0\n")  # a table-only episode
    with pytest.raises(store.RunRefused, match="other settings"):
        store.prepare_out(tmp_path, CONFIG)


def test_agents_json_refuses_a_changed_agent_and_takes_new_ones(tmp_path):
    digest = {"kind": "m:A", "source_sha256": "a" * 64, "name": "a", "spec": "m:A"}
    ppo = {"kind": "agents.learned:PolicyAgent", "path": "one.zip", "model_sha256": "1" * 64}
    utility = {"kind": "agents.utility:GraspSuccessModel", "model_sha256": "u" * 64}
    record = {"agents": {"m:A": digest, "ppo": ppo}, "utility": utility}
    store.prepare_out(tmp_path, CONFIG, record)
    store.save_episode(tmp_path, "x__s00000", {"episode": {}, "decisions": []})
    moved = {**ppo, "path": "elsewhere/one.zip"}  # the same model at another path: the same
    store.prepare_out(tmp_path, CONFIG, {**record, "agents": {"ppo": moved, "b": {"kind": "B"}}})
    stored = json.loads((tmp_path / store.AGENTS_FILE).read_text())
    assert set(stored["agents"]) == {"m:A", "ppo", "b"}  # the new agent is added
    changed = {
        "agents": {
            "m:A": {**digest, "source_sha256": "b" * 64},
            "ppo": {**ppo, "model_sha256": "2" * 64},
        },
        "utility": {**utility, "model_sha256": "v" * 64},
    }
    with pytest.raises(store.RunRefused) as refused:
        store.prepare_out(tmp_path, CONFIG, changed)
    message = str(refused.value)
    assert f"agents.m:A.source_sha256: stored '{'a' * 64}', now '{'b' * 64}'" in message
    assert f"agents.ppo.model_sha256: stored '{'1' * 64}', now '{'2' * 64}'" in message
    assert f"utility.model_sha256: stored '{'u' * 64}', now '{'v' * 64}'" in message
    assert json.loads((tmp_path / store.AGENTS_FILE).read_text()) == stored  # left as it was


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
    trace = store.failure_path(tmp_path, "a__s00001")
    match = rf"a__s00001 failed: boom \(ValueError; traceback in {trace}\)"
    with pytest.raises(RuntimeError, match=match) as failed:
        run_episodes(CONFIG, specs, tmp_path, progress=False, worker=failing_episode)
    assert store.finished_keys(tmp_path) == {"a__s00000"}
    assert failed.value.traceback_file == trace
    assert trace.read_text().splitlines()[-1] == "ValueError: boom"
    run_episodes(CONFIG, specs, tmp_path, progress=False, worker=pure_episode)
    assert not trace.exists()  # played now: the failure is history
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


def test_written_files_follow_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        store.prepare_out(tmp_path, CONFIG)
        store.save_episode(tmp_path, "x__s00000", {"episode": {}, "decisions": []}, {"a": [1]})
    finally:
        os.umask(old)
    for path in (
        tmp_path / store.CONFIG_FILE,
        tmp_path / store.ENV_FILE,
        tmp_path / store.EPISODES_DIR / "x__s00000.json",
        tmp_path / store.EPISODES_DIR / "x__s00000.npz",
    ):
        assert stat.S_IMODE(path.stat().st_mode) == 0o640, path


def test_tables_keep_rows_of_episodes_without_files(tmp_path):
    """Shipped results keep only the tables; a rerun with one more scene keeps every row."""
    specs = episode_specs(("a", "b"), 3)
    run_episodes(CONFIG, specs[:4], tmp_path, progress=False, worker=pure_episode)
    before = (tmp_path / store.EPISODES_CSV).read_text()
    shutil.rmtree(tmp_path / store.EPISODES_DIR)  # as in results/n100: tables only
    assert store.done_keys(tmp_path) == {s.key for s in specs[:4]}
    report = run_episodes(CONFIG, specs, tmp_path, progress=False, worker=pure_episode)
    assert set(report.ran) == {s.key for s in specs[4:]}
    assert set(report.skipped) == {s.key for s in specs[:4]}
    full = run_episodes(CONFIG, specs, tmp_path / "full", progress=False, worker=pure_episode)
    pd.testing.assert_frame_equal(_stable(report.episodes), _stable(full.episodes))
    pd.testing.assert_frame_equal(_stable(report.decisions), _stable(full.decisions))
    assert (tmp_path / store.EPISODES_CSV).read_text().startswith(before.splitlines()[0])


def test_missing_tables_are_said_not_fatal(tmp_path):
    run_episodes(CONFIG, episode_specs(("a",), 2), tmp_path, progress=False, worker=pure_episode)
    (tmp_path / store.DECISIONS_CSV).unlink()
    shutil.rmtree(tmp_path / store.EPISODES_DIR)
    tables = store.load_tables(tmp_path)
    assert len(tables.episodes) == 2 and len(tables.decisions) == 0
    assert [m.split(" ")[0] for m in tables.missing] == ["decisions.csv", "episodes/"]


def test_damaged_files_are_named_and_repair_replays_them(tmp_path):
    specs = episode_specs(("a", "b"), 2)
    run_episodes(CONFIG, specs, tmp_path, progress=False, worker=pure_episode)
    full_tables = [(tmp_path / n).read_text() for n in (store.EPISODES_CSV, store.DECISIONS_CSV)]
    folder = tmp_path / store.EPISODES_DIR
    npz = folder / f"{specs[1].key}.npz"
    npz.write_bytes(npz.read_bytes()[:40])  # truncated, as by a full disk
    js = folder / f"{specs[2].key}.json"
    js.write_text(js.read_text()[:30])
    with pytest.raises(store.DamagedRunError) as exc:
        run_episodes(CONFIG, specs, tmp_path, progress=False, worker=pure_episode)
    message = str(exc.value)
    assert str(npz) in message and str(js) in message and "--repair" in message
    assert set(exc.value.files) == {npz, js}
    report = run_episodes(CONFIG, specs, tmp_path, progress=False, worker=pure_episode, repair=True)
    assert set(report.repaired) == set(report.ran) == {specs[1].key, specs[2].key}
    assert sorted(p.name for p in (tmp_path / store.DAMAGED_DIR).iterdir()) == sorted(
        [f"{specs[1].key}.json", npz.name, js.name, f"{specs[2].key}.npz"]
    )
    assert store.damaged_files(tmp_path) == {}
    tables = [(tmp_path / n).read_text() for n in (store.EPISODES_CSV, store.DECISIONS_CSV)]
    assert tables == full_tables


def test_damaged_config_is_named(tmp_path):
    _played(tmp_path)
    (tmp_path / store.CONFIG_FILE).write_text('{"seed": 1')
    with pytest.raises(store.DamagedRunError, match=r"config\.json is damaged .*original command"):
        store.prepare_out(tmp_path, CONFIG)


def test_other_env_kwargs_are_refused_naming_them(tmp_path):
    rgb = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    _played(tmp_path, RunConfig(env_kwargs={"palette": rgb, "layout": "bin"}))
    # Read back from JSON (the tuples became lists): the same settings.
    store.prepare_out(
        tmp_path, RunConfig(env_kwargs={"layout": "bin", "palette": [[1, 0, 0], [0, 0, 1]]})
    )
    with pytest.raises(ValueError, match=r"env_kwargs: stored \{'layout'.*requested \{'palette'"):
        store.prepare_out(tmp_path, RunConfig(env_kwargs={"palette": 2}))
    with pytest.raises(ValueError, match="n_bricks are run settings"):
        RunConfig(env_kwargs={"n_bricks": 3})
    # A bad value is refused before anything is played, naming the argument.
    with pytest.raises(ValueError, match="palette=9 is not a number of colours"):
        store.prepare_out(tmp_path / "bad", RunConfig(env_kwargs={"palette": 9}))


def test_env_json_records_every_resolved_argument_and_refuses_changed_defaults(tmp_path):
    from envs import BrickPileEnv

    config = RunConfig(n_bricks=5, env_kwargs={"palette": 1})
    _played(tmp_path, config)
    record = json.loads((tmp_path / store.ENV_FILE).read_text())
    env = BrickPileEnv(**config.env_options())
    built = json.loads(json.dumps(env.config))
    env.close()
    assert record["id"] == "BrickPile-v0" and record["kwargs"] == built
    assert record["kwargs"]["sensor"] == "kinect" and record["kwargs"]["layout"] == "pile"
    assert record["kwargs"]["n_bricks"] == 5 and record["kwargs"]["palette"] == 1
    store.prepare_out(tmp_path, config)  # resuming with the same code: accepted
    # As if the stored run had been played when the default sensor was another one.
    record["kwargs"]["sensor"] = "nguyen"
    (tmp_path / store.ENV_FILE).write_text(json.dumps(record))
    with pytest.raises(ValueError, match=r"sensor: stored 'nguyen', now 'kinect'.*another --out"):
        store.prepare_out(tmp_path, config)
    (tmp_path / store.ENV_FILE).write_text('{"kwargs": ')
    with pytest.raises(store.DamagedRunError, match=r"env\.json is damaged"):
        store.prepare_out(tmp_path, config)


def test_env_json_records_package_versions_and_other_versions_warn(tmp_path):
    from importlib import metadata

    _played(tmp_path)
    record = json.loads((tmp_path / store.ENV_FILE).read_text())
    versions = dict(record["versions"])
    assert set(versions) == {"python", "blas", *store.RECORDED_PACKAGES}
    assert versions["mujoco"] == metadata.version("mujoco")
    assert versions["scikit-learn"] == metadata.version("scikit-learn")
    assert versions["python"].count(".") == 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        store.prepare_out(tmp_path, CONFIG)  # the same versions: silent
    # As if the stored run had been made with another MuJoCo and without torch.
    record["versions"].update(mujoco="3.2.0", torch=None)
    (tmp_path / store.ENV_FILE).write_text(json.dumps(record))
    with pytest.warns(store.VersionWarning) as caught:
        store.prepare_out(tmp_path, CONFIG)  # warned, not refused
    (message,) = [str(w.message) for w in caught]
    assert f"mujoco 3.2.0 (stored), {versions['mujoco']} (now)" in message
    assert f"torch None (stored), {versions['torch']} (now)" in message
    assert "requirements.lock" in message and "numpy" not in message
    # Runs made before versions were recorded (the shipped results): nothing to compare.
    del record["versions"]
    (tmp_path / store.ENV_FILE).write_text(json.dumps(record))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        store.prepare_out(tmp_path, CONFIG)


def test_compare_resuming_a_run_of_other_versions_prints_a_warning(tmp_path, capsys):
    from experiments import compare

    out = tmp_path / "run"
    run_episodes(CONFIG, episode_specs(("random",), 1), out, progress=False, worker=pure_episode)
    record = json.loads((out / store.ENV_FILE).read_text())
    now = record["versions"]["numpy"]
    record["versions"]["numpy"] = "1.26.4"
    (out / store.ENV_FILE).write_text(json.dumps(record))
    argv = ["--agents", "random", "--scenes", "1", "--seed", "11", "--max-moves", "3"]
    assert compare.main([*argv, "--out", str(out), "--quiet", "--no-figures"]) == 0
    captured = capsys.readouterr()
    assert f"warning: {out} was played with other package versions: numpy 1.26.4" in captured.err
    assert f"numpy 1.26.4 (stored), {now} (now)" in captured.err
    assert captured.err.startswith("warning: ") and "0 episodes played" in captured.out


@pytest.mark.parametrize("case", ["out-is-a-file", "episodes-is-a-file", "read-only"])
def test_an_unusable_out_is_refused_before_anything_is_written(tmp_path, monkeypatch, case):
    out = tmp_path / "run"
    if case == "out-is-a-file":
        out.write_text("x")
        match = "is a file, not a folder"
    elif case == "episodes-is-a-file":
        out.mkdir()
        (out / store.EPISODES_DIR).write_text("x")
        match = r"episodes is a file, not a folder"
    else:  # a read-only folder (as root, chmod does not stop writes: the write fails instead)
        out.mkdir()

        def refuse(*args, **kwargs):
            raise PermissionError(13, "Permission denied")

        monkeypatch.setattr(store.tempfile, "TemporaryFile", refuse)
        match = r"cannot write in .*run \(Permission denied\)"
    with pytest.raises(ValueError, match=match):
        store.check_out(out)
    with pytest.raises(ValueError, match=match):
        store.prepare_out(out, CONFIG)
    assert not (out.is_dir() and (out / store.CONFIG_FILE).exists())
    monkeypatch.undo()
    store.check_out(tmp_path / "new" / "deeper")  # not there yet: its parent is writable
    assert not (tmp_path / "new").exists()


def _legacy_run(out, config, specs):
    """A run folder as made before protocol versions, holding ``specs``' episodes: config.json
    without ``protocol``."""
    run_episodes(config, specs, out, progress=False, worker=pure_episode)
    data = json.loads((out / store.CONFIG_FILE).read_text())
    del data["protocol"]
    (out / store.CONFIG_FILE).write_text(json.dumps(data, indent=2) + "\n")


def test_a_new_run_seeds_every_agents_first_belief_alike(tmp_path):
    specs = episode_specs(("a", "b", "c"), 3)
    run = run_episodes(CONFIG, specs, tmp_path, progress=False, worker=pure_episode)
    seeds = run.decisions.groupby(["scene", "step"])["belief_seed"].nunique()
    assert (seeds == 1).all() and len(seeds) == 3 * CONFIG.max_moves
    assert json.loads((tmp_path / store.CONFIG_FILE).read_text())["protocol"] == 2


def test_a_legacy_run_resumes_with_its_own_keying_and_refuses_the_new_one(tmp_path):
    old = RunConfig(seed=11, max_moves=3, protocol=1)
    specs = episode_specs(("a", "b"), 3)
    full = run_episodes(old, specs, tmp_path / "full", progress=False, worker=pure_episode)
    part = tmp_path / "part"
    _legacy_run(part, old, specs[:1])
    assert store.stored_protocol(part) == 1 and store.load_config(part) == old
    run_episodes(old, specs[:3], part, progress=False, worker=pure_episode)
    with pytest.raises(ValueError, match="protocol: stored 1, requested 2"):
        run_episodes(CONFIG, specs, part, progress=False, worker=pure_episode)
    resumed = run_episodes(old, specs, part, progress=False, worker=pure_episode)
    pd.testing.assert_frame_equal(_stable(resumed.decisions), _stable(full.decisions))
    # protocol 1: the acting agent is in the key, so paired agents' first seeds differ
    first = full.decisions[full.decisions["step"] == 0]
    assert first.groupby("scene")["belief_seed"].nunique().eq(2).all()
    assert store.stored_protocol(tmp_path / "new") == 2


def test_a_run_stored_with_push_widests_old_kind_resumes_with_its_kind_now(tmp_path):
    # results/push recorded push-widest as "agents.poses:PushWidest" (best-grasp's record named
    # every subclass under agents.poses); the class is agents.push_widest's, recorded so now.
    from agents import describe_agent, make_agent

    shipped = Path(__file__).parents[2] / "results" / "push" / "default-m12" / store.AGENTS_FILE
    old = json.loads(shipped.read_text())
    assert old["agents"]["push-widest"]["kind"] == "agents.poses:PushWidest"
    (tmp_path / store.AGENTS_FILE).write_text(json.dumps(old))
    now = describe_agent(make_agent("push-widest"), "push-widest")
    assert now["kind"] == "agents.push_widest:PushWidest"
    record = {"agents": {"push-widest": now}, "utility": old["utility"]}
    merged = store._check_agents_record(tmp_path, record)
    assert merged["agents"]["push-widest"]["kind"] == "agents.push_widest:PushWidest"
    # Another kind is still another agent.
    other = {**now, "kind": "agents.poses:BestGrasp"}
    with pytest.raises(store.RunRefused, match="agents.push-widest.kind: stored"):
        store._check_agents_record(tmp_path, {**record, "agents": {"push-widest": other}})
