"""How an episode measures h*'s overlap with the true objects, on hand-made label images."""

from __future__ import annotations

import numpy as np
import pytest

from agents import Belief, Decision, make_agent
from agents.rules import NO_PATCH
from experiments.episode import (
    SPAN_MIN_SHARE,
    pair_entropy,
    pipeline_arrays,
    true_bricks_spanned,
)
from perception import SegmentGraph
from sampler import sample_compositions


def test_true_bricks_spanned_counts_objects_holding_a_real_share():
    seg = np.full((4, 10), -1)
    seg[:, 0:5] = 0  # segment 0: 20 px
    seg[:, 5:10] = 1  # segment 1: 20 px
    truth = np.full((4, 10), -1)
    truth[:, 0:4] = 7  # brick 7 under most of segment 0
    truth[:, 4:10] = 3  # brick 3 under the rest
    assert true_bricks_spanned(frozenset({0}), seg, truth) == 2  # 16 + 4 px: 4/20 >= 0.1
    assert true_bricks_spanned(frozenset({1}), seg, truth) == 1
    assert true_bricks_spanned(frozenset({0, 1}), seg, truth) == 2
    truth[0, 4] = 5  # a 1-px sliver of brick 5 inside {0, 1}: 1/40 < SPAN_MIN_SHARE
    assert 1 / 40 < SPAN_MIN_SHARE
    assert true_bricks_spanned(frozenset({0, 1}), seg, truth) == 2
    assert true_bricks_spanned(frozenset({2}), seg, truth) == 0  # no pixels
    truth[:] = -1
    assert true_bricks_spanned(frozenset({0}), seg, truth) == 0  # only background under it


def test_pair_entropy_in_bits():
    prob = np.array([[0.0, 0.5, 0.9], [0.5, 0.0, 1.0], [0.9, 1.0, 0.0]])
    h09 = -(0.9 * np.log2(0.9) + 0.1 * np.log2(0.1))
    assert pair_entropy(prob, np.array([[0, 1]])) == pytest.approx(1.0)
    assert pair_entropy(prob, np.array([[0, 1], [0, 2]])) == pytest.approx((1 + h09) / 2)
    assert pair_entropy(prob, np.array([[1, 2]])) == pytest.approx(0.0, abs=1e-9)
    assert pair_entropy(prob, np.zeros((0, 2), dtype=int)) == 0.0


def test_a_belief_without_patches_is_recorded_as_a_stop():
    graph = SegmentGraph.empty(6, 8)
    dist = sample_compositions(0, np.zeros((0, 2), np.int64), np.zeros((0, 0)), seed=0)
    belief = Belief(graph, dist, (), {}, (), None, seed=0)
    decisions = {n: make_agent(n).decide(belief) for n in ("best-object", "best-composition")}
    assert all(d.stop and d.reason == NO_PATCH for d in decisions.values())
    cam = {"intrinsics": np.eye(3), "cam_to_world": np.eye(4)}
    obs = {"rgb": np.zeros((6, 8, 3), np.uint8), "depth": np.zeros((6, 8), np.float32)}
    arrays = pipeline_arrays(obs, {"camera": cam}, belief, decisions)
    assert arrays["compositions"].shape == (1, 0)  # the one (empty) composition of no patch
    assert arrays["chosen"].shape == (2, 0) and np.isnan(arrays["actions"]).all()
    assert arrays["rgb"].shape == (6, 8, 3)  # no patch to crop to: the whole frame
    assert isinstance(decisions["best-object"], Decision)


BELIEF_COLUMNS = (
    "belief_seed", "n_segments", "n_edges", "n_hypotheses", "n_particles", "n_compositions",
    "hstar_objects", "hstar_existence_median", "pair_entropy", "missing_graspable",
)  # fmt: skip


