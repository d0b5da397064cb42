"""The grasp-success model: exact logistic values, JSON round trip, validation, fitting."""

import json

import numpy as np
import pytest

from agents.fit_utility import fit
from agents.grasp import FEATURE_NAMES, plan_grasp
from agents.utility import GraspSuccessModel, load_grasp_model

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
    true = np.array([-2.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    y = (rng.random(4000) < 1 / (1 + np.exp(-(x @ true + 0.3)))).astype(int)
    m = fit(x, y, {})
    # Standardised features are ~N(0, 1), so the coefficients are close to the true ones.
    assert m.coef == pytest.approx(true, abs=0.2)
    assert m.meta["metrics"]["roc_auc_cv"] > 0.8
    assert m.meta["metrics"]["brier_cv"] < m.meta["metrics"]["brier_base_rate"]
    with pytest.raises(ValueError, match="all successes"):
        fit(x, np.ones(4000, int), {})
