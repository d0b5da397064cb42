"""The belief's existence calibration: every hypothesis scored against the true bricks, the
reliability report, and regime.csv's existence_ece from what a run stores."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from experiments.analysis.regime import EXISTENCE_SOURCE, existence_columns
from experiments.evaluate.existence import calibration, hypothesis_rows, main, record, report
from sampler import SamplerConfig


def _graph(p: float):
    seg = np.full((2, 10), -1)
    seg[:, 0:6], seg[:, 6:10] = 0, 1
    prob = np.array([[1.0, p], [p, 1.0]])
    return SimpleNamespace(n_segments=2, edges=np.array([[0, 1]]), prob=prob, segment_map=seg)


def test_every_hypothesis_is_scored_against_the_true_bricks():
    truth = np.full((2, 10), -1)
    truth[:, 0:10] = 0  # one brick under both patches: 60% of it in patch 0, 40% in patch 1
    for t in (1.0, 4.0):
        rows = hypothesis_rows(_graph(0.5), truth, t, seed=3)
        by_iou = dict(zip(rows["iou"].round(6), rows["existence"], strict=True))
        assert set(by_iou) == {0.6, 0.4, 1.0}  # {0}, {1} and {0, 1}
        assert rows.set_index(rows["iou"].round(6))["is_object"].to_dict() == {
            0.6: True, 0.4: False, 1.0: True,
        }  # fmt: skip
        # each particle holds {0} and {1} apart, or {0, 1}: the existences add up exactly
        assert by_iou[0.6] == by_iou[0.4]
        assert by_iou[0.6] + by_iou[1.0] == pytest.approx(1.0)
    # a confident "apart" pair model: the merged hypothesis is (almost) never sampled
    rows = hypothesis_rows(_graph(1e-6), truth, 1.0, seed=3)
    assert rows.loc[rows["iou"].round(6) == 0.6, "existence"].item() == pytest.approx(1.0, abs=0.01)


def test_calibration_and_report_on_hand_counted_hypotheses():
    rows = pd.DataFrame(
        {
            "existence": [0.95, 0.95, 0.95, 0.95, 0.05, 0.05],
            "is_object": [True, True, True, False, False, True],
            "scene": [0, 0, 1, 1, 1, 1],
            "preset": "osd",
            "temperature": 1.0,
        }
    )
    c = calibration(rows)
    # bins: [0.9, 1.0] holds 4 (predicted 0.95, 3 of 4 true), [0.0, 0.1) holds 2 (0.05, 1 of 2)
    assert c["ece"] == pytest.approx((4 * 0.2 + 2 * 0.45) / 6)
    assert c["true_share"] == pytest.approx(4 / 6) and c["hypotheses"] == 6
    text = report(rows)
    assert "| `osd` | 1 | 2 | 6 | 66.7% | 0.650 | 0.283 |" in text
    assert "| [0.0, 0.1) | 50% (2) |" in text and "| [0.9, 1.0] | 75% (4) |" in text


def test_regime_existence_ece_from_the_chosen_hypotheses_and_old_runs():
    decisions = pd.DataFrame(
        {
            "stop": [False, False, False, False, True],
            "existence": [0.9, 0.9, 0.1, 0.1, 0.0],
            "chosen_is_object": ["True", "False", "False", "False", None],  # as read from CSV
        }
    )
    cols = existence_columns(decisions)
    assert cols["existence_ece"] == pytest.approx((2 * 0.4 + 2 * 0.1) / 4)
    assert cols["existence_ece_n"] == 4 and cols["existence_ece_source"] == EXISTENCE_SOURCE
    old = existence_columns(decisions.drop(columns=["chosen_is_object"]))
    assert np.isnan(old["existence_ece"]) and old["existence_ece_source"] == "not stored"


def test_hypotheses_under_the_partition_law_on_a_triangle():
    # Three patches, every pair a candidate at p = 0.5: under the partition law every one of
    # the 5 partitions has weight 0.5^3 (each pair is either joined or apart), so each
    # singleton exists with P = 2/5 ({0}{1}{2} and {i}{jk}), each pair with 1/5, all three 1/5.
    # (The paper's law samples the three connections: 4 of its 8 equally likely states join
    # all three, so there a singleton has P = 1/4: the setting reaches the sampler.)
    seg = np.full((1, 9), -1)
    seg[0, 0:3], seg[0, 3:6], seg[0, 6:9] = 0, 1, 2
    prob = np.full((3, 3), 0.5)
    graph = SimpleNamespace(
        n_segments=3, edges=np.array([[0, 1], [0, 2], [1, 2]]), prob=prob, segment_map=seg
    )
    truth = seg.copy()  # each patch is one true brick
    config = SamplerConfig(law="partition", n_ess=2000, n_particles=4000)
    rows = hypothesis_rows(graph, truth, 1.0, seed=11, sampler=config)
    assert not rows["budget_dependent"].any()  # no time budget: reproducible bit for bit
    singles = rows[rows["iou"] == 1.0]  # a pair has IoU 1/2 with each of its bricks
    assert len(rows) == 7 and len(singles) == 3  # 3 singletons, 3 pairs, the triple
    assert singles["existence"].to_numpy() == pytest.approx([0.4] * 3, abs=0.04)
    others = rows[rows["iou"] < 1.0]["existence"].to_numpy()  # the pairs and the triple
    assert others == pytest.approx([0.2] * 4, abs=0.04)


def test_a_bad_sampler_setting_is_refused_before_any_scene(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--scenes", "1", "--sampler", "law=nonsense"])
    assert exc.value.code == 2
    assert "law" in capsys.readouterr().err


def test_the_record_of_a_calibration_run_names_what_decides_its_rows():
    import json

    sampler = SamplerConfig.from_string("law=partition,t_max=auto,time_budget=5")
    made = record(30, ["osd"], [1.0, 4.0], {"layout": "bin", "palette": 1}, 17, sampler)
    assert json.loads(json.dumps(made)) == made  # JSON-ready
    assert (made["scenes"], made["presets"], made["temperatures"], made["root_seed"]) == (
        30, ["osd"], [1.0, 4.0], 17,
    )  # fmt: skip
    assert made["sampler"] == "t_max=auto,law=partition,time_budget=5.0"
    assert made["env"]["kwargs"]["layout"] == "bin" and made["env"]["kwargs"]["palette"] == 1
    assert "commit" in made["env"]["source"] and made["env"]["versions"]["numpy"]
    osd = made["perception"]["osd"]
    assert osd["model"] == "pair_model_real.npz" and len(osd["model_sha256"]) == 64
    assert record(1, ["sim"], [1.0], {}, 0)["sampler"] == ""  # the paper's settings
