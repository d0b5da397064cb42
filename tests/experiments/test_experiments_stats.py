"""Statistics of a run on hand-computed cases."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from experiments.analysis.report import summary_markdown
from experiments.analysis.statistics import (
    clearing_metrics,
    counterfactual_asked,
    counterfactual_early,
    counterfactual_gaps,
    mann_whitney,
    paired_effect,
    paired_successes,
    summarize,
    timing_summary,
    wilcoxon_paired,
)


def _episodes(rows):
    return pd.DataFrame(
        rows,
        columns=[
            "agent",
            "scene",
            "successes",
            "attempts",
            "finished_early",
            "cf_early_a",
            "cf_early_b",
        ],
    )


TABLE = _episodes(
    [
        ("a", 0, 3, 3, False, 0, 2),
        ("a", 1, 4, 5, False, 0, 1),
        ("a", 2, 2, 2, True, 1, 2),
        ("b", 0, 1, 1, True, 0, 1),
        ("b", 1, 4, 4, True, 0, 1),
        ("b", 2, 0, 0, True, 1, 1),
    ]
)


def test_mann_whitney_exact_small_case():
    # All of x below all of y: U = 0; exact two-sided p = 2 / C(6, 3) = 0.1.
    r = mann_whitney(np.array([1.0, 2, 3]), np.array([4.0, 5, 6]))
    assert r["U"] == 0.0
    assert r["p"] == pytest.approx(0.1)
    assert r["rank_biserial"] == -1.0


def test_wilcoxon_exact_and_zero_differences():
    # d = (1, 2, 3): W = 0, exact p = 2 * 1/8.
    r = wilcoxon_paired(np.array([1.0, 2, 3]), np.zeros(3))
    assert (r["statistic"], r["p"], r["n_nonzero"]) == (0.0, pytest.approx(0.25), 3)
    # d = (1, -2, 3, 0): the zero is dropped; ranks 1, 2, 3; W = min(4, 2) = 2; p = 6/8.
    r = wilcoxon_paired(np.array([1.0, -2, 3, 0]), np.zeros(4))
    assert (r["statistic"], r["p"], r["n_pairs"], r["n_nonzero"]) == (2.0, 0.75, 4, 3)
    r = wilcoxon_paired(np.ones(5), np.ones(5))
    assert r["statistic"] is None and r["p"] == 1.0
    assert "all paired differences are zero" in r["note"]


def test_paired_effect_interval():
    x = np.array([3.0, 4, 2, 5, 1, 4, 3, 2])
    y = np.array([1.0, 4, 0, 2, 1, 3, 1, 2])
    r = paired_effect(x, y, np.random.default_rng(0))
    assert r["value"] == pytest.approx(np.mean(x - y))
    assert r["ci_low"] < r["value"] < r["ci_high"]
    assert r["ci_low"] >= (x - y).min() and r["ci_high"] <= (x - y).max()
    again = paired_effect(x, y, np.random.default_rng(0))
    assert again == r
    deg = paired_effect(np.full(4, 2.0), np.ones(4), np.random.default_rng(0))
    assert (deg["value"], deg["ci_low"], deg["ci_high"], deg["method"]) == (
        1.0,
        1.0,
        1.0,
        "degenerate",
    )
    one = paired_effect(np.array([2.0]), np.array([0.0]), np.random.default_rng(0))
    assert one["value"] == 2.0 and one["ci_low"] is None


def test_paired_successes_match_scenes():
    t = pd.concat([TABLE, _episodes([("a", 7, 9, 9, False, 0, 0)])])
    x, y = paired_successes(t, "a", "b")
    assert x.tolist() == [3.0, 4.0, 2.0] and y.tolist() == [1.0, 4.0, 0.0]


def test_counterfactual_early_sums_per_acting_agent():
    assert counterfactual_early(TABLE) == {"a": {"a": 1, "b": 5}, "b": {"a": 1, "b": 3}}


def test_summary_figures_and_json():
    decisions = pd.DataFrame(
        {"t_perception": [0.1, 0.3], "t_sampler": [0.2, 0.2], "t_arm": [1.0, 2.0]}
    )
    s = summarize(TABLE, decisions, seed=1)
    json.dumps(s, allow_nan=False)
    a, b = s["agents"]
    assert (a["agent"], a["mean"], a["median"], a["total"], a["attempts"]) == (
        "a",
        3.0,
        3.0,
        9.0,
        10,
    )
    assert (b["mean"], b["median"], b["finished_early"]) == (pytest.approx(5 / 3), 1.0, 3)
    assert a["counterfactual_early"] == {"b": 5}
    # a would have stopped once on b's beliefs, b five times on a's.
    assert (a["would_stop_on_others"], b["would_stop_on_others"]) == (1, 5)
    mw = s["mann_whitney"]
    assert [(m["a"], m["b"]) for m in mw] == [("a", "b")]
    assert set(mw[0]) >= {"a", "b", "U", "p"}
    # Ranks of (3, 4, 2 | 1, 4, 0): U_a = 2 + 2.5 + 2 = 6.5.
    assert mw[0]["U"] == 6.5
    assert s["wilcoxon"][0]["n_nonzero"] == 2
    assert s["timings"]["mean_seconds"] == {
        "perception": pytest.approx(0.2),
        "sampler": pytest.approx(0.2),
        "arm": 1.5,
    }
    md = summary_markdown(s)
    assert "| a | 3 | 3.00 | 3.0 | 9 | 10 | 1 | 1 |" in md
    assert "| b | 1 | 3 |" in md  # counterfactual row of acting agent b


def test_timing_summary_share():
    t = timing_summary(pd.DataFrame({"t_sampler": [1.0, 3.0], "t_arm": [2.0, 2.0]}))
    assert t["cycle_seconds"] == 4.0
    assert t["share"] == {"sampler": 0.5, "arm": 0.5}


CLUTTER = pd.DataFrame(
    [
        # agent, scene, successes, attempts, finished_early, bricks_initial, bricks_left
        ("a", 0, 3, 4, False, 5, 1),  # 3 in the tray and 1 knocked off: 4 cleared
        ("a", 1, 2, 2, False, 2, 0),  # all cleared within the budget
        ("a", 2, 0, 3, False, 6, 6),
        ("b", 0, 0, 0, True, 5, 5),  # stopped at once: no attempt
    ],
    columns="agent scene successes attempts finished_early bricks_initial bricks_left".split(),
)


def test_clearing_metrics_on_a_hand_made_table():
    a = clearing_metrics(CLUTTER[CLUTTER["agent"] == "a"])
    # a: 5 successes in 9 attempts; 13 bricks, 7 left -> 6 cleared; 1 of 3 episodes complete.
    assert a["grasp_success"] == 5 / 9
    assert a["cleared_percent"] == 100 * 6 / 13
    assert a["completion"] == 1 / 3
    assert a["action_efficiency"] == 6 / 9
    # 9 attempts of 79.9 s are 0.19975 h: 5 / 0.19975 = 25.03 picks per hour.
    assert a["picks_per_hour"] == 5 / (9 * 79.9 / 3600)
    assert round(a["picks_per_hour"], 2) == 25.03
    b = clearing_metrics(CLUTTER[CLUTTER["agent"] == "b"])
    assert b == {
        "grasp_success": None,
        "cleared_percent": 0.0,
        "completion": 0.0,
        "action_efficiency": None,
        "picks_per_hour": None,
    }
    assert clearing_metrics(CLUTTER, pick_seconds=3600)["picks_per_hour"] == 5 / 9
    with pytest.raises(ValueError, match="pick_seconds=0 must be positive"):
        clearing_metrics(CLUTTER, pick_seconds=0)
    # Tables from before bricks_initial / bricks_left: the grasp figures only.
    old = clearing_metrics(TABLE[TABLE["agent"] == "a"])
    assert old["grasp_success"] == 9 / 10 and old["cleared_percent"] is None


def test_summary_reports_the_clearing_metrics():
    s = summarize(CLUTTER)
    a, b = s["agents"]
    assert (a["grasp_success"], a["completion"], s["pick_seconds"]) == (5 / 9, 1 / 3, 79.9)
    md = summary_markdown(s)
    assert "| a | 55.6% | 46.2% | 33.3% | 0.67 | 25.0 |" in md
    assert "| b | – | 0.0% | 0.0% | – | – |" in md
    assert "79.9 s per attempt" in md


def test_counterfactuals_of_an_agent_added_later_are_unknown_not_zero(tmp_path):
    """Agent c joined the run after a's first two episodes: their cf_early_c cells are empty."""
    table = _episodes(
        [
            ("a", 0, 3, 3, False, 0, 2),
            ("a", 1, 4, 5, False, 0, 1),
            ("a", 2, 2, 2, True, 1, 2),
        ]
    ).assign(cf_early_c=[np.nan, np.nan, 1])
    table = pd.concat([table, pd.DataFrame([("c", 2, 1, 2, True, 0, 0, 1)], columns=table.columns)])
    assert counterfactual_early(table)["a"] == {"a": 1, "b": 5, "c": 1}
    assert counterfactual_asked(table) == {
        "a": {"a": 3, "b": 3, "c": 1},
        "c": {"a": 1, "b": 1, "c": 1},
    }
    (gap,) = counterfactual_gaps(table)
    assert gap.startswith("the decisions c would have made in 2 of the 3 episodes of a")
    s = summarize(table)
    assert s["counterfactual_missing"] == [gap]
    assert "| a | 1 | 5 | 1 (1 of 3 asked) |" in summary_markdown(s)
    # Through a run directory: analyse says it in summary.json's missing list.
    from experiments.analysis.report import analyse

    table.to_csv(tmp_path / "episodes.csv", index=False)
    summary = analyse(tmp_path, figures=False)
    assert gap in summary["missing"]
    assert f"Not in this run directory: {gap}." in (tmp_path / "summary.md").read_text()


