"""Camera geometry, depth clipping and colour noise of envs.camera; the Nguyen et al. model."""

import numpy as np
import pytest

from envs.camera import (
    cam_to_world,
    camera_dict,
    clip_depth,
    intrinsics,
    noisy_rgb,
    projector_shadow,
)
from envs.scene import CameraSpec
from envs.sensor import NguyenSensor, axial_sigma
from envs.sensor import nguyen_depth as noisy_depth


def test_intrinsics_kinect_and_scaled():
    k = intrinsics(CameraSpec(), 640, 480)
    np.testing.assert_allclose(k, [[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    k = intrinsics(CameraSpec(), 320, 240)
    np.testing.assert_allclose(k, [[262.5, 0, 159.5], [0, 262.5, 119.5], [0, 0, 1]])
    assert CameraSpec().fovy_deg == pytest.approx(49.13, abs=0.01)


def test_cam_to_world_is_a_rigid_opencv_pose_looking_at_the_target():
    cam = CameraSpec()
    t = cam_to_world(cam)
    r = t[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(t[:3, 3], cam.pos)
    forward = np.subtract(cam.target, cam.pos)
    np.testing.assert_allclose(r[:, 2], forward / np.linalg.norm(forward), atol=1e-12)
    assert abs(r[2, 0]) < 1e-12  # image x is horizontal
    assert r[2, 1] < 0 or r[2, 2] < 0  # looking down
    d = camera_dict(cam, 640, 480)
    assert set(d) == {"intrinsics", "cam_to_world", "width", "height", "depth_range"}
    assert (d["width"], d["height"], d["depth_range"]) == (640, 480, (0.5, 4.0))


def test_clip_depth_zeroes_out_of_range_and_non_finite():
    raw = np.array([[0.3, 0.5, 1.0], [4.0, 4.1, np.inf], [np.nan, 90.0, 2.5]])
    out = clip_depth(raw, (0.5, 4.0))
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, np.float32([[0, 0.5, 1.0], [4.0, 0, 0], [0, 0, 2.5]]))
    with pytest.raises(ValueError, match="depth_range"):
        clip_depth(raw, (2.0, 1.0))
    with pytest.raises(ValueError, match="shape"):
        clip_depth(np.zeros(3), (0.5, 4.0))


def test_axial_sigma_matches_nguyen():
    noise = NguyenSensor()
    np.testing.assert_allclose(axial_sigma(np.array([0.4, 1.4]), noise), [0.0012, 0.0031])


def test_projector_shadow_of_a_step_is_exactly_its_disparity_width():
    # Far plane (1.0 m) left of column 20, near plane (0.8 m) from column 20 on. The projector
    # (7.5 cm along +x) casts a shadow left of the near edge: projector columns u - fb/z;
    # fb = 525 * 0.075 = 39.375, so far pixel u is hidden iff u - 39.375 > 20 - 49.21875 + 0.5,
    # i.e. u >= 11: columns 11..19.
    depth = np.full((3, 40), 1.0)
    depth[:, 20:] = 0.8
    mask = projector_shadow(depth, 525.0, 0.075)
    expected = np.zeros((3, 40), bool)
    expected[:, 11:20] = True
    np.testing.assert_array_equal(mask, expected)
    # The mirrored step (near on the left) casts no shadow.
    assert not projector_shadow(depth[:, ::-1].copy(), 525.0, 0.075).any()
    with pytest.raises(ValueError, match="non-finite"):
        projector_shadow(np.full((2, 2), np.inf), 525.0, 0.075)


def test_noisy_depth_on_a_plane_is_quantised_unbiased_and_of_the_right_spread():
    rng = np.random.default_rng(0)
    noise = NguyenSensor()
    fx = 525.0
    depth = np.full((200, 300), 1.2, np.float32)
    out = noisy_depth(depth, fx, (0.5, 4.0), noise, rng)
    inner = out[1:-1, 1:-1]
    assert out.dtype == np.float32 and np.all(inner > 0)
    disparity = fx * noise.baseline / inner.astype(np.float64) / noise.subpixel
    np.testing.assert_allclose(disparity, np.round(disparity), atol=2e-3)
    assert abs(inner.mean() - 1.2) < 2e-4
    sigma = axial_sigma(1.2, noise)
    quant = 1.2**2 / (fx * noise.baseline) * noise.subpixel
    expected = np.sqrt(sigma**2 + quant**2 / 12.0)
    assert 0.85 * expected < inner.std() < 1.15 * expected


def test_noisy_depth_invalidates_discontinuities_and_keeps_invalid_pixels():
    rng = np.random.default_rng(1)
    depth = np.full((10, 20), 1.0, np.float32)
    depth[:, 10:] = 1.05  # 5 cm jump: farther on the right, so no projector shadow
    depth[0, 0] = 0.0
    out = noisy_depth(depth, 525.0, (0.5, 4.0), NguyenSensor(), rng)
    assert np.all(out[1:-1, 9:11] == 0)
    assert out[0, 0] == 0
    assert np.all(out[2:-2, 2:8] > 0) and np.all(out[2:-2, 12:18] > 0)


def test_noise_is_deterministic_given_the_generator():
    depth = np.full((20, 20), 1.0, np.float32)
    rgb = np.full((20, 20, 3), 128, np.uint8)
    a = noisy_depth(depth, 525.0, (0.5, 4.0), NguyenSensor(), np.random.default_rng(5))
    b = noisy_depth(depth, 525.0, (0.5, 4.0), NguyenSensor(), np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    c = noisy_rgb(rgb, 3.0, np.random.default_rng(5))
    np.testing.assert_array_equal(c, noisy_rgb(rgb, 3.0, np.random.default_rng(5)))
    assert 2.5 < c.astype(float).std() < 3.5
    with pytest.raises(ValueError, match="uint8"):
        noisy_rgb(rgb.astype(float), 3.0, np.random.default_rng(5))
