"""End to end on the real pipeline: env, perception, sampler, agents; resumable and identical.

Small on purpose: 1 scene, 3 agents (one of them a custom agent given by import path, which
the spawned ``--jobs 2`` workers must load themselves), at most 2 moves, a small sampler.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from agents.grasp import OPENINGS
from experiments import compare, store
from experiments.stats import main as stats_main

CUSTOM = "custom_agents:TallestFirst"
ARGS = [
    "--agents",
    f"best-object,best-composition,{CUSTOM}",
    "--jobs",
    "2",
    "--scenes",
    "1",
    "--seed",
    "3",
    "--max-moves",
    "2",
    "--sampler",
    "n_ess=20,n_start=10,n_particles=200,t_max=4096",
    "--quiet",
]


def _stable(df: pd.DataFrame) -> pd.DataFrame:
    return df[[c for c in df.columns if not c.startswith("t_")]]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("e2e") / "run"
    assert compare.main([*ARGS, "--out", str(out), "--no-figures"]) == 0
    return out


def test_tables_are_consistent(run_dir):
    episodes, decisions = store.read_tables(run_dir)
    assert sorted(episodes["agent"]) == ["best-composition", "best-object", CUSTOM]
    assert set(episodes.columns) >= {
        "agent",
        "scene",
        "seed",
        "successes",
        "attempts",
        "finished_early",
        "cf_early_best-object",
        "cf_early_best-composition",
        f"cf_early_{CUSTOM}",
    }
    # Paired design: both agents played the very same pile.
    assert episodes["seed"].nunique() == 1
    assert episodes["bricks_initial"].nunique() == 1
    for _, ep in episodes.iterrows():
        mine = decisions[decisions["agent"] == ep["agent"]]
        assert len(mine) == ep["moves"] <= 2
        assert ep["successes"] == mine["reward"].sum() <= ep["attempts"] <= 2
        assert ep["finished_early"] == bool(mine["stop"].any())
        # The acting agent's counterfactual is its own decision.
        assert (mine[f"cf_{ep['agent']}_choice"] == mine["segments"]).all()
        assert ep[f"cf_early_{ep['agent']}"] == int(mine["stop"].sum())
        # Bricks only ever leave the table.
        assert (mine["bricks_after"] <= mine["bricks_before"]).all()
        assert ep["bricks_left"] == mine["bricks_after"].iloc[-1]
        # "moved" lists the bricks that reached the tray, e.g. "[3]" or "[]".
        assert all(
            (r > 0) == (m != "[]") for r, m in zip(mine["reward"], mine["moved"], strict=True)
        )
    for col in ("t_perception", "t_sampler", "t_planning", "t_decision", "t_arm", "t_render"):
        assert (decisions[col] >= 0).all()
    assert (decisions["t_sampler"] > 0).all() and (decisions["t_arm"][~decisions["stop"]] > 0).all()
    first = decisions[decisions["step"] == 0]
    assert (first["t_reset"] > 0).all() and (first["t_render"] > 0).all()
    assert (decisions["n_particles"] == 200).all()
    # h*'s overlap with the true objects (ground truth from info["segmentation"]).
    assert (decisions["hstar_multi"] <= decisions["hstar_objects"]).all()
    share = decisions["hstar_multi"] / decisions["hstar_objects"]
    assert np.allclose(decisions["hstar_multi_share"], share)
    assert ((decisions["chosen_true_objects"] >= 1) | decisions["stop"]).all()
    # chosen_is_object: known for every grasp on patches, empty when stopping
    is_object = decisions["chosen_is_object"]
    patches = ~decisions["stop"] & decisions["segments"].str.startswith("{")
    assert is_object[patches].notna().all() and is_object[decisions["stop"]].isna().all()
    assert decisions["pair_entropy"].between(0, 1).all()
    assert decisions["hstar_existence_median"].between(0, 1).all()
    # The grasps carry the pre-close opening the planner chose (sent as the 5th action entry).
    sent = decisions[~decisions["stop"]]
    assert (
        sent["action_opening"].isin(OPENINGS).all()
        and decisions["stop"].eq(decisions["action_opening"].isna()).all()
    )


def test_resumed_run_reproduces_the_tables(run_dir, tmp_path):
    episodes, decisions = store.read_tables(run_dir)
    copy = tmp_path / "resumed"
    (copy / store.EPISODES_DIR).mkdir(parents=True)
    (copy / store.CONFIG_FILE).write_text((run_dir / store.CONFIG_FILE).read_text())
    kept = "best-composition__s00000"
    for key in (kept, "custom_agents_TallestFirst__s00000"):
        for suffix in (".json", ".npz"):
            src = run_dir / store.EPISODES_DIR / f"{key}{suffix}"
            (copy / store.EPISODES_DIR / src.name).write_bytes(src.read_bytes())
    # best-object's episode is missing, as after a kill -9: the rerun plays only it.
    assert compare.main([*ARGS, "--out", str(copy), "--no-figures"]) == 0
    assert json.loads((copy / store.EPISODES_DIR / f"{kept}.json").read_text()) == json.loads(
        (run_dir / store.EPISODES_DIR / f"{kept}.json").read_text()
    )
    e2, d2 = store.read_tables(copy)
    pd.testing.assert_frame_equal(_stable(episodes), _stable(e2))
    pd.testing.assert_frame_equal(_stable(decisions), _stable(d2))


def test_statistics_and_figures_from_saved_files(run_dir, capsys):
    assert stats_main([str(run_dir)]) == 0
    assert "| best-object | 1 |" in capsys.readouterr().out
    summary = json.loads((run_dir / "summary.json").read_text())
    assert [(m["a"], m["b"]) for m in summary["mann_whitney"]] == [
        ("best-composition", "best-object"),
        ("best-composition", CUSTOM),
        ("best-object", CUSTOM),
    ]
    for name in ("boxplot.png", "scenes.png", "pipeline.png", "summary.md"):
        assert (run_dir / name).stat().st_size > 0
