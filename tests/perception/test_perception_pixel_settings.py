"""A preset with pixel settings says so on frames of another size (where it degrades, down to
no patch at all); one with settings in metres does not."""

import warnings

import pytest
from perception_flat import box_frame

from perception import make_segmenter
from perception.segmenters import PIXEL_SETTINGS_SIZE, PixelSettingsWarning


def test_pixel_settings_warn_on_frames_of_another_size():
    rgb, depth, _, camera = box_frame([(-0.03, 0.03, -0.02, 0.02, 0.03, (200, 30, 30))])
    assert depth.shape == (120, 160) != PIXEL_SETTINGS_SIZE
    with pytest.warns(PixelSettingsWarning, match=r"'sim' has pixel settings made for 480 x 640 "
                      r"frames; this frame is 120 x 160"):  # fmt: skip
        make_segmenter("sim")(rgb, depth, camera)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PixelSettingsWarning)
        make_segmenter("osd")(rgb, depth, camera)  # metric: the same patches at any size
