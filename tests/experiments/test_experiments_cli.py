"""Invalid command lines fail with a clear message and no traceback."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from experiments import compare
from sampler import SamplerConfig

ROOT = Path(__file__).resolve().parents[2]


def _error(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        compare.parse(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_scenes_and_jobs_are_checked(capsys, tmp_path):
    assert "scenes=0 must be at least 1" in _error(
        capsys, ["--scenes", "0", "--out", str(tmp_path)]
    )
    assert "--jobs 0 must be at least 1" in _error(capsys, ["--jobs", "0", "--out", str(tmp_path)])
    assert "repeated" in _error(capsys, ["--agents", "random,random", "--out", str(tmp_path)])
    assert "AGENT=PATH" in _error(capsys, ["--agent-path", "ppo", "--out", str(tmp_path)])


def test_unknown_agent_and_sampler_key(capsys, tmp_path):
    pytest.importorskip("agents.rules")
    err = _error(capsys, ["--agents", "best-object,nosuch", "--out", str(tmp_path)])
    assert "unknown agent(s) nosuch" in err and "best-composition" in err
    err = _error(capsys, ["--sampler", "n_ess=5,bogus=1", "--out", str(tmp_path)])
    assert "unknown sampler setting 'bogus'" in err
    err = _error(capsys, ["--sampler", "n_ess=many", "--out", str(tmp_path)])
    assert "n_ess" in err
    args, config, specs = compare.parse(
        [
            "--agents",
            "random,oracle",
            "--scenes",
            "2",
            "--seed",
            "4",
            "--sampler",
            "n_ess=20",
            "--out",
            str(tmp_path),
        ]
    )
    assert (config.seed, config.sampler, len(specs)) == (4, SamplerConfig(n_ess=20), 4)
    assert not tmp_path.joinpath("config.json").exists()  # parsing writes nothing


def test_command_line_error_has_no_traceback(tmp_path):
    pytest.importorskip("agents.rules")
    env = {**os.environ, "MUJOCO_GL": "egl"}
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "experiments.compare",
            "--agents",
            "nosuch",
            "--out",
            str(tmp_path / "run"),
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2
    assert "unknown agent(s) nosuch" in res.stderr
    assert "Traceback" not in res.stderr
    res = subprocess.run(
        [sys.executable, "-m", "experiments.stats", str(tmp_path / "none")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and "does not exist" in res.stderr
    assert "Traceback" not in res.stderr


def test_env_kwargs_are_parsed_as_literals_and_recorded(tmp_path):
    assert compare.parse_env(["palette=1", "layout=bin", "noise=0.5", "rgb=[[1, 0, 0]]"]) == {
        "palette": 1,
        "layout": "bin",
        "noise": 0.5,
        "rgb": [[1, 0, 0]],
    }
    assert compare.parse_env(['name="x y"', "flag=True", "flag=false"]) == {
        "name": "x y",
        "flag": False,  # later items win; JSON's false parses too
    }
    args, config, _ = compare.parse(["--env", "image_size=(120, 160)", "--out", str(tmp_path)])
    assert config.env_kwargs == {"image_size": [120, 160]}
    assert config.env_options()["image_size"] == [120, 160]
    assert json.loads(config.to_json())["env_kwargs"] == {"image_size": [120, 160]}


def test_bad_env_kwargs_exit_2_naming_them(capsys, tmp_path):
    assert "KEY=VALUE" in _error(capsys, ["--env", "palette", "--out", str(tmp_path)])
    assert "--n-bricks" in _error(capsys, ["--env", "n_bricks=3", "--out", str(tmp_path)])
    assert "bogus" in _error(capsys, ["--env", "bogus=1", "--out", str(tmp_path)])


def test_render_mode_that_films_every_step_is_refused(capsys, tmp_path):
    err = _error(capsys, ["--env", "render_mode=rgb_array_list", "--out", str(tmp_path / "r")])
    assert "--env render_mode=rgb_array_list is refused" in err and "experiments.video" in err
    compare.parse(["--env", "render_mode=rgb_array", "--out", str(tmp_path / "r")])  # free


def test_unreachable_ray_address_is_refused_at_once_naming_it(capsys, tmp_path):
    """Nothing listens on port 1: refused while parsing (ray.init would retry for minutes)."""
    out = str(tmp_path / "r")
    err = _error(capsys, ["--backend", "ray", "--address", "127.0.0.1:1", "--out", out])
    assert "no Ray cluster at --address 127.0.0.1:1" in err and "connection refused" in err.lower()
    assert "--address needs --backend ray" in _error(capsys, ["--address", "h:1", "--out", out])
    err = _error(capsys, ["--backend", "ray", "--address", "nohost", "--out", out])
    assert "--address 'nohost' is not host:port" in err
    assert not (tmp_path / "r").exists()


def test_unreachable_ray_address_times_out_within_the_bound(monkeypatch):
    """An address that never answers (a dropped SYN) fails after RAY_CONNECT_SECONDS."""
    import socket

    from experiments import runner

    seen = {}

    def silent(address, timeout):
        seen.update(address=address, timeout=timeout)
        raise TimeoutError("timed out")

    monkeypatch.setattr(socket, "create_connection", silent)
    with pytest.raises(ValueError, match=r"10\.0\.0\.9:6379: .*\(timed out, within 10 s\)"):
        runner.check_ray_address("ray://10.0.0.9:6379")
    assert seen == {"address": ("10.0.0.9", 6379), "timeout": runner.RAY_CONNECT_SECONDS}
    assert runner.RAY_CONNECT_SECONDS <= 60
    runner.check_ray_address("auto")  # left to Ray


def test_unusable_out_exits_2_without_a_traceback(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl"}
    (tmp_path / "file").write_text("x")
    (tmp_path / "run" / "episodes").parent.mkdir()
    (tmp_path / "run" / "episodes").write_text("x")
    for out, message in ((tmp_path / "file", "is a file"), (tmp_path / "run", "episodes is a")):
        res = subprocess.run(
            [sys.executable, "-m", "experiments.compare", "--agents", "random", "--out", str(out)],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode == 2 and message in res.stderr, res.stderr
        assert "Traceback" not in res.stderr


def test_stats_on_a_folder_it_cannot_write_exits_2(tmp_path, monkeypatch, capsys):
    from experiments import stats, store

    (tmp_path / "episodes.csv").write_text("agent,scene,successes,attempts,finished_early\n")

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(store.tempfile, "TemporaryFile", refuse)
    with pytest.raises(SystemExit) as exc:
        stats.main([str(tmp_path), "--no-figures"])
    assert exc.value.code == 2
    assert f"error: cannot write in {tmp_path} (Permission denied)" in capsys.readouterr().err


def test_run_episodes_on_an_unreachable_ray_address_fails_naming_it(tmp_path):
    pytest.importorskip("ray")
    from fake_runs import CONFIG, pure_episode

    from experiments import store
    from experiments.protocol import episode_specs
    from experiments.runner import run_episodes

    specs = episode_specs(("a",), 1)
    with pytest.raises(ValueError, match=r"no Ray cluster at --address 127\.0\.0\.1:1"):
        run_episodes(
            CONFIG,
            specs,
            tmp_path,
            progress=False,
            worker=pure_episode,
            backend="ray",
            address="127.0.0.1:1",
        )
    assert store.finished_keys(tmp_path) == set()


def test_a_resumed_run_keeps_its_protocol_unless_told(tmp_path):
    new = tmp_path / "new"
    assert compare.parse(["--out", str(new)])[1].protocol == 2
    old = tmp_path / "old"
    old.mkdir()
    data = json.loads(compare.RunConfig().to_json())
    del data["protocol"]  # a run made before protocol versions
    (old / "config.json").write_text(json.dumps(data))
    (old / "episodes.csv").write_text("agent,scene\nbest-object,0\n")  # a shipped run's table
    assert compare.parse(["--out", str(old)])[1].protocol == 1
    assert compare.parse(["--out", str(old), "--protocol", "2"])[1].protocol == 2
    assert compare.parse(["--out", str(new), "--protocol", "1"])[1].protocol == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--env", "render_mode=human"], "render_mode=human is not one of BrickPile-v0's"),
        (
            ["--agents", "learned-grasp", "--env", "image_size=(120,160)"],
            r"agent 'learned-grasp': the grasp detector .* was trained on \[480, 640\] depth "
            r"images, this frame is \[120, 160\]",
        ),
        (
            ["--env", "image_size=(5,5)", "--n-bricks", "3"],
            r"image_size=\(5,5\): perception 'sim' finds no patch in scene 0's 5 x 5 frame",
        ),
    ],
)
def test_what_would_fail_at_the_first_episode_is_refused_before_config_json(
    capsys, tmp_path, argv, message
):
    out = tmp_path / "run"
    assert re.search(message, _error(capsys, [*argv, "--out", str(out)]))
    assert not (out / "config.json").exists()


def test_an_empty_out_is_refused(capsys):
    assert "--out is empty: name a run directory" in _error(capsys, ["--out", ""])


def test_stats_on_a_sweep_directory_names_its_conditions(tmp_path, capsys):
    from experiments import stats

    for name in ("bin", "pile"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.json").write_text("{}")
    with pytest.raises(SystemExit) as exc:
        stats.main([str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"{tmp_path} is a sweep directory, not a run" in err
    assert f"{tmp_path / 'bin'}, {tmp_path / 'pile'}" in err


def test_an_installed_copy_without_git_records_its_version(monkeypatch):
    from importlib import metadata

    from experiments.train import pair_model

    def no_git(*args, **kwargs):
        raise FileNotFoundError("git")

    monkeypatch.setattr(pair_model.subprocess, "run", no_git)
    source = pair_model.source_version()
    assert source["version"] == metadata.version("brickpile")
