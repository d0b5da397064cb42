"""A pose utility that sees: U(o, a) from the pose's geometry on o and the depth under its fingers.

``U(o, a) = sigmoid(w . f(o, a) + c * d(a) + b)``: ``f`` the pose-on-object attributes of
``agents.poses.pose_pairs`` (the planner's grasp features on them, :data:`FEATURE_NAMES`),
``d`` the logit ``learned-grasp``'s detector gives the pose from the height map under it (its
grasp-frame crop and scalars: :func:`pose_detector_logits`), 0 where the pose cannot be sent
or its fingers would run into a fixture. The weights are fitted (``python -m
experiments.train.pose_utility``) by maximum likelihood of each attempt's outcome under the
belief's own mixture ``P(success | a) = sum over o of existence(o) U(o, a)``, so that the EU
``best-grasp`` ranks by is the probability it predicts.

The shipped file (:data:`DEFAULT_MODEL_FILE`, JSON, no pickle) holds the weights, the feature
names and the SHA-256 of the detector file the logits come from; :func:`load_pose_utility`
refuses a file that does not match (missing, another feature list, another detector digest).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from agents.belief import Frame
from agents.detector import (
    ABOVE_TABLE,
    SCALAR_NAMES,
    DetectorModel,
    HeightMap,
    grasp_crops,
    height_map,
    load_detector,
    surface_cells,
    surface_context,
    top_surfaces,
)
from agents.grasp import _MIN_POINTS, FEATURE_NAMES, MAX_SPREAD, OPENINGS, grasp_features
from agents.hand import CLEARANCE_CAP, finger_paths
from brickpile.plugins import file_digest

DEFAULT_MODEL_FILE = "pose_utility.json"
"""The shipped weights (in the ``agents`` package)."""

FORMAT = "brickpile-pose-utility/1"

CAP = 0.2
"""Spreads and lengths (metres) enter the features capped here (a hypothesis of fewer than
three points has none: inf)."""

EXTRA_NAMES = ("over_spread", "too_few_points", "detector_logit")
"""Features beside the planner's: how far the spread on the object exceeds the hand's limit
(metres, 0 within it), whether the object has fewer points than the planner needs, and the
detector's logit of the pose."""

FEATURE_NAMES_ALL = (*FEATURE_NAMES, *EXTRA_NAMES)
"""The model's features, in order."""

_SURFACE_SEARCH = 3
"""A pose whose centre cell lies on no top surface takes the nearest surface cell within this
many cells (Chebyshev) for its crop and scalars."""


def pose_features(raw: np.ndarray, logits: np.ndarray, max_spread: float = MAX_SPREAD):
    """(n, len(FEATURE_NAMES_ALL)) features of pose-on-object attributes (n, 12) and the
    detector logits (n,) of the poses."""
    raw = np.array(raw, dtype=np.float64).reshape(-1, 12)
    spread = raw[:, 0].copy()
    raw[:, 0] = np.minimum(raw[:, 0], CAP)
    raw[:, 1] = np.minimum(raw[:, 1], CAP)
    base = grasp_features(raw)
    over = np.maximum(np.minimum(spread, CAP) - max_spread, 0.0)
    few = (raw[:, 3] < _MIN_POINTS).astype(np.float64)
    return np.c_[base, over, few, np.asarray(logits, dtype=np.float64).reshape(-1)]


