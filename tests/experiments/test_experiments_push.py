"""BrickPile-v1 in the experiments: --env-id / env_id, config.json, decisions.csv's primitive and
push columns, pushes in the clearing metrics, and the agents' grasps in v1's layout."""

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from agents import Decision
from agents.episode import env_action
from agents.learned import DecisionEnv
from brickpile.interface import grasp_v1, push_v1
from experiments import compare, store, sweep
from experiments.analysis.statistics import clearing_metrics
from experiments.episode import action_columns, run_episode
from experiments.protocol import EpisodeSpec, RunConfig

GRASP = np.array([0.1, -0.05, 0.004, 0.3, 0.4])


def _small_v1(n_bricks: int, max_moves: int) -> RunConfig:
    """Seed 1 on BrickPile-v1 with small frames: the quick scenes of these tests."""
    return RunConfig(
        seed=1,
        n_bricks=n_bricks,
        max_moves=max_moves,
        env_id="BrickPile-v1",
        env_kwargs={"image_size": (240, 320)},
    )


def _papers_condition_dev(max_moves: int) -> RunConfig:
    """Development seed 99 in the paper's condition (osd, one colour, bin) on BrickPile-v1."""
    return RunConfig(
        seed=99,
        max_moves=max_moves,
        env_id="BrickPile-v1",
        perception="osd",
        env_kwargs={"layout": "bin", "palette": 1, "physics": "sleep"},
    )


def test_env_id_defaults_to_v0_is_stored_and_old_configs_read_back_as_v0():
    assert RunConfig().env_id == "BrickPile-v0"
    v1 = RunConfig(seed=2, env_id="BrickPile-v1")
    assert json.loads(v1.to_json())["env_id"] == "BrickPile-v1"
    assert RunConfig.from_json(v1.to_json()) == v1
    old = json.loads(RunConfig(seed=2).to_json())
    del old["env_id"]  # a run made before BrickPile-v1
    assert RunConfig.from_json(json.dumps(old)).env_id == "BrickPile-v0"
    with pytest.raises(ValueError, match=r"env_id='BrickPile-v9' is not one of BrickPile-v0, "):
        RunConfig(env_id="BrickPile-v9")


def test_compare_and_sweep_take_the_env_id(tmp_path):
    config = compare.parse(["--out", str(tmp_path / "a"), "--env-id", "BrickPile-v1"])[1]
    assert config.env_id == "BrickPile-v1"
    assert compare.parse(["--out", str(tmp_path / "b")])[1].env_id == "BrickPile-v0"
    with pytest.raises(SystemExit):
        compare.build_parser().parse_args(["--out", "x", "--env-id", "CartPole-v1"])
    data = {
        "agents": ["best-object", "best-composition"],
        "scenes": 2,
        "seed": 0,
        "env_id": "BrickPile-v1",
        "condition": [{"name": "a"}, {"name": "b", "env_id": "BrickPile-v0"}],
    }
    a, b = sweep.parse_config(data)
    assert (a.config.env_id, b.config.env_id) == ("BrickPile-v1", "BrickPile-v0")
    with pytest.raises(ValueError, match="condition 'a': env_id='v1' is not one of"):
        sweep.parse_config({**data, "env_id": "v1"})


def test_env_record_resolves_v1_s_own_defaults():
    v1 = store.env_record(RunConfig(env_id="BrickPile-v1"))
    v0 = store.env_record(RunConfig())
    assert v1["id"] == "BrickPile-v1" and v1["kwargs"]["physics"] == "sleep"
    assert v0["id"] == "BrickPile-v0" and v0["kwargs"]["physics"] == "full"


def test_env_action_sends_grasps_in_the_env_s_layout():
    v1 = SimpleNamespace(action_space=SimpleNamespace(shape=(7,)))
    v0 = SimpleNamespace(action_space=SimpleNamespace(shape=(5,)))
    np.testing.assert_array_equal(env_action(v1, GRASP), grasp_v1(GRASP))
    np.testing.assert_array_equal(env_action(v0, GRASP), GRASP)
    push = push_v1(0.0, 0.0, 0.01, 1.0, 0.05)
    np.testing.assert_array_equal(env_action(v1, push), push)
    np.testing.assert_array_equal(env_action(v0, push), push)  # v0 refuses it, naming v1


