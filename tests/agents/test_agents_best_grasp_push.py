"""best-grasp-push on hand-built beliefs: which patches a push moves under each composition, the
exact value of a push, and the choice between pushing and grasping over the moves left; and
best-grasp-push-tracked, the same rule on a belief's tracked part."""

import dataclasses
from types import SimpleNamespace

import gymnasium
import numpy as np
import pytest
from agents_cases import belief_of, distribution_of, graph_of, top_face

from agents import BeliefPipeline, BeliefTracker, TrackedBelief, make_agent
from agents.best_grasp_push import push_candidates
from agents.episode import env_action
from agents.poses import pose_candidates
from agents.push_value import (
    Compositions,
    PushValuer,
    Scene,
    front_reach,
    move_classes,
    push_moves,
    short_of_walls,
)
from agents.tracker import episode_pipeline
from brickpile.interface import (
    V1_ACTION_SPACE_HIGH,
    V1_ACTION_SPACE_LOW,
    in_v1_action_bounds,
    push_v1,
)

W, L, H = 0.0636, 0.0318, 0.0192  # a 2x4 brick's top: 63.6 x 31.8 mm, 19.2 mm up


def _pair_case(along_x=False):
    """Two bricks touching, one edge: joined (0.6) or apart (0.4). Side by side along y, or
    end to end along x."""
    if along_x:
        faces = [top_face(0.0, 0.0, W, L, H), top_face(W, 0.0, W, L, H)]
    else:
        faces = [top_face(0.0, 0.0, W, L, H), top_face(0.0, L, W, L, H)]
    g = graph_of(faces, [[0, 1]])
    return belief_of(g, distribution_of(g, [([0, 0], 0.6), ([0, 1], 0.4)]))


# Push brick 1 (y in [L/2, 3L/2]) along +x from 2 cm beyond its edge, the fingers' corridor
# (+-28 mm) centred at y = 0.046 so that it covers y >= 0.018: brick 1, not brick 0 (y < L/2).
# The centre travels 12 mm below the top: the front meets the edge at x = -W/2 after
# 0.02 - front_reach(0.012) = 0.02 - 0.0112 m, and pushes it for the rest of the 0.10 m.
PUSH_B = push_v1(-W / 2 - 0.02, 0.046, H - 0.012, 0.0, 0.10)
D_B = 0.10 - (0.02 - 0.0112)


def _certainty_utility(whole):
    """U(o, a) = 1 for a pose planned on o when o is one patch, ``whole`` when o is more, 0
    otherwise: no geometry, so the value of a push is its certainty alone."""

    def utility(pairs):
        cands = pairs.candidates
        out = np.zeros(len(pairs))
        for q, (c, o) in enumerate(zip(pairs.candidate, pairs.hypothesis, strict=True)):
            source = cands.source[cands.pose[c]]
            segments = pairs.belief.hypotheses[o].segments
            if source == segments:
                out[q] = 1.0 if len(segments) == 1 else whole
        return out

    return utility


_source_utility = _certainty_utility(0.8)
"""The certainty utility: the two bricks as one worth 0.8."""


def _clear_utility(pairs):
    """U(o, a) = 1 for a valid pose on a single patch whose fingers clear every other point
    (the clearance attribute, ``RAW_NAMES[4]``, positive), 0 otherwise."""
    single = np.array([len(pairs.belief.hypotheses[o].segments) == 1 for o in pairs.hypothesis])
    return (single & pairs.valid & (pairs.raw[:, 4] > 0)).astype(np.float64)


