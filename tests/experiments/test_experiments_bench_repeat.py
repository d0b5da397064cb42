"""The repeat bench's summary on hand-computed probes."""

import pytest

from experiments.bench.bench_repeat import markdown, summarise


def test_summary_gives_the_beta_concentration_the_rate_implies():
    probes = [{"U": u, "success": s} for u, s in ((0.4, True), (0.6, False), (0.5, False))]
    probes.append({"U": 0.5, "success": False})
    s = summarise("c", probes, unprobed=3)
    # rate 1/4 at mean U 0.5: 0.25 = kappa 0.5 / (kappa + 1) -> kappa = 0.25 / 0.25 = 1
    assert (s["probes"], s["successes"], s["unprobed"]) == (4, 1, 3)
    assert s["mean_U"] == pytest.approx(0.5) and s["kappa"] == pytest.approx(1.0)
    assert s["ci"][0] < 0.25 < s["ci"][1]
    assert markdown(s).startswith("| c | 4 | 1 | 0.25 [")


def test_summary_of_no_probes_or_rates_above_u_has_no_kappa():
    assert summarise("c", [], 2)["kappa"] is None
    assert summarise("c", [{"U": 0.3, "success": True}], 0)["kappa"] is None


def test_motion_events_pair_each_scored_edge_with_its_truth():
    from types import SimpleNamespace

    import numpy as np

    from experiments.bench.bench_tracking import motion_events

    # patches 0, 1 on object 5, patch 2 on object 7, patch 3 on no object
    graph = SimpleNamespace(
        edges=np.array([[0, 1], [1, 2], [2, 3]]),
        segment_map=np.array([[0, 0, 1, 1, 2, 2, 3]]),
        n_segments=4,
    )
    truth = np.array([[5, 5, 5, 5, 7, 7, -1]])
    llr = np.zeros((4, 4))
    llr[0, 1], llr[1, 2] = -1.2, -0.4
    assert motion_events(graph, llr, truth) == [(-1.2, 1.0), (-0.4, 0.0)]  # edge (2, 3) left out
