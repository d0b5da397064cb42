"""Stage 3: touching pairs, groups and pair features; the border kernel against a naive loop."""

import numpy as np
import pytest
from perception_flat import box_frame

from perception import _kernels
from perception.cloud import build_cloud
from perception.features import NEIGHBOUR_FEATURES, NON_NEIGHBOUR_FEATURES, pair_features
from perception.patches import grow_patches

RED, BLUE, GREEN = (200, 20, 20), (20, 40, 200), (20, 180, 40)
NB = {name: k for k, name in enumerate(NEIGHBOUR_FEATURES)}
NN = {name: k for k, name in enumerate(NON_NEIGHBOUR_FEATURES)}


def _features(boxes):
    rgb, depth, truth, cam = box_frame(boxes)
    cloud = build_cloud(rgb, depth, cam)
    patches = grow_patches(cloud)
    return patches, pair_features(cloud, patches)


def test_two_touching_coplanar_boxes_of_different_colour():
    patches, f = _features(
        [(-0.04, 0.0, -0.02, 0.02, 0.02, RED), (0.0, 0.04, -0.02, 0.02, 0.02, BLUE)]
    )
    np.testing.assert_array_equal(f.edges, [[0, 1]])
    assert len(f.groups) == 1 and f.others.shape == (0, 2)
    x = f.neighbour[0]
    assert x[NB["hist_similarity"]] == 0.0  # chromaticities fall in different bins
    assert x[NB["relative_size"]] == pytest.approx(1.0, abs=0.05)
    assert x[NB["normal_alignment"]] == pytest.approx(1.0, abs=1e-6)
    assert x[NB["coplanarity"]] == pytest.approx(0.0, abs=1e-5)
    assert x[NB["border_depth_mean"]] == pytest.approx(0.0, abs=1e-6)
    assert x[NB["border_3d_2d_ratio"]] == 1.0
    assert x[NB["border_crease"]] == pytest.approx(0.0, abs=1e-5)
    expected = np.abs(np.subtract(RED, BLUE)).mean() / 255
    assert x[NB["border_color_diff"]] == pytest.approx(expected, abs=1e-6)


def test_a_small_step_touches_and_its_depth_step_is_measured():
    _, f = _features([(-0.04, 0.0, -0.02, 0.02, 0.02, RED), (0.0, 0.04, -0.02, 0.02, 0.025, BLUE)])
    np.testing.assert_array_equal(f.edges, [[0, 1]])
    assert f.neighbour[0, NB["border_depth_mean"]] == pytest.approx(0.005, abs=1e-4)
    assert f.neighbour[0, NB["coplanarity"]] == pytest.approx(0.005, abs=1e-4)


def test_air_between_patches_rules_out_an_edge():
    _, f = _features([(-0.05, -0.02, -0.02, 0.02, 0.02, RED), (0.01, 0.04, -0.02, 0.02, 0.02, RED)])
    assert f.edges.shape == (0, 2)
    assert len(f.groups) == 2 and f.others.shape == (0, 2)


def test_non_touching_pairs_inside_a_group_get_non_neighbour_features():
    # RED | BLUE | GREEN in a row: RED and GREEN share a group but do not touch.
    _, f = _features(
        [
            (-0.06, -0.02, -0.02, 0.02, 0.02, RED),
            (-0.02, 0.02, -0.02, 0.02, 0.02, BLUE),
            (0.02, 0.06, -0.02, 0.02, 0.02, GREEN),
        ]
    )
    np.testing.assert_array_equal(f.edges, [[0, 1], [1, 2]])
    np.testing.assert_array_equal(f.others, [[0, 2]])
    x = f.non_neighbour[0]
    assert x[NN["min_distance"]] == pytest.approx(0.04, abs=0.006)
    assert x[NN["centroid_distance"]] == pytest.approx(0.08, abs=0.004)
    assert x[NN["normal_alignment"]] == pytest.approx(1.0, abs=1e-6)


def _naive_pair_stats(labels, pts, nrm, depth, rgb, n, radius, touch, steps=None, reach=None):
    """The kernel's sums by brute force; with ``steps`` ((step_u, step_v) arrays) only pairs
    whose offset spans at most ``reach`` metres at the first pixel count."""
    st = np.zeros((len(_kernels.PAIR_STATS), n, n))
    st[9] = np.inf
    h, w = labels.shape
    for v in range(h):
        for u in range(w):
            for qv in range(h):
                for qu in range(w):
                    dv, du = qv - v, qu - u
                    if dv < 0 or (dv == 0 and du <= 0) or dv * dv + du * du > radius * radius:
                        continue
                    if (
                        steps is not None
                        and np.hypot(du * steps[0][v, u], dv * steps[1][v, u]) > reach
                    ):
                        continue
                    a, b = labels[v, u], labels[qv, qu]
                    if a < 0 or b < 0 or a == b:
                        continue
                    i, j = min(a, b), max(a, b)
                    d = pts[v, u].astype(float) - pts[qv, qu]
                    dist = np.linalg.norm(d)
                    st[9, i, j] = min(st[9, i, j], dist)
                    if abs(dv) + abs(du) <= 2:
                        dd = abs(float(depth[v, u]) - depth[qv, qu])
                        st[0:3, i, j] += [1, dd, dd * dd]
                        st[3, i, j] += dist < touch
                    if dist < touch:
                        conv = (nrm[v, u].astype(float) - nrm[qv, qu]) @ d / dist
                        crease = 1 - nrm[v, u].astype(float) @ nrm[qv, qu]
                        st[4:9, i, j] += [
                            1,
                            conv,
                            crease,
                            crease**2,
                            np.abs(rgb[v, u].astype(float) - rgb[qv, qu]).mean(),
                        ]
                        st[10, i, j] += conv > 0
    return st


