"""The belief tracker on hand-made frame pairs: a fixed camera above a flat table, bricks as
boxes, and a scripted segmenter that labels each frame's pixels as the test says."""

import dataclasses

import numpy as np
import pytest

from agents import BeliefPipeline, BeliefTracker, Decision, make_agent
from agents.belief import Hypothesis
from agents.correspondence import LLR_APART, LLR_TOGETHER
from agents.episode import Outcome
from agents.tracker import (
    FAILURE_CONCENTRATION,
    LLR_LEFT_TOGETHER,
    TrackedBelief,
    _discount,
    episode_pipeline,
    failure_discount,
    same_grasp,
)
from perception import SegmentGraph, backproject
from perception.graph import connected_groups

H, W = 60, 80
FX = 525.0
CAM_HEIGHT = 0.9  # metres above the table, looking straight down


def camera():
    # OpenCV axes: x right, y down, z forward (= world -z)
    c2w = np.eye(4)
    c2w[:3, :3] = np.diag([1.0, -1.0, -1.0])
    c2w[2, 3] = CAM_HEIGHT
    k = np.array([[FX, 0, (W - 1) / 2], [0, FX, (H - 1) / 2], [0, 0, 1.0]])
    return {"intrinsics": k, "cam_to_world": c2w, "width": W, "height": H}


def scene(boxes):
    """Depth and patch labels of boxes ``(u0, u1, v0, v1, height_m)`` in pixels; each box is one
    patch, in order; later boxes cover earlier ones."""
    depth = np.full((H, W), CAM_HEIGHT, dtype=np.float32)
    labels = np.full((H, W), -1, dtype=np.int32)
    for i, (u0, u1, v0, v1, h) in enumerate(boxes):
        depth[v0:v1, u0:u1] = CAM_HEIGHT - h
        labels[v0:v1, u0:u1] = i
    return depth, labels


def graph_from(depth, labels, edges, probs):
    cloud = backproject(depth, camera())
    n = int(labels.max()) + 1
    points = tuple(cloud[labels == i].astype(np.float32) for i in range(n))
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    prob = np.full((n, n), 1e-3)
    np.fill_diagonal(prob, 1.0)
    for (i, j), p in zip(edges.tolist(), probs, strict=True):
        prob[i, j] = prob[j, i] = p
    return SegmentGraph(
        n_segments=n,
        segment_map=labels,
        points=points,
        colors=np.full((n, 3), 0.5),
        normals=np.tile([0.0, 0.0, 1.0], (n, 1)),
        centroids=np.array([p.mean(axis=0) for p in points]),
        edges=edges,
        prob=prob,
        groups=connected_groups(n, edges),
    )


def same_hypotheses(a, b):
    key = [(h.segments, h.probability, h.success, h.grasp.command.tobytes()) for h in a]
    return key == [(h.segments, h.probability, h.success, h.grasp.command.tobytes()) for h in b]


class Scripted:
    """A segmenter returning the graph the test scripted for each depth image it is given."""

    name = "scripted"

    def __init__(self):
        self.graphs = {}

    def add(self, depth, graph):
        self.graphs[depth.tobytes()] = graph

    def __call__(self, rgb, depth, camera):
        return self.graphs[np.asarray(depth).tobytes()]


def frame(depth):
    return {"rgb": np.zeros((H, W, 3), np.uint8), "depth": depth}, {"camera": camera()}


def outcome(step, obs, info, *, reward, action=(0.0, 0.0, 0.02, 0.0, 0.1), segments=()):
    d = Decision("best-object", np.asarray(action), 0, frozenset(segments), 1.0, 0.5, 0.5, "")
    return Outcome(step, d, reward, False, False, obs, info, -1, 0.0, 0.0)


# Two bricks side by side (patches 0 and 1, touching), a third apart (patch 2).
PAIR = [(20, 36, 20, 36, 0.02), (36, 52, 20, 36, 0.02), (60, 72, 40, 50, 0.02)]


def tracker_with(frames):
    seg = Scripted()
    for depth, graph in frames:
        seg.add(depth, graph)
    return BeliefTracker(BeliefPipeline(segmenter=seg))


