"""The pair-model file format and its NumPy evaluation of the scikit-learn pipeline."""

import numpy as np
import pytest

from experiments.train.pair_model import TrainConfig, fit_svm
from perception.features import NEIGHBOUR_FEATURES, NON_NEIGHBOUR_FEATURES
from perception.model import PairModel, RbfSvm, load_model


def _data(n_features, n=300, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, n_features)) * rng.uniform(0.01, 5, n_features)
    y = (x[:, 0] / x[:, 0].std() + 0.5 * rng.normal(size=n)) > 0.3
    return x, y


def _model():
    tc = TrainConfig()
    nb, _ = fit_svm(*_data(len(NEIGHBOUR_FEATURES)), tc, np.random.default_rng(0), 1000)
    nn, _ = fit_svm(*_data(len(NON_NEIGHBOUR_FEATURES), seed=1), tc, np.random.default_rng(1), 1000)
    return PairModel(nb, nn, {"note": "test", "value": 1.5})


def test_numpy_evaluation_reproduces_the_pipeline():
    x, y = _data(5)
    svm, pipe = fit_svm(x, y, TrainConfig(), np.random.default_rng(0), 1000)
    xt = _data(5, n=50, seed=9)[0]
    np.testing.assert_allclose(
        svm.predict_proba(xt), pipe.predict_proba(xt)[:, 1], rtol=0, atol=1e-12
    )
    svc = pipe[-1].calibrated_classifiers_[0].estimator
    np.testing.assert_allclose(
        svm.decision_function(xt), svc.decision_function(pipe[0].transform(xt)), rtol=0, atol=1e-10
    )


def test_the_probability_rises_with_the_signal():
    x, y = _data(5)
    svm, _ = fit_svm(x, y, TrainConfig(), np.random.default_rng(0), 1000)
    probe = np.zeros((3, 5))
    probe[:, 0] = [-3 * x[:, 0].std(), 0.0, 3 * x[:, 0].std()]
    p = svm.predict_proba(probe)
    assert p[0] < 0.2 < p[1] < 0.8 < p[2]


def test_subsampling_caps_the_training_set_and_one_class_is_refused():
    x, y = _data(5)
    svm, pipe = fit_svm(x, y, TrainConfig(), np.random.default_rng(0), 100)
    assert pipe[0].n_samples_seen_ == 100
    with pytest.raises(ValueError, match="one class"):
        fit_svm(x, np.ones(len(x), bool), TrainConfig(), np.random.default_rng(0), 1000)


def test_save_and_load_round_trip_exactly(tmp_path):
    model = _model()
    path = tmp_path / "m.npz"
    model.save(path)
    back = load_model(path)
    assert back.info == model.info
    for a, b in ((model.neighbour, back.neighbour), (model.non_neighbour, back.non_neighbour)):
        for field in ("scale", "shift", "support", "dual"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert (a.intercept, a.gamma, a.prob_a, a.prob_b) == (
            b.intercept,
            b.gamma,
            b.prob_a,
            b.prob_b,
        )


def test_load_refuses_files_that_are_not_pair_models(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, a=np.zeros(3))
    with pytest.raises(ValueError, match="no header"):
        load_model(path)


def test_feature_count_mismatch_is_refused():
    model = _model()
    with pytest.raises(ValueError, match="neighbour classifier takes"):
        PairModel(model.non_neighbour, model.non_neighbour)
    with pytest.raises(ValueError, match="expected"):
        model.neighbour.predict_proba(np.zeros((2, 3)))


def test_model_evaluation_on_no_pairs_is_empty():
    model = _model()
    assert model.neighbour.predict_proba(np.zeros((0, len(NEIGHBOUR_FEATURES)))).shape == (0,)
    assert isinstance(model.neighbour, RbfSvm)
