"""The real-data path: table pose from depth, RGB-D files, unit errors, array-likes."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from perception_flat import box_frame

from experiments.evaluate.osd_scenes import object_truth
from perception import (
    KINECT_INTRINSICS,
    backproject,
    camera_from_table,
    load_rgbd,
    sample_frame,
    segment,
)

K = np.array([[100.0, 0, 79.5], [0, 100.0, 59.5], [0, 0, 1]])


def tilted_table_depth(box=True):
    """Depth of the plane through (0, 0, 1) with normal n (camera frame), and a 4 cm box."""
    n = np.array([0.0, -0.6, -0.8])  # faces the camera: n . (0 - p) > 0 on the plane
    u, v = np.meshgrid(np.arange(160), np.arange(120))
    ray = np.stack([(u - 79.5) / 100, (v - 59.5) / 100, np.ones_like(u, float)], axis=-1)
    on = np.array([0.0, 0.0, 1.0])
    depth = (on @ n) / (ray @ n)  # z of the ray's hit: ray * t with n . (ray t - on) = 0
    if box:  # a raised square: the plane shifted 4 cm toward the camera
        inside = (abs(u - 80) < 15) & (abs(v - 60) < 15)
        depth = np.where(inside, ((on + 0.04 * n) @ n) / (ray @ n), depth)
    return depth.astype(np.float32), n


def test_camera_from_table_puts_the_dominant_plane_at_z_zero():
    depth, n = tilted_table_depth()
    cam = camera_from_table(depth, K)
    assert cam["width"] == 160 and cam["height"] == 120 and cam["depth_range"] == (0.4, 4.0)
    t = cam["cam_to_world"]
    np.testing.assert_allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(t[:3, :3]), 1.0, atol=1e-9)
    np.testing.assert_allclose(t[:3, :3] @ n, [0, 0, 1], atol=1e-6)  # normal -> world +z
    p = backproject(depth, cam)
    u, v = np.meshgrid(np.arange(160), np.arange(120))
    raised = (abs(u - 80) < 15) & (abs(v - 60) < 15)
    np.testing.assert_allclose(p[~raised][:, 2], 0.0, atol=1e-5)
    np.testing.assert_allclose(p[raised][:, 2], 0.04, atol=1e-5)
    assert t[2, 3] > 0  # the camera is above the table
    again = camera_from_table(depth.copy(), K)
    np.testing.assert_array_equal(again["cam_to_world"], t)


def test_camera_from_table_on_a_real_frame_and_segment_runs_on_it():
    rgb_path, depth_path, label_path = sample_frame("test20")
    rgb, depth = load_rgbd(rgb_path, depth_path)
    assert rgb.dtype == np.uint8 and rgb.shape == (480, 640, 3)
    np.testing.assert_array_equal(rgb, cv2.imread(str(rgb_path))[..., ::-1])
    raw = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.float32
    np.testing.assert_allclose(depth, raw / 1000.0, rtol=1e-6)
    labels = cv2.imread(str(label_path), cv2.IMREAD_UNCHANGED)
    cam = camera_from_table(depth, KINECT_INTRINSICS)
    z = backproject(depth, cam)[..., 2]
    table = (labels == 1) & np.isfinite(z)
    # Kinect noise is ~3 mm at this range: the table's points lie within a few mm of z = 0
    assert np.median(np.abs(z[table])) < 0.003
    truth = object_truth(labels)
    assert np.nanmedian(z[truth >= 0]) > 0.03
    g = segment(rgb, depth, cam)
    assert g.n_segments > 0 and (g.segment_map[truth < 0] >= 0).mean() < 0.01


@pytest.mark.parametrize(
    ("factor", "dtype", "unit"),
    [(1000, np.float32, "millimetres"), (100, np.float64, "centimetres"), (1000, np.uint16, "mm")],
)
def test_depth_in_other_units_is_named(factor, dtype, unit):
    depth, _ = tilted_table_depth()
    scaled = (depth * factor).astype(dtype)
    with pytest.raises(ValueError, match=unit if unit != "mm" else "uint16.*millimetres"):
        camera_from_table(scaled, K)
    _, _, _, cam = box_frame([])
    rgb = np.zeros((120, 160, 3), np.uint8)
    with pytest.raises(ValueError, match="millimetres|centimetres"):
        segment(rgb, scaled, cam)


def test_segment_accepts_nested_lists_like_arrays():
    boxes = [
        (-0.03, 0.0, -0.02, 0.02, 0.03, (200, 30, 30)),
        (0.0, 0.03, -0.02, 0.02, 0.05, (30, 30, 200)),
    ]
    rgb, depth, _, cam = box_frame(boxes)
    a = segment(rgb, depth, cam)
    b = segment(rgb.tolist(), depth.tolist(), cam)
    assert a.n_segments == b.n_segments == 2
    np.testing.assert_array_equal(a.segment_map, b.segment_map)
    np.testing.assert_array_equal(a.prob, b.prob)
    with pytest.raises(ValueError, match="2-D array"):
        segment(rgb, depth.ravel().tolist(), cam)


def test_load_rgbd_names_a_bad_file(tmp_path):
    rgb_path, depth_path, _ = sample_frame("test20")
    with pytest.raises(ValueError, match="cannot read a depth image"):
        load_rgbd(rgb_path, tmp_path / "missing.png")
    with pytest.raises(ValueError, match="16-bit"):
        load_rgbd(rgb_path, rgb_path)
    with pytest.raises(ValueError, match="no sample frame"):
        sample_frame("test99")


def test_readme_real_frame_example_runs(capsys):
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = text.split("### Real RGB-D frames", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    graph, dist = namespace["graph"], namespace["compositions"]
    assert 2 <= graph.n_segments <= 12  # two boxes, at most six patches each
    assert dist.cftp_coalesced
    assert re.fullmatch(r"\d+ patches; \d+ object hypotheses\n", capsys.readouterr().out)


def test_package_docstring_real_frame_example_runs():
    """The ``Real frames`` block of ``perception``'s docstring, run as written."""
    import textwrap

    import perception

    block = perception.__doc__.split("Real frames", 1)[1].split("::\n", 1)[1]
    code = textwrap.dedent(block.split("\n\n", 1)[0])
    namespace: dict = {"segment": segment}
    exec(compile(code, "perception/__init__.py", "exec"), namespace)
    assert namespace["graph"].n_segments > 0