def pose_detector_logits(
    frame: Frame,
    poses: np.ndarray,
    pose: np.ndarray,
    opening: np.ndarray,
    detector: DetectorModel,
) -> np.ndarray:
    """The detector's logit of each candidate (``poses[pose[c]]`` with ``OPENINGS[opening[c]]``)
    on the frame's height map: the crop around the pose in its grasp frame
    (``agents.detector.grasp_crops``) and the scalars of :func:`pose_scalars`."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4)
    pose = np.asarray(pose, dtype=np.int64)
    if not len(pose):
        return np.zeros(0)
    hmap = height_map(frame.depth, frame.camera)
    labels, _ = top_surfaces(hmap)
    fixed = np.zeros((0, 3)) if frame.obstacles is None else np.asarray(frame.obstacles, float)
    scalars, lab_of = pose_scalars(hmap, labels, poses, pose, opening, fixed)
    crops = grasp_crops(hmap, labels, poses, lab_of)
    return detector.logit(detector.trunk(crops)[pose], scalars)


def pose_scalars(
    hmap: HeightMap,
    labels: np.ndarray,
    poses: np.ndarray,
    pose: np.ndarray,
    opening: np.ndarray,
    fixed: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``agents.detector``'s scalars (:data:`agents.detector.SCALAR_NAMES`) of each candidate
    and the top surface under each pose: the surface under the pose's centre (or the nearest
    within :data:`_SURFACE_SEARCH` cells) framed as ``agents.detector.surface_context`` frames
    it, its extents along and across the pose's closing line, the finger clearances from its
    other cells and its own; a pose over no surface gets its clearance from every cell above
    the table and zero extents (label 0). For the detector's own candidates at a surface's
    centre these are its scalars exactly."""
    above = hmap.known & (hmap.heights > ABOVE_TABLE)
    n0, n1 = labels.shape
    lab_of = np.zeros(len(poses), dtype=np.int64)
    r = _SURFACE_SEARCH
    for p, (x, y) in enumerate(poses[:, :2]):
        i = int(np.floor((x - hmap.origin[0]) / hmap.cell))
        j = int(np.floor((y - hmap.origin[1]) / hmap.cell))
        i0, j0 = max(i - r, 0), max(j - r, 0)
        win = labels[i0 : max(min(i + r + 1, n0), i0), j0 : max(min(j + r + 1, n1), j0)]
        if 0 <= i < n0 and 0 <= j < n1 and labels[i, j]:
            lab_of[p] = labels[i, j]
        elif win.size and win.max() > 0:
            ii, jj = np.nonzero(win)
            k = int(np.argmin(np.maximum(np.abs(ii + i0 - i), np.abs(jj + j0 - j))))
            lab_of[p] = win[ii[k], jj[k]]
    cells = surface_cells(hmap, labels, above)
    contexts = {
        lab: surface_context(hmap, labels, lab, above, fixed, cells)
        for lab in sorted(set(lab_of.tolist()) - {0})
    }
    scalars = np.zeros((len(pose), len(SCALAR_NAMES)))
    paths = finger_paths(OPENINGS)
    pose = np.asarray(pose, dtype=np.int64)
    opening = np.asarray(opening, dtype=np.int64)
    used = np.unique(pose)
    for lab in sorted(set(lab_of[used].tolist())):
        of_lab = used[lab_of[used] == lab]
        if lab:
            s = contexts[lab]
            lines = [_on_object(float(poses[p, 3]), (s.yaw, s.spread, s.length)) for p in of_lab]
            groups, tops = [s.others, s.own], [s.top] * len(of_lab)
        else:
            lines = [(0.0, 0.0, 0.0)] * len(of_lab)
            groups, tops = [cells[0][cells[2]], np.zeros((0, 3))], poses[of_lab, 2].tolist()
        # One pass for every opening: agents.hand's values of FingerSweep.min_clearance, bit
        # for bit (an empty group's clearance is the cap).
        out = paths.min_clearances_of_poses(
            groups, poses[of_lab], [line[0] for line in lines], (True, False)
        )
        for k, p in enumerate(of_lab.tolist()):
            spread, length, _ = lines[k]
            for c in np.flatnonzero(pose == p).tolist():
                o = int(opening[c])
                own = out[k, o, 1] if lab else CLEARANCE_CAP
                scalars[c] = [out[k, o, 0], own, OPENINGS[o], spread, length, tops[k]]
    return scalars, lab_of


_LAST_LOGITS: list = []
"""``[belief, candidates, detector, logits]`` of the last valuation."""


def _on_object(yaw: float, line: tuple[float, float, float]) -> tuple[float, float, float]:
    """Spread, length and turn of a pose of ``yaw`` on an object framed by ``line``: the
    planner's meaning (the footprint's extents along and across the footprint axis nearest to
    the pose's closing direction, and the pose's angle off that axis, within +-pi/4)."""
    line_yaw, spread, length = line
    d = (yaw - line_yaw + np.pi / 2.0) % np.pi - np.pi / 2.0  # in [-pi/2, pi/2)
    if abs(d) <= np.pi / 4.0:
        return spread, length, float(d)
    return length, spread, float(d - np.sign(d) * np.pi / 2.0)


