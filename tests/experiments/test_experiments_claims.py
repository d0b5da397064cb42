"""The generated result tables: the repository's documents match the shipped folders, a changed
figure is named, and the pieces (markers, formats, commits, Holm, AUC) on hand-made cases."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest
from fake_runs import CONFIG, pure_episode

from experiments import claims, store
from experiments.protocol import episode_specs
from experiments.runner import run_episodes


def test_the_documents_match_the_shipped_results(capsys):
    assert claims.main(["--check"]) == 0
    assert "every generated table matches" in capsys.readouterr().out


def _copy_docs(tmp_path):
    """A root with the repository's documents and a link to its results."""
    for name in claims.DOCUMENTS:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(claims.ROOT / name, tmp_path / name)
    for entry in (claims.ROOT / "results").iterdir():
        if entry.is_dir() and not (tmp_path / "results" / entry.name).exists():
            (tmp_path / "results" / entry.name).symlink_to(entry)
    return tmp_path


def test_a_changed_figure_is_named_and_generation_restores_it(tmp_path, capsys):
    root = _copy_docs(tmp_path)
    doc = root / "results" / "README.md"
    text = doc.read_text()
    written = "| best composition (Eq. 2) | lower | mean 5.11, median 5 |"
    assert written in text  # the n100 block
    doc.write_text(
        text.replace(written, "| best composition (Eq. 2) | lower | mean 5.31, median 5 |")
    )
    assert claims.main(["--check", "--root", str(root)]) == 1
    out = capsys.readouterr().out
    assert (
        "results/README.md, block n100, row 'best composition (Eq. 2)', column "
        "'brickpile (100 paired scenes per agent)': written 'mean 5.31, median 5', the tables "
        "give 'mean 5.11, median 5'"
    ) in out
    assert "1 generated cell(s) differ" in out
    assert claims.main(["--root", str(root)]) == 0
    assert doc.read_text() == text


def test_markers_are_checked_and_blocks_rewritten(tmp_path):
    with pytest.raises(ValueError, match="doc:1: block 'x' has no end marker"):
        claims.find_blocks(["<!-- begin generated: x -->", "text"], "doc")
    with pytest.raises(ValueError, match="doc:2: end of 'y' without its begin"):
        claims.find_blocks(["<!-- begin generated: x -->", "<!-- end generated: y -->"], "doc")
    folder = tmp_path / "results" / "mine"
    folder.mkdir(parents=True)
    (folder / "value.json").write_text(json.dumps({"mean": 1.2345}))

    def mine(path):
        value = json.loads((path / "value.json").read_text())["mean"]
        return claims.Table(("what", "mean"), (("mine", claims.num(value)),), "lr")

    claims.register("test-mine", "mine")(mine)
    try:
        with pytest.raises(ValueError, match="registered already"):
            claims.register("test-mine", "mine")
        begin, end = "<!-- begin generated: test-mine -->", "<!-- end generated: test-mine -->"
        text = f"prose\n{begin}\nold\n{end}\nend"
        new = claims.generate(text, tmp_path)
        assert new == (
            "prose\n<!-- begin generated: test-mine -->\n| what | mean |\n|---|---:|\n"
            "| mine | 1.23 |\n<!-- end generated: test-mine -->\nend"
        )
        assert claims.differences(new, tmp_path) == []
        (folder / "value.json").write_text(json.dumps({"mean": 1.5}))
        assert claims.differences(new, tmp_path) == [
            "document, block test-mine, row 'mine', column 'mean': written '1.23', the tables "
            "give '1.50'"
        ]
    finally:
        del claims.REGISTRY["test-mine"]
    with pytest.raises(ValueError, match="no generated table 'test-mine'"):
        claims.generate(text, tmp_path)


def test_number_formats():
    assert [claims.pval(p) for p in (0.56, 0.073, 0.046, 0.0006, 0.002, 3e-5, 3e-16, 1.0)] == [
        "0.56", "0.073", "0.046", "0.0006", "0.002", "< 1e-4", "< 1e-15", "1.0",
    ]  # fmt: skip
    assert claims.p_is(0.68) == "p = 0.68" and claims.p_is(1e-13) == "p < 1e-12"
    assert claims.num(-0.004, sign=True) == "+0.00" and claims.num(-0.06) == "−0.06"
    assert claims.interval(0.16, 0.02, 0.32, sign=True) == "+0.16 [+0.02, +0.32]"
    assert claims.share_of(346, 590) == "346 / 590 (58.6%)" and claims.pct(0.3) == "30%"


