"""make demo's table and sentences, on a hand-made summary (the run itself is measured in
BENCHMARKS.md, not here)."""

from experiments.demo import DEMO_ARGS, _value, demo_sentences, demo_table


def _row(agent, mean, early, success=0.5, episodes=4):
    return {"agent": agent, "mean": mean, "finished_early": early, "grasp_success": success,
            "episodes": episodes}  # fmt: skip


SUMMARY = {
    "agents": [
        _row("best-composition", 1.0, 3, 0.25),
        _row("best-object", 2.5, 1, 0.625),
        _row("learned-grasp", 2.0, 0, None),
        _row("random", 1.25, 2),
    ]
}


def test_the_demo_table_has_one_row_per_agent():
    assert demo_table(SUMMARY).splitlines() == [
        "| agent | bricks moved per scene | grasp success | finished early |",
        "|---|---:|---:|---:|",
        "| best-composition | 1.00 | 25% | 3 of 4 |",
        "| best-object | 2.50 | 62% | 1 of 4 |",
        "| learned-grasp | 2.00 | - | 0 of 4 |",
        "| random | 1.25 | 50% | 2 of 4 |",
    ]


def test_the_sentences_carry_the_runs_numbers_and_comparisons():
    text = demo_sentences(SUMMARY)
    assert "finished early in 3 of 4 scenes and moved 1.00 bricks per scene" in text
    assert "best object, which weighs every object hypothesis" in text and "moved 2.50." in text
    assert "random moved 1.25" in text
    assert "moved 2.00 and did not beat both rules" in text
    better = {"agents": [*SUMMARY["agents"][:2], _row("learned-grasp", 3.0, 0)]}
    assert "moved 3.00 and beat both rules" in demo_sentences(better)
    assert "random" not in demo_sentences(better) and "best-grasp" not in demo_sentences(better)
    poses = {"agents": [*SUMMARY["agents"], _row("best-grasp", 3.5, 1)]}
    assert "best-grasp, which asks Eq. 3 of grasp poses" in demo_sentences(poses)
    assert "moved 3.50 and finished early in 1 of 4" in demo_sentences(poses)


def test_the_demo_runs_the_papers_condition_and_later_arguments_win():
    args = " ".join(DEMO_ARGS)
    assert "--perception osd" in args and "palette=1 layout=bin physics=sleep" in args
    assert "best-grasp" in args.split("--agents ")[1].split()[0].split(",")
    assert _value([*DEMO_ARGS], "--out", "x") == "runs/demo"
    assert _value([*DEMO_ARGS, "--out", "elsewhere"], "--out", "x") == "elsewhere"
    assert _value(["--out=there"], "--out", "x") == "there"
