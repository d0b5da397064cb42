"""brickpile perception: RGB-D frame -> surface patches -> segment graph with P(c_ij).

Public API::

    from perception import segment, load_default_model, SegmentGraph, backproject
    graph = segment(rgb, depth, camera)        # model=None loads the shipped default

Real frames (uint16 millimetre depth, no camera pose)::

    from perception import KINECT_INTRINSICS, camera_from_table, load_rgbd, sample_frame
    rgb, depth = load_rgbd(*sample_frame("test20")[:2])  # or your own rgb / depth files
    graph = segment(rgb, depth, camera_from_table(depth, KINECT_INTRINSICS), domain="real")

Any callable ``(rgb, depth, camera) -> SegmentGraph`` is a :class:`Segmenter`; named presets
(``"sim"``, ``"osd"``, ``"real"``), import paths and entry points resolve through
:func:`make_segmenter`, and :func:`check_graph` refuses a malformed graph naming the field.

The method follows the paper's reference [11] (Richtsfeld et al., IROS 2012): region-grown
surface patches, pair features, and two RBF SVMs (touching / non-touching pairs) with Platt
probabilities.
"""

from perception.cloud import backproject
from perception.config import DEFAULT_CONFIG, OSD_CONFIG, REAL_CONFIG, SegmentConfig, config_for
from perception.graph import SegmentGraph
from perception.model import PairModel, load_default_model, load_model
from perception.pipeline import analyse, segment
from perception.realdata import KINECT_INTRINSICS, camera_from_table, load_rgbd, sample_frame
from perception.segmenters import (
    PRESETS,
    SEGMENTER_ENTRY_POINT_GROUP,
    PairSegmenter,
    Segmenter,
    available_segmenters,
    check_graph,
    describe_segmenter,
    make_segmenter,
    register_segmenter,
)

__all__ = [
    "DEFAULT_CONFIG",
    "PRESETS",
    "SEGMENTER_ENTRY_POINT_GROUP",
    "PairSegmenter",
    "Segmenter",
    "available_segmenters",
    "check_graph",
    "describe_segmenter",
    "make_segmenter",
    "register_segmenter",
    "KINECT_INTRINSICS",
    "OSD_CONFIG",
    "REAL_CONFIG",
    "PairModel",
    "SegmentConfig",
    "SegmentGraph",
    "analyse",
    "backproject",
    "camera_from_table",
    "config_for",
    "load_rgbd",
    "sample_frame",
    "load_default_model",
    "load_model",
    "segment",
]