def test_border_kernel_matches_a_naive_loop_over_pixel_pairs():
    rng = np.random.default_rng(7)
    h, w, n = 9, 11, 4
    labels = rng.integers(-1, n, size=(h, w)).astype(np.int32)
    pts = (rng.normal(size=(h, w, 3)) * 0.01).astype(np.float32)
    nrm = rng.normal(size=(h, w, 3))
    nrm = (nrm / np.linalg.norm(nrm, axis=2, keepdims=True)).astype(np.float32)
    depth = rng.uniform(0.6, 0.7, size=(h, w)).astype(np.float32)
    rgb = rng.uniform(size=(h, w, 3)).astype(np.float32)
    ones = np.ones((h, w))
    got = _kernels._pair_stats(labels, pts, nrm, depth, rgb, n, 3, 0.015, ones, ones, 3.0)
    want = _naive_pair_stats(labels, pts, nrm, depth, rgb, n, 3, 0.015)
    upper = np.triu(np.ones((n, n), bool), k=1)
    np.testing.assert_allclose(got[:, upper], want[:, upper], rtol=1e-5, atol=1e-9)
    assert want[4][upper].sum() > 0 and want[0][upper].sum() > 0  # the case exercises both
    # A metric window: s per pixel across, 2 s down, reach 3 s at every pixel keeps the
    # offsets with du^2 + 4 dv^2 <= 9 of the radius-3 disc (s = 2^-10 m: exact in binary).
    s = 2.0**-10
    steps = (ones * s, ones * 2 * s)
    got = _kernels._pair_stats(labels, pts, nrm, depth, rgb, n, 3, 0.015, *steps, 3 * s)
    want_metric = _naive_pair_stats(labels, pts, nrm, depth, rgb, n, 3, 0.015, steps, 3 * s)
    np.testing.assert_allclose(got[:, upper], want_metric[:, upper], rtol=1e-5, atol=1e-9)
    assert 0 < want_metric[0][upper].sum() < want[0][upper].sum()


def test_front_distances_are_signed_toward_the_camera():
    # RED | BLUE | GREEN in a row, GREEN's top 4 mm higher: GREEN's centroid is 4 mm in front
    # of RED's plane (toward the camera above), RED's centroid 4 mm behind GREEN's.
    _, f = _features(
        [
            (-0.06, -0.02, -0.02, 0.02, 0.02, RED),
            (-0.02, 0.02, -0.02, 0.02, 0.022, BLUE),
            (0.02, 0.06, -0.02, 0.02, 0.024, GREEN),
        ]
    )
    np.testing.assert_array_equal(f.others, [[0, 2]])
    x = f.non_neighbour[0]
    assert x[NN["front_max"]] == pytest.approx(0.004, abs=2e-4)
    assert x[NN["front_min"]] == pytest.approx(-0.004, abs=2e-4)


def test_min_distance_kernel_matches_brute_force():
    rng = np.random.default_rng(2)
    pts = rng.normal(size=(30, 3))
    starts, counts = np.array([0, 10, 18]), np.array([10, 8, 12])
    pairs = np.array([[0, 1], [0, 2], [1, 2]])
    got = _kernels._pair_min_distances(pts, starts, counts, pairs)
    runs = [pts[s : s + c] for s, c in zip(starts, counts, strict=True)]
    for (a, b), d in zip(pairs, got, strict=True):
        want = np.linalg.norm(runs[a][:, None] - runs[b][None], axis=2).min()
        assert d == pytest.approx(want, rel=1e-12)


def test_inside_convex_polygon_kernel_on_hand_placed_points():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # counter-clockwise
    pts = np.zeros((1, 5, 3), np.float32)
    pts[0, :, :2] = [[0.5, 0.5], [1.5, 0.5], [0.5, -0.1], [1.0, 0.5], [0.2, 0.9]]
    mask = np.array([[True, True, True, True, False]])
    got = _kernels._inside_convex(pts, mask, square)
    np.testing.assert_array_equal(got, [[True, False, False, True, False]])  # edge = inside
