"""Stage 2: region growing on analytic frames and on rendered, noisy piles."""

import numpy as np
import pytest
from perception_flat import CAM_H, box_frame, down_camera
from perception_synth import render_pile

from perception.cloud import build_cloud
from perception.patches import grow_patches

RED, BLUE = (200, 20, 20), (20, 40, 200)


def _patches(boxes):
    rgb, depth, truth, cam = box_frame(boxes)
    cloud = build_cloud(rgb, depth, cam)
    patches = grow_patches(cloud)
    v0, v1, u0, u1 = cloud.box
    return patches, truth[v0:v1, u0:u1]


def _assert_one_patch_per_box(patches, truth, n_boxes):
    assert patches.n == n_boxes
    for k in range(patches.n):
        ids = np.unique(truth[patches.labels == k])
        assert len(ids) == 1 and ids[0] >= 0  # pure
    for b in range(n_boxes):
        assert len(np.unique(patches.labels[truth == b])) == 1  # not split


def test_touching_boxes_of_equal_height_split_by_colour():
    boxes = [(-0.04, 0.0, -0.02, 0.02, 0.02, RED), (0.0, 0.04, -0.02, 0.02, 0.02, BLUE)]
    patches, truth = _patches(boxes)
    _assert_one_patch_per_box(patches, truth, 2)
    np.testing.assert_allclose(patches.normals, [[0, 0, 1], [0, 0, 1]], atol=1e-5)
    np.testing.assert_allclose(patches.centroids[:, 2], 0.02, atol=1e-5)
    np.testing.assert_allclose(patches.colors[0], np.array(RED) / 255, atol=1e-6)


def test_touching_boxes_of_one_colour_split_by_the_depth_step():
    boxes = [(-0.04, 0.0, -0.02, 0.02, 0.02, RED), (0.0, 0.04, -0.02, 0.02, 0.04, RED)]
    patches, truth = _patches(boxes)
    _assert_one_patch_per_box(patches, truth, 2)


def test_coplanar_boxes_of_one_colour_merge_which_features_must_resolve():
    boxes = [(-0.04, 0.0, -0.02, 0.02, 0.02, RED), (0.0, 0.04, -0.02, 0.02, 0.02, RED)]
    patches, _ = _patches(boxes)
    assert patches.n == 1


def test_specks_below_the_minimum_size_are_dropped():
    # A 14 mm square seen from 0.67 m with f = 200 px is 4 x 4 px: under min_patch_pixels.
    boxes = [(-0.04, 0.0, -0.02, 0.02, 0.02, RED), (0.05, 0.064, 0.0, 0.014, 0.03, BLUE)]
    patches, truth = _patches(boxes)
    assert 9 <= (truth == 1).sum() < 20
    assert patches.n == 1
    assert (patches.labels[truth == 1] == -1).all()


def _purity(labels, truth):
    pure, spans = [], []
    for k in range(labels.max() + 1):
        ids = truth[labels == k]
        counts = np.bincount(ids[ids >= 0] + 0, minlength=1) if (ids >= 0).any() else [0]
        share = np.sort(np.asarray(counts))[::-1] / len(ids)
        pure.append(share[0] >= 0.95)
        spans.append(len(share) > 1 and share[1] >= 0.05)
    return np.mean(pure), np.mean(spans)


@pytest.mark.parametrize("seed", [11, 12])
def test_rendered_noisy_piles_are_over_segmented_into_pure_patches(seed):
    rgb, depth, seg, cam = render_pile(seed, n_boxes=10)
    cloud = build_cloud(rgb, depth, cam)
    patches = grow_patches(cloud)
    v0, v1, u0, u1 = cloud.box
    truth = seg[v0:v1, u0:u1]
    purity, spanning = _purity(patches.labels, truth)
    assert purity >= 0.9 and spanning <= 0.1
    visible = len(np.unique(truth[truth >= 0]))
    assert visible <= patches.n <= 5 * visible
    covered = ((patches.labels >= 0) & (truth >= 0)).sum() / (truth >= 0).sum()
    assert covered >= 0.6


def test_patch_stage_is_deterministic():
    rgb, depth, _, cam = render_pile(5, n_boxes=8)
    a = grow_patches(build_cloud(rgb, depth, cam))
    b = grow_patches(build_cloud(rgb, depth, cam))
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.normals, b.normals)


def test_normals_and_plane_fit_of_a_tilted_plane_are_exact():
    cam = down_camera()
    k = cam["intrinsics"]
    tilt = np.radians(25.0)
    n_world = np.array([np.sin(tilt), 0.0, np.cos(tilt)])  # up and toward +x
    u, v = np.meshgrid(np.arange(160), np.arange(120))
    # Camera-frame ray of each pixel, in world axes: x = +x_cam, y = -y_cam, z = -1 per unit depth.
    rx = (u - k[0, 2]) / k[0, 0]
    ry = -(v - k[1, 2]) / k[1, 1]
    # Plane n . p = n . (0, 0, 0.05) with p = (0, 0, CAM_H) + d (rx, ry, -1).
    d = (0.05 * n_world[2] - CAM_H * n_world[2]) / (n_world[0] * rx - n_world[2])
    inside = (np.abs(rx * d) < 0.03) & (np.abs(ry * d) < 0.03)
    depth = np.where(inside, d, CAM_H).astype(np.float32)
    rgb = np.full((120, 160, 3), 150, dtype=np.uint8)
    cloud = build_cloud(rgb, depth, cam)
    ok = cloud.valid & np.isfinite(cloud.normals[..., 0])
    np.testing.assert_allclose(
        cloud.normals[ok], np.broadcast_to(n_world, (ok.sum(), 3)), atol=1e-3
    )
    patches = grow_patches(cloud)
    assert patches.n == 1
    np.testing.assert_allclose(patches.normals[0], n_world, atol=1e-4)
    assert patches.flatness[0] < 1e-6
    assert (patches.labels >= 0).sum() == cloud.valid.sum()
