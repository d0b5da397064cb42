"""The seeing pose utility: its features, the detector's scalars of a pose, the file's checks."""

from __future__ import annotations

import json
import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from test_agents_detector import _flat_map, _with_brick

from agents import make_agent
from agents.detector import grasp_candidates, top_surfaces
from agents.grasp import FEATURE_NAMES, MAX_SPREAD, OPENINGS
from agents.pose_utility import (
    FEATURE_NAMES_ALL,
    FORMAT,
    file_digest,
    load_pose_utility,
    pose_features,
    pose_scalars,
)


def _write(tmp_path: Path, **changes) -> Path:
    """A pose-utility file (all weights 0: U = 1/2) beside a copy of the shipped detector."""
    shipped = Path(str(resources.files("agents")))
    for name in ("grasp_detector.json", "grasp_detector.npz"):
        shutil.copy(shipped / name, tmp_path / name)
    n = len(FEATURE_NAMES_ALL)
    data = {
        "format": FORMAT,
        "feature_names": list(FEATURE_NAMES_ALL),
        "mean": [0.0] * n,
        "scale": [1.0] * n,
        "coef": [0.0] * n,
        "intercept": 0.0,
        "min_value": 0.3,
        "detector": "grasp_detector.json",
        "detector_sha256": file_digest(tmp_path / "grasp_detector.json"),
        **changes,
    }
    path = tmp_path / "pose_utility.json"
    path.write_text(json.dumps(data))
    return path


def test_a_matching_file_loads_and_gives_the_agent_its_min_value(tmp_path):
    path = _write(tmp_path)
    utility = load_pose_utility(path)
    assert utility.min_value == 0.3
    assert utility.probability(np.zeros((2, len(FEATURE_NAMES_ALL)))) == pytest.approx([0.5] * 2)
    agent = make_agent("best-grasp", path=str(path))
    assert agent.min_value == 0.3
    assert make_agent("best-grasp", path=str(path), min_value=0.6).min_value == 0.6
    record = agent.describe()["utility"]
    assert record["model_sha256"] == file_digest(path)
    assert record["detector_sha256"] == file_digest(tmp_path / "grasp_detector.json")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"feature_names": list(FEATURE_NAMES_ALL[:-1])},
            "has 26 features; this agent computes 27",
        ),
        ({"feature_names": list(reversed(FEATURE_NAMES_ALL))}, "has features"),
        ({"detector_sha256": "0" * 64}, "was fitted on detector logits of SHA-256 '0000"),
        ({"coef": [0.0] * 3}, "coef must be 27 finite numbers"),
        ({"min_value": 1.5}, r"min_value=1.5 is outside \[0, 1\]"),
        ({"format": "other"}, "format is not"),
        ({"detector": "nowhere.json"}, "which does not exist"),
    ],
)
def test_a_file_that_does_not_match_is_refused_before_any_episode(tmp_path, changes, message):
    path = _write(tmp_path, **changes)
    with pytest.raises(ValueError, match=message):
        make_agent("best-grasp", path=str(path))


def test_a_missing_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        make_agent("best-grasp", path=str(tmp_path / "none.json"))
    with pytest.raises(ValueError, match="not both"):
        make_agent("best-grasp", path=str(tmp_path / "none.json"), utility="geometry")


def test_features_are_the_planners_then_the_excess_spread_the_point_floor_and_the_logit():
    raw = np.zeros((2, 12))
    raw[:, 0] = [0.03, np.inf]  # spread
    raw[:, 1] = [0.06, np.inf]  # length
    raw[:, 3] = [300, 2]  # points
    f = pose_features(raw, np.array([1.5, -2.0]))
    assert f.shape == (2, len(FEATURE_NAMES) + 3)
    assert np.all(np.isfinite(f))
    assert f[0, len(FEATURE_NAMES) :].tolist() == [0.0, 0.0, 1.5]
    assert f[1, len(FEATURE_NAMES) :].tolist() == [pytest.approx(0.2 - MAX_SPREAD), 1.0, -2.0]


def test_the_detectors_own_centred_candidates_get_its_scalars_exactly():
    hmap = _with_brick(_flat_map(), (0.05, -0.02), (0.032, 0.064))
    hmap = _with_brick(hmap, (0.05, 0.045), (0.032, 0.032), height=0.0384)
    labels, _ = top_surfaces(hmap)
    cands = grasp_candidates(hmap, labels)
    opening = np.array([OPENINGS.index(o) for o in cands.commands[:, 4]])
    scalars, lab_of = pose_scalars(hmap, labels, cands.poses, cands.pose, opening, np.zeros((0, 3)))
    assert np.array_equal(lab_of, cands.surface)
    # Off-centre candidates (a quarter of a long surface away) frame a shorter length.
    rows = []
    for c in range(len(cands)):
        p = cands.pose[c]
        mine = labels == cands.surface[p]
        ix, iy = np.nonzero(mine)
        centre = hmap.centres(ix, iy)
        if np.linalg.norm(cands.poses[p, :2] - centre.mean(axis=0)) < 0.004:
            rows.append(c)
    assert rows
    assert np.array_equal(scalars[rows], cands.scalars[rows])


def test_a_seeing_utility_values_poses_by_the_detector_logit_under_them(tmp_path):
    from agents_cases import belief_of, distribution_of, graph_of, top_face
    from test_agents_detector import _synthetic_frame

    from agents.detector import load_detector
    from agents.pose_utility import pose_detector_logits
    from agents.poses import pose_candidates, pose_values

    coef = [0.0] * len(FEATURE_NAMES_ALL)
    coef[FEATURE_NAMES_ALL.index("detector_logit")] = 1.0  # U(o, a) = sigmoid(logit(a))
    path = _write(tmp_path, coef=coef)
    bricks = [((0.0, 0.0), (0.0318, 0.0636), 0.0192), ((0.0, 0.034), (0.0318, 0.0318), 0.0192)]
    frame = _synthetic_frame(bricks)
    pts = [top_face(x, y, sx, sy, top) for (x, y), (sx, sy), top in bricks]
    g = graph_of(pts, [[0, 1]])
    belief = belief_of(g, distribution_of(g, [([0, 0], 0.6), ([0, 1], 0.4)]))
    import dataclasses

    belief = dataclasses.replace(belief, frame=frame)
    cands = pose_candidates(belief)
    utility = load_pose_utility(path)
    values = pose_values(belief, cands, utility)
    logits = pose_detector_logits(frame, cands.poses, cands.pose, cands.opening, load_detector())
    over = cands.patch[cands.pose] >= 0
    # Existences of the objects holding a patch sum to 1: EU = sigmoid(logit) over a patch.
    np.testing.assert_allclose(values[over], 1 / (1 + np.exp(-logits[over])), rtol=1e-12)
    assert np.all(values[~over] == 0.0)
    agent = make_agent("best-grasp", path=str(path), min_value=0.0)
    d = agent.decide(belief)
    assert d.expected_utility == pytest.approx(values.max(), rel=1e-12)
    again = make_agent("best-grasp", path=str(path), min_value=0.0).decide(belief)
    assert np.array_equal(d.action, again.action)


def test_the_shipped_utility_loads_and_is_best_grasps_default():
    shipped = load_pose_utility()
    assert 0.0 < shipped.min_value < 0.5
    agent = make_agent("best-grasp")
    assert agent.utility is shipped and agent.min_value == shipped.min_value
    record = agent.describe()["utility"]
    assert record["path"] == "pose_utility.json"
    assert record["model_sha256"] == file_digest(
        Path(str(resources.files("agents"))) / "pose_utility.json"
    )