def test_camera_from_table_refuses_a_frame_without_a_dominant_plane():
    # Uniformly random depth: its best plane holds ~1.5% of the pixels, and about half of
    # them lie below any plane through it: nothing is supported there.
    noise = np.random.default_rng(0).uniform(0.5, 3.0, (120, 160)).astype(np.float32)
    with pytest.raises(ValueError, match=r"no table in the depth image: 5\d\.\d% .* lie below"):
        camera_from_table(noise, K)
    # A table with a box on it keeps its plane (the box's top is 7% of the pixels).
    depth, _ = tilted_table_depth()
    assert camera_from_table(depth, K)["width"] == 160


def test_camera_from_table_keeps_the_table_of_the_least_planar_real_frames():
    """The three OSD frames whose table holds the smallest share of the pixels (of all 85:
    test19 0.769, test12 0.773, learn39 0.775), from ``../shared/data/osd`` (CI's layout):
    still far above the threshold. Skipped, saying why, where the frames are absent."""
    from experiments.evaluate.osd_scenes import default_osd_root

    root = default_osd_root()
    frames = [root / "test" / "test19", root / "test" / "test12", root / "learn" / "learn39"]
    if not all(Path(f"{f}_depth.png").exists() for f in frames):
        pytest.skip(f"no OSD frames in {root} (set BRICKPILE_OSD to the root of learn/, test/)")
    for f in frames:
        depth = load_rgbd(f"{f}_rgb.png", f"{f}_depth.png")[1]
        assert camera_from_table(depth, KINECT_INTRINSICS)["width"] == 640, f.name


def _covered(depth, cam, rows, cols, height):
    """``depth`` with a flat object top ``height`` m above the table over the pixel block
    (rows, cols): each ray's hit on the plane z = height, where it is nearer (a z-buffer)."""
    r, t = cam["cam_to_world"][:3, :3], cam["cam_to_world"][:3, 3]
    k = cam["intrinsics"]
    v, u = np.mgrid[rows, cols]
    ray = np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones(u.shape)], -1)
    top = (height - t[2]) / (ray @ r[2])
    out = depth.copy()
    block = out[rows, cols]
    out[rows, cols] = np.where(block > 0, np.minimum(block, top), 0).astype(np.float32)
    return out


def test_camera_from_table_finds_a_table_mostly_covered_by_an_object():
    """OSD learn0 with a 6 cm high flat top over most of the frame: the table shows in
    10.5% of the pixels, the top in 76%. The table is what supports the rest (nothing lies
    below it), not the largest plane."""
    from experiments.evaluate.osd_scenes import default_osd_root

    frame = default_osd_root() / "learn" / "learn0"
    if not Path(f"{frame}_depth.png").exists():
        pytest.skip(f"no OSD frames in {default_osd_root()} (set BRICKPILE_OSD)")
    depth = load_rgbd(f"{frame}_rgb.png", f"{frame}_depth.png")[1]
    bare = camera_from_table(depth, KINECT_INTRINSICS)
    covered = _covered(depth, bare, slice(150, 480), slice(60, 600), 0.06)
    seen = (covered >= 0.4) & (covered <= 4.0)  # the pixels in camera_from_table's range
    z = backproject(covered, bare)[..., 2][seen]
    assert 0.10 < np.mean(np.abs(z) < 0.008) < 0.11 and np.mean(np.abs(z - 0.06) < 0.008) > 0.75
    cam = camera_from_table(covered, KINECT_INTRINSICS)
    up, up_bare = cam["cam_to_world"][2, :3], bare["cam_to_world"][2, :3]
    assert np.degrees(np.arccos(np.clip(up @ up_bare, -1, 1))) < 1.0  # the same plane
    assert abs(cam["cam_to_world"][2, 3] - bare["cam_to_world"][2, 3]) < 0.01  # not 6 cm up
    z = backproject(covered, cam)[..., 2][seen]
    assert np.mean(np.abs(z - 0.06) < 0.01) > 0.75  # the object's top stands 6 cm high


def test_camera_from_table_takes_a_bare_plane_and_refuses_what_floats_above_nothing():
    u, v = np.meshgrid(np.arange(160), np.arange(120))
    # A bare table seen from above (the task done) is a table: z = 0 on it, nothing above.
    bare = np.full((120, 160), 2.0, np.float32) + 0.001 * (u - 80) / 80
    cam = camera_from_table(bare, K)
    z = backproject(bare, cam)[..., 2]
    assert np.abs(z).max() < 0.004
    depth, _ = tilted_table_depth()  # a box on a table: a table top
    assert camera_from_table(depth, K)["width"] == 160
    # A plane floating in front of random depth (half the frame each): the plane supports
    # nothing behind it, and no plane through the random half supports the rest.
    floating = np.where(u < 80, 1.0, np.random.default_rng(1).uniform(1.5, 3.0, u.shape))
    with pytest.raises(ValueError, match=r"no table in the depth image: .* lie below"):
        camera_from_table(floating.astype(np.float32), K)