def test_holm_and_auc_on_hand_computed_cases():
    # sorted 0.01, 0.02, 0.04: 3 * 0.01, max(0.03, 2 * 0.02), max(0.04, 1 * 0.04)
    assert claims.holm([0.04, 0.01, 0.02]) == pytest.approx([0.04, 0.03, 0.04])
    assert claims.holm([0.5, 0.6]) == pytest.approx([1.0, 1.0])
    outcome = pd.Series([True, True, False, False])
    assert claims.auc(pd.Series([0.9, 0.8, 0.1, 0.2]), outcome) == 1.0
    assert claims.auc(pd.Series([0.5, 0.5, 0.5, 0.5]), outcome) == 0.5  # ties: no information
    # pairs (positive, negative): (0.9, 0.1) (0.9, 0.95) (0.3, 0.1) (0.3, 0.95): 2 of 4
    assert claims.auc(pd.Series([0.9, 0.3, 0.1, 0.95]), outcome) == 0.5


def test_commits_come_from_the_records_and_agents_added_later_have_none(tmp_path):
    run_episodes(
        CONFIG, episode_specs(("a", "b"), 2), tmp_path, progress=False, worker=pure_episode
    )
    env = json.loads((tmp_path / store.ENV_FILE).read_text())
    first = env["source"]["commit"][:7]
    assert claims.commits(tmp_path) == {"a": f"`{first}`", "b": f"`{first}`"}
    # a later command adds agent c: the first episodes were not asked about it
    run_episodes(CONFIG, episode_specs(("a", "b", "c"), 2), tmp_path, progress=False,
                 worker=pure_episode)  # fmt: skip
    episodes = pd.read_csv(tmp_path / store.EPISODES_CSV)
    assert "cf_early_c" not in episodes  # the fake episodes ask nobody: mark it by hand
    episodes["cf_early_c"] = [None, None, 0, 0, 0, 0]  # a's and b's first rows predate c
    episodes.to_csv(tmp_path / store.EPISODES_CSV, index=False)
    assert claims.commits(tmp_path)["c"] == claims.NOT_RECORDED
    # episodes that record their commit say it per row
    episodes["commit"] = ["1111111aaa", "1111111aaa", "2222222bbb", "2222222bbb", "2222222bbb",
                          "2222222bbb"]  # fmt: skip
    episodes.to_csv(tmp_path / store.EPISODES_CSV, index=False)
    assert claims.commits(tmp_path) == {"a": "`1111111`", "b": "`2222222`", "c": "`2222222`"}


def _regime_row(name, scenes, lo, wilcoxon_p, early_bc, early_bo, random_p):
    return {
        "condition": name, "scenes": scenes, "mean_best-object": 1.5,
        "mean_best-composition": 1.0, "effect": 0.5, "effect_lo": lo, "effect_hi": 0.9,
        "mw_p": 0.2, "wilcoxon_p": wilcoxon_p, "early_best-composition": early_bc,
        "early_best-object": early_bo, "mean_random": 1.4, "random_p": random_p,
    }  # fmt: skip


def test_the_confirmation_verdicts_follow_the_written_targets(tmp_path):
    for folder, rows in (
        ("perception_regime", [_regime_row("osd-t1-bin-1colour", 100, 0.1, 1e-3, 0.9, 0.8, 0.5)]),
        (
            "confirm",
            [
                _regime_row("osd-t1-bin-1colour", 100, 0.05, 0.02, 0.85, 0.8, 0.3),
                _regime_row("osd-t1-bin-4colour", 40, 0.10, 0.001, 0.25, 0.1, 0.001),
            ],
        ),
    ):
        (tmp_path / "results" / folder).mkdir(parents=True)
        pd.DataFrame(rows).to_csv(tmp_path / "results" / folder / "regime.csv", index=False)
    (tmp_path / "results" / "perception_regime" / "regime.csv").write_text(
        pd.concat([pd.read_csv(tmp_path / "results" / "perception_regime" / "regime.csv")] * 2)
        .assign(condition=["osd-t1-bin-1colour", "osd-t1-bin-4colour"])
        .to_csv(index=False)
    )
    table = claims.render("confirm", tmp_path)
    fresh = [r for r in table.rows if r[1].startswith("3101")]
    # Holm over three conditions, the one not played at p = 1: 0.001 * 3, then max(0.003, 0.04)
    assert [r[-4] for r in fresh] == ["0.040", "0.003"]
    assert fresh[0][-3:] == ("yes", "yes", "yes")  # interval above 0, Holm p < 0.05; 85% early
    # 40 scenes: an interim verdict; early 25% >= 20%, random p 0.001 < 0.01
    assert fresh[1][-3:] == tuple("yes (interim: 40 scenes)" for _ in range(3))


