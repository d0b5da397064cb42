"""The numba Kinect model reproduces its whole-image NumPy/SciPy reference bit for bit."""

import dataclasses

import numpy as np
import pytest
from scipy import ndimage
from sensor_reference import kinect_depth as reference_depth
from sensor_reference import window_spread

from envs import BrickPileEnv
from envs._kernels import _gaussian_blur, _keep_runs
from envs.sensor import KinectSensor, _gaussian_weights, kinect_depth

_RANGE = (0.5, 4.0)


@pytest.fixture(scope="module")
def frames():
    """Clean 480 x 640 depth of two piles and a bin, and the focal length."""
    out = []
    for layout, seed in (("pile", 0), ("pile", 7), ("bin", 1)):
        env = BrickPileEnv(sensor="ideal", layout=layout)
        obs, info = env.reset(seed=seed)
        out.append(obs["depth"])
        env.close()
    return out, float(info["camera"]["intrinsics"][0, 0])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kinect_depth_is_the_reference_bit_for_bit_on_scenes(frames, seed):
    depths, fx = frames
    for depth in depths:
        fast = kinect_depth(depth, fx, _RANGE, KinectSensor(), np.random.default_rng(seed))
        slow = reference_depth(depth, fx, _RANGE, KinectSensor(), np.random.default_rng(seed))
        assert fast.dtype == slow.dtype == np.float32
        np.testing.assert_array_equal(fast, slow)
        assert 0.5 < np.mean(fast > 0) < 1.0  # a real frame: mostly valid, some invalid


@pytest.mark.parametrize(
    "shape, params",
    [
        ((2, 2), KinectSensor()),  # smaller than every filter: SciPy's mirroring repeats
        ((3, 7), KinectSensor(shadow_min_px=3)),
        ((40, 50), KinectSensor(smooth_px=1.7, noise_corr_px=0.6, jump_steps=3.0)),
        ((40, 50), KinectSensor(baseline=0.0)),
    ],
)
def test_kinect_depth_is_the_reference_on_random_depth(shape, params):
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.4, 1.8, shape)
    depth[rng.random(shape) < 0.2] = 0.0
    for seed in range(3):
        fast = kinect_depth(depth, 525.0, _RANGE, params, np.random.default_rng(seed))
        slow = reference_depth(depth, 525.0, _RANGE, params, np.random.default_rng(seed))
        np.testing.assert_array_equal(fast, slow)


@pytest.mark.parametrize("sigma, truncate", [(0.8, 3.0), (1.3, 4.0), (2.6, 4.0)])
@pytest.mark.parametrize("shape", [(1, 9), (4, 3), (31, 17)])
def test_gaussian_blur_is_scipys(sigma, truncate, shape):
    img = np.random.default_rng(0).standard_normal(shape, dtype=np.float32)
    expected = ndimage.gaussian_filter(img, sigma, truncate=truncate)
    np.testing.assert_array_equal(_gaussian_blur(img, _gaussian_weights(sigma, truncate)), expected)


@pytest.mark.parametrize("length", [2, 3])
def test_keep_runs_is_scipys_row_opening(length):
    mask = np.random.default_rng(1).random((30, 40)) < 0.6
    mask[:, :2] = True  # runs touching the border
    expected = ndimage.binary_opening(mask, structure=np.ones((1, length), bool))
    np.testing.assert_array_equal(_keep_runs(mask, length), expected)
    # By hand: a single pixel goes, a pair stays (length 2), a triple stays.
    row = np.array([[1, 0, 1, 1, 0, 1, 1, 1]], bool)
    kept = {2: [0, 0, 1, 1, 0, 1, 1, 1], 3: [0, 0, 0, 0, 0, 1, 1, 1]}[length]
    np.testing.assert_array_equal(_keep_runs(row, length), np.array([kept], bool))


def test_the_reference_window_spread_by_hand():
    values = np.array([[1.0, 2.0, 4.0], [8.0, 16.0, 0.0]], np.float32)
    valid = values > 0
    # Each valid pixel: max - min of the valid values in its 3 x 3 window; 0 at invalid ones.
    np.testing.assert_array_equal(
        window_spread(values, valid), np.array([[15.0, 15.0, 14.0], [15.0, 15.0, 0.0]])
    )


def test_parameters_reach_the_kernels():
    # A changed parameter changes the output: the comparison above is not vacuous.
    depth = np.linspace(0.9, 1.1, 30)[:, None].repeat(30, 1)  # a tilted table
    depth[10:20, 10:20] -= 0.02  # and a brick-height step, smoothed into a ramp
    base = kinect_depth(depth, 525.0, _RANGE, KinectSensor(), np.random.default_rng(0))
    for field in ("smooth_px", "noise_steps", "noise_corr_px"):
        params = dataclasses.replace(KinectSensor(), **{field: 2 * getattr(KinectSensor(), field)})
        other = kinect_depth(depth, 525.0, _RANGE, params, np.random.default_rng(0))
        assert not np.array_equal(base, other), field