@dataclass(frozen=True)
class SeeingPoseUtility:
    """``sigmoid(w . standardised features + b)`` on :func:`pose_features` (module docstring);
    0 where the pose leaves the action bounds or its fingers meet a fixture.

    Attributes:
        mean, scale, coef: Per feature (:data:`FEATURE_NAMES_ALL`).
        intercept: The bias.
        detector: The detector the logits come from.
        min_value: ``best-grasp``'s stop value chosen on the training scenes.
        meta: What the file records (training command, data, held-out metrics), and ``file``
            and ``sha256``: where it was read from and its digest.
    """

    mean: np.ndarray
    scale: np.ndarray
    coef: np.ndarray
    intercept: float
    detector: DetectorModel
    min_value: float
    meta: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        """What a run records: the file (its name when shipped, else its path), its SHA-256 and
        the detector file's it was fitted with."""
        path = Path(self.meta["file"])
        shipped = path == Path(str(resources.files("agents").joinpath(DEFAULT_MODEL_FILE)))
        return {
            "kind": "agents.pose_utility:SeeingPoseUtility",
            "path": path.name if shipped else str(path),
            "model_sha256": self.meta["sha256"],
            "detector_sha256": self.meta["detector_sha256"],
        }

    def probability(self, features: np.ndarray) -> np.ndarray:
        """U of (n, len(FEATURE_NAMES_ALL)) features."""
        x = (np.asarray(features, dtype=np.float64) - self.mean) / self.scale
        return 1.0 / (1.0 + np.exp(-(x @ self.coef + self.intercept)))

    def logits_of(self, pairs) -> np.ndarray:
        """The detector logit of each pair's candidate: every candidate of ``pairs.candidates``
        scored in one batch (kept for the last belief), so a candidate's value does not depend
        on which pairs are asked about."""
        frame = pairs.belief.frame
        if frame is None:
            raise ValueError("the seeing pose utility needs belief.frame (the depth image)")
        cands = pairs.candidates
        if cands is None:
            raise ValueError("the seeing pose utility needs pairs.candidates (pose_pairs)")
        last = _LAST_LOGITS
        if not (last and last[0] is pairs.belief and last[1] is cands and last[2] is self.detector):
            logits = pose_detector_logits(
                frame, cands.poses, cands.pose, cands.opening, self.detector
            )
            last[:] = [pairs.belief, cands, self.detector, logits]
        return last[3][pairs.candidate]

    def __call__(self, pairs) -> np.ndarray:
        if not len(pairs):
            return np.zeros(0)
        feats = pose_features(pairs.raw, self.logits_of(pairs))
        u = self.probability(feats)
        impossible = pairs.fixture_blocked | ~pairs.in_bounds
        return np.where(impossible, 0.0, u)


def load_pose_utility(path: str | Path | None = None) -> SeeingPoseUtility:
    """The seeing pose utility of a file (``None``: the shipped one, read once).

    Raises:
        ValueError: Naming the file and the mismatch: missing, not this format, another feature
            list or count, non-finite weights, a detector file whose digest differs from the
            one recorded.
    """
    if path is None:
        return _shipped()
    return _load(Path(path))


@lru_cache(maxsize=1)
def _shipped() -> SeeingPoseUtility:
    return _load(Path(str(resources.files("agents").joinpath(DEFAULT_MODEL_FILE))))


def _load(path: Path) -> SeeingPoseUtility:
    if not path.is_file():
        raise ValueError(f"pose utility file {path} does not exist")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"pose utility file {path} is not JSON: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"pose utility file {path}: format is not {FORMAT!r}")
    names = data.get("feature_names")
    want = list(FEATURE_NAMES_ALL)
    if not isinstance(names, list) or len(names) != len(want):
        count = len(names) if isinstance(names, list) else 0
        raise ValueError(
            f"pose utility file {path} has {count} features; this agent computes {len(want)}"
        )
    if names != want:
        raise ValueError(f"pose utility file {path} has features {names}; this agent's: {want}")
    arrays = {}
    for key in ("mean", "scale", "coef"):
        arr = np.asarray(data.get(key, []), dtype=np.float64)
        if arr.shape != (len(FEATURE_NAMES_ALL),) or not np.all(np.isfinite(arr)):
            raise ValueError(
                f"pose utility file {path}: {key} must be {len(FEATURE_NAMES_ALL)} finite numbers"
            )
        arrays[key] = arr
    if np.any(arrays["scale"] <= 0):
        raise ValueError(f"pose utility file {path}: scale entries must be positive")
    intercept = data.get("intercept")
    if not isinstance(intercept, int | float) or not np.isfinite(intercept):
        raise ValueError(f"pose utility file {path}: intercept {intercept!r} is not a number")
    detector_file = path.parent / str(data.get("detector", ""))
    if not data.get("detector") or not detector_file.is_file():
        raise ValueError(
            f"pose utility file {path} names detector {detector_file}, which does not exist"
        )
    digest = file_digest(detector_file)
    if digest != data.get("detector_sha256"):
        raise ValueError(
            f"pose utility file {path} was fitted on detector logits of SHA-256 "
            f"{data.get('detector_sha256')!r}; {detector_file} has {digest}"
        )
    min_value = data.get("min_value")
    if not isinstance(min_value, int | float) or not 0.0 <= min_value <= 1.0:
        raise ValueError(f"pose utility file {path}: min_value={min_value!r} is outside [0, 1]")
    detector = load_detector(detector_file)
    meta = {**dict(data.get("meta", {})), "file": str(path), "sha256": file_digest(path)}
    meta["detector_sha256"] = digest
    return SeeingPoseUtility(
        arrays["mean"], arrays["scale"], arrays["coef"], float(intercept), detector,
        float(min_value), meta,
    )  # fmt: skip
