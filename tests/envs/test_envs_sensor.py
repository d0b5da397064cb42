"""The fitted Kinect model against the statistics measured on real Kinect frames (OSD)."""

import numpy as np
import pytest

from envs.sensor import KinectSensor, kinect_depth, make_sensor
from experiments.train.sensor_stats import edge_transitions, plane_noise

_FX = 525.0
_RANGE = (0.5, 4.0)
# Measured on the 85 OSD frames by experiments.train.sensor_stats' plane_noise (16 px blocks of
# the table):
# median residual sigma in 0.9-1.0 m and 1.4-1.5 m, and the lag-1 correlation of residuals.
_REAL_SIGMA = {0.95: 0.00162, 1.45: 0.00372}
_REAL_LAG1 = 0.65


def _sense(depth, seed=0):
    return kinect_depth(depth, _FX, _RANGE, KinectSensor(), np.random.default_rng(seed))


@pytest.mark.parametrize("z", sorted(_REAL_SIGMA))
def test_plane_noise_matches_the_real_sensor_at_its_range(z):
    out = _sense(np.full((160, 320), z))
    stats = plane_noise(out.astype(np.float64), np.ones(out.shape, int))
    assert len(stats) >= 150  # nearly every block is valid and planar
    assert np.median(stats[:, 1]) == pytest.approx(_REAL_SIGMA[z], rel=0.15)
    assert np.median(stats[:, 2]) == pytest.approx(_REAL_LAG1, abs=0.1)
    assert abs(out.mean() - z) < 3e-4  # unbiased


def test_a_tilted_table_loses_no_pixel():
    # Real frames have no isolated invalid pixels on the table (0.00 of 0-5 mm label steps).
    tilted = np.linspace(0.9, 1.1, 160)[:, None].repeat(200, 1)
    assert np.all(_sense(tilted) > 0)


def test_depth_is_quantised_to_the_real_disparity_step():
    out = _sense(np.linspace(0.8, 1.6, 200)[None, :].repeat(50, 0)).astype(np.float64)
    steps = KinectSensor().steps_per_metre / out[out > 0]
    np.testing.assert_allclose(steps, np.rint(steps), atol=1e-3)
    # The step between neighbouring depths at 1 m is 1/346 of 1/z: 2.9 mm, as measured.
    levels = np.unique(out[(out > 0.99) & (out < 1.01)])
    assert np.median(np.diff(levels)) == pytest.approx(0.00289, rel=0.05)


def _step_image(near, far, rows=200, near_left=False):
    """A vertical step: near surface on the right (it shadows the far one) or on the left."""
    depth = np.full((rows, 60), far)
    depth[:, 30:] = near
    labels = np.ones(depth.shape, int)
    labels[:, 30:] = 2
    if near_left:
        return depth[:, ::-1].copy(), labels[:, ::-1].copy()
    return depth, labels


def _gap_share(depth, labels):
    edges = edge_transitions(depth.astype(np.float64), labels)
    across = edges[:, 0] > 0.005
    return float(np.mean(edges[across, 1] > 0)), int(across.sum())


def test_brick_height_steps_keep_no_seam_unlike_the_previous_model():
    # A 19.2 mm brick step at 1 m: real frames have an invalid gap at 7-9% of 10-30 mm steps.
    depth, labels = _step_image(1.0 - 0.0192, 1.0)
    kinect, n = _gap_share(_sense(depth), labels)
    nguyen_depth = make_sensor("nguyen").depth(depth, _FX, _RANGE, np.random.default_rng(0))
    nguyen, _ = _gap_share(nguyen_depth, labels)
    assert n >= 150 and kinect < 0.2
    assert nguyen == 1.0


def test_large_jumps_lose_pixels_as_often_as_on_the_real_sensor():
    # A 15 cm step: real frames have a gap at 58% of 100-300 mm steps, all four sides of
    # objects counted; the projector (7.5 cm along +x) shadows only the one left of a near edge.
    lit, n = _gap_share(*_labelled(_step_image(0.85, 1.0, near_left=True)))
    shadowed, _ = _gap_share(*_labelled(_step_image(0.85, 1.0)))
    assert n >= 150 and 0.25 < lit < 0.6 and shadowed == 1.0
    assert 0.45 < (shadowed + 3 * lit) / 4 < 0.7


def _labelled(image):
    depth, labels = image
    return _sense(depth), labels


def test_same_generator_same_depth_and_bad_input_is_refused():
    depth, _ = _step_image(0.9, 1.0, rows=20)
    np.testing.assert_array_equal(_sense(depth, 3), _sense(depth, 3))
    assert not np.array_equal(_sense(depth, 3), _sense(depth, 4))
    with pytest.raises(ValueError, match="finite"):
        _sense(np.full((4, 4), np.inf))
    with pytest.raises(ValueError, match=r"sensor='sonar'"):
        make_sensor("sonar")


def test_edge_transitions_on_a_hand_made_row():
    # Table (1.0 m) | two invalid pixels | object (0.9 m): one transition, step 0.1 m, gap 2.
    depth = np.array([[1.0, 1.0, 1.0, 0.0, 0.0, 0.9, 0.9, 0.9]])
    labels = np.array([[1, 1, 1, 0, 0, 2, 2, 2]])
    np.testing.assert_allclose(edge_transitions(depth, labels), [[0.1, 2.0]])


def test_window_spread_kernel_matches_a_naive_reference():
    from envs._kernels import _kinect_disparity

    rng = np.random.default_rng(7)
    for shape in [(1, 1), (2, 3), (7, 5), (16, 20)]:
        depth = rng.uniform(0.5, 2.0, shape)
        depth[rng.random(shape) >= 0.7] = 0.0
        valid, disp, spread, source, masked = _kinect_disparity(depth, 346.1, np.float32(12.0))
        np.testing.assert_array_equal(valid, depth > 0)
        np.testing.assert_array_equal(disp[valid], (346.1 / depth[valid]).astype(np.float32))
        expected = np.zeros(shape, np.float32)
        for v, u in zip(*np.nonzero(valid), strict=True):
            window = (slice(max(v - 1, 0), v + 2), slice(max(u - 1, 0), u + 2))
            near = disp[window][valid[window]]
            expected[v, u] = near.max() - near.min()
        np.testing.assert_array_equal(spread, expected)
        smooth = valid & (spread <= 12.0)
        np.testing.assert_array_equal(source, smooth.astype(np.float32))
        np.testing.assert_array_equal(masked, np.where(smooth, disp, 0))