def test_giving_up_counts_only_stops_with_six_or_more_bricks_left(tmp_path):
    """The poses table's 'stops with >= 6 left': a run of the budget with 6 left is not giving
    up, a stop with 6 left is, a stop with 5 left is not (hand-counted: 1 of 4)."""
    rows = [
        ("best-grasp", 0, False, 6),  # ran its 6 moves, 6 bricks left
        ("best-grasp", 1, True, 6),  # stopped with 6 left: gave up
        ("best-grasp", 2, True, 5),  # stopped with 5 left
        ("best-grasp", 3, False, 9),
        ("best-object", 0, True, 12),
    ]
    frame = pd.DataFrame(rows, columns=["agent", "scene", "finished_early", "bricks_left"])
    frame.to_csv(tmp_path / "episodes.csv", index=False)
    assert claims._left_many(tmp_path, "best-grasp") == claims.share_of(1, 4)
    assert claims._left_many(tmp_path, "best-object") == claims.share_of(1, 1)


def test_four_colour_bin_targets_are_the_ones_written_for_it(tmp_path):
    """The four-colour bin is held to its own targets (results/README): BG − BO's lower bound
    ≥ −0.1 (−0.05 here: met) and not the paper's condition's +1.5; its stretch needs BG ahead
    with MW p < 0.01 (0.02 here: not met); the shared ones as in the paper's condition."""
    s = {
        "effect_size": [
            {"a": "best-object", "b": "best-grasp", "value": -0.2, "ci_low": -0.4, "ci_high": 0.05},
            {
                "a": "best-grasp",
                "b": "learned-grasp",
                "value": -0.1,
                "ci_low": -0.25,
                "ci_high": 0.1,
            },
        ],
        "mann_whitney": [{"a": "best-grasp", "b": "best-object", "p": 0.02}],
        "wilcoxon": [{"a": "best-grasp", "b": "learned-grasp", "p": 0.4}],
        "value_calibration": {"best-grasp": {"ece": 0.06}},
    }
    rows = [("best-grasp", i, i == 0, 7 if i == 0 else 2) for i in range(20)]
    frame = pd.DataFrame(rows, columns=["agent", "scene", "finished_early", "bricks_left"])
    frame.to_csv(tmp_path / "episodes.csv", index=False)
    checks = claims.POSES_TARGETS["osd-bin-4colour"](s, tmp_path)
    assert [(target.split(":")[0], ok) for target, _, ok in checks] == [
        ("BG − BO", True),  # lower bound −0.05 ≥ −0.1 (BO − BG stored: signs flipped)
        ("stretch", False),  # +0.2 but MW p = 0.02
        ("BG − learned-grasp", True),  # −0.25 > −0.3
        ("BG stops with ≥ 6 bricks left in ≤ 10%", True),  # 1 of 20 = 5%
        ("ECE of BG's chosen value ≤ 0.05", False),
    ]
    assert checks[0][1] == "+0.20 [−0.05, +0.40]"
    paper = claims.POSES_TARGETS["osd-bin-1colour"](s, tmp_path)
    assert paper[0][2] is False and len(paper) == 5  # +0.2 < +1.5; the Wilcoxon stretch added


