"""The shipped model on BrickPile-v0: its provenance, and quality on brick piles it never saw.

Full-scale figures (50 scenes) are in BENCHMARKS.md; this checks the same measures on a few
scenes, with seeds from the evaluation range (training used ``objects="training"``).
"""

import os
from dataclasses import replace

import numpy as np
import pytest

from experiments.evaluate.perception import EVAL_FIRST_SEED, Evaluation, brick_frames
from experiments.train.pair_model import TrainConfig, collect, fit_pair_model
from perception import DEFAULT_CONFIG, load_default_model, segment
from perception.model import default_model_path

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="module")
def frames():
    seeds = list(range(EVAL_FIRST_SEED + 500, EVAL_FIRST_SEED + 504))
    return seeds, list(brick_frames(seeds))


def test_shipped_model_is_small_and_carries_its_provenance():
    assert default_model_path().stat().st_size < 200_000
    model = load_default_model()
    info = model.info
    assert info["segment_config"] == DEFAULT_CONFIG.to_dict()
    assert info["train_config"]["objects"] == "training"
    assert info["domain"] == "sim" and info["train_config"]["val_fraction"] == 0.0
    assert info["scenes"]["train"] == {"sim": info["train_config"]["scenes"]}
    assert info["neighbour"]["train_pairs"] > 1000 and info["non_neighbour"]["train_pairs"] > 1000


def test_default_model_on_unseen_brick_piles(frames):
    seeds, data = frames
    ev = Evaluation()
    model = load_default_model()
    for seed, (rgb, depth, seg, cam) in zip(seeds, data, strict=True):
        ev.add(seed, rgb, depth, seg, cam, model)
    s = ev.summary()
    assert s["purity_pooled"] >= 0.95 and s["purity_worst_scene"] >= 0.85
    assert s["spanning_pooled"] < 0.05
    assert 1.0 <= s["patches_per_brick"] <= 4.0 and s["coverage"] >= 0.6
    assert s["touching_pairs"]["auc"] >= 0.9 and s["touching_pairs"]["brier"] < 0.1


def test_segment_without_a_model_uses_the_shipped_one(frames):
    _, data = frames
    rgb, depth, seg, cam = data[0]
    g = segment(rgb, depth, cam)
    assert g.n_segments >= len(np.unique(seg[seg >= 0])) // 2
    np.testing.assert_array_equal(g.prob, segment(rgb, depth, cam, load_default_model()).prob)


def test_training_is_reproducible_from_its_seed_with_any_number_of_workers():
    tc = TrainConfig(scenes=3, seed=7, val_fraction=0.0)
    a = fit_pair_model(collect([7, 8, 9], tc), tc)
    b = fit_pair_model(collect([7, 8, 9], replace(tc, workers=2)), tc)
    for x, y in ((a.neighbour, b.neighbour), (a.non_neighbour, b.non_neighbour)):
        np.testing.assert_array_equal(x.support, y.support)
        np.testing.assert_array_equal(x.dual, y.dual)
        assert (x.intercept, x.prob_a, x.prob_b) == (y.intercept, y.prob_a, y.prob_b)
