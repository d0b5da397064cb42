"""brickpile perception: RGB-D frame -> surface patches -> segment graph with P(c_ij).

Public API::

    from perception import segment, load_default_model, SegmentGraph, backproject
    graph = segment(rgb, depth, camera)        # model=None loads the shipped default

The method follows the paper's reference [11] (Richtsfeld et al., IROS 2012): region-grown
surface patches, pair features, and two RBF SVMs (touching / non-touching pairs) with Platt
probabilities.
"""

from perception.cloud import backproject
from perception.config import DEFAULT_CONFIG, SegmentConfig
from perception.graph import SegmentGraph
from perception.model import PairModel, load_default_model, load_model
from perception.segment import analyse, segment

__all__ = [
    "DEFAULT_CONFIG",
    "PairModel",
    "SegmentConfig",
    "SegmentGraph",
    "analyse",
    "backproject",
    "load_default_model",
    "load_model",
    "segment",
]
