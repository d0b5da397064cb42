"""A user's segmenter through the command line: ``compare --perception module:Attr`` with two
workers, the sweep's ``perception`` key, the recorded perception, and refusals before any
episode runs."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from agents.rules import NO_PATCH
from experiments import compare, store, sweep

SMALL = [
    "--sampler",
    "n_ess=20,n_start=10,n_particles=200,t_max=4096",
    "--max-moves",
    "1",
    "--n-bricks",
    "6",
    "--seed",
    "5",
    "--quiet",
    "--no-figures",
]
COIN_FLIP = "custom_segmenters:CoinFlip"


@pytest.fixture(scope="module")
def coin_flip_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("perception") / "run"
    args = ["--agents", "best-object", "--scenes", "2", "--jobs", "2", "--perception", COIN_FLIP]
    assert compare.main([*args, *SMALL, "--out", str(out)]) == 0
    return out


def test_a_custom_segmenter_runs_in_the_workers_and_is_recorded(coin_flip_run):
    _, decisions = store.read_tables(coin_flip_run)
    assert len(decisions) == 2
    # P = 0.5 on every candidate connection: exactly one bit of entropy per pair.
    assert (decisions["pair_entropy"] == 1.0).all()
    assert {"hstar_valid", "missing_graspable", "missing_graspable_eu"} <= set(decisions)
    record = json.loads((coin_flip_run / store.PERCEPTION_FILE).read_text())
    assert record["kind"] == COIN_FLIP and record["spec"] == COIN_FLIP
    assert len(record["source_sha256"]) == 64
    config = json.loads((coin_flip_run / store.CONFIG_FILE).read_text())
    assert config["perception"] == COIN_FLIP


def test_a_resumed_run_with_other_perception_is_refused(coin_flip_run, capsys):
    args = ["--agents", "best-object", "--scenes", "2", "--out", str(coin_flip_run)]
    assert compare.main([*args, *SMALL, "--perception", "sim"]) == 2  # a refusal
    assert "perception: stored 'custom_segmenters:CoinFlip', requested 'sim'" in (
        capsys.readouterr().err
    )
    path = coin_flip_run / store.PERCEPTION_FILE
    saved = path.read_text()
    try:
        record = json.loads(saved)
        record["source_sha256"] = "0" * 64
        path.write_text(json.dumps(record))
        assert compare.main([*args, *SMALL, "--perception", COIN_FLIP]) == 2
        err = capsys.readouterr().err
        assert "other perception (source_sha256: stored '0000" in err
    finally:
        path.write_text(saved)


@pytest.mark.parametrize(
    ("perception", "message"),
    [
        ("custom_segmenters:Overconfident", r"segmenter 'custom_segmenters:Overconfident' "
         r"returned a malformed SegmentGraph: prob\[\d+,\d+\]=1.4 is outside \[0, 1\]"),
        ("no-such-preset", "unknown perception 'no-such-preset'; available: .*osd"),
        ("custom_segmenters:Missing", "has no attribute 'Missing'"),
    ],
)  # fmt: skip
def test_bad_perception_is_refused_before_any_episode(tmp_path, capsys, perception, message):
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exc:
        compare.main(["--agents", "best-object", "--scenes", "1", "--out", str(out), *SMALL,
                      "--perception", perception])  # fmt: skip
    assert exc.value.code == 2
    assert re.search(message, capsys.readouterr().err)
    assert not out.exists()


def test_a_sweep_condition_names_its_perception_and_temperature(tmp_path):
    config = tmp_path / "sweep.toml"
    config.write_text(
        'agents = ["best-object", "best-composition"]\nscenes = 1\nseed = 5\nmax_moves = 1\n'
        'sampler = "n_ess=20,n_start=10,n_particles=200,t_max=4096"\n'
        "[[condition]]\n"
        f'name = "coin-flip"\nperception = "{COIN_FLIP}"\ntemperature = 2.0\n'
        "env = { n_bricks = 6 }\n"
    )
    out = tmp_path / "sweep"
    assert sweep.main([str(config), "--out", str(out), "--quiet", "--no-figures"]) == 0
    stored = json.loads((out / "coin-flip" / store.CONFIG_FILE).read_text())
    assert (stored["perception"], stored["temperature"]) == (COIN_FLIP, 2.0)
    _, decisions = store.read_tables(out / "coin-flip")
    # logit(0.5) = 0: tempering leaves a coin flip a coin flip.
    assert (decisions["pair_entropy"] == 1.0).all()


def test_a_segmenter_finding_no_patch_makes_every_rule_stop(tmp_path):
    out = tmp_path / "run"
    agents = "best-object,best-composition,best-object-tracked"
    args = ["--agents", agents, "--scenes", "1", "--out", str(out)]
    assert compare.main([*args, *SMALL, "--perception", "custom_segmenters:no_patches"]) == 0
    episodes, decisions = store.read_tables(out)
    assert episodes["finished_early"].all() and (episodes["attempts"] == 0).all()
    assert list(decisions["reason"]) == [NO_PATCH] * 3
    assert (decisions["n_segments"] == 0).all() and (decisions["outcome"] == "stop").all()
