"""The perception seam: checked segmenter output, the lazy truth, the paper's mechanism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from agents_cases import graph_of, paper_case, top_face

from agents import BeliefPipeline, LazyTruth
from agents.belief import MISSING_MIN_EXISTENCE
from experiments.episode import mechanism_columns
from perception import check_graph, describe_segmenter, make_segmenter, register_segmenter


def _two_bricks():
    a = top_face(0.0, 0.0, 0.0636, 0.0318, 0.0192)
    b = top_face(0.0, 0.0318, 0.0636, 0.0318, 0.0192)
    return graph_of([a, b], [[0, 1]])


def test_check_graph_accepts_a_well_formed_graph():
    graph = _two_bricks()
    assert check_graph(graph, "mine", (4, 4)) is graph


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda g: {"prob": np.array([[1.0, 1.4], [1.4, 1.0]])}, r"prob\[0,1\]=1.4 is outside"),
        (lambda g: {"prob": np.array([[1.0, 0.2], [0.3, 1.0]])}, r"prob\[0,1\]=0.2 differs"),
        (lambda g: {"prob": np.full((3, 3), 0.5)}, r"prob has shape \(3, 3\), expected \(2, 2\)"),
        (lambda g: {"prob": np.array([[1.0, np.nan], [np.nan, 1.0]])}, r"prob\[0, 1\] is not"),
        (lambda g: {"edges": np.array([[1, 0]])}, r"edges\[0\]=\[1, 0\] is not a pair i < j"),
        (lambda g: {"edges": np.array([[0, 2]])}, r"edges hold segment ids outside \[0, 2\)"),
        (lambda g: {"normals": np.zeros((2, 2))}, r"normals has shape \(2, 2\), expected"),
        (lambda g: {"points": g.points[:1]}, r"points holds 1 arrays for 2 segments"),
        (lambda g: {"segment_map": np.full((4, 4), 5, np.int32)}, r"labels outside \[-1, 2\)"),
        (lambda g: {"segment_map": np.full((3, 4), -1, np.int32)}, r"segment_map has shape"),
        (lambda g: {"groups": (np.array([0]),)}, r"groups do not partition the 2 segments"),
        (lambda g: {"n_segments": -1}, r"n_segments =-1 is not a non-negative integer"),
    ],
)
def test_check_graph_names_the_segmenter_and_the_field(change, message):
    graph = _two_bricks()
    bad = dataclasses.replace(graph, **change(graph))
    with pytest.raises(ValueError, match="segmenter 'mine' returned a malformed SegmentGraph"):
        check_graph(bad, "mine", (4, 4))
    with pytest.raises(ValueError, match=message):
        check_graph(bad, "mine", (4, 4))


def test_check_graph_refuses_what_is_not_a_graph():
    with pytest.raises(ValueError, match="segmenter 'mine' returned dict, not a"):
        check_graph({}, "mine")


def test_make_segmenter_resolves_names_paths_and_objects():
    sim = make_segmenter("sim")
    assert make_segmenter(None) is sim
    assert make_segmenter("osd").model_domain == "real"
    fn = make_segmenter("custom_segmenters:patches_only")
    assert callable(fn) and fn.__name__ == "patches_only"
    assert type(make_segmenter("custom_segmenters:CoinFlip")).__name__ == "CoinFlip"
    assert make_segmenter(fn) is fn
    with pytest.raises(ValueError, match="unknown perception 'nope'; available: .*osd.*sim"):
        make_segmenter("nope")
    with pytest.raises(ValueError, match="cannot import 'no_such_module'"):
        make_segmenter("no_such_module:X")
    with pytest.raises(ValueError, match="has no attribute 'Nope'"):
        make_segmenter("custom_segmenters:Nope")
    with pytest.raises(ValueError, match="unknown perception"):
        BeliefPipeline(segmenter="nope")


def test_registered_segmenters_and_their_records():
    register_segmenter("test-coin-flip", lambda: make_segmenter("custom_segmenters:CoinFlip"))
    with pytest.raises(ValueError, match="already registered"):
        register_segmenter("test-coin-flip", lambda: None)
    with pytest.raises(ValueError, match="already registered"):
        register_segmenter("sim", lambda: None)
    record = describe_segmenter(make_segmenter("test-coin-flip"), "test-coin-flip")
    assert record["kind"] == "custom_segmenters:CoinFlip"
    assert record["spec"] == "test-coin-flip"
    assert len(record["source_sha256"]) == 64
    sim = describe_segmenter(make_segmenter("sim"))
    osd = describe_segmenter(make_segmenter("osd"))
    assert (sim["model"], osd["model"]) == ("pair_model.npz", "pair_model_real.npz")
    assert sim["model_sha256"] != osd["model_sha256"]


def test_pipeline_checks_its_settings():
    for bad in (0.0, -1.0, float("inf"), True):
        with pytest.raises(ValueError, match="temperature="):
            BeliefPipeline(temperature=bad)
    with pytest.raises(ValueError, match="max_spread="):
        BeliefPipeline(max_spread=0.0)
    assert BeliefPipeline().perception_name == "sim"
    assert BeliefPipeline(segmenter="osd").perception_name == "osd"


def test_lazy_truth_plans_once_when_read():
    calls = []
    timings: dict[str, float] = {}

    def plan():
        calls.append(1)
        return ("a", "b")

    truth = LazyTruth(plan, timings)
    assert not truth.planned and calls == [] and "truth" not in timings
    assert "not planned" in repr(truth)
    assert len(truth) == 2 and truth[1] == "b" and list(truth) == ["a", "b"]
    assert truth == ("a", "b")
    assert calls == [1] and truth.planned and timings["truth"] >= 0


def test_mechanism_columns_on_the_papers_case():
    """h* merges the two bricks (60%), which is too wide to grasp: best composition stops,
    while each brick alone (40%) is a valid grasp that h* lacks."""
    belief = paper_case()
    (merged,) = belief.most_likely
    assert belief.hypotheses[merged].segments == frozenset({0, 1})
    assert not belief.hypotheses[merged].grasp.valid
    cols = mechanism_columns(belief)
    singles = [i for i, h in enumerate(belief.hypotheses) if len(h.segments) == 1]
    assert cols["hstar_valid"] is False
    assert cols["missing_graspable"] == 2
    assert belief.missing_graspable() == singles
    assert [belief.hypotheses[i].probability for i in singles] == [0.4, 0.4]
    best = max(0.4 * belief.hypotheses[i].success for i in singles)
    assert cols["missing_graspable_eu"] == pytest.approx(best, abs=0)
    assert MISSING_MIN_EXISTENCE == 0.05
    assert belief.missing_graspable(0.5) == []
    with pytest.raises(ValueError, match="min_existence=1.5 is outside"):
        belief.missing_graspable(1.5)
