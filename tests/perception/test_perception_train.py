"""Training helpers: palette recolouring and pair labelling on analytic frames."""

import numpy as np
from perception_flat import box_frame

from experiments.train.pair_model import labelled_pairs, recolour
from perception.features import NEIGHBOUR_FEATURES


def test_recolour_keeps_shading_and_background_and_is_seeded():
    rgb = np.full((4, 6, 3), 90, dtype=np.uint8)
    truth = np.full((4, 6), -1, dtype=np.int32)
    truth[:, :2], truth[:, 2:4] = 0, 1
    rgb[:, :2] = (200, 100, 50)
    rgb[0, :2] = (100, 50, 25)  # a shaded row, half as bright
    rgb[:, 2:4] = (10, 200, 10)
    out = recolour(rgb, truth, np.random.default_rng(4), palette_size=3)
    np.testing.assert_array_equal(out[:, 4:], rgb[:, 4:])
    lit, shaded = out[1, 0].astype(float), out[0, 0].astype(float)
    np.testing.assert_allclose(shaded, lit / 2, atol=1.0)
    assert len({tuple(c) for c in out[1:, :2].reshape(-1, 3)}) == 1  # one colour per object
    np.testing.assert_array_equal(out, recolour(rgb, truth, np.random.default_rng(4), 3))
    assert not np.array_equal(out, recolour(rgb, truth, np.random.default_rng(5), 3))


def test_labelled_pairs_mark_same_and_different_objects():
    red, blue = (200, 20, 20), (20, 40, 200)
    # Boxes 0 and 1 touch (different objects); box 2 lies apart.
    rgb, depth, truth, cam = box_frame(
        [
            (-0.04, 0.0, -0.02, 0.02, 0.02, red),
            (0.0, 0.04, -0.02, 0.02, 0.02, blue),
            (0.06, 0.09, -0.02, 0.02, 0.02, red),
        ]
    )
    pairs = labelled_pairs(rgb, depth, truth, cam, min_share=0.8)
    assert pairs.neighbour.shape == (1, len(NEIGHBOUR_FEATURES))
    np.testing.assert_array_equal(pairs.neighbour_y, [False])
    assert pairs.non_neighbour.shape[0] == 0  # box 2 is in a group of its own
    # Relabel boxes 0 and 1 as one object: the touching pair becomes a positive.
    merged = np.where(truth == 1, 0, truth)
    np.testing.assert_array_equal(labelled_pairs(rgb, depth, merged, cam).neighbour_y, [True])
