"""BrickPile-v0 registration, reset observations, ground truth and settled piles."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import envs  # noqa: F401  (registers BrickPile-v0)
from envs import BrickPileEnv
from envs.pile import object_speeds


@pytest.fixture(scope="module")
def env():
    e = gym.make("BrickPile-v0")
    yield e
    e.close()


def test_make_both_ids_and_the_observation(env):
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["rgb"].shape == (480, 640, 3) and obs["depth"].shape == (480, 640)
    assert set(info["camera"]) == {"intrinsics", "cam_to_world", "width", "height", "depth_range"}
    seg = info["segmentation"]
    assert seg.dtype == np.int32 and seg.shape == (480, 640)
    labels = set(np.unique(seg)) - {-1}
    assert labels <= set(range(12)) and len(labels) >= 9
    objects = info["objects"]
    assert objects["pos"].shape == (12, 3) and objects["quat"].shape == (12, 4)
    assert objects["size"].shape == (12, 3) and objects["color"].shape == (12, 3)
    assert objects["on_table"].dtype == bool and objects["on_table"].all()
    other = gym.make("envs:BrickPile-v0", sensor="ideal")
    obs2, _ = other.reset(seed=0)
    assert other.observation_space.contains(obs2)
    other.close()


def test_same_seed_same_reset_bit_for_bit(env):
    a, ia = env.reset(seed=7)
    b, ib = env.reset(seed=7)
    for key in ("rgb", "depth"):
        np.testing.assert_array_equal(a[key], b[key])
    np.testing.assert_array_equal(ia["segmentation"], ib["segmentation"])
    for key in ia["objects"]:
        np.testing.assert_array_equal(ia["objects"][key], ib["objects"][key])
    c, _ = env.reset(seed=8)
    assert not np.array_equal(a["depth"], c["depth"])


def _back_project(depth, camera, mask):
    v, u = np.nonzero(mask)
    d = depth[v, u].astype(np.float64)
    pix = np.stack([u, v, np.ones_like(u)]).astype(np.float64)
    p_cam = d * (np.linalg.inv(camera["intrinsics"]) @ pix)
    return (camera["cam_to_world"] @ np.vstack([p_cam, np.ones_like(d)]))[:3].T


def test_clean_depth_back_projects_onto_the_table_and_into_each_object():
    e = BrickPileEnv(sensor="ideal")
    obs, info = e.reset(seed=3)
    depth, seg, cam = obs["depth"], info["segmentation"], info["camera"]
    objects = info["objects"]
    table = (seg == -1) & (depth > 0)
    pts = _back_project(depth, cam, table)
    on_top = np.all(np.abs(pts[:, :2]) < [0.39, 0.29], axis=1)
    assert on_top.sum() > 50_000
    assert np.abs(pts[on_top, 2]).max() < 1e-3
    for i in np.unique(seg[seg >= 0]):
        p = _back_project(depth, cam, seg == i)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, objects["quat"][i])
        local = (p - objects["pos"][i]) @ rot.reshape(3, 3)
        assert np.all(np.abs(local) <= 0.5 * objects["size"][i] + 1.5e-3), i
    e.close()


def test_parked_arm_is_out_of_the_sensor_view():
    e = BrickPileEnv()
    e.reset(seed=1)
    scene, data = e.scene, e.data
    renderer = mujoco.Renderer(scene.model, 480, 640)
    renderer.update_scene(data, camera=scene.spec.camera.name)
    renderer.enable_segmentation_rendering()
    seg = renderer.render()
    renderer.close()
    geoms = seg[..., 0][seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)]
    assert not np.isin(geoms, scene.robot_geoms).any()
    e.close()


def test_training_objects_are_labelled_like_bricks():
    e = BrickPileEnv(objects="training", n_bricks=9)
    obs, info = e.reset(seed=2)
    sizes = info["objects"]["size"]
    assert not np.any(np.all(np.isclose(sizes, [0.0636, 0.0318, 0.0192]), axis=1))
    assert np.any(np.isclose(sizes[:, 0], sizes[:, 1]))  # cylinders have equal x, y extents
    labels = set(np.unique(info["segmentation"])) - {-1}
    assert labels <= set(range(9)) and len(labels) >= 6
    _, info2 = e.reset(seed=3)
    assert not np.array_equal(sizes, info2["objects"]["size"])
    e.close()


def test_render_sensor_false_gives_ground_truth_without_images():
    e = BrickPileEnv(render_sensor=False)
    obs, info = e.reset(seed=4)
    assert "segmentation" not in info and not obs["rgb"].any()
    full = BrickPileEnv(sensor="ideal")
    _, info_full = full.reset(seed=4)
    np.testing.assert_array_equal(info["objects"]["pos"], info_full["objects"]["pos"])
    e.close()
    full.close()


def test_200_seeded_piles_are_settled_without_interpenetration_and_on_the_table():
    e = BrickPileEnv(render_sensor=False)
    scene, data = e.scene, e.data
    objects = np.zeros(scene.model.ngeom, bool)
    objects[scene.object_geom] = True
    worst_speed, worst_depth, touching = 0.0, 0.0, []
    for seed in range(200):
        _, info = e.reset(seed=seed)
        worst_speed = max(worst_speed, float(object_speeds(scene, data).max()))
        g = data.contact.geom[: data.ncon]
        mine = objects[g[:, 0]] | objects[g[:, 1]]
        if mine.any():
            worst_depth = max(worst_depth, float(-data.contact.dist[: data.ncon][mine].min()))
        both = objects[g[:, 0]] & objects[g[:, 1]]
        touching.append(len(set(scene.geom_to_object[g[both].ravel()])))
        assert info["objects"]["on_table"].all(), seed
        pos = info["objects"]["pos"]
        assert np.all(np.abs(pos[:, :2]) < [0.4, 0.3]) and np.all(pos[:, 2] > 0), seed
    assert worst_speed < 0.005
    assert worst_depth < 0.003
    # Piles, not scattered bricks: on average at least 5 of the 12 bricks rest on or against
    # another brick (measured: 7.1), and at least 95% of piles have touching bricks.
    assert np.mean(touching) >= 5.0
    assert np.mean(np.array(touching) >= 2) >= 0.95
