"""learned-grasp: candidates from a height map, the crop, the weights file, bounds, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents import Belief, Frame, make_agent
from agents.detector import (
    CROP_CELL,
    CROP_LOW,
    CROP_SIZE,
    HEIGHT_CELL,
    MAP_HALF,
    DetectorModel,
    HeightMap,
    LearnedGrasp,
    grasp_candidates,
    grasp_crops,
    load_detector,
    top_surfaces,
    weight_shapes,
)
from agents.grasp import OPENINGS
from agents.hand import CLEARANCE_CAP
from brickpile.interface import (
    ACTION_HIGH,
    ACTION_LOW,
    ACTION_SPACE_HIGH,
    ACTION_SPACE_LOW,
    PRECLOSE_MAX,
)
from envs.jaco import FINGER_OPEN

BRICK_H = 0.0192


def _flat_map() -> HeightMap:
    n = int(round(2 * MAP_HALF / HEIGHT_CELL))
    return HeightMap(np.zeros((n, n)), np.ones((n, n), bool), np.array([-MAP_HALF, -MAP_HALF]))


def _with_brick(hmap: HeightMap, centre, size, yaw=0.0, height=BRICK_H) -> HeightMap:
    """Raise the cells whose centres lie inside a (size x, size y) rectangle turned by yaw."""
    n = hmap.heights.shape[0]
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    xy = hmap.centres(ix.ravel(), iy.ravel()) - np.asarray(centre)
    c, s = np.cos(yaw), np.sin(yaw)
    u, v = xy @ np.array([c, s]), xy @ np.array([-s, c])
    inside = ((np.abs(u) < size[0] / 2) & (np.abs(v) < size[1] / 2)).reshape(n, n)
    heights = np.where(inside, height, hmap.heights)
    return HeightMap(heights, hmap.known, hmap.origin)


def test_lone_brick_candidates_straddle_it_with_the_exact_yaw():
    # A 16 x 32 mm brick top (a 1x2 Duplo) with its edges on cell boundaries, short side along x.
    hmap = _with_brick(_flat_map(), (0.05, -0.02), (0.016, 0.032))
    labels, count = top_surfaces(hmap)
    assert count == 1 and (labels == 1).sum() == 8 * 16
    cands = grasp_candidates(hmap, labels)
    # Placements: across the minor axis at the centre and +-8 mm along the brick (length 32 mm
    # >= 1.5 x 16), across the major axis (32 mm <= 40 mm); two hand orientations each; three
    # openings per pose.
    assert len(cands.poses) == 8 and len(cands) == 8 * len(OPENINGS)
    assert set(np.round(cands.commands[:, 4], 12)) == set(np.round(OPENINGS, 12))
    z = BRICK_H - 0.015  # the planner's height rule on a flat top: 15 mm below it
    np.testing.assert_allclose(cands.poses[:, 2], z, atol=1e-12)
    minor = np.isclose(cands.scalars[:, 3], 0.016, atol=1e-9)
    major = np.isclose(cands.scalars[:, 3], 0.032, atol=1e-9)
    assert minor.sum() == 6 * len(OPENINGS) and major.sum() == 2 * len(OPENINGS)
    yaw = cands.commands[:, 3]
    # Closing across the minor axis is along x (yaw 0 or pi), across the major along y.
    np.testing.assert_allclose(np.abs(np.sin(yaw[minor])), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.cos(yaw[major])), 0.0, atol=1e-9)
    np.testing.assert_allclose(cands.commands[major, :2], [[0.05, -0.02]] * major.sum(), atol=1e-9)
    ys = sorted(set(np.round(cands.commands[minor, 1], 9)))
    np.testing.assert_allclose(ys, [-0.028, -0.02, -0.012], atol=1e-9)
    np.testing.assert_allclose(cands.commands[minor, 0], 0.05, atol=1e-9)
    # Nothing else on the table: the fingers' path is clear of neighbours.
    np.testing.assert_array_equal(cands.scalars[:, 0], CLEARANCE_CAP)


def test_turned_brick_candidates_follow_its_yaw():
    yaw0 = 0.3
    hmap = _with_brick(_flat_map(), (0.0, 0.0), (0.016, 0.064), yaw=yaw0)
    cands = grasp_candidates(hmap)
    minor = np.isclose(cands.scalars[:, 3], 0.016, atol=0.003)
    assert minor.any()
    # Yaw mod pi within 0.03 rad of the brick's (the rectangle is fitted to 2 mm cells).
    diff = (cands.commands[minor, 3] - yaw0 + np.pi / 2) % np.pi - np.pi / 2
    assert np.all(np.abs(diff) < 0.03)
    # The grasp centres lie on the brick's long axis.
    along_minor = cands.commands[minor, :2] @ np.array([np.cos(yaw0), np.sin(yaw0)])
    assert np.all(np.abs(along_minor) < 0.002)


def test_stacked_brick_is_its_own_surface_and_a_neighbour_to_the_lower():
    # A 1x2 brick lying across the far end of a 1x4, overhanging it on +x where finger 1 of a
    # grasp across the lower brick comes down.
    hmap = _with_brick(_flat_map(), (0.0, 0.0), (0.016, 0.064))
    hmap = _with_brick(hmap, (0.012, 0.024), (0.032, 0.016), height=2 * BRICK_H)
    labels, count = top_surfaces(hmap)
    assert count == 2
    cands = grasp_candidates(hmap, labels)
    top = cands.scalars[:, 5]
    lower, upper = np.isclose(top, BRICK_H), np.isclose(top, 2 * BRICK_H)
    assert lower.any() and upper.any()
    # Grasping the lower brick near the upper puts a finger into it (every candidate there);
    # 16 mm off the lower brick's centre, away from it, some hand orientation keeps 14 mm clear.
    near = lower & (cands.commands[:, 1] > 0.0)
    far = lower & (cands.commands[:, 1] < -0.01)
    assert near.any() and cands.scalars[near, 0].max() < 0
    assert cands.scalars[far, 0].max() > 0.014


def test_crop_geometry_in_the_grasp_frame():
    # A 16 mm square bump, 30 mm high, over table x 14..30 mm, y 22..38 mm.
    hmap = _with_brick(_flat_map(), (0.022, 0.030), (0.016, 0.016), height=0.03)
    labels, count = top_surfaces(hmap)
    assert count == 1
    z = 0.01
    # Grasp centre 1 mm off the origin, so that crop cells sample height-map cell centres.
    pose = np.array([[0.001, 0.001, z, np.pi / 2]])
    crop = grasp_crops(hmap, labels, pose, np.array([1]))[0]
    # yaw pi/2: grasp x = table y, grasp y = (sin, -cos) = table x. Crop cell i samples table
    # y = 0.001 + (i + 0.5 - 16) * 0.004, inside 22..38 mm for i = 21..24; cell j table x
    # = 0.001 + (j + 0.5 - 16) * 0.004, inside 14..30 mm for j = 19..22.
    bump = np.argwhere(crop[0] > 0)
    assert bump.min(axis=0).tolist() == [21, 19] and bump.max(axis=0).tolist() == [24, 22]
    assert len(bump) == 16
    np.testing.assert_allclose(crop[0, 23, 21], 0.03 - z, atol=1e-7)
    np.testing.assert_allclose(crop[0, 0, 0], -z, atol=1e-7)  # the table, 10 mm below
    np.testing.assert_array_equal(crop[1], crop[0] > 0)  # the surface channel: the bump
    assert not crop[2].any()  # every cell known
    # Off the map: the table (clipped), unknown.
    edge = grasp_crops(hmap, labels, np.array([[MAP_HALF, 0.0, 0.05, 0.0]]), np.array([1]))[0]
    assert edge[2, CROP_SIZE - 1, 0] == 1 and edge[0, CROP_SIZE - 1, 0] == CROP_LOW
    assert edge[2, 0, 0] == 0
    assert CROP_SIZE * CROP_CELL == pytest.approx(0.128)


def _random_model(tmp_path, threshold=0.2, **meta_overrides):
    from experiments.train.grasp_detector import write_model

    rng = np.random.default_rng(0)
    weights = {
        k: (0.1 * rng.standard_normal(s)).astype(np.float32) for k, s in weight_shapes().items()
    }
    weights["scalar_scale"] = np.abs(weights["scalar_scale"]) + 0.01
    path = tmp_path / "det.json"
    write_model(path, weights, {"threshold": threshold}, "test")
    if meta_overrides:
        meta = json.loads(path.read_text())
        meta.update(meta_overrides)
        path.write_text(json.dumps(meta))
    return path, weights


def test_weights_file_refusals(tmp_path):
    path, weights = _random_model(tmp_path)
    model = load_detector(path)
    assert model.threshold == 0.2
    with pytest.raises(ValueError, match="does not exist"):
        make_agent("learned-grasp", path=tmp_path / "missing.json")
    (tmp_path / "a").mkdir()
    bad, _ = _random_model(tmp_path / "a", crop_size=48)
    with pytest.raises(
        ValueError, match=r"det\.json was trained for crop_size=48, this agent uses crop_size=32"
    ):
        make_agent("learned-grasp", path=bad)
    (tmp_path / "b").mkdir()
    cell, _ = _random_model(tmp_path / "b", crop_cell=0.003)
    with pytest.raises(ValueError, match="crop_cell=0.003"):
        LearnedGrasp(path=cell)
    # Weights changed after the digest was recorded.
    np.savez_compressed(tmp_path / "det.npz", **{**weights, "f2.bias": np.ones(1, np.float32)})
    with pytest.raises(ValueError, match=r"det\.npz: SHA-256 .* differs"):
        load_detector(path)
    # Weights of another shape with a matching digest: a network for another crop.
    from agents.detector import file_digest

    np.savez_compressed(
        tmp_path / "det.npz", **{**weights, "f1.weight": np.zeros((64, 10), np.float32)}
    )
    meta = json.loads(path.read_text())
    meta["sha256"] = file_digest(tmp_path / "det.npz")
    path.write_text(json.dumps(meta))
    with pytest.raises(
        ValueError, match=r"f1.weight has shape \(64, 10\), this agent's crop needs \(64, 518\)"
    ):
        load_detector(path)
    (tmp_path / "det.npz").unlink()
    with pytest.raises(ValueError, match="names weights .*det.npz, which do not exist"):
        load_detector(path)


def _synthetic_frame(bricks) -> Frame:
    """A camera 1 m above the table looking straight down (1 mm per pixel), bricks as boxes."""
    h, w, f = 480, 640, 1000.0
    camera = {
        "intrinsics": np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]]),
        "cam_to_world": np.array(
            [[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, 1.0], [0, 0, 0, 1.0]]
        ),
        "width": w,
        "height": h,
        "depth_range": (0.3, 3.0),
    }
    v, u = np.mgrid[0:h, 0:w]
    x, y = (u + 0.5 - w / 2) / f, -(v + 0.5 - h / 2) / f  # table coordinates at depth 1
    depth = np.ones((h, w))
    for (cx, cy), (sx, sy), top in bricks:
        inside = (np.abs(x - cx) < sx / 2) & (np.abs(y - cy) < sy / 2)
        depth[inside] = 1.0 - top
    rgb = np.zeros((h, w, 3), np.uint8)
    return Frame(rgb, depth.astype(np.float32), camera, None)


def _belief(frame: Frame) -> Belief:
    return Belief(None, None, (), {}, (), None, 0, {}, frame)  # type: ignore[arg-type]


def test_actions_inside_the_action_bounds_and_deterministic(tmp_path):
    path, _ = _random_model(tmp_path, threshold=0.0)
    # Bricks near the workspace's edge too: candidates beyond the bounds are left out.
    frame = _synthetic_frame(
        [((0.0, 0.0), (0.032, 0.064), BRICK_H), ((0.05, 0.1), (0.016, 0.032), BRICK_H),
         ((0.0, 0.22), (0.032, 0.032), 2 * BRICK_H), ((0.15, -0.2), (0.016, 0.032), BRICK_H)]
    )  # fmt: skip
    agent = LearnedGrasp(path=path)
    from agents.detector import score_frame

    scored = score_frame(frame, agent.model)
    assert len(scored.candidates) > 20
    cmds = scored.candidates.commands
    assert cmds.dtype == np.float64 and cmds.shape[1] == 5
    # The env's Box(5) bounds: [x, y, z, yaw] and the opening between open and PRECLOSE_MAX.
    assert ACTION_LOW[4] == np.float32(FINGER_OPEN) and ACTION_HIGH[4] == np.float32(PRECLOSE_MAX)
    assert np.all((cmds >= ACTION_SPACE_LOW) & (cmds <= ACTION_SPACE_HIGH))
    a = agent.decide(_belief(frame))
    b = LearnedGrasp(path=path, seed=5).decide(_belief(frame))
    assert not a.stop and a.action.dtype == np.float64
    np.testing.assert_array_equal(a.action, b.action)
    assert a.success == b.success == pytest.approx(scored.probability.max())
    assert np.all((a.action >= ACTION_SPACE_LOW) & (a.action <= ACTION_SPACE_HIGH))
    # A frame of another size than the training images is refused, naming both.
    small = Frame(frame.rgb[:240, :320], frame.depth[:240, :320], frame.camera, None)
    with pytest.raises(ValueError, match=r"det\.json was trained on \[480, 640\] .* \[240, 320\]"):
        agent.decide(_belief(small))
    # Threshold: no candidate exceeds 1, so the agent stops.
    assert LearnedGrasp(path=path, threshold=1.0).decide(_belief(frame)).stop
    # An empty table: no candidate.
    assert agent.decide(_belief(_synthetic_frame([]))).stop


def test_numpy_forward_matches_torch(tmp_path):
    torch = pytest.importorskip("torch")
    from experiments.train.grasp_detector import _torch_net

    path, weights = _random_model(tmp_path)
    model = load_detector(path)
    net = _torch_net(len(weights["scalar_mean"]))
    net.load_state_dict({k: torch.tensor(v) for k, v in weights.items() if "." in k})
    rng = np.random.default_rng(1)
    crops = np.stack(
        [rng.uniform(-0.03, 0.06, (4, 32, 32)), rng.random((4, 32, 32)) < 0.5,
         rng.random((4, 32, 32)) < 0.1], axis=1
    ).astype(np.float32)  # fmt: skip
    scalars = rng.standard_normal((4, 6))
    x = crops.copy()
    x[:, 0] *= 100.0
    s = (scalars - weights["scalar_mean"]) / weights["scalar_scale"]
    with torch.no_grad():
        ref = torch.sigmoid(net(torch.tensor(x), torch.tensor(s.astype(np.float32)))).numpy()
    np.testing.assert_allclose(model.probability(crops, scalars), ref, rtol=1e-4, atol=1e-6)
    assert isinstance(model, DetectorModel)


def test_threshold_choice_on_a_hand_computed_case():
    from experiments.train.grasp_detector import choose_threshold

    prob = np.array([0.05, 0.1, 0.2, 0.3, 0.4, 0.6, 0.8])
    labels = np.array([0, 0, 0, 1, 0, 1, 1])
    # Cumulative success share by rising prediction: 0, 0, 0, 1/4, 1/5, 2/6, 3/7.
    assert choose_threshold(prob, labels, rate=0.05) == 0.2
    assert choose_threshold(prob, labels, rate=0.25) == 0.4
    assert choose_threshold(np.array([0.5]), np.array([1]), rate=0.05) == 0.0


def test_fit_report_and_write_round_trip(tmp_path):
    pytest.importorskip("torch")
    from experiments.train.grasp_detector import fit_and_report, write_model

    rng = np.random.default_rng(2)
    n = 60
    scalars = rng.standard_normal((n, 6))
    crops = rng.uniform(-0.03, 0.06, (n, 3, 32, 32)).astype(np.float16)
    reward = (scalars[:, 0] > 0).astype(np.float64)  # success follows the clearance
    data = {
        "scene": np.repeat(np.arange(10), 6),
        "selector": np.tile([0, 0, 0, 1, 0, 1], 10),
        "crop": crops,
        "scalars": scalars,
        "reward": reward,
        "scene_seconds": np.full(n, 2.0),
    }
    weights, report = fit_and_report(data, seed=0, epochs=20)
    assert report["attempts"] == 60 and report["scenes"] == 10 and report["held_out_scenes"] == 2
    assert report["held_out"]["n"] == 12 and report["seconds_per_attempt"] == 2.0
    assert report["train"]["auc"] > 0.9  # the clearance scalar separates the training attempts
    assert 0.0 <= report["threshold"] <= 1.0
    assert sum(r["n"] for r in report["held_out"]["reliability"]) == 12
    write_model(tmp_path / "m.json", weights, report, "test")
    assert load_detector(tmp_path / "m.json").threshold == report["threshold"]


def test_shipped_detector_loads_for_this_crop():
    agent = make_agent("learned-grasp")
    assert isinstance(agent, LearnedGrasp) and agent.name == "learned-grasp"
    meta = agent.model.meta
    assert meta["image_size"] == [480, 640] and meta["crop_size"] == CROP_SIZE
    assert 0.0 <= agent.threshold < 0.5
    assert meta["report"]["held_out"]["n"] > 0


@pytest.mark.parametrize("shape", [(1, 1), (1, 5), (2, 2), (7, 3), (12, 11)])
def test_median_kernel_is_scipys_median_filter(shape):
    from scipy import ndimage

    from agents._height_kernels import median3x3

    rng = np.random.default_rng(sum(shape))
    for values in (rng.standard_normal(shape), rng.integers(0, 3, shape).astype(np.float64)):
        assert np.array_equal(median3x3(values), ndimage.median_filter(values, size=3))


def _highest_reference(pts: np.ndarray, n: int) -> np.ndarray:
    """np.maximum.at of the finite points' z over the cells in range (-inf elsewhere)."""
    top = np.full(n * n, -np.inf)
    idx = np.floor((pts[:, :2] + MAP_HALF) / HEIGHT_CELL).astype(np.int64)
    keep = np.all((idx >= 0) & (idx < n), axis=1) & np.isfinite(pts[:, 2])
    np.maximum.at(top, idx[keep, 0] * n + idx[keep, 1], pts[keep, 2])
    return top


