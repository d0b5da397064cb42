"""Metric thresholds (``min_patch_area``, ``normal_offset``, ``window_distance``): the unit
conversions on hand-computed cases, and the same patches at twice the image resolution."""

from dataclasses import replace

import numpy as np
import pytest
from perception_flat import box_frame
from perception_synth import render_pile

from perception.cloud import build_cloud, pixel_areas, pixel_radii
from perception.config import (
    DEFAULT_CONFIG,
    MAX_PIXEL_RADIUS,
    OSD_CONFIG,
    REAL_CONFIG,
    SegmentConfig,
)
from perception.features import touch_window
from perception.patches import patch_weights
from perception.pipeline import analyse

RED, BLUE, GREEN = (200, 20, 20), (20, 40, 200), (20, 160, 40)


def test_pixel_footprints_and_radii_by_hand():
    # (z / fx)(z / fy): 1 m with fx = 500, fy = 250 -> 1 / 125000 m^2; 2 m -> 4x that.
    np.testing.assert_allclose(
        pixel_areas(np.array([[1.0, 2.0, 0.0]]), (500.0, 250.0)), [[8e-6, 3.2e-5, 0.0]], rtol=1e-12
    )
    # round(L f / z): 1 cm at 1 m with f = 500 is 5 px, at 0.5 m 10 px, at 4 m 1.25 -> 1 px;
    # no depth -> 1; 1 mm away -> 5000 px, capped.
    depth = np.array([[1.0, 0.5, 4.0, 0.0, 0.001]])
    np.testing.assert_array_equal(
        pixel_radii(0.01, depth, 500.0), [[5, 10, 1, 1, MAX_PIXEL_RADIUS]]
    )
    # OSD_CONFIG is REAL_CONFIG's pixels at 1 m from a Kinect v1 (f = 525 px).
    d = np.array([[1.0, 0.5]])
    np.testing.assert_array_equal(pixel_radii(OSD_CONFIG.normal_offset, d, 525.0), [[3, 6]])
    np.testing.assert_array_equal(pixel_radii(OSD_CONFIG.window_distance, d, 525.0), [[4, 8]])


def test_patch_weights_and_touch_window_follow_the_settings():
    rgb, depth, _, cam = box_frame([(-0.02, 0.02, -0.02, 0.02, 0.05, RED)])
    cloud = build_cloud(rgb, depth, cam)
    assert cloud.focal == (200.0, 200.0)
    w, least = patch_weights(cloud, DEFAULT_CONFIG)
    assert least == DEFAULT_CONFIG.min_patch_pixels and (w == 1).all()
    metric = replace(DEFAULT_CONFIG, min_patch_area=2e-4, window_distance=0.01)
    w, least = patch_weights(cloud, metric)
    z = cloud.depth.astype(np.float64)
    assert least == 2e-4
    np.testing.assert_allclose(w, z * z / 200.0**2, rtol=1e-12)
    radius, su, sv, reach = touch_window(cloud, cloud.valid, DEFAULT_CONFIG)
    assert (radius, reach) == (6, 6.0) and (su == 1).all() and (sv == 1).all()
    # The box top is at depth 0.65 m: 1 cm there is 200 * 0.01 / 0.65 = 3.08 -> 4 px.
    radius, su, sv, reach = touch_window(cloud, cloud.valid, metric)
    assert (radius, reach) == (4, 0.01)
    np.testing.assert_allclose(su, z / 200.0, rtol=1e-12)


def test_metric_settings_are_validated_and_kept_out_of_pixel_dicts():
    for bad in (-1.0, 0.0, float("nan"), float("inf"), "1"):
        with pytest.raises(ValueError, match="min_patch_area"):
            SegmentConfig(min_patch_area=bad)
    with pytest.raises(ValueError, match="window_distance"):
        SegmentConfig(window_distance=-0.01)
    # The pixel configs' dicts are those recorded with the shipped models.
    assert "min_patch_area" not in DEFAULT_CONFIG.to_dict() and not DEFAULT_CONFIG.metric
    assert not REAL_CONFIG.metric and OSD_CONFIG.metric
    assert OSD_CONFIG.to_dict()["min_patch_area"] == 1e-4