def test_a_push_moves_the_object_it_meets_under_each_composition():
    belief = _pair_case()
    assert front_reach(0.012) == pytest.approx(0.0112)
    valuer = PushValuer(belief, pose_candidates(belief), _source_utility, 0.04)
    disp = push_moves(valuer.scene, valuer.comps, PUSH_B)
    # Compositions in label order: joined [0, 0] (both move), apart [0, 1] (brick 1 alone).
    np.testing.assert_array_equal(valuer.comps.labels, [[0, 0], [0, 1]])
    np.testing.assert_allclose(disp, [[D_B, D_B], [0.0, D_B]], atol=1e-12)
    assert [m.tolist() for m in move_classes(disp)] == [[0], [1]]
    # Started 1 mm inside brick 1's edge, the fingers would come down on it: blocked.
    inside = push_v1(-W / 2 + 0.001, 0.046, H - 0.012, 0.0, 0.10)
    assert push_moves(valuer.scene, valuer.comps, inside) is None
    # A push along the row from beyond brick 0 meets brick 0, which runs into brick 1: under
    # either composition both move by the same amount, so the push tells nothing.
    along = push_v1(0.0, -L / 2 - 0.02, H - 0.012, np.pi / 2, 0.05)
    disp = push_moves(valuer.scene, valuer.comps, along)
    np.testing.assert_allclose(disp, 0.05 - (0.02 - 0.0112), atol=1e-12)
    assert len(move_classes(disp)) == 1


@pytest.mark.parametrize(("upper_z", "moves"), [(2 * H, True), (H, False)])
def test_what_rests_on_a_pushed_brick_moves_with_it(upper_z, moves):
    # Brick 1 overlaps brick 0's edge by 1.8 mm across y, one brick higher (resting on it) or
    # level beside it. The corridor (y in [-0.043, 0.013]) meets brick 0 alone.
    faces = [top_face(0.0, 0.0, W, L, H), top_face(0.0, 0.03, W, L, upper_z)]
    g = graph_of(faces, [[0, 1]])
    belief = belief_of(g, distribution_of(g, [([0, 1], 1.0)]))
    valuer = PushValuer(belief, pose_candidates(belief), _source_utility, 0.04)
    disp = push_moves(
        valuer.scene, valuer.comps, push_v1(-W / 2 - 0.02, -0.015, H - 0.012, 0.0, 0.10)
    )
    np.testing.assert_allclose(disp, [[D_B, D_B if moves else 0.0]], atol=1e-12)


def test_a_push_toward_a_wall_stops_short_of_it():
    # A wall's inner face at x = 0.1, 4 cm tall: its highest points (h >= 30 mm above the
    # push's z) meet the front 22 mm ahead of the centre; stop 5 mm before that.
    u, v = np.meshgrid(np.linspace(-0.05, 0.05, 11), np.linspace(0.0, 0.04, 9))
    wall = np.c_[np.full(u.size, 0.1), u.ravel(), v.ravel()]
    none = np.zeros(0, np.int64)
    scene = Scene(np.zeros((0, 3)), none, wall, none, none, np.zeros((0, 2), np.int64))
    short = short_of_walls(scene, push_v1(0.0, 0.0, 0.007, 0.0, 0.10))
    assert short[6] == pytest.approx(0.1 - 0.022 - 0.005, abs=1e-12)
    np.testing.assert_array_equal(short[:6], push_v1(0.0, 0.0, 0.007, 0.0, 0.10)[:6])
    assert short_of_walls(scene, push_v1(0.0, 0.0, 0.007, 0.0, 0.05))[6] == 0.05  # clear
    assert short_of_walls(scene, push_v1(0.09, 0.0, 0.007, 0.0, 0.05)) is None
    assert short_of_walls(scene, push_v1(0.0, 0.0, 0.007, np.pi, 0.10))[6] == 0.10  # away


