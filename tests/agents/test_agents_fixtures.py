"""build_belief on a bin scene: the bin's walls are removed before perception."""

import numpy as np
import pytest

from agents import build_belief
from agents.belief import fixture_points, hypotheses_from, thin_points
from agents.utility import load_grasp_model
from envs import BrickPileEnv


@pytest.fixture(scope="module")
def bin_scene():
    env = BrickPileEnv(n_bricks=6, layout="bin")
    obs, info = env.reset(seed=2)
    env.close()
    return obs, info


@pytest.fixture(scope="module")
def bin_belief(bin_scene):
    return build_belief(*bin_scene, seed=0)


def _in_walls(points, fixtures, margin):
    d = points[:, None, :] - fixtures["centre"][None]
    return np.any(np.all(np.abs(d) <= 0.5 * fixtures["size"][None] + margin, axis=2), axis=1)


def test_fixture_pixels_are_the_walls_and_not_the_bricks(bin_scene):
    obs, info = bin_scene
    mask, points = fixture_points(obs["depth"], info)
    seg, depth = info["segmentation"], obs["depth"]
    assert points.shape == (mask.sum(), 3) and mask.sum() > 1000  # the walls are in view
    assert np.mean(mask[seg >= 0]) < 0.02  # bricks touching a wall lose at most a rim
    # Every valid wall-top pixel (not a brick, well above the table, near the walls) is caught.
    from perception import backproject

    cloud = backproject(depth, info["camera"])
    valid = np.isfinite(cloud[..., 2])
    wall = valid & (seg < 0) & (cloud[..., 2] > 0.01)
    wall &= _in_walls(np.nan_to_num(cloud).reshape(-1, 3), info["fixtures"], 0.0).reshape(seg.shape)
    assert wall.sum() > 500 and np.mean(mask[wall]) > 0.97
    assert fixture_points(depth, {**info, "fixtures": {"centre": np.zeros((0, 3))}})[0].sum() == 0


def test_build_belief_sees_no_wall_in_its_segments(bin_scene, bin_belief):
    obs, info = bin_scene
    belief = bin_belief
    pts = np.concatenate(belief.graph.points)
    assert len(pts) > 1000 and not _in_walls(pts, info["fixtures"], 0.0).any()
    assert belief.hypotheses  # the bricks are still there to decide on


def test_the_walls_are_obstacles_for_the_grasps(bin_scene, bin_belief):
    obs, info = bin_scene
    belief = bin_belief
    _, walls = fixture_points(obs["depth"], info)
    thin = thin_points(walls)
    assert 100 < len(thin) < len(walls) / 3
    # The same hypotheses planned without the walls: clearances only grow, some grasps near
    # the walls had fingers going into them.
    blind, _, _ = hypotheses_from(belief.graph, belief.distribution, load_grasp_model())
    seen = np.array([h.grasp.clearance for h in belief.hypotheses])
    free = np.array([h.grasp.clearance for h in blind])
    assert np.all(seen <= free + 1e-12) and np.any(seen < free - 1e-3)


def test_thin_points_keeps_one_point_per_cube():
    pts = np.array([[0.001, 0.001, 0.0], [0.002, 0.003, 0.004], [0.006, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(thin_points(pts), pts[[0, 2]])