def test_every_agent_of_a_scene_decides_first_on_the_same_belief():
    """Protocol 2: the first decision of each acting agent is made on one belief, so the
    belief's columns and every deterministic rule's counterfactual at step 0 are the same in
    every agent's episode (random's own generator is keyed by the acting agent)."""
    from experiments.episode import run_episode
    from experiments.protocol import EpisodeSpec, RunConfig

    config = RunConfig(seed=5, n_bricks=4, max_moves=1, env_kwargs={"image_size": (240, 320)})
    agents = ("best-object", "best-composition", "random")
    first = [run_episode(config, EpisodeSpec(a, 0, agents))[0]["decisions"][0] for a in agents]
    rules = [f"cf_{a}_{k}" for a in agents[:2] for k in ("choice", "stop", "eu")]
    rows = [{c: r[c] for c in (*BELIEF_COLUMNS, *rules)} for r in first]
    assert rows[0] == rows[1] == rows[2]
    assert first[0]["belief_seed"] == config.belief_seed(0, "anyone", 0)
    assert first[0]["n_hypotheses"] > 1
    # each episode's own choice is its agent's counterfactual in the others' episodes
    assert first[1]["segments"] == first[0]["cf_best-composition_choice"]


def test_true_object_iou_on_hand_counted_pixels():
    from experiments.episode import TRUE_OBJECT_IOU, true_object_iou, truth_overlap

    seg = np.full((4, 12), -1)
    seg[:, 0:5] = 0  # 20 px
    seg[:, 5:10] = 1  # 20 px
    truth = np.full((4, 12), -1)
    truth[:, 0:4] = 7  # 16 px, all under segment 0
    truth[:, 4:12] = 3  # 32 px: 4 under segment 0, 20 under segment 1, 8 outside any segment
    overlap = truth_overlap(seg, truth, 3)  # segment 2 has no pixel
    assert overlap[0].shape == (3, 8) and overlap[0][0, 7] == 16 and overlap[0][0, 3] == 4
    assert true_object_iou(frozenset({0}), overlap) == pytest.approx(16 / 20)  # brick 7
    assert true_object_iou(frozenset({1}), overlap) == pytest.approx(20 / 32)  # brick 3
    # both: brick 3 gives 24 / (40 + 32 - 24) = 0.5, brick 7 16 / 40: exactly at the bar
    assert true_object_iou(frozenset({0, 1}), overlap) == pytest.approx(0.5)
    assert TRUE_OBJECT_IOU == 0.5
    assert true_object_iou(frozenset({2}), overlap) == 0.0
    assert true_object_iou(frozenset(), overlap) == 0.0
    truth[0, 11] = -1  # brick 3 loses a pixel outside the segments: 24 / 47 > 0.5
    assert true_object_iou(frozenset({0, 1}), truth_overlap(seg, truth)) == pytest.approx(24 / 47)
    truth[0, 5] = -1  # and one under segment 1: 23 / 47 < 0.5
    assert true_object_iou(frozenset({0, 1}), truth_overlap(seg, truth)) == pytest.approx(23 / 47)
    with pytest.raises(ValueError, match="shape"):
        truth_overlap(seg, truth[:, :5])


def test_chosen_is_object_column():
    from types import SimpleNamespace as NS

    from experiments.episode import segmentation_columns

    seg = np.full((4, 10), -1)
    seg[:, 0:5], seg[:, 5:10] = 0, 1
    truth = np.full((4, 10), -1)
    truth[:, 0:5] = 0  # brick 0 is patch 0 exactly
    truth[:, 5:10] = 1
    graph = NS(segment_map=seg, n_segments=2, prob=np.zeros((2, 2)), edges=np.array([[0, 1]]))
    hyps = (
        NS(segments=frozenset({0}), probability=0.9),
        NS(segments=frozenset({0, 1}), probability=0.1),
    )
    belief = NS(graph=graph, hypotheses=hyps, most_likely=(0,))

    def column(segments, stop=False, truth=truth):
        decision = NS(segments=frozenset(segments), stop=stop)
        return segmentation_columns(belief, decision, truth)["chosen_is_object"]

    assert column({0}) is True
    assert column({0, 1}) is True  # IoU 20 / 40 with either brick: at the bar
    truth[0, 0] = truth[0, 9] = -1  # each brick a pixel smaller: 19 / 40 for {0, 1}
    assert column({0, 1}) is False and column({0}) is True
    assert column((), stop=True) is None
    assert column({0}, truth=None) is None