def test_height_map_kernel_is_the_highest_point_per_cell():
    from agents._height_kernels import highest_per_cell
    from agents.detector import height_map_from_points

    rng = np.random.default_rng(5)
    pts = rng.uniform(-0.45, 0.45, (4000, 3))  # some beyond MAP_HALF
    pts[:500, :2] = np.round(pts[:500, :2], 2)  # many points per cell, some on cell edges
    pts[::17, 2] = np.nan
    pts[::19, 2] = -np.inf
    n, origin = int(round(2 * MAP_HALF / HEIGHT_CELL)), np.array([-MAP_HALF, -MAP_HALF])
    top = _highest_reference(pts, n)
    assert 2000 < np.isfinite(top).sum() < 3400  # cells of several points among them
    assert np.array_equal(highest_per_cell(pts, origin, HEIGHT_CELL, n, -np.inf), top)
    assert np.array_equal(height_map_from_points(pts).known.ravel(), np.isfinite(top))
    # float32 points (as back-projected), those not above z_above left out
    pts32 = pts.astype(np.float32)
    wide = pts32.astype(np.float64)
    high = _highest_reference(wide[~(wide[:, 2] <= 0.1)], n)
    assert np.array_equal(highest_per_cell(pts32, origin, HEIGHT_CELL, n, 0.1), high)