def test_push_targets_on_a_hand_made_set(tmp_path):
    """results/push's targets: +0.6 with MW p = 0.004 meets "BGP ≥ BG + 0.5, p < 0.01"; BGP −
    push-widest −0.2 (stored as push-widest − BGP = +0.2) is not ahead; 40 scenes: interim."""
    folder = tmp_path / "results" / "push" / "osd-bin-1colour-m12"
    folder.mkdir(parents=True)
    s = {
        "agents": [{"agent": a, "episodes": 40} for a in ("best-grasp-push", "best-grasp")],
        "effect_size": [
            {"a": "best-grasp-push", "b": "best-grasp", "value": 0.6, "ci_low": 0.2,
             "ci_high": 1.0},
            {"a": "push-widest", "b": "best-grasp-push", "value": 0.2, "ci_low": -0.1,
             "ci_high": 0.5},
        ],
        "mann_whitney": [{"a": "best-grasp", "b": "best-grasp-push", "p": 0.004}],
    }  # fmt: skip
    (folder / "summary.json").write_text(json.dumps(s))
    # The first sets' record of best-grasp-push carries no valuation: theirs is the held one.
    record = {"agents": {"best-grasp-push": {"kind": "agents.best_grasp_push:BestGraspPush"}}}
    (folder / "agents.json").write_text(json.dumps(record))
    table = claims.render("push-targets", tmp_path)
    assert [(r[2], r[3], r[5]) for r in table.rows] == [
        ("held", "best-grasp-push ≥ best-grasp + 0.5, MW p < 0.01", "yes (interim: 40 scenes)"),
        ("held", "best-grasp-push ahead of push-widest", "**no** (interim: 40 scenes)"),
    ]
    assert table.rows[1][4] == "−0.20 [−0.50, +0.10]"
    record["agents"]["best-grasp-push"]["valuation"] = "sequence"
    (folder / "agents.json").write_text(json.dumps(record))
    assert {r[2] for r in claims.render("push-targets", tmp_path).rows} == {"sequence"}


def test_push_valuation_on_a_hand_made_set(tmp_path):
    """results/push's two valuations on one set: sequence 7.2, held 6.9, best-grasp 7.0."""
    folder = tmp_path / "results" / "push" / "osd-bin-1colour-m12-sequence-confirm"
    folder.mkdir(parents=True)
    means = {"best-grasp-push": 7.2, "best-grasp-push-held": 6.9, "best-grasp": 7.0}
    s = {
        "agents": [{"agent": a, "episodes": 100, "mean": m} for a, m in means.items()],
        "effect_size": [
            {"a": "best-grasp-push", "b": "best-grasp-push-held", "value": 0.3, "ci_low": 0.1,
             "ci_high": 0.5},
            {"a": "best-grasp", "b": "best-grasp-push-held", "value": 0.1, "ci_low": -0.1,
             "ci_high": 0.3},
        ],
    }  # fmt: skip
    (folder / "summary.json").write_text(json.dumps(s))
    pd.DataFrame(
        {"agent": ["best-grasp-push"] * 2 + ["best-grasp-push-held"] * 2, "pushes": [1, 2, 0, 3]}
    ).to_csv(folder / "episodes.csv", index=False)
    (row,) = claims.render("push-valuation", tmp_path).rows
    assert row[:4] == ("paper's condition", "12", "4517 (confirmation)", "100")
    assert row[4:] == (
        "7.20",
        "6.90",
        "7.00",
        "+0.30 [+0.10, +0.50]",
        "−0.10 [−0.30, +0.10]",
        "1.50",
        "1.50",
    )


def _law_run(folder, bo, bc, converged, t_sampler):
    """A hand-made run of results/sampler_law: episodes, decisions and the summary's parts the
    tables read."""
    folder.mkdir(parents=True)
    episodes = pd.DataFrame(
        [
            {
                "agent": a,
                "scene": i,
                "successes": v,
                "finished_early": a == "best-object" and i == 0,
            }
            for a, values in (("best-object", bo), ("best-composition", bc))
            for i, v in enumerate(values)
        ]
    )
    episodes.to_csv(folder / "episodes.csv", index=False)
    n = len(converged)
    pd.DataFrame(
        {
            "converged": converged,
            "t_sampler": t_sampler,
            "stop": [False] * n,
            "existence": [0.9] * n,
            "chosen_is_object": [True] * (n - 1) + [False],
        }
    ).to_csv(folder / "decisions.csv", index=False)
    s = {
        "agents": [
            {"agent": "best-object", "episodes": len(bo), "mean": sum(bo) / len(bo),
             "finished_early": 1},
            {"agent": "best-composition", "episodes": len(bc), "mean": sum(bc) / len(bc),
             "finished_early": 0},
        ],
        "effect_size": [{"a": "best-object", "b": "best-composition", "value": 0.5,
                         "ci_low": -0.1, "ci_high": 1.0}],
    }  # fmt: skip
    (folder / "summary.json").write_text(json.dumps(s))


