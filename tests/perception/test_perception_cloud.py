"""Stage 1: back-projection, input validation, table removal, plane fit."""

import numpy as np
import pytest
from perception_flat import CAM_H, box_frame, down_camera

from perception import backproject, segment
from perception.cloud import build_cloud, fit_support_plane


def test_backproject_matches_hand_computed_points():
    cam = {
        "intrinsics": np.array([[2.0, 0, 1], [0, 4.0, 0.5], [0, 0, 1]]),
        "cam_to_world": np.eye(4),
    }
    cam["cam_to_world"][:3, 3] = [1.0, 2.0, 3.0]
    depth = np.array([[2.0, 0.0], [1.0, 4.0]], dtype=np.float32)
    p = backproject(depth, cam)
    assert p.dtype == np.float32 and p.shape == (2, 2, 3)
    # (u, v) = (0, 0), d = 2: x = 2 (0 - 1) / 2 = -1, y = 2 (0 - 0.5) / 4 = -0.25, z = 2.
    np.testing.assert_allclose(p[0, 0], [0.0, 1.75, 5.0], atol=1e-6)
    assert np.isnan(p[0, 1]).all()
    # (u, v) = (0, 1), d = 1: x = -0.5, y = 0.125; (1, 1), d = 4: x = 0, y = 0.5.
    np.testing.assert_allclose(p[1, 0], [0.5, 2.125, 4.0], atol=1e-6)
    np.testing.assert_allclose(p[1, 1], [1.0, 2.5, 7.0], atol=1e-6)


def test_backproject_down_camera_puts_the_table_at_z_zero():
    _, depth, _, cam = box_frame([(-0.02, 0.02, -0.01, 0.01, 0.03, (200, 0, 0))])
    p = backproject(depth, cam)
    z = p[..., 2]
    on_box = np.isclose(depth, CAM_H - 0.03)
    np.testing.assert_allclose(z[~on_box], 0.0, atol=1e-6)
    np.testing.assert_allclose(z[on_box], 0.03, atol=1e-6)
    assert np.abs(p[on_box][:, 0]).max() <= 0.02 and np.abs(p[on_box][:, 1]).max() <= 0.01


def test_depth_outside_the_sensor_range_is_invalid():
    cam = down_camera(4, 3)
    depth = np.full((3, 4), 0.5, dtype=np.float32)
    depth[0, 0] = 0.1  # nearer than depth_range[0] = 0.2
    depth[0, 1] = 5.0  # farther than depth_range[1] = 3
    p = backproject(depth, cam)
    assert np.isnan(p[0, 0]).all() and np.isnan(p[0, 1]).all()
    assert np.isfinite(p[1:]).all()


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda r, d, c: (r, d[None], c), "2-D array"),
        (lambda r, d, c: (r, d.astype(np.int32), c), "integer dtype int32; expected float"),
        (lambda r, d, c: (r, d.astype(np.float16), c), "float32 or float64"),
        (
            lambda r, d, c: (
                r,
                np.where(np.arange(d.size).reshape(d.shape) == 7, np.nan, d).astype(np.float32),
                c,
            ),
            "depth\\[0,7\\] is NaN",
        ),
        (lambda r, d, c: (r, -d, c), "is not a distance"),
        (lambda r, d, c: (r, np.zeros_like(d), c), "invalid .* at every pixel"),
        (lambda r, d, c: (r[:, :-1], d, c), "rgb size"),
        (lambda r, d, c: (r.astype(np.float32), d, c), "rgb must be uint8"),
        (lambda r, d, c: (r[..., :2], d, c), "rgb must be an"),
        (lambda r, d, c: (r, d, {**c, "width": 10}), "camera width 10"),
        (
            lambda r, d, c: (r, d, {k: v for k, v in c.items() if k != "intrinsics"}),
            "no 'intrinsics'",
        ),
        (lambda r, d, c: (r, d, {**c, "intrinsics": np.eye(4)}), "shape \\(4, 4\\)"),
        (lambda r, d, c: (r, d, {**c, "cam_to_world": 2 * np.eye(4)}), "not a rigid"),
        (lambda r, d, c: (r, d, [1, 2]), "must be a mapping"),
    ],
)
def test_bad_input_raises_value_error_naming_the_problem(make, message):
    rgb, depth, _, cam = box_frame([(-0.02, 0.02, -0.01, 0.01, 0.03, (200, 0, 0))])
    args = make(rgb, depth, cam)
    with pytest.raises(ValueError, match=message):
        segment(*args)


def test_empty_table_gives_no_segments():
    rgb, depth, _, cam = box_frame([])
    graph = segment(rgb, depth, cam)
    assert graph.n_segments == 0 and graph.edges.shape == (0, 2) and graph.prob.shape == (0, 0)
    assert (graph.segment_map == -1).all() and graph.segment_map.shape == depth.shape


def test_a_brick_flatter_than_the_table_margin_is_removed_with_the_table():
    rgb, depth, _, cam = box_frame([(-0.02, 0.02, -0.01, 0.01, 0.004, (200, 0, 0))])
    assert build_cloud(rgb, depth, cam) is None


def test_ransac_recovers_a_tilted_plane_among_outliers():
    rng = np.random.default_rng(3)
    n_true = np.array([0.1, -0.2, 1.0])
    n_true /= np.linalg.norm(n_true)
    basis = np.linalg.svd(n_true[None])[2][1:]
    plane = rng.uniform(-0.3, 0.3, (800, 2)) @ basis + 0.05 * n_true
    plane += rng.normal(0, 0.0005, plane.shape)
    outliers = rng.uniform(-0.3, 0.3, (300, 3))
    n, d = fit_support_plane(np.vstack([plane, outliers]), np.random.default_rng(0))
    assert np.degrees(np.arccos(min(1.0, n @ n_true))) < 0.5
    assert abs(d + 0.05) < 1e-3


def test_ransac_table_mode_matches_the_known_plane_on_a_level_table():
    from perception import SegmentConfig

    rgb, depth, _, cam = box_frame([(-0.02, 0.02, -0.01, 0.01, 0.03, (200, 0, 0))])
    known = build_cloud(rgb, depth, cam)
    fitted = build_cloud(rgb, depth, cam, SegmentConfig(table_mode="ransac"))
    assert known.box == fitted.box
    np.testing.assert_array_equal(known.valid, fitted.valid)