def one_frame(p):
    """A tracker over the scene PAIR with P(c_01) = p, the frame and its graph."""
    depth, labels = scene(PAIR)
    graph = graph_from(depth, labels, [(0, 1)], [p])
    obs, info = frame(depth)
    return tracker_with([(depth, graph)]), obs, info, graph


def test_nothing_changed_gives_the_single_frame_law_exactly():
    tracker, obs, info, graph = one_frame(0.3)
    first = tracker.build(obs, info, seed=5)
    for step in (1, 2, 3):
        tracker.observe(outcome(step - 1, obs, info, reward=1.0, action=(0.3, 0.3, 0.02, 0, 0.1)))
        belief = tracker.build(obs, info, seed=5)
        # the combination rule: mean of identical appearance log-odds = that log-odds, no
        # physical evidence, so the tracked law is the single-frame law bit for bit
        assert belief.track.carried == 1 and belief.track.motion == 0
        assert belief.tracked.graph.prob.tobytes() == graph.prob.tobytes()
        np.testing.assert_array_equal(belief.tracked.distribution.labels, first.distribution.labels)
        np.testing.assert_array_equal(
            belief.tracked.distribution.weights, first.distribution.weights
        )
        assert same_hypotheses(belief.tracked.hypotheses, first.hypotheses)


def test_repeated_views_average_their_log_odds():
    depth, labels = scene(PAIR)
    depth2 = depth.copy()
    depth2[0, 0] += 0.0001  # a different frame of the same scene (a table pixel's noise)
    g1 = graph_from(depth, labels, [(0, 1)], [0.2])
    g2 = graph_from(depth2, labels, [(0, 1)], [0.8])
    tracker = tracker_with([(depth, g1), (depth2, g2)])
    obs, info = frame(depth)
    tracker.build(obs, info)
    obs2, info2 = frame(depth2)
    tracker.observe(outcome(0, obs2, info2, reward=0.0, action=(0.3, 0.3, 0.02, 0, 0.1)))
    b = tracker.build(obs2, info2)
    # logit 0.2 and logit 0.8 average to 0: P = 1/2
    assert b.tracked.graph.prob[0, 1] == pytest.approx(0.5, abs=1e-12)
    assert b.graph.prob[0, 1] == 0.8  # the single-frame belief is the segmenter's


def track_pair(before, before_edges, after, after_edges, reward):
    """Two frames of boxes, every edge at P = 0.5 in both; the tracker after the second."""
    depth, labels = scene(before)
    g1 = graph_from(depth, labels, before_edges, [0.5] * len(before_edges))
    depth2, labels2 = scene(after)
    g2 = graph_from(depth2, labels2, after_edges, [0.5] * len(after_edges))
    tracker = tracker_with([(depth, g1), (depth2, g2)])
    tracker.build(*frame(depth))
    obs2, info2 = frame(depth2)
    tracker.observe(outcome(0, obs2, info2, reward=reward, segments={0, 1}))
    return tracker, g1, tracker.build(obs2, info2)


def test_brick_lifted_away_its_patches_left_together():
    # one brick seen as two patches (0, 1), lifted away with a successful grasp; 2 stays
    tracker, g1, b = track_pair(PAIR, [(0, 1)], [PAIR[2]], [], reward=1.0)
    assert b.track.moved == 2 and b.track.still == 1
    assert b.track.outcome_pairs == 1
    prev_graph, logodds = tracker.hindsight
    assert prev_graph is g1
    # appearance logit 0 plus the outcome's merge evidence
    assert logodds[0, 1] == pytest.approx(LLR_LEFT_TOGETHER)
    # the same frames after a failed grasp: the patches left, but nothing says together
    tracker, _, b = track_pair(PAIR, [(0, 1)], [PAIR[2]], [], reward=0.0)
    assert b.track.outcome_pairs == 0 and tracker.hindsight[1][0, 1] == 0.0


def test_brick_shifted_against_a_still_neighbour_gives_split_evidence():
    # bricks 0 and 1 touch; brick 1 is pushed 4 px (~7 mm) to the right, 0 stays
    shifted = [PAIR[0], (40, 56, 20, 36, 0.02), PAIR[2]]
    _, _, b = track_pair(PAIR, [(0, 1)], shifted, [(0, 1)], reward=0.0)
    assert b.track.moved == 1 and b.track.still == 2
    assert b.track.motion == 1
    # appearance logit 0 (0.5 twice) + LLR_APART: one-to-one correspondence of both patches
    assert b.tracked.graph.prob[0, 1] == pytest.approx(1 / (1 + np.exp(-LLR_APART)), rel=1e-9)
    assert b.tracked.graph.prob[0, 1] < 0.25 < b.graph.prob[0, 1] == 0.5  # sigmoid(-1.2) = 0.23