def test_a_brick_pushed_toward_a_wall_stops_short_of_it():
    # One brick (x in [-W/2, W/2]) pushed along +x for 0.05 m, the wall at x = 0.06: the
    # fingers would push it 0.05 - 0.0088 m, the wall lets it go 0.06 - W/2 - 0.005.
    u, v = np.meshgrid(np.linspace(-0.05, 0.05, 11), np.linspace(0.0, 0.04, 9))
    wall = np.c_[np.full(u.size, 0.06), u.ravel(), v.ravel()]
    brick = top_face(0.0, 0.0, W, L, H).astype(np.float64)
    none = np.zeros(0, np.int64)
    owner = np.zeros(len(brick), np.int64)
    scene = Scene(brick, owner, wall, none, none, np.zeros((0, 2), np.int64))
    one = Compositions(np.zeros((1, 1), np.int64), np.ones(1), np.zeros((1, 1), np.int64))
    push = push_v1(-W / 2 - 0.02, 0.0, H - 0.012, 0.0, 0.05)
    assert short_of_walls(scene, push)[6] == 0.05
    np.testing.assert_allclose(push_moves(scene, one, push), [[0.06 - W / 2 - 0.005]])
    free = Scene(brick, owner, wall[:0], none, none, np.zeros((0, 2), np.int64))
    np.testing.assert_allclose(push_moves(free, one, push), [[0.05 - 0.0088]])


def test_the_value_of_a_push_that_tells_the_compositions_apart():
    belief = _pair_case()
    valuer = PushValuer(belief, pose_candidates(belief), _source_utility, 0.04)
    # Now: the merged pose is worth 0.6 * 0.8 (its patch is the merged object's with 0.6),
    # a single brick's 0.4 * 1.
    assert np.max(valuer.eu) == pytest.approx(0.48, abs=1e-12)
    # After the push the camera says which composition holds: 0.6 * 0.8 + 0.4 * 1.
    v = valuer.value(PUSH_B)
    assert v.value == pytest.approx(0.88, abs=1e-12) and v.classes == 2
    # What one grasp could take, each object once: now 0.48 (joined: its one object; apart:
    # the better brick, 0.48 through the merged pose's patch); after, 0.6 * 0.8 + 0.4 * 1.
    assert v.gain == pytest.approx(0.88 - 0.48, abs=1e-12)
    # Two grasps: now 0.6 * 0.48 + 0.4 * (0.48 + 0.4); after 0.6 * 0.8 + 0.4 * (1 + 1).
    two = valuer.value(PUSH_B, horizon=2)
    assert two.gain == pytest.approx(1.28 - 0.64, abs=1e-12) and two.value == v.value
    assert v.moved == pytest.approx(0.6 * 2 + 0.4 * 1)
    assert v.travel == pytest.approx((0.6 * 2 + 0.4 * 1) * D_B, abs=1e-8)
    # A push that meets nothing is worth the best EU now.
    far = push_v1(0.2, 0.2, 0.01, 0.0, 0.05)
    assert valuer.value(far).value == pytest.approx(0.48, abs=1e-12)
    assert valuer.value(far, horizon=3).gain == pytest.approx(0.0, abs=1e-12)


def test_the_value_of_a_push_that_clears_the_fingers_way():
    belief = _pair_case()
    valuer = PushValuer(belief, pose_candidates(belief), _clear_utility, 0.04)
    # Touching, every pose's fingers run into the other brick: nothing is worth anything now.
    assert np.max(valuer.eu) == 0.0
    # Pushed 9 cm apart (the apart composition, 0.4), a single brick's fingers are clear; joined
    # (0.6) they move together and stay one object wider than the hand.
    v = valuer.value(PUSH_B, horizon=2)
    assert v.value == pytest.approx(0.4, abs=1e-12)
    assert v.gain == pytest.approx(0.4 * 2, abs=1e-12)  # both bricks, in the apart world


