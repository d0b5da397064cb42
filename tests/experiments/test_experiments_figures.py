"""Figures drawn from saved files only, and the helpers that prepare what they show."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from experiments import store
from experiments.analysis.figures import (
    draw_all,
    pick_pipeline_episode,
    project,
    scene_order,
    segment_centres,
)
from experiments.episode import crop_box, format_segments
from experiments.protocol import RunConfig
from experiments.stats import analyse


def test_crop_box_and_segment_formatting():
    seg = np.full((100, 120), -1, dtype=np.int32)
    seg[40:50, 30:35] = 2
    assert crop_box(seg, margin=5).tolist() == [35, 55, 25, 40]
    assert crop_box(seg, margin=60).tolist() == [0, 100, 0, 95]
    assert crop_box(np.full((4, 6), -1)).tolist() == [0, 4, 0, 6]
    assert format_segments(frozenset({9, 2, 5})) == "{2,5,9}"
    assert format_segments(frozenset()) == "{}"


def test_project_and_centres():
    k = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.0, -1.0]  # camera 1 m behind the origin, looking along +z
    uv = project(np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 1.0]]), k, pose)
    assert uv.tolist() == [[320.0, 240.0], [345.0, 190.0]]
    seg = np.array([[0, 0, -1], [1, -1, -1]])
    c = segment_centres(seg, 3)
    assert c[0].tolist() == [0.5, 0.0] and c[1].tolist() == [0.0, 1.0]
    assert np.isnan(c[2]).all()


def _fake_run(out):
    """A run directory with tables and saved arrays, as experiments.compare leaves it."""
    store.prepare_out(out, RunConfig())
    seg = np.full((40, 60), -1, dtype=np.int32)
    seg[5:20, 5:25], seg[5:20, 25:45], seg[22:35, 10:40] = 0, 1, 2
    rng = np.random.default_rng(0)
    for agent, succ in (("best-object", [3, 1, 2]), ("best-composition", [0, 2, 1])):
        for scene, s in enumerate(succ):
            ep = {
                "agent": agent,
                "scene": scene,
                "successes": s,
                "attempts": 3,
                "finished_early": s == 0,
                "cf_early_best-object": 0,
                "cf_early_best-composition": 1,
            }
            dec = {
                "agent": agent,
                "scene": scene,
                "step": 0,
                "cf_best-object_choice": "{0,1}",
                "cf_best-composition_choice": "stop" if scene == 1 else "{0,1}",
                "t_sampler": 0.1,
                "t_arm": 0.3,
            }
            arrays = {
                "crop_box": np.array([0, 40, 0, 60]),
                "rgb": rng.integers(0, 255, (40, 60, 3), dtype=np.uint8),
                "segment_map": seg,
                "edges": np.array([[0, 1], [1, 2]]),
                "compositions": np.array([[0, 0, 1], [0, 1, 2], [0, 0, 0]]),
                "composition_weights": np.array([0.5, 0.3, 0.1]),
                "agent_names": np.array(["best-object", "best-composition"]),
                "chosen": np.array([[True, True, False], [False, False, False]]),
                "actions": np.array([[0.0, 0.0, 0.02, 0.3], [np.nan] * 4]),
                "intrinsics": np.array([[50.0, 0, 30], [0, 50, 20], [0, 0, 1]]),
                "cam_to_world": np.diag([1.0, -1.0, -1.0, 1.0])
                + np.array([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1.0], [0, 0, 0, 0]]),
            }
            store.save_episode(
                out, f"{agent}__s{scene:05d}", {"episode": ep, "decisions": [dec]}, arrays
            )
    episodes, decisions = store.tables_from_records(store.load_records(out))
    episodes.to_csv(out / store.EPISODES_CSV, index=False)
    decisions.to_csv(out / store.DECISIONS_CSV, index=False)
    return episodes, decisions


def test_scenes_are_shown_once_with_every_agents_result(tmp_path):
    episodes, _ = _fake_run(tmp_path)
    table = scene_order(episodes, limit=30)
    # Means over the two agents: scene 0: 1.5, scene 1: 1.5, scene 2: 1.5 -> ties by scene.
    assert table.index.tolist() == [0, 1, 2]
    assert table.columns.tolist() == ["best-composition", "best-object"]
    assert table.loc[0].tolist() == [0, 3] and table.loc[2].tolist() == [1, 2]
    more = pd.concat([episodes, episodes.assign(scene=3, successes=5)], ignore_index=True)
    assert scene_order(more, limit=30).index[0] == 3
    assert scene_order(more, limit=2).index.tolist() == [3, 2]  # first and last of the ranking


def test_pipeline_episode_prefers_disagreement(tmp_path):
    episodes, decisions = _fake_run(tmp_path)
    assert pick_pipeline_episode(episodes, decisions) == ("best-composition", 1)
    same = decisions.assign(**{"cf_best-composition_choice": "{0,1}"})
    assert pick_pipeline_episode(episodes, same) == ("best-composition", 0)


def test_figures_from_saved_files(tmp_path):
    _fake_run(tmp_path)
    summary = analyse(tmp_path, figures=True)
    assert [a["agent"] for a in summary["agents"]] == ["best-composition", "best-object"]
    for name in ("boxplot.png", "scenes.png", "pipeline.png", "summary.json", "summary.md"):
        assert (tmp_path / name).stat().st_size > 0
    box = imread(tmp_path / "boxplot.png")
    scenes = imread(tmp_path / "scenes.png")
    pipe = imread(tmp_path / "pipeline.png")
    # Three scenes side by side, one row: each thumbnail at least 200 px wide.
    assert box.ndim == 3 and scenes.shape[1] >= 3 * 200 and scenes.shape[0] < scenes.shape[1]
    # A 2 x 3 grid, not a strip.
    assert pipe.shape[1] > pipe.shape[0] > 0.5 * pipe.shape[1]
    written = draw_all(tmp_path, *store.read_tables(tmp_path))
    assert [p.name for p in written] == ["boxplot.png", "scenes.png", "pipeline.png"]


def test_analyse_without_tables_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="episodes.csv does not exist"):
        analyse(tmp_path)
    _ = pd  # pandas is used by the helpers above
