"""bench_grasps' counterfactual summary on hand-made records."""

import pytest

from experiments.bench.bench_grasps import summarise_alternatives


def test_alternatives_summary_counts_rescues_and_the_ranking_gap():
    records = [
        # The oracle's choice (0) failed; object 2 would have succeeded with a lower U.
        {"chosen": 0, "tried": {0: ("obstructed", 0.9), 1: ("missed", 0.5), 2: ("success", 0.6)}},
        # Chosen and successful.
        {"chosen": 1, "tried": {1: ("success", 0.8), 3: ("obstructed", 0.4)}},
        # Chosen failed, nothing else would have worked.
        {"chosen": 4, "tried": {4: ("slipped", 0.7), 5: ("obstructed", 0.2)}},
    ]
    out = summarise_alternatives(records)
    assert out["decisions"] == 3 and out["some_true_object_succeeds"] == 2
    assert out["oracle_failed"] == 2 and out["another_object_would_have_succeeded"] == 1
    assert out["mean_share_of_valid_grasps_succeeding"] == pytest.approx((1 / 3 + 1 / 2 + 0) / 3)
    assert out["median_U_gap_chosen_minus_best_succeeding"] == pytest.approx(0.3)
    empty = summarise_alternatives([])
    assert empty["decisions"] == 0 and empty["median_U_gap_chosen_minus_best_succeeding"] is None
