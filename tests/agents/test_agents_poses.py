"""Eq. 3 over grasp poses (``agents.poses``): values computed by hand on hand-built beliefs."""

import numpy as np
import pytest
from agents_cases import belief_of, distribution_of, graph_of, paper_case, top_face

from agents import load_grasp_model, make_agent
from agents.planning import hypotheses_from
from agents.poses import (
    BestGrasp,
    GeometryPoseUtility,
    hypothesis_parts,
    pose_candidates,
    pose_pairs,
    pose_values,
)
from brickpile.interface import ACTION_SPACE_HIGH, ACTION_SPACE_LOW
from sampler import SamplerConfig, sample_compositions


class TableUtility:
    """U(o, a) by the object alone: a hand-computable pose utility."""

    def __init__(self, table):
        self.table = table

    def __call__(self, pairs):
        hyps = pairs.belief.hypotheses
        return np.array([self.table[hyps[i].segments] for i in pairs.hypothesis])


def three_patches():
    """Two bricks end to end (patches 0, 1) and a lone brick (2); {0, 1} merged in 70%."""
    pts = [
        top_face(0.0, 0.0, 0.0636, 0.0318, 0.0192),
        top_face(0.0636, 0.0, 0.0636, 0.0318, 0.0192),
        top_face(0.0, 0.15, 0.0636, 0.0318, 0.0192),
    ]
    g = graph_of(pts, [[0, 1]])
    d = distribution_of(g, [([0, 0, 1], 0.7), ([0, 1, 2], 0.3)])
    return belief_of(g, d)


def test_eu_of_a_pose_is_the_existence_weighted_sum_over_the_objects_holding_its_patch():
    belief = three_patches()
    table = {
        frozenset({0, 1}): 0.25,
        frozenset({0}): 0.5,
        frozenset({1}): 0.125,
        frozenset({2}): 0.75,
    }
    cands = pose_candidates(belief)
    values = pose_values(belief, cands, TableUtility(table))
    by_patch = {0: 0.7 * 0.25 + 0.3 * 0.5, 1: 0.7 * 0.25 + 0.3 * 0.125, 2: 1.0 * 0.75}
    patch = cands.patch[cands.pose]
    assert set(patch.tolist()) == {0, 1, 2}
    for c in range(len(cands)):
        assert values[c] == by_patch[int(patch[c])]  # exactly, not approximately


def test_existences_of_the_objects_holding_a_patch_sum_to_one():
    rng = np.random.default_rng(5)
    pts = [top_face(0.04 * i, 0.03 * (i % 2), 0.03, 0.03, 0.0192) for i in range(5)]
    edges = [[0, 1], [1, 2], [2, 3], [3, 4], [0, 2]]
    g = graph_of(pts, edges)
    prob = g.prob.copy()
    for i, j in edges:
        prob[i, j] = prob[j, i] = rng.uniform(0.2, 0.8)
    dist = sample_compositions(
        5, g.edges, prob, config=SamplerConfig(n_ess=20, n_start=8, n_particles=200), seed=3
    )
    hyps, _, _ = hypotheses_from(g, dist, lambda *a: 0.5)
    assert len(hyps) > 5  # several compositions
    for s in range(5):
        total = sum(h.probability for h in hyps if s in h.segments)
        assert total == pytest.approx(1.0, abs=1e-12)