def test_a_push_that_frees_bricks_gains_them_on_its_geometry_and_nothing_on_what_it_tells():
    # Two bricks touching, certainly apart: each one's fingers run into the other (nothing is
    # worth anything now); pushed apart, both are clear: a gain of two bricks on the geometry
    # the push leaves. It tells nothing (one composition): with U as now, no gain.
    faces = [top_face(0.0, 0.0, W, L, H), top_face(0.0, L, W, L, H)]
    g = graph_of(faces, [[0, 1]])
    belief = belief_of(g, distribution_of(g, [([0, 1], 1.0)]))
    valuer = PushValuer(belief, pose_candidates(belief), _clear_utility, 0.04)
    moved = valuer.value(PUSH_B, horizon=2)
    told = valuer.value(PUSH_B, horizon=2, geometry=False)
    assert moved.gain == pytest.approx(2.0, abs=1e-12) and moved.after == moved.gain
    assert (told.after, told.gain, told.classes) == (0.0, 0.0, 1)
    # With retries (each brick worth 1 per move): two moves take both, one takes one.
    assert valuer.value(PUSH_B, horizon=1, retry=True).after == pytest.approx(1.0, abs=1e-12)


def test_with_retries_the_moves_count_not_the_objects():
    # Side by side, the certainty utility: joined (0.6) one object worth 0.48 now (its pose's
    # EU), apart (0.4) bricks worth 0.48 and 0.4. Moves spent best first, 1 / v each:
    # R_1 = 0.48; R_2 = 0.6 * 0.96 + 0.4 * 0.96; R_3 = 0.6 * 1 + 0.4 * (1 + (3 - 1 / 0.48) * 0.4).
    belief = _pair_case()
    valuer = PushValuer(belief, pose_candidates(belief), _source_utility, 0.04)
    r3 = 0.6 + 0.4 * (1 + (3 - 1 / 0.48) * 0.4)
    for horizon, now in ((1, 0.48), (2, 0.96), (3, r3)):
        assert valuer.now(horizon, retry=True) == pytest.approx(now, abs=1e-12)
    # After the push the outcome tells the compositions apart: joined 0.8, apart 1 and 1.
    # R_1 = 0.6 * 0.8 + 0.4 * 1; R_2 = 0.6 * 1 + 0.4 * 2. No geometry here: U as now, the same.
    for geometry in (True, False):
        for horizon, after in ((1, 0.88), (2, 1.4)):
            v = valuer.value(PUSH_B, horizon, geometry=geometry, retry=True)
            assert v.after == pytest.approx(after, abs=1e-12) and v.classes == 2
    # A floor of 0.85 drops every object now (0.48 at best) and the joined one after (0.8).
    floored = valuer.value(PUSH_B, horizon=1, floor=0.85, retry=True)
    assert valuer.now(1, floor=0.85, retry=True) == 0.0
    assert (floored.after, floored.gain) == pytest.approx((0.4, 0.4), abs=1e-12)


