"""build_belief on a bin scene: the bin's walls are removed before perception."""

import numpy as np
import pytest

from agents import build_belief
from agents.fixtures import fixture_points, fixture_surface
from agents.grasp import FIXTURE_MARGIN
from agents.hand import CLEARANCE_CAP
from agents.planning import hypotheses_from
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
    _, seen_walls = fixture_points(obs["depth"], info)
    surface = fixture_surface(info["fixtures"])
    # The planner's wall points lie on the walls and cover every wall pixel the camera sees
    # (to within the sampling and the sensor's noise).
    assert _in_walls(surface, info["fixtures"], 1e-9).all()
    from scipy.spatial import cKDTree

    gap, _ = cKDTree(surface).query(seen_walls[_in_walls(seen_walls, info["fixtures"], 0.0)])
    assert np.percentile(gap, 99) < 0.004
    # Every grasp the agents may send keeps its fingers out of the walls.
    for h in belief.hypotheses:
        assert not h.grasp.valid or h.grasp.fixture_clearance >= FIXTURE_MARGIN
    # The same hypotheses planned without the walls: some grasps near the walls change (another
    # closing line, orientation or opening) or lose validity, and none gains it.
    blind, _, _ = hypotheses_from(belief.graph, belief.distribution, load_grasp_model())
    assert all(h.grasp.fixture_clearance == CLEARANCE_CAP for h in blind)
    changed = [
        not np.array_equal(a.grasp.command, b.grasp.command) or a.grasp.valid != b.grasp.valid
        for a, b in zip(belief.hypotheses, blind, strict=True)
    ]
    assert any(changed)
    pairs = zip(belief.hypotheses, blind, strict=True)
    assert not any(a.grasp.valid and not b.grasp.valid for a, b in pairs)


def test_fixture_surface_samples_the_top_and_sides_of_each_box():
    # A 1 cm cube sampled every 5 mm: 27 grid points, of which the centre and the bottom centre
    # are on neither the top nor a side.
    cube = {"centre": np.array([[0.1, 0.0, 0.005]]), "size": np.full((1, 3), 0.01), "yaw": [0.0]}
    pts = fixture_surface(cube, spacing=0.005)
    assert len(pts) == 25
    assert not np.any(np.all(np.isclose(pts, [0.1, 0.0, 0.005]), axis=1))
    assert not np.any(np.all(np.isclose(pts, [0.1, 0.0, 0.0]), axis=1))
    # A wall 4 cm x 1 cm turned by 90 degrees lies along y.
    wall = {"centre": np.zeros((1, 3)), "size": np.array([[0.04, 0.01, 0.02]]), "yaw": [np.pi / 2]}
    pts = fixture_surface(wall, spacing=0.005)
    np.testing.assert_allclose(pts.min(axis=0), [-0.005, -0.02, -0.01], atol=1e-12)
    np.testing.assert_allclose(pts.max(axis=0), [0.005, 0.02, 0.01], atol=1e-12)
    assert fixture_surface(None).shape == (0, 3)
    with pytest.raises(ValueError, match="spacing must be positive"):
        fixture_surface(cube, spacing=0.0)
