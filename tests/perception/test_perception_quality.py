"""Quality measures on hand-made label images and probabilities."""

import numpy as np
import pytest

from experiments.evaluate.quality import (
    pair_truth,
    patch_quality,
    patch_shares,
    probability_quality,
    reliability_table,
)


def test_patch_shares_and_quality_on_a_hand_made_image():
    seg = np.array([[0, 0, 0, 0, 1, 1], [0, 0, 0, 0, 1, 1], [2, 2, -1, -1, 1, 1]])
    truth = np.array([[5, 5, 5, 5, 5, 7], [5, 5, 5, 5, 7, 7], [-1, -1, 7, 7, 7, 7]])
    majority, shares = patch_shares(seg, truth)
    np.testing.assert_array_equal(majority, [5, 7, -1])
    np.testing.assert_allclose(shares, [[1.0, 0.0], [5 / 6, 1 / 6], [0.0, 0.0]])
    q = patch_quality(seg, truth)
    assert (q.n_patches, q.n_objects, q.n_pure, q.n_spanning) == (3, 2, 1, 1)
    assert q.purity == pytest.approx(1 / 3) and q.spanning == pytest.approx(1 / 3)
    assert q.covered_pixels == 14 and q.object_pixels == 16
    assert q.coverage == pytest.approx(14 / 16)
    assert q.pure_pixels == 8 + 5 and q.patch_pixels == 16
    np.testing.assert_array_equal(
        pair_truth(majority, [[0, 1], [0, 2], [2, 2]]), [False, False, False]
    )
    np.testing.assert_array_equal(pair_truth(np.array([3, 3, 4]), [[0, 1], [1, 2]]), [True, False])


def test_reliability_table_counts_and_frequencies():
    p = np.array([0.05, 0.15, 0.12, 0.95, 1.0, 0.5])
    y = np.array([0, 1, 0, 1, 1, 0])
    t = reliability_table(p, y, bins=4)
    np.testing.assert_allclose(t[:, 2], [3, 0, 1, 2])
    np.testing.assert_allclose(t[0, 3:], [(0.05 + 0.15 + 0.12) / 3, 1 / 3])
    assert np.isnan(t[1, 3]) and np.isnan(t[1, 4])
    np.testing.assert_allclose(t[3, 3:], [0.975, 1.0])


def test_probability_quality_exact_auc_and_brier():
    p = np.array([0.9, 0.4, 0.6, 0.2])
    y = np.array([1, 1, 0, 0])
    q = probability_quality(p, y)
    # positives (0.9, 0.4) vs negatives (0.6, 0.2): 3 of 4 ordered pairs are right.
    assert q["auc"] == pytest.approx(0.75)
    assert q["brier"] == pytest.approx((0.01 + 0.36 + 0.36 + 0.04) / 4)
    assert q["positive_rate"] == 0.5


def test_expected_calibration_error_on_a_hand_computed_case():
    from experiments.evaluate.quality import expected_calibration_error

    prob = np.array([0.05, 0.05, 0.95, 0.95])
    # bin 0: mean 0.05, observed 1/2 -> gap 0.45; bin 9: mean 0.95, observed 1 -> gap 0.05
    assert expected_calibration_error(prob, np.array([0, 1, 1, 1])) == pytest.approx(0.25)
    assert expected_calibration_error(prob, np.array([0, 0, 1, 1])) == pytest.approx(0.05)
