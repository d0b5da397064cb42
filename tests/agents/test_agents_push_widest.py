"""push-widest on hand-built beliefs: which hypothesis it pushes, where and how, and that it
grasps as best-grasp at the next decision."""

import numpy as np
import pytest
from agents_cases import belief_of, distribution_of, graph_of, top_face

from agents import make_agent
from agents.push_widest import PUSH_BELOW_TOP, PUSH_CLEARANCE, PUSH_LENGTH, widest_invalid
from brickpile.interface import in_v1_action_bounds

# Three 2x4 bricks (63.6 x 31.8 mm, 19.2 mm tall) side by side along y, centred at y = 0.05:
# merged they are 63.6 mm wide across a 95.4 mm long axis along y (too wide to grasp).
W, L, H = 0.0636, 0.0318, 0.0192


def _row_case(cy=0.05):
    faces = [top_face(0.0, cy + k * L, W, L, H) for k in (-1, 0, 1)]
    g = graph_of(faces, [[0, 1], [1, 2]])
    d = distribution_of(g, [([0, 0, 0], 0.7), ([0, 1, 2], 0.3)])
    return belief_of(g, d)


def test_widest_invalid_is_the_merged_row_with_its_long_axis():
    belief = _row_case()
    merged = [i for i, h in enumerate(belief.hypotheses) if h.segments == frozenset({0, 1, 2})]
    assert not belief.hypotheses[merged[0]].grasp.valid
    i, width, centre, axis, half = widest_invalid(belief)
    assert i == merged[0]
    assert width == pytest.approx(W, abs=1e-6)  # the faces' sample points span exactly W
    np.testing.assert_allclose(centre, [0.0, 0.05], atol=1e-6)
    # Long axis along y, toward the table's centre (the row sits at +y): -y.
    np.testing.assert_allclose(axis, [0.0, -1.0], atol=1e-6)
    assert half == pytest.approx(1.5 * L, abs=1e-6)


def test_push_widest_pushes_then_grasps_as_best_grasp():
    belief = _row_case()
    # Hand-made beliefs hold no depth image: the geometry utility (the seeing one needs it).
    agent = make_agent("push-widest", seed=0, utility="geometry")
    push = agent.decide(belief)
    assert push.primitive == "push" and push.segments == frozenset({0, 1, 2})
    act = push.action
    assert in_v1_action_bounds(act)
    # Start 20 mm beyond the row's +y end, travel -y, below its top.
    start_y = 0.05 + 1.5 * L + PUSH_CLEARANCE
    np.testing.assert_allclose(act[1:5], [0.0, start_y, H - PUSH_BELOW_TOP, -np.pi / 2], atol=1e-6)
    assert act[6] == PUSH_LENGTH
    grasp = agent.decide(belief)  # never twice in a row
    same = make_agent("best-grasp", seed=0, utility="geometry").decide(belief)
    assert grasp.primitive == same.primitive != "push"
    assert (grasp.action is None) == (same.action is None) and grasp.reason == same.reason
    if same.action is not None:
        np.testing.assert_array_equal(grasp.action, same.action)
    assert agent.decide(belief).primitive == "push"  # and again after best-grasp's turn


def test_push_widest_grasps_when_every_hypothesis_is_graspable():
    a = top_face(0.0, 0.0, W, L, H)  # one brick: closed across its 31.8 mm side
    g = graph_of([a], [])
    belief = belief_of(g, distribution_of(g, [([0], 1.0)]))
    assert widest_invalid(belief) is None
    agent = make_agent("push-widest", seed=0, utility="geometry")
    assert agent.decide(belief).primitive == "grasp"


def test_bad_push_length_is_refused():
    with pytest.raises(ValueError, match=r"length=0.2 must be in \(0, 0.10\]"):
        make_agent("push-widest", length=0.2)


def _observe(tracker, decision, reward):
    from agents.episode import Outcome

    tracker._awaiting, tracker._step = True, 1  # as after the belief of step 0
    tracker.observe(Outcome(0, decision, reward, False, False, {}, {}, 3, 0.0, 0.0))
    return tracker._failed


def test_the_tracker_takes_a_push_for_no_failed_grasp_and_reads_v1_grasps():
    from agents import BeliefTracker, Decision
    from brickpile.interface import grasp_v1, push_v1

    push = Decision.push("push-widest", push_v1(0.0, 0.1, 0.01, 0.5, 0.05))
    assert _observe(BeliefTracker(), push, 0.0) == []
    grasp = np.array([0.1, -0.05, 0.004, 0.3, 0.4])
    v1 = Decision("a", grasp_v1(grasp), 0, frozenset({1}), 1.0, 0.5, 0.5, "")
    (failed,) = _observe(BeliefTracker(), v1, 0.0)
    np.testing.assert_array_equal(failed, grasp[:4])
    v0 = Decision("a", grasp, 0, frozenset({1}), 1.0, 0.5, 0.5, "")
    (failed,) = _observe(BeliefTracker(), v0, 0.0)
    np.testing.assert_array_equal(failed, grasp[:4])