def test_two_patches_moved_together_get_the_fitted_together_ratio():
    # brick 0 lower than brick 1, so that the pixels brick 1 leaves are revealed though
    # brick 0 moves into them (two equal heights would look unchanged there)
    low = [(20, 36, 20, 36, 0.015), (36, 52, 20, 36, 0.03), PAIR[2]]
    moved = [(24, 40, 20, 36, 0.015), (40, 56, 20, 36, 0.03), PAIR[2]]
    _, _, b = track_pair(low, [(0, 1)], moved, [(0, 1)], reward=0.0)
    assert b.track.moved == 2 and b.track.motion == 1
    # appearance logit 0 + LLR_TOGETHER
    assert b.tracked.graph.prob[0, 1] == pytest.approx(1 / (1 + np.exp(-LLR_TOGETHER)), rel=1e-9)


def test_failed_grasp_lowers_its_success_estimate():
    assert failure_discount(0.8, 0) == 0.8
    assert failure_discount(0.8, 1) == pytest.approx(FAILURE_CONCENTRATION * 0.8 / 2.5)
    assert failure_discount(0.8, 2) == pytest.approx(1.5 * 0.8 / 3.5)
    a = np.array([0.1, 0.2, 0.02, 0.3, 0.1])
    assert same_grasp(a, a + [0.007, 0.007, 0.05, 0.1, 0])  # 9.9 mm, 0.1 rad
    assert not same_grasp(a, a + [0.008, 0.008, 0, 0, 0])  # 11.3 mm
    assert not same_grasp(a, a + [0, 0, 0, 0.2, 0])
    assert same_grasp(a, a + [0, 0, 0, 2 * np.pi - 0.1, 0])  # yaw wraps at 2 pi
    assert not same_grasp(a, a + [0, 0, 0, np.pi, 0])  # the other finger side

    tracker, obs, info, graph = one_frame(0.3)
    first = tracker.build(obs, info, seed=1)
    best = make_agent("best-object-tracked").decide(first)
    tracker.observe(outcome(0, obs, info, reward=0.0, action=best.action))
    again = tracker.build(obs, info, seed=1)
    chosen = first.hypotheses[best.hypothesis]
    i = again.tracked.index[chosen.segments]
    assert again.tracked.hypotheses[i].success == pytest.approx(chosen.success * 1.5 / 2.5)
    assert again.track.discounted >= 1
    assert again.hypotheses[again.index[chosen.segments]].success == chosen.success  # untracked


def test_discount_applies_to_near_identical_grasps_only():
    depth, labels = scene(PAIR)
    tracker = tracker_with([(depth, graph_from(depth, labels, [(0, 1)], [0.3]))])
    belief = tracker.build(*frame(depth))
    g = next(h.grasp for h in belief.hypotheses if h.grasp.valid)
    near = dataclasses.replace(g, action=g.action + [0.005, 0.0, 0.0, 0.1])
    far = dataclasses.replace(g, action=g.action + [0.05, 0.0, 0.0, 0.0])
    hyps = tuple(Hypothesis(frozenset({i}), 1.0, gr, 0.9) for i, gr in enumerate((g, near, far)))
    plain = dataclasses.replace(
        belief, hypotheses=hyps, index={h.segments: i for i, h in enumerate(hyps)}
    )
    out, changed = _discount(plain, [g.command[:4]])
    assert changed == 2
    assert [h.success for h in out.hypotheses] == pytest.approx([0.54, 0.54, 0.9])
    out, changed = _discount(plain, [g.command[:4], near.command[:4]])
    # g is within tolerance of both failures, near of both, far of none: 1.5 * 0.9 / 3.5
    assert [h.success for h in out.hypotheses] == pytest.approx([1.35 / 3.5, 1.35 / 3.5, 0.9])


