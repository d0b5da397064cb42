"""segment(): the SegmentGraph contract and pair probabilities, with a model trained here on
rendered piles of one box size and scored on piles of another."""

import numpy as np
import pytest
from perception_synth import render_pile, synth_model

from experiments.evaluate.quality import pair_truth, patch_shares, probability_quality
from perception import backproject, segment


@pytest.fixture(scope="module")
def model():
    return synth_model()


@pytest.fixture(scope="module")
def scene():
    return render_pile(900, n_boxes=12)


def test_segment_graph_honours_its_contract(model, scene):
    rgb, depth, seg, cam = scene
    g = segment(rgb, depth, cam, model)
    n = g.n_segments
    assert n > 5
    assert g.segment_map.shape == depth.shape and g.segment_map.dtype == np.int32
    assert g.segment_map.min() == -1 and g.segment_map.max() == n - 1
    assert len(g.points) == n and all(p.dtype == np.float32 for p in g.points)
    counts = np.bincount(g.segment_map[g.segment_map >= 0], minlength=n)
    np.testing.assert_array_equal([len(p) for p in g.points], counts)
    cloud = backproject(depth, cam)
    for k in (0, n // 2, n - 1):
        np.testing.assert_array_equal(
            np.sort(g.points[k], axis=0), np.sort(cloud[g.segment_map == k], axis=0)
        )
        np.testing.assert_allclose(g.centroids[k], g.points[k].mean(axis=0), atol=1e-5)
    assert min(p[:, 2].min() for p in g.points) > 0.005  # table removed
    assert g.colors.shape == (n, 3) and (g.colors >= 0).all() and (g.colors <= 1).all()
    np.testing.assert_allclose(np.linalg.norm(g.normals, axis=1), 1.0, atol=1e-9)
    to_cam = cam["cam_to_world"][:3, 3] - g.centroids
    assert (np.einsum("ij,ij->i", g.normals, to_cam) > 0).all()
    e = g.edges
    assert e.dtype == np.int64 and e.ndim == 2 and e.shape[1] == 2 and len(e) > 0
    assert (e[:, 0] < e[:, 1]).all()
    assert [tuple(r) for r in e] == sorted({tuple(r) for r in e})
    p = g.prob
    assert p.shape == (n, n) and p.dtype == np.float64
    np.testing.assert_array_equal(p, p.T)
    np.testing.assert_array_equal(np.diag(p), 1.0)
    off = p[~np.eye(n, dtype=bool)]
    assert (off > 0).all() and (off < 1).all()
    # groups: a partition into connected components of the edge graph
    members = np.sort(np.concatenate(g.groups))
    np.testing.assert_array_equal(members, np.arange(n))
    group_of = g.group_of()
    assert (group_of[e[:, 0]] == group_of[e[:, 1]]).all()
    for grp in g.groups:
        assert (np.diff(grp) > 0).all()
        reached, frontier = {int(grp[0])}, [int(grp[0])]
        while frontier:
            a = frontier.pop()
            for i, j in e:
                for x, y in ((i, j), (j, i)):
                    if x == a and y not in reached:
                        reached.add(int(y))
                        frontier.append(int(y))
        assert reached == set(grp.tolist())


def test_segment_is_deterministic(model, scene):
    rgb, depth, _, cam = scene
    a, b = segment(rgb, depth, cam, model), segment(rgb, depth, cam, model)
    np.testing.assert_array_equal(a.segment_map, b.segment_map)
    np.testing.assert_array_equal(a.prob, b.prob)
    np.testing.assert_array_equal(a.edges, b.edges)


def test_probabilities_separate_same_and_different_objects_on_unseen_sizes(model):
    probs, outcomes = [], []
    for seed in (901, 902, 903):
        rgb, depth, seg, cam = render_pile(seed, n_boxes=12)
        g = segment(rgb, depth, cam, model)
        majority, _ = patch_shares(g.segment_map, seg)
        probs.append(g.prob[g.edges[:, 0], g.edges[:, 1]])
        outcomes.append(pair_truth(majority, g.edges))
    q = probability_quality(np.concatenate(probs), np.concatenate(outcomes))
    assert q["n"] > 60 and 0.2 < q["positive_rate"] < 0.9
    assert q["auc"] >= 0.9
    assert q["brier"] < 0.12
    assert model.info["neighbour"]["validation_sim"]["auc"] >= 0.9


def test_perception_segment_is_the_function_not_a_module():
    from pathlib import Path

    import perception
    from perception import pipeline

    assert perception.segment is pipeline.segment and callable(perception.segment)
    package = Path(perception.__file__).parent
    assert not (package / "segment.py").exists() and not (package / "segment").exists()