def test_repeated_failures_counts_the_decision_after_each_failed_grasp():
    from experiments.analysis.statistics import repeated_failures

    cols = ["agent", "scene", "step", "stop", "reward", "action_x", "action_y", "action_yaw"]
    rows = [
        # scene 0: fail, then 9 mm / 0.1 rad away (a repeat), fail again, then a new grasp
        ("a", 0, 0, False, 0.0, 0.100, 0.0, 0.0),
        ("a", 0, 1, False, 0.0, 0.109, 0.0, 0.1),
        ("a", 0, 2, False, 1.0, 0.200, 0.0, 0.0),
        # scene 1 (rows out of order): a failure followed by a stop, then the end
        ("a", 1, 1, True, 0.0, 0.0, 0.0, 0.0),
        ("a", 1, 0, False, 0.0, 0.300, 0.0, 0.0),
        # scene 2: a success, then the same grasp again (not after a failure)
        ("a", 2, 0, False, 1.0, 0.1, 0.1, 0.0),
        ("a", 2, 1, False, 0.0, 0.1, 0.1, 0.0),
        # agent b: the yaw differs by 0.2 rad, the other side of the fingers is pi away
        ("b", 0, 0, False, 0.0, 0.1, 0.1, 0.0),
        ("b", 0, 1, False, 0.0, 0.1, 0.1, 0.2),
        ("b", 0, 2, False, 0.0, 0.1, 0.1, 0.2 + 2 * np.pi - 0.05),
    ]
    out = repeated_failures(pd.DataFrame(rows, columns=cols))
    assert out["a"]["post_failure"] == 3 and out["a"]["repeated"] == 1
    assert out["a"]["share"] == pytest.approx(1 / 3)
    # Wilson interval of 1 of 3
    z = 1.959963984540054
    centre = (1 / 3 + z * z / 6) / (1 + z * z / 3)
    half = z / (1 + z * z / 3) * np.sqrt(1 / 3 * 2 / 3 / 3 + z * z / 36)
    assert out["a"]["ci_low"] == pytest.approx(centre - half, rel=1e-9)
    assert out["a"]["ci_high"] == pytest.approx(centre + half, rel=1e-9)
    assert (out["b"]["post_failure"], out["b"]["repeated"]) == (2, 1)  # yaw wraps at 2 pi
    assert repeated_failures(pd.DataFrame(rows, columns=cols).drop(columns="reward")) == {}
    md = summary_markdown({**summarize(TABLE), "repeated_failures": out})
    assert "| a | 3 | 1 | 33.3% [6.1%, 79.2%] |" in md


