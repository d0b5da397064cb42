"""The grasp planner on synthetic point clouds of known boxes."""

import numpy as np
import pytest

from agents.grasp import FEATURE_NAMES, MAX_SPREAD, plan_grasp, plan_grasps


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


def test_low_objects_are_grasped_no_lower_than_the_safe_height():
    pts = box_corners_top((0, 0), (0.03, 0.02), 0.0, 0.010)
    g = plan_grasp(pts)
    assert g.action[2] == pytest.approx(0.004)


def test_obstruction_measures_neighbours_in_the_finger_zones():
    brick = box_corners_top((0, 0), (0.0636, 0.0318), 0.0, 0.0192)
    # A taller neighbour right beside the long side: in the way of a finger closing along y.
    tall = box_corners_top((0, 0.0318), (0.0318, 0.0318), 0.0, 0.0384)
    far = box_corners_top((0.3, 0.3), (0.0318, 0.0318), 0.0, 0.0384)
    g_blocked = plan_grasp(brick, others=tall)
    g_free = plan_grasp(brick, others=far)
    assert g_free.obstruction == 0.0
    # fingertips at z - 2 mm = 0.0192 - 0.015 - 0.002; the neighbour's top is 0.0384.
    assert g_blocked.obstruction == pytest.approx(0.0384 - (0.0192 - 0.015 - 0.002))


def test_plan_grasps_unions_segments_and_checks_ids():
    a = box_corners_top((0.0, 0.0), (0.0318, 0.0318), 0.0, 0.0192)
    b = box_corners_top((0.0318, 0.0), (0.0318, 0.0318), 0.0, 0.0192)
    both, only_a = plan_grasps([a, b], [frozenset({0, 1}), frozenset({0})])
    assert both.length == pytest.approx(0.0636, abs=1e-4)
    assert both.spread == pytest.approx(0.0318, abs=1e-4)
    assert only_a.spread == pytest.approx(0.0318, abs=1e-4)
    # A square brick: of the two closing directions, the planner keeps the one whose finger
    # zones are clear of the neighbour at +x, i.e. it closes along y.
    assert only_a.obstruction == 0.0
    assert yaw_close(only_a.action[3], np.pi / 2) < 1e-3
    blocked_both = plan_grasp(
        a,
        others=np.r_[
            b, b - [0.0636, 0, 0], box_corners_top((0, 0.0318), (0.0318, 0.0318), 0, 0.0192)
        ],
    )
    assert blocked_both.obstruction > 0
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