def test_decision_primitive_and_action_columns():
    grasp = Decision("a", GRASP, 0, frozenset({1}), 1.0, 0.5, 0.5, "")
    push = Decision.push("a", push_v1(0.1, 0.2, 0.01, -1.0, 0.07), reason="widest")
    stop = Decision.finish("a")
    assert (grasp.primitive, push.primitive, stop.primitive) == ("grasp", "push", "stop")
    assert Decision("a", grasp_v1(GRASP), 0, frozenset(), 1, 1, 1, "").primitive == "grasp"
    cols = action_columns(push)
    assert cols["primitive"] == "push" and cols["push_length"] == 0.07
    assert [cols[f"action_{k}"] for k in ("x", "y", "z", "yaw")] == [0.1, 0.2, 0.01, -1.0]
    assert np.isnan(cols["action_opening"])
    cols = action_columns(grasp)
    assert cols["primitive"] == "grasp" and np.isnan(cols["push_length"])
    assert cols["action_opening"] == 0.4
    assert action_columns(Decision("a", grasp_v1(GRASP), 0, frozenset(), 1, 1, 1, "")) == cols
    cols = action_columns(stop)
    assert cols["primitive"] == "stop" and np.isnan(cols["action_x"])
    with pytest.raises(ValueError, match="not a BrickPile-v1 push"):
        Decision.push("a", grasp_v1(GRASP))
    with pytest.raises(ValueError, match="not a BrickPile-v1 push"):
        Decision.push("a", push_v1(0.0, 0.0, 0.01, 0.0, 0.2))  # too long


def test_clearing_metrics_count_pushes_as_actions_not_grasps():
    # Episode 1: 2 pushes and 2 grasps, one of which put a brick in the tray; episode 2: two
    # grasps, both successful. 3 of 4 grasps succeeded; 3 bricks cleared in 6 actions.
    rows = pd.DataFrame(
        {
            "successes": [1, 2],
            "attempts": [4, 2],
            "pushes": [2, 0],
            "bricks_initial": [3, 3],
            "bricks_left": [2, 1],
        }
    )
    m = clearing_metrics(rows, pick_seconds=3600.0)
    assert m["grasp_success"] == 3 / 4 and m["action_efficiency"] == 3 / 6
    assert m["picks_per_hour"] == 3 / 6
    old = rows.drop(columns="pushes")  # a run made before BrickPile-v1: every attempt a grasp
    assert clearing_metrics(old)["grasp_success"] == 3 / 6


def test_decision_env_takes_the_env_id():
    with pytest.raises(ValueError, match="env_id='BrickPile-v2' is not one of"):
        DecisionEnv(env_id="BrickPile-v2")


def test_an_episode_on_v1_sends_the_agents_grasps_in_its_layout():
    config = _small_v1(3, 1)
    record, _ = run_episode(config, EpisodeSpec("best-object", 0, ("best-object",)))
    (row,) = record["decisions"]
    assert row["primitive"] == "grasp" and np.isnan(row["push_length"])
    assert row["outcome"] in ("success", "missed", "slipped", "obstructed", "collided", "dropped")
    assert record["episode"]["pushes"] == 0 and record["episode"]["attempts"] == 1


def test_the_push_bench_pushes_a_brick_through_its_centre():
    from experiments.bench.push_physics import choose_push

    objects = {
        "on_table": np.array([False, True]),
        "pos": np.array([[0.0, 0.0, 0.01], [0.05, -0.02, 0.0096]]),
    }
    act = choose_push(objects, np.random.default_rng(0))
    yaw, length = act[4], act[6]
    np.testing.assert_allclose(
        act[1:3] + 0.06 * np.array([np.cos(yaw), np.sin(yaw)]), [0.05, -0.02]
    )
    assert act[0] == 1.0 and act[3] == pytest.approx(0.0056) and 0.04 <= length <= 0.10


def test_an_agent_that_pushes_is_refused_on_v0_before_the_run(tmp_path):
    with pytest.raises(SystemExit):
        compare.parse(["--out", str(tmp_path / "a"), "--agents", "push-widest,best-object"])
    with pytest.raises(ValueError, match="agent 'push-widest' pushes: BrickPile-v0 cannot"):
        compare.check_agents(["push-widest"], None, {}, None, "BrickPile-v0")
    compare.check_agents(["push-widest"], None, {}, None, "BrickPile-v1")