def test_sampler_law_tables_on_hand_made_runs(tmp_path):
    root = tmp_path / "results" / "sampler_law"
    _law_run(root / "osd-t1-bin-1colour-paper", [2, 3, 1, 4], [1, 1, 1, 1],
             [True, False, True, True], [0.010, 0.020, 0.030, 0.040])  # fmt: skip
    _law_run(root / "osd-t1-bin-1colour-partition", [3, 3, 1, 2], [1, 1, 1, 1],
             [True, True, True, True], [0.004, 0.004, 0.006, 0.006])  # fmt: skip
    _law_run(root / "osd-t2-bin-1colour-paper", [1], [1], [True], [0.1])  # no partition run
    table = claims.render("sampler-law", tmp_path)
    assert [r[:3] for r in table.rows] == [
        ("osd T=1, bin (the paper's)", "paper", "4"),
        ("osd T=1, bin (the paper's)", "partition", "4"),
        ("osd T=2, bin", "paper", "1"),
    ]
    # BO 10 / 4 bricks; 1 of 4 finished early; existence 0.9 against 3 of 4 true bricks
    assert table.rows[0][3:] == ("2.50", "1.00", "+0.50 [−0.10, +1.00]", "25%", "0%",
                                 "0.150", "–", "–", "75.0%", "25", "38")  # fmt: skip
    assert table.rows[1][11:13] == ("100.0%", "5")
    # the sweep's regime.csv gives the mechanism's columns
    pd.DataFrame({"condition": ["osd-t1-bin-1colour-partition"], "n_compositions": [3.25],
                  "missing_graspable": [0.5]}).to_csv(root / "regime.csv", index=False)  # fmt: skip
    assert claims.render("sampler-law", tmp_path).rows[1][9:11] == ("3.2", "0.50")
    effect = claims.render("sampler-law-effect", tmp_path)
    # only the condition played under both laws; partition - paper: +1, 0, 0, -2 for best object
    assert [r[:3] for r in effect.rows] == [
        ("osd T=1, bin (the paper's)", "best-object", "4"),
        ("osd T=1, bin (the paper's)", "best-composition", "4"),
    ]
    assert effect.rows[0][3:5] == ("2.50", "2.25") and effect.rows[0][7] == "2"
    assert effect.rows[0][5].startswith("−0.25 [")
    assert effect.rows[0][8] == "25% / 25%"  # scene 0 finished early under both laws
    assert effect.rows[1][5:] == ("+0.00 [+0.00, +0.00]", "1.0", "0", "0% / 0%")
    # a second condition under both laws adds the pooled rows: 8 paired scenes per agent
    _law_run(root / "osd-t4-pile-1colour-paper", [1, 1, 1, 1], [2, 2, 2, 2],
             [True] * 4, [0.01] * 4)  # fmt: skip
    _law_run(root / "osd-t4-pile-1colour-partition", [2, 2, 2, 2], [2, 2, 2, 2],
             [True] * 4, [0.01] * 4)  # fmt: skip
    effect = claims.render("sampler-law-effect", tmp_path)
    assert [r[:3] for r in effect.rows[-2:]] == [
        ("all six, pooled", "best-object", "8"),
        ("all six, pooled", "best-composition", "8"),
    ]
    # best object: (10 + 4) / 8 paper, (9 + 8) / 8 partition; 2 + 4 of the 8 scenes differ
    assert effect.rows[-2][3:5] == ("1.75", "2.12") and effect.rows[-2][7] == "6"


def test_sampler_law_existence_table_from_the_hypotheses(tmp_path):
    folder = tmp_path / "results" / "sampler_law" / "existence"
    folder.mkdir(parents=True)
    rows = pd.DataFrame(
        {
            "existence": [0.95, 0.95, 0.95, 0.95, 0.05, 0.05, 0.5],
            "is_object": [True, True, True, False, False, True, True],
            "scene": [0, 0, 1, 1, 1, 1, 0],
            "temperature": [1.0] * 6 + [2.0],
        }
    )
    rows.to_csv(folder / "osd-bin-1colour-partition.csv", index=False)
    table = claims.render("sampler-law-existence", tmp_path)
    assert table.rows == (
        ("bin (the paper's)", "1", "partition", "2", "6", "66.7%", "0.650", "0.283"),
        ("bin (the paper's)", "2", "partition", "1", "1", "100.0%", "0.500", "0.500"),
    )