def test_step_zero_decides_as_the_untracked_twin():
    tracker, obs, info, graph = one_frame(0.4)
    belief = tracker.build(obs, info, seed=3)
    plain = tracker.pipeline.build(obs, info, seed=3)
    assert isinstance(belief, TrackedBelief)
    for name in ("best-object", "best-composition"):
        d0 = make_agent(name).decide(plain)
        d1 = make_agent(f"{name}-tracked").decide(belief)
        assert d1.agent == f"{name}-tracked"
        assert (d0.hypothesis, d0.segments, d0.existence, d0.success, d0.expected_utility) == (
            d1.hypothesis, d1.segments, d1.existence, d1.success, d1.expected_utility,
        )  # fmt: skip
        assert (d0.action is None and d1.action is None) or d0.action.tobytes() == (
            d1.action.tobytes()
        )


def test_tracked_agents_refuse_an_untracked_belief():
    tracker, obs, info, graph = one_frame(0.4)
    plain = tracker.pipeline.build(obs, info)
    with pytest.raises(ValueError, match="tracked belief"):
        make_agent("best-object-tracked").decide(plain)


def test_episode_pipeline_uses_a_fresh_tracker_when_needed():
    pipe = BeliefPipeline()
    assert episode_pipeline(pipe, [make_agent("best-object")]) is pipe
    t = episode_pipeline(pipe, [make_agent("best-object"), make_agent("best-object-tracked")])
    assert isinstance(t, BeliefTracker) and t.pipeline is pipe
    t2 = episode_pipeline(t)
    assert isinstance(t2, BeliefTracker) and t2 is not t and t2.pipeline is pipe


def test_bad_input_is_refused():
    depth, labels = scene(PAIR)
    graph = graph_from(depth, labels, [(0, 1)], [0.4])
    other, labels2 = scene([PAIR[0]])
    tracker = tracker_with([(depth, graph), (other, graph_from(other, labels2, [], []))])
    obs, info = frame(depth)
    with pytest.raises(ValueError, match="without a belief built"):
        tracker.observe(outcome(0, obs, info, reward=0.0))
    tracker.build(obs, info)
    # reset without a new tracker: a new episode's first frame before the outcome
    with pytest.raises(ValueError, match="reset without a new tracker"):
        tracker.build(obs, info)
    with pytest.raises(ValueError, match="outcome of step 3"):
        tracker.observe(outcome(3, obs, info, reward=0.0))
    tracker.observe(outcome(0, obs, info, reward=0.0))
    with pytest.raises(ValueError, match="without a belief built"):
        tracker.observe(outcome(0, obs, info, reward=0.0))
    # a frame other than the one the outcome returned: out of order
    obs2, info2 = frame(other)
    with pytest.raises(ValueError, match="out of order"):
        tracker.build(obs2, info2)
    # size and camera checks
    t2 = tracker_with([(depth, graph)])
    t2.build(obs, info)
    small = {"rgb": np.zeros((30, 40, 3), np.uint8), "depth": np.zeros((30, 40), np.float32)}
    t2.observe(outcome(0, small, info, reward=0.0))
    with pytest.raises(ValueError, match="size"):
        t2.build(small, info)
    t3 = tracker_with([(depth, graph)])
    t3.build(obs, info)
    moved_cam = camera()
    moved_cam["cam_to_world"] = moved_cam["cam_to_world"].copy()
    moved_cam["cam_to_world"][0, 3] = 0.01
    t3.observe(outcome(0, obs, {"camera": moved_cam}, reward=0.0))
    with pytest.raises(ValueError, match="camera changed"):
        t3.build(obs, {"camera": moved_cam})


def test_tracker_columns_flag_a_repeated_failed_grasp():
    from experiments.episode import tracker_columns

    tracker, obs, info, _ = one_frame(0.3)
    first = tracker.build(obs, info, seed=1)
    best = make_agent("best-object").decide(first)
    assert tracker_columns(first, best)["repeated_failed"] is False
    tracker.observe(outcome(0, obs, info, reward=0.0, action=best.action))
    again = tracker.build(obs, info, seed=1)
    cols = tracker_columns(again, make_agent("best-object").decide(again))
    assert cols["repeated_failed"] is True and cols["track_failed_before"] == 1
    assert cols["track_carried"] == 1 and cols["track_discounted"] >= 1
    assert tracker_columns(tracker.pipeline.build(obs, info), best) == {}  # no tracker


