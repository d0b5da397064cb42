"""Moved: the belief tracker is :mod:`agents.tracker`, its frame-to-frame geometry
:mod:`agents.correspondence`, the rules on the tracked belief :mod:`agents.tracked_rules`. This
path forwards their names with a DeprecationWarning and goes in the next release."""

from brickpile.deprecation import moved_names

_CORRESPONDENCE = (
    "DISPARITY_STEP_PER_Z2",
    "DEPTH_CHANGE_STEPS",
    "REVEALED_MOVED",
    "REVEALED_STILL",
    "MIN_COMPARED",
    "MATCH_RADIUS",
    "FIT_SEARCH",
    "FIT_SIZE_RATIO",
    "FIT_MAX_RESIDUAL",
    "FIT_MIN_INLIERS",
    "SAME_MOTION",
    "LLR_APART",
    "LLR_TOGETHER",
    "_logit",
    "_Frame",
    "_revealed_share",
    "_fit_translation",
    "_Motion",
    "_motion",
    "_correspondence",
    "_pair_motion",
    "_carry",
    "_cloud_tree",
)
_TRACKER = (
    "LLR_LEFT_TOGETHER",
    "SAME_GRASP_XY",
    "SAME_GRASP_YAW",
    "FAILURE_CONCENTRATION",
    "CURRENT_WEIGHT",
    "P_LIMIT",
    "TrackStats",
    "TrackedBelief",
    "tracked_view",
    "same_grasp",
    "failure_discount",
    "BeliefTracker",
    "_tracked_graph",
    "_discount",
    "episode_pipeline",
)
_RULES = ("_needs_tracked", "BestObjectTracked", "BestCompositionTracked")

__getattr__ = moved_names(
    "agents.tracking",
    {
        **dict.fromkeys(_CORRESPONDENCE, "agents.correspondence"),
        **dict.fromkeys(_TRACKER, "agents.tracker"),
        **dict.fromkeys(_RULES, "agents.tracked_rules"),
    },
)