def test_push_widest_pushes_then_grasps_in_a_v1_episode():
    # Seed 1, 6 bricks: the segmenter joins two patches into a 49 mm wide hypothesis.
    config = _small_v1(6, 2)
    record, _ = run_episode(config, EpisodeSpec("push-widest", 0, ("push-widest", "best-grasp")))
    push, grasp = record["decisions"]
    assert push["primitive"] == "push" and push["push_length"] == 0.05
    assert push["outcome"] == "pushed" and push["reward"] == 0.0
    assert np.isnan(push["action_opening"]) and push["cf_best-grasp_stop"] is False
    assert grasp["primitive"] == "grasp" and grasp["reason"].startswith("max EU")
    assert (record["episode"]["pushes"], record["episode"]["attempts"]) == (1, 2)


def test_a_push_is_drawn_as_an_arrow_along_its_travel():
    from experiments import video

    # A camera 1 m above the origin looking down (525 px focal length): a push from the table
    # point (0, 0) along +x for 0.1 m runs from pixel (80, 60) to (132.5, 60).
    k = np.array([[525.0, 0, 80], [0, 525.0, 60], [0, 0, 1]])
    cam_to_world = np.diag([1.0, -1.0, -1.0, 1.0])
    cam_to_world[2, 3] = 1.0
    image = np.zeros((120, 160, 3), np.uint8)
    video.draw_push(
        image, push_v1(0.0, 0.0, 0.0, 0.0, 0.1), {"intrinsics": k, "cam_to_world": cam_to_world}
    )
    rows, cols = np.nonzero(image.any(axis=2))
    assert 75 <= cols.min() <= 80 and 131 <= cols.max() <= 134
    assert image[60, 100].any() and not image[60, 140].any() and not image[20, 100].any()


def test_best_grasp_push_is_refused_on_v0_and_takes_the_run_budget():
    with pytest.raises(ValueError, match="agent 'best-grasp-push' pushes: BrickPile-v0 cannot"):
        compare.check_agents(["best-grasp-push"], None, {}, None, "BrickPile-v0")
    compare.check_agents(["best-grasp-push"], None, {}, None, "BrickPile-v1")
    from experiments.episode import agents_record

    config = RunConfig(max_moves=9, env_id="BrickPile-v1")
    spec = EpisodeSpec("best-grasp-push", 0, ("best-grasp-push", "best-grasp"))
    record = agents_record(config, [spec])["agents"]
    assert record["best-grasp-push"]["max_moves"] == 9 and "max_moves" not in record["best-grasp"]


def test_best_grasp_push_plans_over_the_runs_moves_in_a_v1_episode():
    # Seed 1, 6 bricks, 2 moves: the first decision weighs its pushes over 2 moves left; the
    # last, with one move left, grasps as best-grasp does on the same belief.
    config = _small_v1(6, 2)
    spec = EpisodeSpec("best-grasp-push", 0, ("best-grasp-push", "best-grasp"))
    record, _ = run_episode(config, spec)
    first, last = record["decisions"]
    assert "with 2 moves left" in first["reason"] and first["n_candidates"] > 0
    assert last["reason"].endswith("no push: 1 move left") and last["primitive"] == "grasp"
    assert last["cf_best-grasp_same"] and last["outcome"] in (
        "success",
        "missed",
        "slipped",
        "obstructed",
        "collided",
        "dropped",
    )


@pytest.mark.slow
def test_best_grasp_push_pushes_in_the_papers_condition_when_a_push_is_worth_it():
    # Scene 0 of seed 99 (a development seed), the paper's condition, the rule held still (the
    # first results/push sets'): with 12 moves left the best push gains 0.635 over the next 11
    # grasps, more than the grasp now (EU 0.605) would take; one move is played.
    config = _papers_condition_dev(1)
    twelve = (("best-grasp-push", (("max_moves", 12), ("valuation", "held"))),)
    record, _ = run_episode(config, EpisodeSpec("best-grasp-push", 0, ("best-grasp-push",), twelve))
    (row,) = record["decisions"]
    assert row["primitive"] == "push" and row["outcome"] == "pushed" and row["reward"] == 0.0
    assert row["reason"].startswith("push hypothesis") and "with 12 moves left" in row["reason"]
    assert row["push_length"] == 0.05 and row["bricks_after"] == row["bricks_before"] == 12
    assert record["episode"]["pushes"] == 1 and record["episode"]["attempts"] == 1


