"""Decision rules on hand-built beliefs: the choices computed by hand."""

import numpy as np
import pytest
from agents_cases import belief_of, distribution_of, graph_of, paper_case, top_face

from agents import Belief, Hypothesis, available_agents, make_agent, plan_grasp
from agents.rules import NO_PATCH


def test_paper_case_best_composition_stops_best_object_grasps():
    belief = paper_case()
    merged = belief.hypotheses[belief.index[frozenset({0, 1})]]
    assert merged.probability == pytest.approx(0.6)
    assert not merged.grasp.valid
    assert belief.most_likely == (belief.index[frozenset({0, 1})],)

    stop = make_agent("best-composition").decide(belief)
    assert stop.stop and stop.action is None and stop.hypothesis == -1

    d = make_agent("best-object").decide(belief)
    assert not d.stop
    # {0} and {1} tie (both exist in 40% of the mass, both 31.8 mm wide): the first in order wins.
    assert d.segments == frozenset({0})
    assert d.existence == pytest.approx(0.4)
    assert d.success == pytest.approx(1 - 10 * 0.0318, abs=1e-4)
    assert d.expected_utility == pytest.approx(0.4 * (1 - 10 * 0.0318), abs=1e-4)
    assert d.action[:2] == pytest.approx([0.0, 0.0], abs=1e-6)


def test_best_composition_takes_the_best_grasp_of_the_mode():
    # Three separate bricks of spreads 31.8, 20 and 25 mm; h* keeps them apart.
    pts = [
        top_face(0.0, 0.0, 0.0636, 0.0318, 0.0192),
        top_face(0.2, 0.0, 0.05, 0.02, 0.0192),
        top_face(0.0, 0.2, 0.05, 0.025, 0.0192),
    ]
    g = graph_of(pts, [[0, 1], [1, 2]])
    d = distribution_of(g, [([0, 1, 2], 0.5), ([0, 0, 2], 0.3), ([0, 1, 1], 0.2)])
    belief = belief_of(g, d)
    mode = sorted(sorted(belief.hypotheses[i].segments) for i in belief.most_likely)
    assert mode == [[0], [1], [2]]
    bc = make_agent("best-composition").decide(belief)
    assert bc.segments == frozenset({1})
    assert bc.success == pytest.approx(0.8, abs=1e-4)
    # Eq. 3: {1} exists with 0.5 (U 0.8 -> 0.4); {0} with 0.7 (U 0.682 -> 0.477); {2} with 0.8
    # (U 0.75 -> 0.6): best-object takes {2}.
    bo = make_agent("best-object").decide(belief)
    assert bo.segments == frozenset({2})
    assert bo.existence == pytest.approx(0.8)
    assert bo.expected_utility == pytest.approx(0.8 * 0.75, abs=1e-4)


def test_random_agent_is_seeded_and_only_picks_valid_grasps_from_particles():
    belief = paper_case()
    picks = [make_agent("random", seed=s).decide(belief) for s in range(40)]
    assert all(not p.stop for p in picks)
    assert {p.segments for p in picks} == {frozenset({0}), frozenset({1})}
    again = [make_agent("random", seed=s).decide(belief) for s in range(40)]
    assert [p.segments for p in picks] == [p.segments for p in again]


def test_oracle_plans_on_ground_truth():
    belief = paper_case()
    truth = (
        Hypothesis(frozenset(), 1.0, plan_grasp(top_face(0, 0, 0.05, 0.03, 0.0192)), 0.7, 4),
        Hypothesis(frozenset(), 1.0, plan_grasp(top_face(0, 0, 0.05, 0.02, 0.0192)), 0.9, 7),
        Hypothesis(frozenset(), 1.0, plan_grasp(top_face(0, 0, 0.09, 0.08, 0.0192)), 0.0, 9),
    )
    b = Belief(
        belief.graph,
        belief.distribution,
        belief.hypotheses,
        belief.index,
        belief.most_likely,
        truth,
        0,
    )
    d = make_agent("oracle").decide(b)
    assert d.hypothesis == 1 and d.success == 0.9 and "7" in d.reason
    with pytest.raises(ValueError, match="segmentation"):
        make_agent("oracle").decide(belief)


def test_an_empty_scene_gives_stop_decisions(empty_belief):
    for name in ("best-object", "best-composition", "random", "oracle"):
        assert make_agent(name).decide(empty_belief).stop
    for name in ("best-object", "best-composition", "random"):  # the rules over patches say why
        assert make_agent(name).decide(empty_belief).reason == NO_PATCH


def test_registry_names_and_errors():
    assert {"best-object", "best-composition", "random", "oracle", "ppo"} <= set(available_agents())
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("no-such-agent")
    with pytest.raises(ValueError, match="path"):
        make_agent("ppo")


def test_temperature_scaling_of_pair_probabilities():
    from agents.planning import temper

    p = np.array([[1.0, 0.9, 0.5], [0.9, 1.0, 0.01], [0.5, 0.01, 1.0]])
    t = temper(p, 2.0)
    # sigmoid(logit(0.9) / 2) = 3 / (3 + 1) since logit(0.9) = log 9
    assert t[0, 1] == pytest.approx(0.75) and t[1, 0] == pytest.approx(0.75)
    assert t[0, 2] == pytest.approx(0.5)
    assert t[1, 2] == pytest.approx(1 / (1 + np.sqrt(99)))
    assert np.all(np.diag(t) == 1.0)
    assert temper(p, 1.0) is not None and np.array_equal(temper(p, 1.0), p)
    with pytest.raises(ValueError, match="temperature"):
        temper(p, 0.0)