def test_own_planned_pose_on_its_own_object_gives_the_planners_attributes_bit_for_bit():
    pts = [
        top_face(0.0, 0.0, 0.0636, 0.0318, 0.0192),
        top_face(0.0, 0.034, 0.0636, 0.0318, 0.0192),  # a neighbour 2 mm away
        top_face(0.09, 0.0, 0.0318, 0.0318, 0.0384),  # a taller one nearby
    ]
    g = graph_of(pts, [[0, 1], [0, 2]])
    d = distribution_of(g, [([0, 1, 2], 0.5), ([0, 0, 2], 0.5)])
    belief = belief_of(g, d)
    cands = pose_candidates(belief)
    pairs = pose_pairs(belief, cands)
    model, checked = load_grasp_model(), 0
    u = GeometryPoseUtility()(pairs)
    for q in range(len(pairs)):
        c, o = pairs.candidate[q], pairs.hypothesis[q]
        grasp = belief.hypotheses[o].grasp
        if cands.hypothesis[cands.pose[c]] == o and np.array_equal(
            pairs.commands[q], grasp.command
        ):
            assert np.array_equal(pairs.raw[q], grasp.raw())
            assert pairs.valid[q] == grasp.valid
            # U as the hypothesis' own (a batched product: equal to the last bits).
            assert u[q] == pytest.approx(model(grasp, frozenset(), None), rel=1e-12, abs=0)
            checked += 1
    assert checked == len(belief.hypotheses)


def l_shape():
    """Two bricks in an L, merged in every particle: 79 mm on either footprint axis."""
    a = top_face(0.0, 0.0, 0.0636, 0.0318, 0.0192)
    b = top_face(0.0477, 0.0477, 0.0318, 0.0636, 0.0192)
    g = graph_of([a, b], [[0, 1]])
    return belief_of(g, distribution_of(g, [([0, 0], 1.0)]))


def test_an_invalid_merged_hypothesis_gets_grasps_on_its_parts():
    belief = l_shape()
    (merged,) = belief.hypotheses
    assert not merged.grasp.valid and merged.grasp.spread > 0.04
    assert hypothesis_parts(belief) == [frozenset({0}), frozenset({1})]
    cands = pose_candidates(belief)
    parts = {cands.source[p] for p in range(len(cands.poses)) if cands.hypothesis[p] < 0}
    assert parts == {frozenset({0}), frozenset({1})}
    # Under the fingers of a pose on brick 0 the L is one brick wide: a valid grasp of it.
    pairs = pose_pairs(belief, cands)
    on_part = cands.hypothesis[cands.pose[pairs.candidate]] < 0
    assert pairs.valid[on_part].any()
    assert pairs.raw[on_part & pairs.valid, 0] == pytest.approx(0.0318, abs=0.003)
    assert make_agent("best-object").decide(belief).stop
    d = make_agent("best-grasp", min_value=0.0, utility="geometry").decide(belief)
    assert not d.stop and d.hypothesis == -1 and d.segments in parts
    assert d.n_candidates == len(cands)
    assert d.action.shape == (5,)
    assert np.all(d.action >= ACTION_SPACE_LOW) and np.all(d.action <= ACTION_SPACE_HIGH)
    assert d.expected_utility == pytest.approx(float(pose_values(belief, cands).max()))


def test_hstar_values_a_pose_under_the_most_likely_composition_alone():
    belief = paper_case()  # {0, 1} merged with 0.6 (h*), apart with 0.4
    table = {frozenset({0, 1}): 0.2, frozenset({0}): 0.9, frozenset({1}): 0.8}
    cands = pose_candidates(belief)
    pairs = pose_pairs(belief, cands, hstar=True)
    assert set(pairs.hypothesis.tolist()) <= set(belief.most_likely)
    hstar = pose_values(belief, cands, TableUtility(table), hstar=True)
    eu = pose_values(belief, cands, TableUtility(table))
    patch = cands.patch[cands.pose]
    assert np.all(hstar == 0.2)
    assert np.all(eu[patch == 0] == 0.6 * 0.2 + 0.4 * 0.9)
    assert np.all(eu[patch == 1] == 0.6 * 0.2 + 0.4 * 0.8)
    d = make_agent("best-grasp-hstar", min_value=0.0, utility=TableUtility(table)).decide(belief)
    assert d.expected_utility == 0.2
    d = make_agent("best-grasp", min_value=0.4, utility=TableUtility(table)).decide(belief)
    assert d.expected_utility == 0.6 * 0.2 + 0.4 * 0.9  # a pose over patch 0


