"""The sensor's own two-pass capture agrees with mujoco.Renderer's RGB, depth and segmentation."""

import mujoco
import numpy as np
import pytest

from envs import BrickPileEnv
from envs.camera import clip_depth, depth_from_zbuffer


def test_sensor_capture_matches_mujoco_renderer():
    env = BrickPileEnv(sensor="ideal")
    obs, info = env.reset(seed=5)
    scene, data = env.scene, env.data
    renderer = mujoco.Renderer(scene.model, 480, 640)
    option = mujoco.MjvOption()
    option.sitegroup[:] = 0
    option.geomgroup[5] = 0
    renderer.update_scene(data, camera=scene.spec.camera.name, scene_option=option)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    rgb = renderer.render()
    renderer.enable_depth_rendering()
    depth = clip_depth(renderer.render(), scene.spec.camera.depth_range)
    renderer.disable_depth_rendering()
    renderer.enable_segmentation_rendering()
    seg = renderer.render()
    renderer.close()
    assert np.mean(np.abs(rgb.astype(int) - obs["rgb"].astype(int)) > 2) < 1e-3
    both = (depth > 0) & (obs["depth"] > 0)
    assert np.mean(both) > 0.9 and np.array_equal(depth > 0, obs["depth"] > 0)
    np.testing.assert_allclose(obs["depth"][both], depth[both], rtol=1e-5)
    expected = np.where(
        seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM),
        scene.geom_to_object[np.maximum(seg[..., 0], 0)],
        -1,
    )
    np.testing.assert_array_equal(info["segmentation"], expected)
    env.close()


def test_depth_from_zbuffer_inverts_the_reversed_z_projection():
    near, far = 0.012, 12.0
    z = np.array([[0.5, 1.0], [2.0, 4.0]])
    # Reversed-Z buffer value of a point at depth z: b = d / z - c.
    c = 0.5 * (far + near) / (far - near) - 0.5
    d = far * near / (far - near)
    zbuf = (d / z - c).astype(np.float32)
    out = depth_from_zbuffer(zbuf[::-1].copy(), near, far)  # OpenGL rows are bottom-up
    np.testing.assert_allclose(out, z, rtol=1e-4)
    assert depth_from_zbuffer(np.ones((1, 1), np.float32), near, far)[0, 0] == pytest.approx(near)
    with pytest.raises(ValueError, match="znear"):
        depth_from_zbuffer(zbuf, 1.0, 0.5)