def _upsampled(rgb, depth, cam, s=2):
    """The frame seen by the same camera at s times the resolution (nearest neighbour)."""
    k = np.array(cam["intrinsics"], dtype=np.float64)
    k[:2, :2] *= s
    k[:2, 2] = s * k[:2, 2] + (s - 1) / 2  # pixel centres: u' = s u + (s - 1) / 2
    big = dict(cam, intrinsics=k, width=cam["width"] * s, height=cam["height"] * s)
    up = lambda a: np.repeat(np.repeat(a, s, axis=0), s, axis=1)  # noqa: E731
    return up(rgb), up(depth), big


def _sizes(rgb, depth, cam, config):
    frame = analyse(rgb, depth, cam, config)
    return frame.patches.n, len(frame.features.edges)


def test_twice_the_resolution_gives_the_same_patches_in_metric_units():
    # Seen from 0.67-0.68 m with f = 200 px: a 4 x 4 cm box (16 cm^2, ~ 140 px), a 1.4 cm
    # square (1.96 cm^2, ~ 17 px) 6 mm higher touching it, and a 0.8 cm square (0.64 cm^2).
    boxes = [
        (-0.04, 0.0, -0.02, 0.02, 0.02, RED),
        (0.0, 0.014, 0.0, 0.014, 0.026, BLUE),
        (0.03, 0.038, 0.0, 0.008, 0.026, GREEN),
    ]
    rgb, depth, _, cam = box_frame(boxes)
    big = _upsampled(rgb, depth, cam)
    # In pixels (at least 30): the 1.4 cm square is dropped at 1x (~ 17 px) but kept at 2x.
    pixels = replace(DEFAULT_CONFIG, min_patch_pixels=30)
    assert _sizes(rgb, depth, cam, pixels) == (1, 0)
    assert _sizes(*big, pixels) == (2, 1)
    # In metres (at least 1 cm^2, a 1 cm touching window): the same two patches, one edge.
    metric = replace(pixels, min_patch_area=1e-4, window_distance=0.01, normal_offset=0.006)
    assert _sizes(rgb, depth, cam, metric) == (2, 1)
    assert _sizes(*big, metric) == (2, 1)


def test_twice_the_resolution_of_a_rendered_pile_keeps_the_patch_count():
    rgb, depth, _, cam = render_pile(3, n_boxes=8)
    counts = {}
    for name, config in (("pixels", REAL_CONFIG), ("metric", OSD_CONFIG)):
        counts[name] = [
            _sizes(rgb, depth, cam, config)[0],
            _sizes(*_upsampled(rgb, depth, cam), config)[0],
        ]
    one, two = counts["metric"]
    assert one >= 8 and abs(two - one) <= 0.2 * one, counts
    one, two = counts["pixels"]
    assert two > 1.2 * one, counts  # what the metric settings fix


def test_the_crop_margin_pads_with_pixels_no_stage_reads():
    # Hence no metric counterpart: margins 0 and 8 give the same patches and pair statistics.
    boxes = [(-0.04, 0.0, -0.02, 0.02, 0.02, RED), (0.0, 0.014, 0.0, 0.014, 0.026, BLUE)]
    rgb, depth, _, cam = box_frame(boxes)
    metric = replace(DEFAULT_CONFIG, min_patch_area=1e-4, window_distance=0.01, normal_offset=0.006)
    frames = [analyse(rgb, depth, cam, replace(metric, crop_margin=m)) for m in (0, 8)]
    assert frames[0].cloud.box != frames[1].cloud.box and len(frames[0].features.edges) == 1
    np.testing.assert_array_equal(frames[0].segment_map(), frames[1].segment_map())
    np.testing.assert_array_equal(frames[0].features.neighbour, frames[1].features.neighbour)
