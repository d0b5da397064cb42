"""Tracked agents in the comparison's episodes: replay, step 0, the tracker's columns, and the
learning environment with a tracker."""

import pytest

from agents import BeliefTracker
from agents.learned import DecisionEnv
from experiments.episode import run_episode
from experiments.protocol import EpisodeSpec, RunConfig

SMALL = {"image_size": (240, 320)}


def _without_times(rows):
    return [{k: v for k, v in r.items() if not k.startswith("t_")} for r in rows]


DECISION = (
    "step", "hypothesis", "stop", "existence", "success", "expected_utility", "action_x",
    "action_y", "action_z", "action_yaw", "action_opening", "track_carried", "track_motion",
    "track_outcome", "track_discounted", "repeated_failed",
)  # fmt: skip
CONFIG = RunConfig(seed=3, n_bricks=10, max_moves=3, env_kwargs=SMALL)


@pytest.fixture(scope="module")
def mixed_episode():
    spec = EpisodeSpec("best-object-tracked", 0, ("best-object-tracked", "best-object"))
    return spec, run_episode(CONFIG, spec)[0]


def test_a_replayed_tracked_episode_decides_the_same(mixed_episode):
    # the runner resumes by replaying whole episodes from the scene seed with a fresh tracker
    config = CONFIG
    spec, first = mixed_episode
    again, _ = run_episode(config, spec)
    rows = first["decisions"]
    assert len(rows) >= 2
    assert _without_times(rows) == _without_times(again["decisions"])
    # step 0: the tracked agent decides as its untracked twin
    assert rows[0]["cf_best-object_same"] and rows[0]["track_carried"] == 0
    assert rows[0]["cf_best-object_eu"] == rows[0]["expected_utility"]
    # from step 1 the tracker carried evidence over
    assert rows[1]["track_carried"] > 0
    for r in rows:
        assert {"track_motion", "track_outcome", "repeated_failed"} <= set(r)


def test_a_tracked_only_run_decides_as_beside_an_untracked_agent(mixed_episode):
    # with no untracked agent in the run the single-frame belief is skipped; the tracked
    # agent's decisions, and so its episode, are the same bit for bit
    _, mixed = mixed_episode
    alone, _ = run_episode(CONFIG, EpisodeSpec("best-object-tracked", 0, ("best-object-tracked",)))
    keep = [{k: r[k] for k in DECISION} for r in mixed["decisions"]]
    assert keep == [{k: r[k] for k in DECISION} for r in alone["decisions"]]
    assert alone["episode"]["successes"] == mixed["episode"]["successes"]
    assert any(r["track_carried"] for r in alone["decisions"])
    # ... but the belief columns describe the tracked belief there, and say so per row
    assert {r["belief"] for r in alone["decisions"]} == {"tracked"}
    assert {r["belief"] for r in mixed["decisions"]} == {"frame"}


def test_an_untracked_run_has_no_tracker_columns():
    config = RunConfig(seed=3, n_bricks=2, max_moves=1, env_kwargs=SMALL)
    record, _ = run_episode(config, EpisodeSpec("best-object", 0, ("best-object",)))
    assert not any(k.startswith("track_") for k in record["decisions"][0])
    assert record["decisions"][0]["belief"] == "frame"


def test_decision_env_gets_a_fresh_tracker_every_episode():
    env = DecisionEnv(env_kwargs={"n_bricks": 3, **SMALL}, pipeline=BeliefTracker())
    try:
        for seed in (0, 1):  # a reused tracker would refuse the second episode's first frame
            env.reset(seed=seed)
            env.step(0)
    finally:
        env.close()