@pytest.mark.slow
def test_best_grasp_push_pushes_where_best_grasp_would_stop():
    # Scene 2 of development seed 99, the paper's condition, a 12-move budget, 7 moves played:
    # six grasps as best-grasp's (each moved a brick), then best-grasp would stop (no pose
    # reaches min_value) with 6 moves left, and best-grasp-push pushes instead, against
    # valuation="sequence": stopping is worth 0, a push costs no grasp.
    config = _papers_condition_dev(7)
    twelve = (("best-grasp-push", (("max_moves", 12),)),)
    agents = ("best-grasp-push", "best-grasp")
    record, _ = run_episode(config, EpisodeSpec("best-grasp-push", 2, agents, twelve))
    rows = record["decisions"]
    assert [r["primitive"] for r in rows] == ["grasp"] * 6 + ["push"]
    assert all(r["cf_best-grasp_same"] for r in rows[:6]) and record["episode"]["successes"] == 6
    push = rows[6]
    assert push["cf_best-grasp_stop"] and "best-grasp stops with 6 moves left" in push["reason"]
    assert push["outcome"] == "pushed" and push["reward"] == 0.0


def test_best_grasp_push_tracked_is_refused_on_v0_and_takes_the_run_budget():
    with pytest.raises(ValueError, match="'best-grasp-push-tracked' pushes: BrickPile-v0 cannot"):
        compare.check_agents(["best-grasp-push-tracked"], None, {}, None, "BrickPile-v0")
    compare.check_agents(["best-grasp-push-tracked", "best-grasp"], None, {}, None, "BrickPile-v1")
    from experiments.episode import agents_record

    config = RunConfig(max_moves=9, env_id="BrickPile-v1")
    spec = EpisodeSpec("best-grasp-push-tracked", 0, ("best-grasp-push-tracked", "best-grasp"))
    record = agents_record(config, [spec])["agents"]["best-grasp-push-tracked"]
    assert record["max_moves"] == 9 and record["kind"].endswith(":BestGraspPushTracked")


def test_a_repeated_failed_grasp_is_read_from_v1s_grasp_entries_and_a_push_repeats_none():
    from agents.tracker import TrackStats
    from experiments.episode import tracker_columns

    failed = np.array([[0.1, -0.05, 0.004, 0.3]])
    track = TrackStats(1, 0, 0, 0, 0, failed, 0, 0, 0.0)
    belief = SimpleNamespace(track=track)
    again = Decision("a", grasp_v1(GRASP), 0, frozenset({0}), 1.0, 0.5, 0.5, "")
    assert tracker_columns(belief, again)["repeated_failed"] is True
    assert tracker_columns(belief, dataclasses.replace(again, action=GRASP))["repeated_failed"]
    push = dataclasses.replace(again, action=push_v1(0.1, -0.05, 0.004, 0.3, 0.05))
    assert tracker_columns(belief, push)["repeated_failed"] is False
    assert tracker_columns(belief, Decision.finish("a", "done"))["repeated_failed"] is False


@pytest.mark.slow
def test_best_grasp_push_tracked_pushes_then_decides_on_what_the_push_showed():
    # Scene 0 of development seed 99, the paper's condition, a 12-move budget, two moves played
    # beside best-grasp-push and best-grasp: the first belief is shared (protocol 2, the tracked
    # part is the frame's at step 0), so the tracked agent makes best-grasp-push's push
    # (test_best_grasp_push_pushes_in_the_papers_condition_...); the next belief's tracked part
    # holds the push's motion evidence, and it grasps (never two pushes in a row). Both held
    # still (the rule that pushes here: test_best_grasp_push_pushes_in_the_papers_condition_...).
    config = _papers_condition_dev(2)
    agents = ("best-grasp-push-tracked", "best-grasp-push", "best-grasp")
    twelve = tuple((name, (("max_moves", 12), ("valuation", "held"))) for name in agents[:2])
    record, _ = run_episode(config, EpisodeSpec(agents[0], 0, agents, twelve))
    push, after = record["decisions"]
    assert push["primitive"] == "push" and push["outcome"] == "pushed" and push["reward"] == 0.0
    assert push["push_length"] == 0.05 and "with 12 moves left" in push["reason"]
    assert push["cf_best-grasp-push_same"] and push["belief"] == after["belief"] == "frame"
    assert after["track_motion"] > 0 and after["reason"].endswith("no push: it pushed last")
    assert after["primitive"] == "grasp" and not after["repeated_failed"]
    assert record["episode"]["pushes"] == 1 and record["episode"]["attempts"] == 2