def test_what_a_number_of_moves_takes_with_retries():
    from agents.push_value import retry_take

    ranked = np.array([[1.0, 0.5, 0.25, 0.0], [0.9, 0.9, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    # Row 0: 1 move takes the first; 3 the second (2 moves at 0.5); 7 the third (4 at 0.25).
    expected = {1: [1.0, 0.9, 0.0], 2: [1.5, 1.8, 0.0], 4: [2.25, 2.0, 0.0], 7: [3.0, 2.0, 0.0]}
    for moves, take in expected.items():
        np.testing.assert_allclose(retry_take(ranked, moves), take, rtol=0, atol=1e-12)


_whole_or_single_utility = _certainty_utility(0.5)
"""The certainty utility with a poorer whole: more than one patch worth 0.5."""


@pytest.mark.parametrize(("max_moves", "net"), [(1, None), (2, -0.05), (3, 0.25)])
def test_it_pushes_when_what_it_tells_is_worth_more_than_the_grasp_it_displaces(max_moves, net):
    # Three bricks side by side: one object (0.7) or three (0.3). EU now: the whole's pose
    # 0.7 * 0.5 = 0.35 (a single's 0.3). Objects now: the whole 0.35; apart 0.35 (the middle,
    # under the whole's pose), 0.3, 0.3. With retries, h moves take: R_1 = 0.35,
    # R_2 = 0.7 * 0.7 + 0.3 * 0.7 = 0.7. A push across an end tells the two apart (the end
    # brick moves alone or with the rest): after it the whole is worth 0.5, each brick 1, so
    # R_1 = 0.7 * 0.5 + 0.3 * 1 = 0.65 and R_2 = 0.7 * 1 + 0.3 * 2 = 1.3. Gains 0.30 (m = 2)
    # and 0.60 (m = 3), against the grasp it displaces, 0.35.
    faces = [top_face(0.0, k * L, W, L, H) for k in range(3)]
    g = graph_of(faces, [[0, 1], [1, 2]])
    belief = belief_of(g, distribution_of(g, [([0, 0, 0], 0.7), ([0, 1, 2], 0.3)]))
    agent = make_agent("best-grasp-push", utility=_whole_or_single_utility, max_moves=max_moves)
    d = agent.decide(belief)
    if net is None:
        assert d.primitive == "grasp" and d.reason.endswith("no push: 1 move left")
        return
    gain, after = {2: (0.30, 0.65), 3: (0.60, 1.30)}[max_moves]
    assert (
        f"with {max_moves} moves left, the best push adds {gain:.3f} to what the next "
        f"{max_moves - 1} moves take ({after:.3f}; best EU 0.350 -> 0.650), less 0, less the "
        f"grasp it displaces 0.350: {net:+.3f}"
    ) in d.reason
    assert d.primitive == ("push" if net > 0 else "grasp")
    if d.primitive == "push":
        assert in_v1_action_bounds(d.action) and d.expected_utility == pytest.approx(0.65)
        assert d.n_candidates == len(pose_candidates(belief)) + len(push_candidates(belief))
        again = agent.decide(belief)  # never twice in a row while a grasp is worth making
        assert again.primitive == "grasp" and again.reason.endswith("no push: it pushed last")
    else:
        assert d.expected_utility == pytest.approx(0.35)


def test_when_best_grasp_would_stop_it_pushes_the_push_moving_most_if_none_gains():
    # Three bricks side by side, certainly one object wider than the hand: no grasp is worth
    # anything now or after any push (the belief sees nothing to tell apart), so stopping and
    # pushing are both worth 0 and it pushes the push predicted to move the scene the most.
    faces = [top_face(0.0, 0.05 + k * L, W, L, H) for k in (-1, 0, 1)]
    g = graph_of(faces, [[0, 1], [1, 2]])
    belief = belief_of(g, distribution_of(g, [([0, 0, 0], 1.0)]))
    assert make_agent("best-grasp", utility="geometry").decide(belief).stop
    agent = make_agent("best-grasp-push", utility="geometry", max_moves=4)
    d = agent.decide(belief)
    assert d.primitive == "push" and "best-grasp stops with 4 moves left" in d.reason
    cands = pose_candidates(belief)
    valuer = PushValuer(belief, cands, agent.utility, agent.pipeline.max_spread)
    values = [
        valuer.value(a, 3, floor=agent.min_value, retry=True) for _, a in push_candidates(belief)
    ]
    values = [v for v in values if v is not None]
    assert max(v.after for v in values) == 0.0
    most = max(values, key=lambda v: v.travel)
    assert most.travel > min(v.travel for v in values)  # not a tie itself
    assert d.action.tobytes() == most.action.tobytes()
    # After a push it may push again while best-grasp stops (each push leaves a new scene);
    # never with one move left, and not at all with a cost a push cannot earn back.
    assert agent.decide(belief).primitive == "push"
    assert agent.decide(belief).primitive == "push"
    assert agent.decide(belief).stop
    costly = make_agent("best-grasp-push", utility="geometry", max_moves=4, push_cost=0.5)
    assert costly.decide(belief).stop


@pytest.mark.parametrize(("max_moves", "primitive"), [(1, "grasp"), (2, "grasp"), (3, "push")])
def test_held_it_pushes_only_when_the_moves_left_make_it_worth_it(max_moves, primitive):
    # The first results/push rule. End to end along x; the certainty utility: EU now 0.48, a
    # push across either end tells the compositions apart (as side by side, below): it gains
    # 0.40 over one grasp after it, 0.64 over two. Push iff the gain beats the grasp now, 0.48:
    # m >= 3.
    belief = _pair_case(along_x=True)
    agent = make_agent("best-grasp-push-held", utility=_source_utility, max_moves=max_moves)
    d = agent.decide(belief)
    assert d.primitive == primitive
    if primitive == "push":
        assert in_v1_action_bounds(d.action) and d.expected_utility == pytest.approx(0.88)
        assert "gains 0.640 over the next 2 grasps (best EU 0.480 -> 0.880)" in d.reason
        assert d.reason.endswith("less the grasp now 0.480: +0.160")
        assert d.n_candidates == len(pose_candidates(belief)) + len(push_candidates(belief))
        assert agent.decide(belief).primitive == "grasp"  # never twice in a row
    else:
        assert d.expected_utility == pytest.approx(0.48)


def _row_case():
    # Three bricks side by side along y (push-widest's case): merged (0.7) no grasp is clear.
    faces = [top_face(0.0, 0.05 + k * L, W, L, H) for k in (-1, 0, 1)]
    g = graph_of(faces, [[0, 1], [1, 2]])
    return belief_of(g, distribution_of(g, [([0, 0, 0], 0.7), ([0, 1, 2], 0.3)]))


def test_it_pushes_when_a_merged_hypothesis_blocks_every_grasp():
    belief = _row_case()
    agent = make_agent("best-grasp-push", utility="geometry", max_moves=6)
    best_grasp = make_agent("best-grasp", utility="geometry").decide(belief)
    assert best_grasp.stop  # every grasp's EU below min_value
    d = agent.decide(belief)
    assert d.primitive == "push" and in_v1_action_bounds(d.action)
    assert d.reason.startswith("push hypothesis") and d.n_candidates > 0
    # Across the row at one end: brick 0 or 2 alone moves under the split composition.
    assert abs(np.cos(d.action[4])) == pytest.approx(1.0)
    assert d.expected_utility > 6 / 5 * best_grasp.expected_utility


def test_it_grasps_when_a_grasp_is_certain():
    # Two bricks 10 cm apart, each certain: best-grasp's grasp, no push to value.
    faces = [top_face(-0.05, 0.0, W, L, H), top_face(0.05, 0.0, W, L, H)]
    g = graph_of(faces, [])
    belief = belief_of(g, distribution_of(g, [([0, 1], 1.0)]))
    assert push_candidates(belief) == []
    d = make_agent("best-grasp-push", utility="geometry").decide(belief)
    same = make_agent("best-grasp", utility="geometry").decide(belief)
    assert d.primitive == "grasp" and d.agent == "best-grasp-push"
    np.testing.assert_array_equal(d.action, same.action)
    assert d.reason.startswith(same.reason) and d.n_candidates == same.n_candidates


def test_it_decides_the_same_twice():
    belief = _row_case()
    a = make_agent("best-grasp-push", utility="geometry", seed=3).decide(belief)
    b = make_agent("best-grasp-push", utility="geometry", seed=3).decide(belief)
    np.testing.assert_array_equal(a.action, b.action)
    assert dataclasses.replace(a, action=None) == dataclasses.replace(b, action=None)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_moves": 0}, "max_moves=0 must be an integer"),
        ({"max_moves": -2}, "max_moves=-2"),
        ({"max_moves": 2.5}, "max_moves=2.5"),
        ({"max_moves": True}, "max_moves=True"),
        ({"push_cost": -0.1}, "push_cost=-0.1 must be a number"),
        ({"push_cost": float("nan")}, "push_cost=nan"),
        ({"lengths": (0.05, 0.2)}, "lengths entry=0.2"),
        ({"lengths": (float("nan"),)}, "lengths entry=nan"),
        ({"lengths": ()}, "lengths is empty"),
        ({"max_targets": -1}, "max_targets=-1"),
    ],
)
def test_bad_arguments_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_agent("best-grasp-push", utility="geometry", **kwargs)


def test_make_agent_passes_the_budget_only_to_an_agent_that_names_it():
    assert make_agent("best-grasp-push", utility="geometry", max_moves=12).max_moves == 12
    assert make_agent("best-grasp-push", utility="geometry").max_moves == 6
    # push-widest takes **kwargs on to BestGrasp, which has no budget: not passed.
    assert make_agent("push-widest", utility="geometry", max_moves=12).name == "push-widest"


def test_what_a_run_records_of_it():
    record = make_agent("best-grasp-push", utility="geometry", max_moves=12).describe()
    assert record["kind"] == "agents.best_grasp_push:BestGraspPush"
    assert (record["max_moves"], record["push_cost"], record["max_targets"]) == (12, 0.0, 4)
    assert record["lengths"] == [0.05, 0.10] and record["min_value"] == 0.1
    assert record["valuation"] == "sequence"
    held = make_agent("best-grasp-push-held", utility="geometry", max_moves=12).describe()
    assert held["kind"] == "agents.best_grasp_push:BestGraspPushHeld"
    assert held["valuation"] == "held"
    with pytest.raises(ValueError, match="valuation='held'"):
        make_agent("best-grasp-push-held", valuation="sequence")
    with pytest.raises(ValueError, match="valuation='kept' must be one of sequence, held"):
        make_agent("best-grasp-push", valuation="kept")


def test_the_held_rule_records_what_the_first_push_sets_recorded():
    # best-grasp-push with valuation="held" is the rule those sets ran: its record is theirs.
    import json
    from pathlib import Path

    from agents import describe_agent

    shipped = Path(__file__).parents[2] / "results" / "push" / "default-m12" / "agents.json"
    record = json.loads(shipped.read_text())["agents"]["best-grasp-push"]
    agent = make_agent("best-grasp-push", max_moves=12, valuation="held")
    assert describe_agent(agent, "best-grasp-push") == record


def test_the_value_now_is_best_grasps_eu():
    from agents.poses import GeometryPoseUtility, pose_values

    belief = _row_case()
    cands = pose_candidates(belief)
    valuer = PushValuer(belief, cands, GeometryPoseUtility(), 0.04)
    np.testing.assert_allclose(
        valuer.eu, pose_values(belief, cands, GeometryPoseUtility()), rtol=0, atol=1e-12
    )


# best-grasp-push-tracked: the same rule on belief.tracked (agents.tracked_rules).
V1_SPACE = gymnasium.spaces.Box(V1_ACTION_SPACE_LOW, V1_ACTION_SPACE_HIGH, dtype=np.float64)


def _apart_case():
    # Two bricks 10 cm apart, each certain: best-grasp-push grasps (test_it_grasps_when_...).
    faces = [top_face(-0.05, 0.0, W, L, H), top_face(0.05, 0.0, W, L, H)]
    g = graph_of(faces, [])
    return belief_of(g, distribution_of(g, [([0, 1], 1.0)]))


def _with_tracked(frame_part, tracked_part):
    """A tracker's belief by hand: ``frame_part``'s own fields, ``tracked_part`` as tracked."""
    own = {f.name: getattr(frame_part, f.name) for f in dataclasses.fields(frame_part)}
    return TrackedBelief(**own, tracked=tracked_part)


def _same_decision(a, b):
    """Everything of two decisions but the agent's name (and the action compared bit for bit)."""
    assert a.action.tobytes() == b.action.tobytes()
    assert dataclasses.replace(a, agent="", action=None) == dataclasses.replace(
        b, agent="", action=None
    )


@pytest.mark.parametrize(("frame_part", "tracked_part"), [(_apart_case, _row_case),
                                                          (_row_case, _apart_case)])  # fmt: skip
def test_the_tracked_agent_decides_on_the_tracked_part(frame_part, tracked_part):
    # The frame's part grasps where the tracked part pushes, and the reverse: the tracked agent
    # decides as best-grasp-push does on the tracked part alone, best-grasp-push on the frame's.
    frame_b, tracked_b = frame_part(), tracked_part()
    belief = _with_tracked(frame_b, tracked_b)
    agent = make_agent("best-grasp-push-tracked", utility="geometry", max_moves=6)
    d = agent.decide(belief)
    assert d.agent == "best-grasp-push-tracked"
    _same_decision(d, make_agent("best-grasp-push", utility="geometry").decide(tracked_b))
    untracked = make_agent("best-grasp-push", utility="geometry").decide(belief)
    _same_decision(untracked, make_agent("best-grasp-push", utility="geometry").decide(frame_b))
    assert d.primitive != untracked.primitive
    assert d.primitive == ("push" if tracked_part is _row_case else "grasp")


def test_the_tracked_agent_keeps_the_budget_and_never_pushes_twice_in_a_row():
    faces = [top_face(0.0, k * L, W, L, H) for k in range(3)]
    g = graph_of(faces, [[0, 1], [1, 2]])
    row = belief_of(g, distribution_of(g, [([0, 0, 0], 0.7), ([0, 1, 2], 0.3)]))
    belief = _with_tracked(_apart_case(), row)
    agent = make_agent("best-grasp-push-tracked", utility=_whole_or_single_utility, max_moves=3)
    assert (agent.max_moves, agent.tracked, agent.pushes) == (3, True, True)
    first, second, third = (agent.decide(belief) for _ in range(3))
    assert first.primitive == "push" and "with 3 moves left" in first.reason
    assert second.primitive != "push" and second.reason.endswith("no push: it pushed last")
    # The last move: never a push.
    assert third.primitive != "push" and third.reason.endswith("no push: 1 move left")


def test_the_tracked_agent_refuses_a_belief_without_a_tracked_part():
    agent = make_agent("best-grasp-push-tracked", utility="geometry")
    for plain in (_row_case(), _with_tracked(_row_case(), None)):
        with pytest.raises(ValueError, match="best-grasp-push-tracked decides on the tracked"):
            agent.decide(plain)
    assert agent._decisions == 0  # a refused belief spends no move


def test_the_tracked_agents_actions_lie_in_v1s_space_and_repeat():
    # The push on the row, the grasp on the lone bricks, each as the env is sent it.
    env = SimpleNamespace(action_space=V1_SPACE)
    for tracked_part in (_row_case, _apart_case):
        runs = [
            make_agent("best-grasp-push-tracked", utility="geometry", seed=3).decide(
                _with_tracked(_apart_case(), tracked_part())
            )
            for _ in range(2)
        ]
        _same_decision(*runs)
        assert V1_SPACE.contains(env_action(env, runs[0].action))
    record = make_agent("best-grasp-push-tracked", utility="geometry", max_moves=12).describe()
    assert record["kind"] == "agents.tracked_rules:BestGraspPushTracked"
    assert record["max_moves"] == 12 and record["lengths"] == [0.05, 0.10]


def test_episode_pipeline_tracks_for_the_tracked_agent_beside_single_frame_ones():
    pipe = BeliefPipeline()
    tracked = make_agent("best-grasp-push-tracked", utility="geometry")
    mixed = episode_pipeline(pipe, [tracked, make_agent("best-grasp-push", utility="geometry")])
    assert isinstance(mixed, BeliefTracker) and mixed.single_frame is True
    assert episode_pipeline(pipe, [tracked]).single_frame is False
