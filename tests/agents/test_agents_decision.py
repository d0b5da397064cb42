"""Decision's public constructors, the DecisionRule protocol, and the types agents annotate with."""

import dataclasses
import typing

import numpy as np
import pytest

import agents
from agents import Decision, DecisionRule, make_agent, register_agent
from agents.belief import Belief
from agents.pipeline import build_belief
from agents.planning import hypotheses_from
from envs.camera import CameraInfo, camera_dict
from experiments.evaluate.osd_scenes import OsdScene
from experiments.train.pair_model import labelled_pairs
from perception import PairModel, SegmentGraph, segment
from perception.cloud import backproject, build_cloud
from sampler import CompositionDistribution, SamplerConfig


def test_grasp_copies_the_hypothesis_and_its_action(paper_belief):
    i = paper_belief.index[frozenset({1})]
    h = paper_belief.hypotheses[i]
    d = Decision.grasp("me", paper_belief.hypotheses, i, reason="why")
    assert (d.agent, d.hypothesis, d.segments, d.reason) == ("me", i, frozenset({1}), "why")
    assert (d.existence, d.success) == (h.probability, h.success)
    assert d.expected_utility == h.probability * h.success and not d.stop
    d.action[0] += 1.0  # the decision owns its action: the belief's grasp is untouched
    assert d.action[0] == pytest.approx(h.grasp.action[0] + 1.0)
    chosen = Decision.grasp("me", paper_belief.hypotheses, i, value=0.25)
    assert chosen.expected_utility == 0.25 and chosen.reason == ""


def test_grasp_refuses_an_invalid_or_missing_hypothesis(paper_belief):
    merged = paper_belief.index[frozenset({0, 1})]  # 63.6 mm wide: no valid grasp
    with pytest.raises(ValueError, match=f"hypothesis {merged} has no valid grasp"):
        Decision.grasp("me", paper_belief.hypotheses, merged)
    n = len(paper_belief.hypotheses)
    with pytest.raises(ValueError, match=rf"index {n} is outside \[0, {n}\)"):
        Decision.grasp("me", paper_belief.hypotheses, n)


def test_finish_is_a_stop():
    d = Decision.finish("me", reason="done")
    assert d.stop and d.action is None and d.hypothesis == -1 and d.segments == frozenset()
    assert (d.agent, d.reason, d.expected_utility) == ("me", "done", 0.0)


class _DuckRule:
    """No Agent base class: a name and decide() are all an agent needs."""

    name = "duck"

    def decide(self, belief):
        return Decision.finish(self.name, reason="quack")


def test_every_rule_and_a_duck_typed_one_satisfy_the_protocol(paper_belief):
    for name in ("best-object", "best-composition", "random", "oracle"):
        assert isinstance(make_agent(name), DecisionRule)
    assert not isinstance(object(), DecisionRule)
    try:
        register_agent("duck", _DuckRule)
        rule = make_agent("duck")
        assert isinstance(rule, DecisionRule)
        assert rule.decide(paper_belief).reason == "quack"
    finally:
        agents._REGISTRY.pop("duck", None)


def test_boundary_annotations_name_the_producing_packages_types():
    # The annotations are imported under TYPE_CHECKING only; resolve them with the real types.
    names = {
        "SegmentGraph": SegmentGraph,
        "CompositionDistribution": CompositionDistribution,
        "SamplerConfig": SamplerConfig,
        "PairModel": PairModel,
        "CameraInfo": CameraInfo,
        "DecisionRule": DecisionRule,
    }
    belief = typing.get_type_hints(Belief, localns=names)
    assert belief["graph"] is SegmentGraph
    assert belief["distribution"] is CompositionDistribution
    build = typing.get_type_hints(build_belief, localns=names)
    assert build["sampler_config"] == SamplerConfig | None
    assert build["perception_model"] == PairModel | None
    assert typing.get_type_hints(hypotheses_from, localns=names)["graph"] is SegmentGraph
    assert typing.get_type_hints(make_agent, localns=names)["return"] is DecisionRule
    for func in (segment, backproject, build_cloud, labelled_pairs):
        assert typing.get_type_hints(func, localns=names)["camera"] is CameraInfo, func
    assert typing.get_type_hints(OsdScene, localns=names)["camera"] is CameraInfo


def test_camera_info_lists_every_key_the_env_and_real_frames_produce():
    from envs.scene import CameraSpec
    from perception.realdata import camera_from_table

    camera = camera_dict(CameraSpec(), 64, 48)
    assert set(CameraInfo.__annotations__) - set(camera) == {"table_hull"}
    # A real frame: a camera 1 m above a flat table, looking straight down.
    k = np.array([[52.5, 0.0, 31.5], [0.0, 52.5, 23.5], [0.0, 0.0, 1.0]])
    real = camera_from_table(np.ones((48, 64)), k)
    assert set(real) == set(CameraInfo.__annotations__)
    assert CameraInfo.__required_keys__ == {"intrinsics", "cam_to_world"}
    assert camera["intrinsics"].shape == (3, 3) and camera["cam_to_world"].shape == (4, 4)
    assert (camera["width"], camera["height"]) == (64, 48)
    assert np.asarray(camera["depth_range"]).shape == (2,)


def test_hypotheses_reusing_a_belief_plan_only_its_unknown_objects(monkeypatch):
    """Paper case: a first belief holds only {0, 1} merged; a second distribution over the
    same patches holds it and {0}, {1}: only the two new objects are planned, and every
    hypothesis equals what planning all of them gives, with the new probabilities."""
    from agents_cases import distribution_of, graph_of, narrow_first, top_face

    import agents.planning as belief_module

    a = top_face(0.0, 0.0, 0.0636, 0.0318, 0.0192)
    b = top_face(0.0, 0.0318, 0.0636, 0.0318, 0.0192)
    g = graph_of([a, b], [[0, 1]])
    first = distribution_of(g, [([0, 0], 1.0)])
    hyps, index, ml = hypotheses_from(g, first, narrow_first)
    base = Belief(g, first, hyps, index, ml, None, seed=0)
    second = distribution_of(g, [([0, 0], 0.25), ([0, 1], 0.75)])
    expected = hypotheses_from(g, second, narrow_first)
    planned = []
    real = belief_module.plan_grasps

    def counting(points, keys, **kw):
        planned.extend(keys)
        return real(points, keys, **kw)

    monkeypatch.setattr(belief_module, "plan_grasps", counting)
    got = hypotheses_from(g, second, narrow_first, reuse=base)
    assert sorted(map(sorted, planned)) == [[0], [1]]
    assert got[1] == expected[1] and got[2] == expected[2]
    for h, e in zip(got[0], expected[0], strict=True):
        assert h.segments == e.segments and h.probability == e.probability
        assert h.success == e.success
        for f in dataclasses.fields(e.grasp):
            np.testing.assert_array_equal(getattr(h.grasp, f.name), getattr(e.grasp, f.name))
    assert got[0][got[1][frozenset({0, 1})]].probability == 0.25
