"""The grasp planner on synthetic point clouds of known boxes."""

import numpy as np
import pytest

from agents.grasp import (
    FEATURE_NAMES,
    FIXTURE_MARGIN,
    MAX_SPREAD,
    plan_grasp,
    plan_grasps,
)
from agents.hand import CLEARANCE_CAP, finger_sweep


def box_top(centre, size, yaw, height, n=1500, seed=0):
    """Points on the top face of a box of footprint ``size`` rotated by ``yaw``."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-size[0] / 2, size[0] / 2, n)
    v = rng.uniform(-size[1] / 2, size[1] / 2, n)
    c, s = np.cos(yaw), np.sin(yaw)
    x = centre[0] + c * u - s * v
    y = centre[1] + s * u + c * v
    return np.c_[x, y, np.full(n, height)]


def box_corners_top(centre, size, yaw, height):
    """A dense grid including the exact corners: the footprint is then exact."""
    u, v = np.meshgrid(
        np.linspace(-size[0] / 2, size[0] / 2, 25), np.linspace(-size[1] / 2, size[1] / 2, 13)
    )
    u, v = u.ravel(), v.ravel()
    c, s = np.cos(yaw), np.sin(yaw)
    return np.c_[centre[0] + c * u - s * v, centre[1] + s * u + c * v, np.full(u.size, height)]


def yaw_close(a, b):
    """Angle difference modulo pi (yaw and yaw + pi are the same grasp)."""
    d = (a - b + np.pi / 2) % np.pi - np.pi / 2
    return abs(d)


@pytest.mark.parametrize("yaw_deg", [0, 17, 30, 45, 60, 90, 123, 170])
def test_2x4_brick_grasp_closes_across_the_narrow_side(yaw_deg):
    yaw = np.deg2rad(yaw_deg)
    pts = box_corners_top((0.12, -0.07), (0.0636, 0.0318), yaw, 0.0192)
    g = plan_grasp(pts)
    assert g.action[:2] == pytest.approx([0.12, -0.07], abs=1e-4)
    assert g.spread == pytest.approx(0.0318, abs=1e-4)
    assert g.length == pytest.approx(0.0636, abs=1e-4)
    # The fingers close along the box's short side, perpendicular to its long axis.
    assert yaw_close(g.action[3], yaw + np.pi / 2) < 1e-3
    assert -np.pi / 2 <= g.action[3] < np.pi / 2
    assert g.top == pytest.approx(0.0192)
    assert g.action[2] == pytest.approx(0.0192 - 0.015)
    assert g.valid


def test_random_points_give_the_footprint_within_sampling_error():
    pts = box_top((0.0, 0.05), (0.0636, 0.0318), 0.4, 0.0384, n=3000)
    g = plan_grasp(pts)
    assert g.spread == pytest.approx(0.0318, abs=1.5e-3)
    assert yaw_close(g.action[3], 0.4 + np.pi / 2) < 0.05
    assert g.action[2] == pytest.approx(0.0384 - 0.015)


def test_too_wide_hypothesis_is_invalid_and_threshold_is_configurable():
    # Two 2x2 bricks side by side merged into one hypothesis: 63.6 x 31.8 is fine (spread 31.8),
    # but two 2x4 bricks side by side are 63.6 x 63.6: spread 63.6 mm > 4 cm.
    pts = box_corners_top((0, 0), (0.0636, 0.0636), 0.0, 0.0192)
    g = plan_grasp(pts)
    assert g.spread == pytest.approx(0.0636, abs=1e-4)
    assert not g.valid
    assert plan_grasp(pts, max_spread=0.07).valid
    assert MAX_SPREAD == 0.04


def test_a_leaning_brick_is_grasped_low_on_its_visible_span():
    # The sloping top face of a brick leaning at 45 degrees: 15 mm below its top would pinch its
    # upper edge; the grasp goes to 35% of the visible span above its lowest points instead.
    u, v = np.meshgrid(np.linspace(0, 0.045, 30), np.linspace(-0.016, 0.016, 12))
    pts = np.c_[u.ravel(), v.ravel(), 0.015 + u.ravel()]
    g = plan_grasp(pts)
    top, bottom = np.percentile(pts[:, 2], [95, 5])
    assert g.action[2] == pytest.approx(bottom + 0.35 * (top - bottom))
    assert g.action[2] < top - 0.015


def test_low_objects_are_grasped_no_lower_than_the_safe_height():
    pts = box_corners_top((0, 0), (0.03, 0.02), 0.0, 0.010)
    g = plan_grasp(pts)
    assert g.action[2] == pytest.approx(0.004)


def post(x, y, width=0.01, height=0.04):
    """A thin tall obstacle (its top face) standing at (x, y)."""
    return box_corners_top((x, y), (width, width), 0.0, height)


# A 2x4 brick lying with its long side along y: the fingers close along x (spread 31.8 mm), and
# closing along y is not allowed (63.6 mm > 4 cm). Finger 1 comes down alone near y = 0 on one
# side, fingers 2 and 3 at y = +-17..34 mm on the other, so a thin post on the centre line is
# missed by fingers 2 and 3 but hit by finger 1, and a post at y = 32 mm the other way round.
BRICK = box_corners_top((0.0, 0.0), (0.0318, 0.0636), 0.0, 0.0192)


@pytest.mark.parametrize("opening", [0.15, 0.8])
def test_hand_orientation_puts_finger_1_on_the_free_side(opening):
    alone = plan_grasp(BRICK, opening=opening)
    assert alone.action[3] == pytest.approx(0.0) and alone.opening == opening
    assert alone.clearance == CLEARANCE_CAP and alone.self_clearance > 0
    keep = plan_grasp(BRICK, others=np.r_[post(-0.06, 0.0), post(0.06, 0.032)], opening=opening)
    flip = plan_grasp(BRICK, others=np.r_[post(0.06, 0.0), post(-0.06, 0.032)], opening=opening)
    assert keep.action[3] == pytest.approx(0.0)  # finger 1 on +x, away from the centre post
    assert abs(flip.action[3]) == pytest.approx(np.pi)  # finger 1 on -x
    assert keep.clearance > 0.005 and flip.clearance > 0.005 and keep.obstruction == 0.0
    # The orientation not chosen brings a finger much nearer a post (into it when fully open).
    flipped = np.r_[flip.action[:3], 0.0]
    others = np.r_[post(0.06, 0.0), post(-0.06, 0.032)]
    other = finger_sweep(opening).min_clearance(others, flipped, flip.spread)
    assert other < flip.clearance - 0.005 and (other < 0 or opening > 0.15)
    np.testing.assert_array_equal(keep.command, np.r_[keep.action, opening])


def test_neighbour_blocking_one_closing_direction_makes_the_planner_close_along_the_other():
    # A square 2x2 brick with taller bricks touching it on both x sides: closing along x puts
    # fingers on them; closing along y (also within 4 cm) is clear.
    square = box_corners_top((0.0, 0.0), (0.0318, 0.0318), 0.0, 0.0192)
    sides = np.r_[
        box_corners_top((0.0318, 0), (0.0318, 0.0318), 0, 0.0384),
        box_corners_top((-0.0318, 0), (0.0318, 0.0318), 0, 0.0384),
    ]
    free = plan_grasp(square)
    g = plan_grasp(square, others=sides)
    assert yaw_close(free.action[3], 0.0) < 1e-3 or yaw_close(free.action[3], np.pi / 2) < 1e-3
    assert yaw_close(g.action[3], np.pi / 2) < 1e-3
    assert g.clearance > 0 and g.valid
    # The same blocks given as extra obstacles (e.g. fixtures) act the same way.
    assert yaw_close(plan_grasp(square, obstacles=sides).action[3], np.pi / 2) < 1e-3
    # Blocked both ways: the grasp stays valid (the paper's rule) but reports the obstruction.
    ring = np.r_[sides, box_corners_top((0, 0.0318), (0.0318, 0.0318), 0, 0.0384)]
    ring = np.r_[ring, box_corners_top((0, -0.0318), (0.0318, 0.0318), 0, 0.0384)]
    boxed = plan_grasp(square, others=ring)
    assert boxed.valid and boxed.clearance < 0 and boxed.obstruction == -boxed.clearance


def test_plan_grasps_unions_segments_and_checks_ids():
    a = box_corners_top((0.0, 0.0), (0.0318, 0.0318), 0.0, 0.0192)
    b = box_corners_top((0.0318, 0.0), (0.0318, 0.0318), 0.0, 0.0192)
    both, only_a = plan_grasps([a, b], [frozenset({0, 1}), frozenset({0})])
    assert both.length == pytest.approx(0.0636, abs=1e-4)
    assert both.spread == pytest.approx(0.0318, abs=1e-4)
    assert only_a.spread == pytest.approx(0.0318, abs=1e-4)
    # Closing along x would bring a finger onto the neighbour at +x: the planner closes along y.
    assert only_a.clearance > 0
    assert yaw_close(only_a.action[3], np.pi / 2) < 1e-3
    with pytest.raises(ValueError, match="outside"):
        plan_grasps([a, b], [frozenset({2})])


def test_features_have_the_documented_order():
    g = plan_grasp(box_corners_top((0, 0), (0.0636, 0.0318), 0.0, 0.0192))
    f = g.features()
    assert f.shape == (len(FEATURE_NAMES),)
    assert f[FEATURE_NAMES.index("spread")] == pytest.approx(g.spread)
    assert f[FEATURE_NAMES.index("log_points")] == pytest.approx(np.log1p(g.n_points))


@pytest.mark.parametrize("bad", [np.zeros((5, 2)), np.array([[0, 0, np.nan]] * 5)])
def test_bad_points_raise_value_error(bad):
    with pytest.raises(ValueError):
        plan_grasp(bad)


def test_degenerate_hypotheses_are_invalid_not_errors():
    assert not plan_grasp(np.zeros((0, 3))).valid
    assert not plan_grasp(np.ones((2, 3))).valid


def test_planner_pre_closes_the_fingers_when_open_ones_would_land_on_neighbours():
    # Posts 65-75 mm either side of the 2x4 brick's closing line: open fingertips (reaching 97 mm
    # beside the grasp centre) and half-closed ones (76 mm at 0.5 rad) come down on them,
    # fingers pre-closed to 0.8 rad (54 mm) pass inside them.
    posts = np.r_[post(0.07, 0.0), post(-0.07, 0.0), post(0.07, 0.03), post(-0.07, 0.03)]
    g = plan_grasp(BRICK, others=posts)
    assert g.opening == 0.8 and g.clearance > 0 and g.self_clearance > 0 and g.valid
    np.testing.assert_array_equal(g.command, np.r_[g.action, 0.8])
    for fixed in (0.15, 0.5):
        assert plan_grasp(BRICK, others=posts, opening=fixed).clearance < 0
    # Alone, the fully open hand keeps the most room around the brick itself and is kept.
    assert plan_grasp(BRICK).opening == 0.15
    assert plan_grasp(BRICK, others=posts, opening=(0.15, 0.8)).opening == 0.8


def test_planner_openings_are_checked():
    with pytest.raises(ValueError, match=r"opening=1.2 is outside \[0.15, 1.0\]"):
        plan_grasp(BRICK, opening=1.2)
    with pytest.raises(ValueError, match="non-empty"):
        plan_grasp(BRICK, opening=())


def test_grasps_outside_the_action_bounds_are_not_valid():
    # BrickPile-v0 accepts x, y in [-0.3, 0.3]: a brick whose centre lies beyond cannot be sent.
    inside = plan_grasp(BRICK + [0.29, 0.0, 0.0])
    outside = plan_grasp(BRICK + [0.0, -0.31, 0.0])
    assert inside.valid and inside.in_bounds
    assert not outside.valid and not outside.in_bounds and outside.spread <= MAX_SPREAD


def test_fingers_into_a_fixture_make_the_grasp_invalid_a_movable_neighbour_does_not():
    # Walls 4 cm high, 1 cm from both long sides of the 2x4 brick (closing along y is not
    # allowed): every finger path goes into one of them.
    walls = np.r_[
        box_corners_top((0.031, 0.0), (0.01, 0.1), 0.0, 0.04),
        box_corners_top((-0.031, 0.0), (0.01, 0.1), 0.0, 0.04),
    ]
    walled = plan_grasp(BRICK, obstacles=walls)
    assert not walled.valid and walled.fixture_clearance < FIXTURE_MARGIN
    crowded = plan_grasp(BRICK, others=walls)
    assert crowded.valid and crowded.clearance < 0 and crowded.fixture_clearance == CLEARANCE_CAP
    # Walls 49-74 mm beyond the brick's sides: open fingers would land on them, fingers
    # pre-closed to 0.8 rad pass inside.
    far = walls * [2.5, 1.0, 1.0]
    assert plan_grasp(BRICK, obstacles=far, opening=0.15).valid is False
    spaced = plan_grasp(BRICK, obstacles=far)
    assert spaced.valid and spaced.opening == 0.8 and spaced.fixture_clearance > 0


def test_blocking_attributes_tell_landing_on_a_neighbour_from_pushing_one_while_closing():
    # The 2x4 brick's grasp centre is 4.2 mm above the table (19.2 mm top - 15 mm).
    alone = plan_grasp(BRICK, opening=0.15)
    assert (alone.landing, alone.blocked, alone.blocked_height) == (CLEARANCE_CAP, 0, 0.0)
    # Low rails 40 mm either side, 6 mm high: the open fingers come down above them (their tips
    # are 28 mm above the centre) and sweep through them while closing.
    rail = np.c_[np.full(41, 0.04), np.linspace(-0.04, 0.04, 41), np.full(41, 0.006)]
    low = plan_grasp(BRICK, others=np.r_[rail, rail * [-1, 1, 1]], opening=0.15)
    assert low.clearance < 0 and low.landing == CLEARANCE_CAP
    assert 0 < low.blocked < 82 and low.blocked_height == pytest.approx(0.006 - 0.0042)
    # Slabs 45 mm high under the open fingertips (80-100 mm out): the fingers land on them.
    slab = np.r_[
        box_corners_top((0.09, 0), (0.02, 0.08), 0, 0.045),
        box_corners_top((-0.09, 0), (0.02, 0.08), 0, 0.045),
    ]
    high = plan_grasp(BRICK, others=slab, opening=0.15)
    assert high.landing < 0 and high.clearance <= high.landing
    assert high.blocked > 0 and high.blocked_height == pytest.approx(0.045 - 0.0042)
    raw = high.raw()[-5:].tolist()
    assert raw == [high.landing, high.blocked, high.blocked_height, 0.15, high.turn]


def test_a_turned_hand_passes_posts_that_every_straight_grasp_would_hit():
    # Posts 45 mm out from the 2x4 brick's sides, 30 mm along it, on opposite corners: in either
    # hand orientation fingers 2 and 3 (spread across the closing line) come down on one of
    # them, with any opening. Turned by -0.4 rad the hand's fingers pass beside both.
    posts = np.r_[post(0.045, 0.03), post(-0.045, -0.03)]
    straight = plan_grasp(BRICK, others=posts, turns=())
    assert straight.clearance < -0.005 and straight.turn == 0.0
    g = plan_grasp(BRICK, others=posts)
    assert g.turn == -0.4 and g.clearance > 0.003 and g.valid
    assert yaw_close(g.action[3], -0.4) < 1e-9 and g.spread == pytest.approx(0.0318, abs=1e-4)
    assert g.clearance == finger_sweep(g.opening).min_clearance(posts, g.action, g.spread)
    # The mirror image turns the other way; a clear brick is grasped straight.
    mirrored = plan_grasp(BRICK, others=posts * [1, -1, 1])
    assert mirrored.turn == 0.4 and mirrored.clearance == pytest.approx(g.clearance, abs=0.002)
    assert plan_grasp(BRICK).turn == 0.0
    f = g.features()
    assert f[FEATURE_NAMES.index("turn")] == 0.4
    assert f[FEATURE_NAMES.index("turn_x_length")] == pytest.approx(0.4 * 0.0636, abs=1e-5)
    with pytest.raises(ValueError, match=r"turn=1.0 is outside \[-pi/4, pi/4\]"):
        plan_grasp(BRICK, turns=(1.0,))
