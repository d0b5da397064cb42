"""The real-frame path end to end: OSD labels, the shipped real model, the OSD evaluation.

Runs on the two OSD frames shipped in ``perception/samples`` and three in ``tests/data/osd``;
the full figures (OSD test0-39) are in BENCHMARKS.md
(``python -m experiments.evaluate.perception --osd ../shared/data/osd/test``).
"""

from pathlib import Path

import numpy as np
import pytest

from experiments.evaluate.osd import evaluate_osd, matched_objects, object_overlap
from experiments.evaluate.osd_scenes import load_scene, object_truth, scene_names
from perception import REAL_CONFIG, config_for, load_default_model, sample_frame

SAMPLES = Path(sample_frame("test20")[0]).parent


def test_object_truth_follows_the_osd_label_convention():
    labels = np.array([[0, 1, 20, 29], [30, 35, 41, 1]], dtype=np.uint16)
    np.testing.assert_array_equal(object_truth(labels), [[-1, -1, 0, 0], [1, 1, 2, -1]])
    assert scene_names(SAMPLES) == ["learn37", "test20"]


def test_hypotheses_match_objects_by_pixel_iou():
    seg = np.array([[0, 0, 1, 1, 2, -1]])
    truth = np.array([[0, 0, 0, 0, 1, 1]])
    overlap = object_overlap(seg, truth, 3)
    np.testing.assert_array_equal(overlap, [[2, 0], [2, 0], [0, 1]])
    sizes, objects = np.array([2, 2, 1]), np.array([4, 2])
    # {0, 1} is object 0 exactly; {2} covers half of object 1 (IoU 0.5); {0} has IoU 0.5.
    np.testing.assert_array_equal(matched_objects([(0, 1), (2,)], overlap, sizes, objects), [1, 0])
    np.testing.assert_array_equal(matched_objects([(0,)], overlap, sizes, objects), [0, 0])


def test_shipped_real_model_carries_its_provenance():
    model = load_default_model("real")
    assert model.info["domain"] == "real"
    assert model.info["segment_config"] == REAL_CONFIG.to_dict()
    assert model.info["train_config"]["osd_split"] == "learn"
    assert model.info["scenes"]["train"] == {"real": 45}
    assert model is not load_default_model("sim")
    with pytest.raises(ValueError, match="unknown domain 'kinect'"):
        load_default_model("kinect")
    with pytest.raises(ValueError, match="unknown domain"):
        config_for("osd")


def test_pipeline_on_the_shipped_real_frames():
    ev = evaluate_osd(SAMPLES, warm_up=False)
    s = ev.summary()
    assert s["scenes"] == 2 and s["objects"] == 5
    assert s["patches_per_object_median"] <= 6 and s["purity_pooled"] >= 0.95
    assert s["coverage"] >= 0.9
    # Same-object touching pairs are near certain; the three box-on-box edges of test20 are not
    # all above 0.5 (the two boxes must stay separable), and the sampler converges.
    t = s["touching_pairs"]
    assert t["auc"] >= 0.9 and t["brier"] <= 0.1
    assert all(ev.coalesced) and min(ev.ess_min) >= 200
    scene = load_scene(SAMPLES, "test20")
    assert scene.camera["depth_range"] == (0.4, 4.0) and scene.truth.max() == 1


def test_pipeline_on_three_osd_test_scenes():
    """Three OSD test scenes with objects stacked or touching, shipped in ``tests/data/osd``
    (copies of ``test16``, ``test26`` and ``test33`` of the OSD test split, pixel for pixel), so
    the test needs nothing outside the repository."""
    folder = Path(__file__).resolve().parents[1] / "data" / "osd"
    ev = evaluate_osd(folder, names=["test16", "test26", "test33"], warm_up=False)
    s = ev.summary()
    assert s["purity_pooled"] >= 0.9 and s["patches_per_object_median"] <= 8
    assert s["touching_pairs"]["auc"] >= 0.9
    assert s["cftp_coalesced_fraction"] >= 2 / 3 and s["most_likely_matches_object"] >= 0.5
