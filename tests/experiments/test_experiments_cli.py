"""Invalid command lines fail with a clear message and no traceback."""

from __future__ import annotations

import json
import os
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
