"""bench_physics' summary on hand-made records: agreement, success rates, McNemar, ratios."""

import pytest

from experiments.bench.bench_physics import summarise


def _record(seed, full, fast, perturbed=None, cycle=(2.0, 1.0)):
    outcome = {"full": full, "fast": fast}
    if perturbed is not None:
        outcome["perturbed"] = perturbed
    modes = list(outcome)
    return {
        "seed": seed,
        "outcome": outcome,
        "step_s": dict(zip(modes, (3.0, 1.5, 3.0), strict=False)),
        "cycle_s": dict(zip(modes, (*cycle, cycle[0]), strict=False)),
        "sim_s": dict(zip(modes, (11.0, 9.0, 11.0), strict=False)),
        "skipped": ["return"],
        "close_shift_m": 0.0,
    }


def test_summary_counts_by_hand():
    records = [
        _record(1, "success", "success", "success"),
        _record(1, "success", "obstructed", "obstructed", cycle=(4.0, 1.0)),
        _record(2, "slipped", "success"),
        _record(2, "missed", "missed"),
    ]
    s = summarise(records)
    assert s["attempts"] == 4 and s["piles"] == 2
    assert s["agreement"] == 0.5 and s["perturbed_attempts"] == 2
    assert s["perturbed_agreement"] == 0.5 and s["fast_disagreements_on_those"] == 1
    assert s["full_success_rate"] == 0.5 and s["fast_success_rate"] == 0.5
    assert s["successes_only_full_only_fast"] == [1, 1]
    assert s["mcnemar_exact_p"] == pytest.approx(1.0)  # 1 vs 1 discordant: two-sided p = 1
    assert s["legs_skipped"] == {"return": 4}
    # Cycle totals: full 2 + 4 + 2 + 2 = 10 s, fast 4 x 1 s.
    assert s["times"]["cycle_s"]["ratio_of_totals_full_over_fast"] == 2.5
    assert [d["seed"] for d in s["disagreements"]] == [1, 2]