def test_value_calibration_bins_the_executed_grasps_values_against_their_rewards():
    from experiments.analysis.statistics import value_calibration

    cols = ["agent", "stop", "expected_utility", "reward"]
    rows = [
        # a: two grasps at 0.15 (one moved), one at 0.85 (moved), a stop (left out)
        ("a", False, 0.15, 1.0),
        ("a", False, 0.15, 0.0),
        ("a", False, 0.85, 1.0),
        ("a", True, 0.0, 0.0),
        # b: existence x U of 1.0 lands in the last bin; c's values leave [0, 1]
        ("b", False, 1.0, 0.0),
        ("c", False, 1.5, 1.0),
    ]
    out = value_calibration(pd.DataFrame(rows, columns=cols))
    a = out["a"]
    assert a["grasps"] == 3 and [b["n"] for b in a["bins"]] == [0, 2, 0, 0, 0, 0, 0, 0, 1, 0]
    assert a["bins"][1]["predicted"] == pytest.approx(0.15) and a["bins"][1]["realised"] == 0.5
    # ECE: (2 * |0.15 - 0.5| + 1 * |0.85 - 1|) / 3
    assert a["ece"] == pytest.approx((2 * 0.35 + 0.15) / 3)
    assert out["b"]["bins"][9]["n"] == 1 and out["b"]["ece"] == pytest.approx(1.0)
    assert out["c"]["note"] == "values outside [0, 1]" and not out["c"]["bins"]
    md = summary_markdown({**summarize(TABLE), "value_calibration": out})
    assert "a: 3 grasps, predicted 0.383, realised 0.667, ECE 0.283" in md
    assert "| [0.1, 0.2) | 2 | 0.150 | 0.500 |" in md
    assert "c: 1 grasps, values outside [0, 1]." in md
    assert value_calibration(pd.DataFrame(rows, columns=cols).drop(columns="reward")) == {}
    # A push (BrickPile-v1) is no grasp: its value is left out.
    pushed = pd.DataFrame([(*r, "grasp") for r in rows] + [("a", False, 0.9, 0.0, "push")],
                          columns=[*cols, "primitive"])  # fmt: skip
    assert value_calibration(pushed)["a"] == a