def test_converged_share_per_run_against_the_99_percent_bar(tmp_path):
    from experiments.protocol import RunConfig

    for name, sampler, converged in (
        ("auto", "t_max=auto,time_budget=5", [True] * 99 + [False]),
        ("paper", "", [True] * 98 + [False] * 2),
    ):
        folder = tmp_path / "results" / name
        folder.mkdir(parents=True)
        (folder / store.ENV_FILE).write_text("{}")
        (folder / store.CONFIG_FILE).write_text(RunConfig(sampler=sampler).to_json())
        pd.DataFrame({"converged": converged + [None], "stop": False}).to_csv(
            folder / "decisions.csv", index=False
        )
    table = claims.render("converged", tmp_path)
    assert table.rows == (
        ("`auto/`", "`t_max=auto,time_budget=5.0`", "100", "99.0%", "yes"),
        ("`paper/`", "the paper's", "100", "98.0%", "**no**"),
    )


def test_push_stops_on_a_hand_made_set(tmp_path):
    """Two scenes of the sequence valuation: a push replacing a stop that collided and was
    followed by a grasp that moved a brick; another push followed by a stop."""
    folder = tmp_path / "results" / "push" / "osd-bin-1colour-m12-sequence-confirm"
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text("{}")
    record = {"agents": {"best-grasp-push": {"valuation": "sequence"}}}
    (folder / "agents.json").write_text(json.dumps(record))
    stop = "push hypothesis 1 (...): best-grasp stops with 5 moves left; the best push ..."
    pd.DataFrame(
        {
            "agent": ["best-grasp-push"] * 5 + ["best-grasp"],
            "scene": [0, 0, 0, 1, 1, 0],
            "step": [2, 1, 0, 1, 0, 0],  # out of order, as a table may be read
            "primitive": ["grasp", "push", "grasp", "stop", "push", "grasp"],
            "outcome": ["success", "collided", "success", "stop", "pushed", "success"],
            "reason": ["max EU", stop, "max EU", "no pose", "push hypothesis 0: with 6", "x"],
        }
    ).to_csv(folder / "decisions.csv", index=False)
    pd.DataFrame(
        {"agent": ["best-grasp-push", "best-grasp"] * 2, "scene": [0, 0, 1, 1],
         "successes": [2, 1, 0, 0]}
    ).to_csv(folder / "episodes.csv", index=False)  # fmt: skip
    (row,) = claims.render("push-stops", tmp_path).rows
    assert row == (
        "paper's condition", "12", "4517 (confirmation)", "2", "2", "2", "50%", "50%", "0%",
        "50%", "50%", "1", "0",
    )  # fmt: skip


def test_sampler_law_targets_on_hand_made_sets(tmp_path):
    """The four targets on a confirmation set of six conditions: best composition moves one
    brick more in every scene under the partition law (CI above 0); best object finishes early
    in scene 0 under both laws (not less); four scenes cannot reach p < 0.01; one partition
    run converged in 3 of 4 decisions."""
    root = tmp_path / "results" / "sampler_law_confirm"
    for k, name in enumerate(claims.SAMPLER_LAW):
        for law, bc in (("paper", [1, 1, 1, 1]), ("partition", [2, 2, 2, 2])):
            converged = [True, True, True, law == "paper" or k != 3]
            _law_run(root / f"{name}-{law}", [1, 2, 3, 4], bc, converged, [0.01] * 4)
    table = claims.render("sampler-law-targets", tmp_path)
    assert [r[0] for r in table.rows] == ["6151 (confirmation)"] * 4
    assert [(r[2], r[3]) for r in table.rows] == [
        ("+1.00 [+1.00, +1.00]", "yes"),
        ("25% / 25%", "**no**"),
        ("0 of 12", "yes"),
        ("lowest 75.0%", "**no**"),
    ]
    # A set with a condition missing is left out (not judged on part of it).
    shutil.rmtree(root / "osd-t4-bin-1colour-paper")
    assert claims.render("sampler-law-targets", tmp_path).rows == ()
