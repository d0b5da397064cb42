"""The grasp-success model: exact logistic values, JSON round trip, validation, fitting."""

import json

import numpy as np
import pytest

from agents.belief import Hypothesis
from agents.grasp import FEATURE_NAMES, plan_grasp
from agents.utility import GraspSuccessModel, load_grasp_model
from envs.jaco import FINGER_OPEN
from experiments.train.grasp_data import GRASP_FIELDS, grasp_fields
from experiments.train.utility import feature_matrix, fit, metrics, split_scenes, truth_ranking

F = len(FEATURE_NAMES)


def model(coef, intercept=0.0):
    return GraspSuccessModel(
        FEATURE_NAMES, np.zeros(F), np.ones(F), np.asarray(coef, float), intercept
    )


def test_probability_is_the_logistic_of_the_standardised_features():
    m = GraspSuccessModel(
        FEATURE_NAMES, np.full(F, 1.0), np.full(F, 2.0), np.r_[1.0, np.zeros(F - 1)], 0.5
    )
    x = np.r_[3.0, np.zeros(F - 1)]  # standardised first feature: (3 - 1) / 2 = 1
    assert m.probability(x) == pytest.approx(1 / (1 + np.exp(-1.5)))
    assert m.probability(np.zeros((4, F))) == pytest.approx(np.full(4, 1 / (1 + np.exp(0.0))))


def test_invalid_grasps_have_zero_utility():
    u, v = np.meshgrid(np.linspace(-0.05, 0.05, 11), np.linspace(-0.05, 0.05, 11))
    wide = plan_grasp(np.c_[u.ravel(), v.ravel(), np.full(u.size, 0.02)])
    assert not wide.valid
    assert model(np.zeros(F), 5.0)(wide, frozenset({0}), None) == 0.0


def test_json_round_trip_and_validation(tmp_path):
    m = GraspSuccessModel(
        FEATURE_NAMES,
        np.arange(F, dtype=float),
        np.ones(F),
        np.ones(F),
        -1.0,
        {"metrics": {"n": 3}},
    )
    m.save(tmp_path / "m.json")
    back = load_grasp_model(tmp_path / "m.json")
    assert back.to_dict() == m.to_dict()
    data = json.loads((tmp_path / "m.json").read_text())
    with pytest.raises(ValueError, match="features"):
        GraspSuccessModel.from_dict({**data, "feature_names": ["a"] * F})
    with pytest.raises(ValueError, match="scale"):
        GraspSuccessModel.from_dict({**data, "scale": [0.0] * F})
    with pytest.raises(ValueError, match="lacks"):
        GraspSuccessModel.from_dict({"mean": data["mean"]})


def test_fit_recovers_a_known_logistic_relation():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4000, F))
    true = np.zeros(F)
    true[0], true[3] = -2.0, 1.0
    y = (rng.random(4000) < 1 / (1 + np.exp(-(x @ true + 0.3)))).astype(int)
    m = fit(x, y, {})
    # Standardised features are ~N(0, 1), so the coefficients are close to the true ones.
    assert m.coef == pytest.approx(true, abs=0.2)
    assert m.intercept == pytest.approx(0.3, abs=0.15)
    with pytest.raises(ValueError, match="all successes"):
        fit(x, np.ones(4000, int), {})


def test_metrics_compare_with_the_base_rate_and_bin_by_prediction():
    m = metrics(np.array([1, 0, 1, 0]), np.array([0.9, 0.25, 0.65, 0.7]))
    brier = (0.01 + 0.0625 + 0.1225 + 0.49) / 4  # squared errors by hand
    assert (m["roc_auc"], m["brier"], m["brier_base_rate"]) == pytest.approx((0.75, brier, 0.25))
    assert m["brier_reduction"] == pytest.approx(1 - brier / 0.25)
    rows = [(r["bin"][0], r["n"], r["observed"]) for r in m["reliability"]]
    np.testing.assert_allclose(rows, [(0.2, 1, 0.0), (0.6, 2, 0.5), (0.8, 1, 1.0)])


def test_held_out_scenes_are_the_last_quarter():
    scene = np.repeat(np.arange(8), 3)
    test = split_scenes(scene)
    np.testing.assert_array_equal(np.unique(scene[test]), [6, 7])


def test_truth_ranking_scores_the_top_ranked_true_object_of_each_decision():
    # selectors: 3 = oracle, 5 = truth (true objects), 0 = best-object (ignored); scene 1 is not
    # in the mask. Decision (0, 0): U ranks a failing object first although two succeed;
    # decision (0, 1): it ranks the succeeding one first.
    data = {
        "scene": np.array([0, 0, 0, 0, 0, 0, 1]),
        "step": np.array([0, 0, 0, 0, 1, 1, 0]),
        "selector": np.array([3, 5, 5, 0, 5, 3, 3]),
        "reward": np.array([0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0]),
    }
    prob = np.array([0.9, 0.2, 0.5, 0.99, 0.3, 0.6, 0.1])
    out = truth_ranking(data, prob, data["scene"] == 0)
    assert out["decisions"] == 2
    assert out["top_ranked_succeeds"] == 0.5 and out["some_true_object_succeeds"] == 1.0
    assert out["drawn_true_object_succeeds"] == pytest.approx((2 / 3 + 1 / 2) / 2)


def test_collected_fields_give_the_planners_features():
    g = plan_grasp(
        np.c_[np.random.default_rng(1).uniform(-0.015, 0.015, (200, 2)), np.full(200, 0.019)],
        others=np.array(
            [[0.06, 0.0, 0.03], [-0.06, 0.0, 0.03], [0.0, 0.06, 0.03], [0.0, -0.06, 0.03]]
        ),
        opening=FINGER_OPEN,  # open fingers land on the posts; pre-closed ones would clear them
        turns=(),  # and so would a turned hand
    )
    h = Hypothesis(frozenset({2, 5}), 0.4, g, 0.0)
    fields = grasp_fields(h)
    assert fields[GRASP_FIELDS.index("existence")] == 0.4
    assert fields[GRASP_FIELDS.index("n_segments")] == 2
    np.testing.assert_allclose(feature_matrix(fields[None])[0], g.features())
    assert g.clearance < 0 and g.features()[FEATURE_NAMES.index("obstruction")] == -g.clearance


def test_shipped_model_predicts_on_held_out_scenes_and_is_reproduced_from_the_data():
    from pathlib import Path

    from experiments.train import grasp_data

    meta = load_grasp_model().meta
    held = meta["held_out"]["logistic"]
    assert meta["attempts"] >= 2000 and meta["held_out"]["held_out_scenes"] >= 20
    assert held["roc_auc"] >= 0.80 and held["brier_reduction"] >= 0.25
    data = grasp_data.load(Path(__file__).parents[2] / "results" / "grasp_attempts")
    assert len(data["reward"]) == meta["attempts"]
    refit = fit(feature_matrix(data["fields"]), (data["reward"] > 0).astype(int), {})
    np.testing.assert_allclose(refit.coef, load_grasp_model().coef, rtol=1e-6, atol=1e-9)