def test_best_grasp_stops_only_when_no_candidate_reaches_min_value():
    belief = paper_case()
    table = {frozenset({0, 1}): 0.2, frozenset({0}): 0.9, frozenset({1}): 0.8}
    best = 0.6 * 0.2 + 0.4 * 0.9
    go = make_agent("best-grasp", min_value=best, utility=TableUtility(table)).decide(belief)
    assert not go.stop
    stop = make_agent(
        "best-grasp", min_value=float(np.nextafter(best, 1.0)), utility=TableUtility(table)
    ).decide(belief)
    assert stop.stop and "min_value" in stop.reason and stop.n_candidates > 0
    again = make_agent("best-grasp", min_value=best, utility=TableUtility(table)).decide(belief)
    assert np.array_equal(again.action, go.action)


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan"), True, "0.5"])
def test_min_value_outside_the_unit_interval_is_refused(bad):
    with pytest.raises(ValueError, match="min_value"):
        make_agent("best-grasp", min_value=bad)


@pytest.mark.parametrize("values", [np.nan, 1.5, -0.25])
def test_a_utility_returning_values_outside_the_unit_interval_is_refused(values):
    belief = paper_case()

    def bad(pairs):
        out = np.full(len(pairs), 0.5)
        out[-1] = values
        return out

    with pytest.raises(ValueError, match=r"pose utility .* must be in \[0, 1\]"):
        make_agent("best-grasp", utility=bad)  # tried on a probe belief when made
    ok = make_agent("best-grasp", utility=lambda pairs: np.full(len(pairs), 0.5))
    ok.utility = bad  # swapped after the probe: refused on the belief itself
    with pytest.raises(ValueError, match=r"pose utility .* must be in \[0, 1\]"):
        ok.decide(belief)


def test_no_patch_no_candidate_stops(empty_belief):
    d = make_agent("best-grasp", utility="geometry").decide(empty_belief)
    assert d.stop and d.n_candidates == 0


def test_fixture_buckets_change_no_value(monkeypatch):
    import dataclasses

    import agents.poses as poses
    from agents.belief import Frame
    from agents.fixtures import fixture_surface

    belief = three_patches()
    walls = fixture_surface(
        {"centre": np.array([[0.0, 0.1, 0.02], [0.11, 0.0, 0.02]]),
         "size": np.array([[0.2, 0.01, 0.04], [0.01, 0.2, 0.04]]), "yaw": np.zeros(2)}
    )  # fmt: skip
    frame = Frame(np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4)), {}, walls)
    belief = dataclasses.replace(belief, frame=frame)
    cands = pose_candidates(belief)
    bucketed = pose_pairs(belief, cands)
    assert bucketed.fixture_blocked.any() and not bucketed.fixture_blocked.all()
    monkeypatch.setattr(poses, "BUCKET", 10.0)  # one bucket: every pose looks at every point
    poses.forget()  # not the pairs kept from the call above
    whole = pose_pairs(belief, cands)
    assert whole is not bucketed
    assert np.array_equal(bucketed.raw, whole.raw)
    assert np.array_equal(bucketed.fixture_blocked, whole.fixture_blocked)


class _OwnBestGrasp(BestGrasp):
    """A user's rule over best-grasp's poses, defined outside agents."""

    name = "own-best-grasp"


def test_a_subclass_is_recorded_as_its_own_class_with_its_sources_digest():
    from brickpile.plugins import file_digest

    record = _OwnBestGrasp(utility="geometry").describe()
    assert record["kind"] == f"{__name__}:_OwnBestGrasp"
    assert record["source_sha256"] == file_digest(__file__)
    own = make_agent("best-grasp", utility="geometry").describe()
    assert own["kind"] == "agents.poses:BestGrasp" and "source_sha256" not in own
    widest = make_agent("push-widest", utility="geometry").describe()
    assert widest["kind"] == "agents.push_widest:PushWidest" and "source_sha256" not in widest