@pytest.mark.parametrize("weight, expected", [(0.0, None), (0.5, 0.75)])
def test_current_weight_caps_the_earlier_frames(weight, expected):
    depth, labels = scene(PAIR)
    frames = []
    for k, p in enumerate((0.2, 0.8, 0.9)):
        d = depth.copy()
        d[0, 0] += 1e-4 * k  # three frames of one unchanged scene
        frames.append((d, graph_from(d, labels, [(0, 1)], [p])))
    seg = Scripted()
    for d, g in frames:
        seg.add(d, g)
    tracker = BeliefTracker(BeliefPipeline(segmenter=seg), current_weight=weight)
    for k, (d, _) in enumerate(frames):
        obs, info = frame(d)
        if k:
            tracker.observe(outcome(k - 1, obs, info, reward=1.0, action=(0.3, 0.3, 0.02, 0, 0.1)))
        b = tracker.build(obs, info)
    logits = [np.log(p / (1 - p)) for p in (0.2, 0.8, 0.9)]
    if expected is None:  # the plain mean of the three logits
        expected = 1 / (1 + np.exp(-np.mean(logits)))
    # weight 0.5: (l1 + l2) / 2 = 0, then halfway to l3 = ln 9: ln 3, P = 3/4
    assert b.tracked.graph.prob[0, 1] == pytest.approx(expected, rel=1e-12)
    with pytest.raises(ValueError, match="current_weight"):
        BeliefTracker(current_weight=1.5)


def test_a_tracked_only_tracker_makes_the_same_tracked_belief():
    # brick 1 pushed against a still brick 0, then the same frame again after a failed grasp:
    # motion evidence, carried evidence and the failure discount, with and without the
    # single-frame belief beside the tracked one
    shifted = [PAIR[0], (40, 56, 20, 36, 0.02), PAIR[2]]
    depth, labels = scene(PAIR)
    depth2, labels2 = scene(shifted)
    frames = [
        (depth, graph_from(depth, labels, [(0, 1)], [0.5])),
        (depth2, graph_from(depth2, labels2, [(0, 1)], [0.6])),
    ]
    beliefs = {}
    for single in (True, False):
        tracker = tracker_with(frames)
        tracker.single_frame = single
        out = []
        for k, d in enumerate((depth, depth2, depth2)):
            obs, info = frame(d)
            if k:
                act = make_agent("best-object-tracked").decide(out[-1]).action
                tracker.observe(outcome(k - 1, obs, info, reward=0.0, action=act))
            out.append(tracker.build(obs, info, seed=7))
        beliefs[single] = out
    for full, only in zip(beliefs[True], beliefs[False], strict=True):
        assert only.tracked is not None and same_hypotheses(
            full.tracked.hypotheses, only.hypotheses
        )
        assert only.tracked.graph.prob.tobytes() == full.tracked.graph.prob.tobytes()
        assert only.graph.prob.tobytes() == full.tracked.graph.prob.tobytes()  # its own fields
        assert full.track.discounted == only.track.discounted
    assert beliefs[True][1].track.motion == 1 and beliefs[True][2].track.discounted >= 1
    # the single-frame belief differs once there is evidence: the two modes are not one
    assert beliefs[True][1].graph.prob[0, 1] == 0.6 != beliefs[False][1].graph.prob[0, 1]


def test_episode_pipeline_skips_the_single_frame_belief_when_no_agent_needs_it():
    pipe = BeliefPipeline()
    tracked = [make_agent("best-object-tracked"), make_agent("best-composition-tracked")]
    only = episode_pipeline(pipe, tracked)
    assert isinstance(only, BeliefTracker) and only.single_frame is False
    assert episode_pipeline(only).single_frame is False  # fresh() keeps it
    other = only.fresh(single_frame=True)  # or takes another mode, over the same pipeline
    assert other.single_frame is True and other.pipeline is only.pipeline
    assert other.current_weight == only.current_weight and other.history == []
    with pytest.raises(ValueError, match="single_frame"):
        only.fresh(single_frame=1)
    mixed = episode_pipeline(pipe, [make_agent("best-object"), *tracked])
    assert mixed.single_frame is True
    with pytest.raises(ValueError, match="single_frame"):
        BeliefTracker(single_frame=1)
