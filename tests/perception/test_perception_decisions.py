"""The paper's mechanism on labelled frames: which true objects h* misses although the
distribution holds them, and whether a rule's chosen hypothesis is a true object."""

import numpy as np
import pytest

from experiments.evaluate.osd import (
    FrameDecisions,
    decisions_summary,
    is_true_object,
    missed_by_hstar,
    object_overlap,
    within_one_object,
)

# One row of 9 pixels: patches 0 0 1 1 2 2 2 2 3 over objects 0 0 0 0 1 1 1 1 1.
SEG = np.array([[0, 0, 1, 1, 2, 2, 2, 2, 3]])
TRUTH = np.array([[0, 0, 0, 0, 1, 1, 1, 1, 1]])
PATCHES = np.array([2, 2, 4, 1])
OBJECTS = np.array([4, 5])


def test_overlap_of_the_hand_made_frame():
    np.testing.assert_array_equal(object_overlap(SEG, TRUTH, 4), [[2, 0], [2, 0], [0, 4], [0, 1]])


def test_true_object_means_iou_at_least_0_8():
    overlap = object_overlap(SEG, TRUTH, 4)
    assert is_true_object(frozenset({0, 1}), overlap, PATCHES, OBJECTS)  # IoU 4/4
    assert is_true_object((2,), overlap, PATCHES, OBJECTS)  # 4/5 = 0.8 exactly
    assert is_true_object((2, 3), overlap, PATCHES, OBJECTS)  # 5/5
    assert not is_true_object((0,), overlap, PATCHES, OBJECTS)  # 2/4
    assert not is_true_object((1, 2), overlap, PATCHES, OBJECTS)  # 4/(5+6-4) and 2/(4+6-2)
    assert not is_true_object((), overlap, PATCHES, OBJECTS)
    # A part of one object: {0} (2 px, all on object 0) and {3} are; {1, 2} (2 + 4 px) is not.
    assert within_one_object((0,), overlap, PATCHES) and within_one_object((3,), overlap, PATCHES)
    assert not within_one_object((1, 2), overlap, PATCHES)
    assert not within_one_object((), overlap, PATCHES)


def test_hstar_misses_a_held_object():
    overlap = object_overlap(SEG, TRUTH, 4)
    hyps = [(0, 1), (0,), (1,), (2, 3), (2,), (3,)]
    # h* splits object 0 into {0}, {1}; {0, 1} exists with 0.3, so object 0 is held and missed.
    existence = [0.3, 0.7, 0.7, 0.6, 0.4, 0.4]
    held, missed = missed_by_hstar(hyps, existence, [(0,), (1,), (2, 3)], overlap, PATCHES, OBJECTS)
    np.testing.assert_array_equal(held, [True, True])
    np.testing.assert_array_equal(missed, [True, False])
    # {0, 1} below the 0.1 floor: object 0 is no longer held, hence not missed either.
    existence = [0.05, 0.95, 0.95, 0.6, 0.4, 0.4]
    held, missed = missed_by_hstar(hyps, existence, [(0,), (1,), (2, 3)], overlap, PATCHES, OBJECTS)
    np.testing.assert_array_equal(held, [False, True])
    np.testing.assert_array_equal(missed, [False, False])
    # Object 1 matched in h* by {2} alone (IoU 0.8) is not missed; an h* of {0,1},{2,3} none.
    held, missed = missed_by_hstar(hyps, [0.3] * 6, [(0, 1), (2, 3)], overlap, PATCHES, OBJECTS)
    np.testing.assert_array_equal(missed, [False, False])
    with pytest.raises(ValueError, match="2 existence values for 6 hypotheses"):
        missed_by_hstar(hyps, [0.5, 0.5], [], overlap, PATCHES, OBJECTS)


def test_summary_pools_frames():
    def frame(name, objects, held, missed, bo, bc):
        chosen = {"best-object": None if bo is None else (0,), "best-composition": None}
        if bc is not None:
            chosen["best-composition"] = (1,)
        true = {"best-object": bo, "best-composition": bc}
        within = {k: None if v is None else True for k, v in true.items()}
        return FrameDecisions(name, objects, held, missed, 5, 2, chosen, true, within)

    frames = [frame("a", 3, 2, 1, True, None), frame("b", 2, 2, 0, False, False)]
    s = decisions_summary(frames)
    assert (s["objects"], s["held"], s["missed"]) == (5, 4, 1)
    assert s["missed_share"] == 0.2 and s["missed_share_of_held"] == 0.25
    assert s["best-object"] == {
        "grasps": 2,
        "stops": 0,
        "true_object": 1,
        "true_object_share": 0.5,
        "within_object": 2,
        "within_object_share": 1.0,
    }
    assert s["best-composition"] == {
        "grasps": 1,
        "stops": 1,
        "true_object": 0,
        "true_object_share": 0.0,
        "within_object": 1,
        "within_object_share": 1.0,
    }
    assert s["frames"][1]["name"] == "b" and s["frames_with_missed"] == 1


def test_decisions_need_osd_frames():
    from experiments.evaluate.perception import main, named_seeds

    with pytest.raises(SystemExit, match="--decisions needs --osd DIR"):
        main(["--decisions"])
    # Named scene seeds: SHA-256 of "name/i", 31 bits; distinct names give distinct seeds.
    # 741971828: the first 4 bytes of sha256(b"osd-config/tune/0"), little-endian, & 0x7FFFFFFF.
    assert named_seeds("osd-config/tune", 2) == [741971828, 785459455]
    assert set(named_seeds("osd-config/check", 40)).isdisjoint(named_seeds("osd-config/tune", 30))
