"""What a push teaches the belief: the motion events of a push and their ratios, and the
calibration figures of experiments.train.push_evidence, on hand-made cases."""

from types import SimpleNamespace

import numpy as np
import pytest

from agents.correspondence import (
    DIFFERENT,
    GRASP_LLRS,
    NO_EVENT,
    ONE_STAYED,
    PUSH_LLRS,
    TOGETHER,
    _Frame,
    _Motion,
    _pair_motion,
)
from experiments.train.push_evidence import brier, event_table


def test_motion_events_and_their_ratios_per_primitive():
    # Four patches in a row, edges 0-1, 1-2, 2-3: 0 stays, 1 and 2 move together, 3 moves
    # 3 cm otherwise.
    graph = SimpleNamespace(n_segments=4, edges=np.array([[0, 1], [1, 2], [2, 3]]))
    n = 4
    frame = _Frame(graph, np.zeros((4, 4)), np.zeros((n, n)), np.ones((n, n)), np.zeros((n, n)))
    shift = [None, np.array([0.02, 0, 0]), np.array([0.025, 0, 0]), np.array([0.05, 0.01, 0])]
    motion = _Motion(
        np.array([False, True, True, True]), np.array([True, False, False, False]), shift
    )
    for llrs in (GRASP_LLRS, PUSH_LLRS, (0.0, -1.0, 2.0, -3.0)):
        llr, codes = _pair_motion(frame, motion, llrs)
        assert [codes[0, 1], codes[1, 2], codes[2, 3], codes[0, 2]] == [
            ONE_STAYED, TOGETHER, DIFFERENT, NO_EVENT,
        ]  # fmt: skip
        assert [llr[0, 1], llr[1, 2], llr[2, 3], llr[0, 2]] == [llrs[1], llrs[2], llrs[3], 0.0]
        np.testing.assert_array_equal(llr, llr.T)


def _push(code, same, before, after):
    return {
        "code": np.asarray(code),
        "same": np.asarray(same, dtype=float),
        "before": np.asarray(before, dtype=float),
        "after": np.asarray(after, dtype=float),
    }


def test_event_table_and_brier_by_hand():
    a = _push([0, 1, 1, 2], [1, 0, 1, 1], [0.9, 0.8, 0.6, 0.7], [0.9, 0.4, 0.3, 0.9])
    b = _push([1, 0], [0, 0], [0.5, 0.2], [0.1, 0.2])
    rows = {r["event"]: r for r in event_table([a, b])}
    # 6 pairs, 3 one object: base 1/2 (logit 0). "one moved, one stayed": 1 of 3 -> log(1/2).
    assert rows["one moved, one stayed"]["pairs"] == 3
    assert rows["one moved, one stayed"]["fitted_llr"] == pytest.approx(np.log(0.5))
    assert rows["none"]["one_object"] == 0.5 and rows["none"]["fitted_llr"] == pytest.approx(0)
    assert rows["moved together"]["fitted_llr"] is None  # 1 of 1: no finite ratio
    assert rows["moved differently"]["pairs"] == 0
    out = brier([a, b], np.random.default_rng(0))
    # Moved pairs: a's three (codes 1, 1, 2) and b's first.
    before = (0.8**2 + 0.4**2 + 0.3**2 + 0.5**2) / 4
    after = (0.4**2 + 0.7**2 + 0.1**2 + 0.1**2) / 4
    assert (out["pushes"], out["pairs"]) == (2, 4)
    assert out["brier_before"] == round(before, 4) and out["brier_after"] == round(after, 4)
    lo, hi = out["difference_95"]
    assert lo <= after - before <= hi
    assert brier([_push([0], [1], [0.5], [0.5])], np.random.default_rng(0))["pairs"] == 0