def test_wilson_interval_by_hand():
    from experiments.analysis.statistics import wilson_interval

    # Wilson: (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), z = 1.959964.
    z, k, n = 1.959963984540054, 3, 10
    p = k / n
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2))
    want = (
        (p + z**2 / (2 * n) - half) / (1 + z**2 / n),
        (p + z**2 / (2 * n) + half) / (1 + z**2 / n),
    )
    assert wilson_interval(k, n) == pytest.approx(want, abs=1e-12)
    assert wilson_interval(0, 0) is None
    low, high = wilson_interval(0, 5)
    assert low == pytest.approx(0.0, abs=1e-15) and 0.4 < high < 0.5


def test_a_pairs_interval_does_not_depend_on_the_other_agents(tmp_path):
    rng = np.random.default_rng(5)
    rows = [
        {"agent": a, "scene": i, "successes": int(rng.integers(0, 6)), "attempts": 6,
         "finished_early": False}
        for a in ("a", "b", "c")
        for i in range(30)
    ]  # fmt: skip
    three = pd.DataFrame(rows)
    two = three[three["agent"] != "a"]  # "a" sorts first: it came before (b, c) in the pairs

    def interval(s, a, b):
        (row,) = [r for r in s["effect_size"] if (r["a"], r["b"]) == (a, b)]
        return row["value"], row["ci_low"], row["ci_high"]

    assert interval(summarize(three, seed=3), "b", "c") == interval(
        summarize(two, seed=3), "b", "c"
    )
    assert interval(summarize(two, seed=3), "b", "c") != interval(summarize(two, seed=4), "b", "c")
    # re-analysing a run directory uses the run's own root seed, as compare did
    from experiments import store
    from experiments.analysis.report import analyse
    from experiments.protocol import RunConfig

    three.to_csv(tmp_path / store.EPISODES_CSV, index=False)
    (tmp_path / store.CONFIG_FILE).write_text(RunConfig(seed=3).to_json())
    again = analyse(tmp_path, figures=False)
    assert interval(again, "b", "c") == interval(summarize(three, seed=3), "b", "c")


def test_a_shipped_summary_is_given_back_by_re_analysing_its_folder(tmp_path):
    import json
    import shutil
    from pathlib import Path

    from experiments.analysis.report import analyse

    shipped = (
        Path(__file__).resolve().parents[2] / "results" / "push" / "osd-bin-1colour-m6-confirm"
    )
    for name in ("config.json", "episodes.csv", "decisions.csv"):
        shutil.copy(shipped / name, tmp_path / name)
    again = analyse(tmp_path, figures=False)  # root seed 8123, from config.json
    stored = json.loads((shipped / "summary.json").read_text())
    for key in ("effect_size", "mann_whitney", "wilcoxon", "agents", "value_calibration"):
        assert json.loads(json.dumps(again[key])) == stored[key], key
