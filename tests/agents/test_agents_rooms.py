"""The split of agents.tracking and agents.belief: old paths forward, new code uses the new
ones, and the belief source is a declared protocol."""

import ast
import importlib
from pathlib import Path

import pytest

import agents.belief
import agents.tracking
from agents import BeliefPipeline, BeliefSource, BeliefTracker

ROOT = Path(__file__).resolve().parents[2]
TRACKING = {
    "BeliefTracker": "agents.tracker",
    "TrackedBelief": "agents.tracker",
    "same_grasp": "agents.tracker",
    "episode_pipeline": "agents.tracker",
    "LLR_APART": "agents.correspondence",
    "_fit_translation": "agents.correspondence",
    "BestObjectTracked": "agents.tracked_rules",
}
BELIEF = {
    "hypotheses_from": "agents.planning",
    "truth_hypotheses": "agents.planning",
    "temper": "agents.planning",
    "fixture_surface": "agents.fixtures",
    "fixture_points": "agents.fixtures",
}


@pytest.mark.parametrize(
    ("old", "name", "new"),
    [("agents.tracking", n, m) for n, m in TRACKING.items()]
    + [("agents.belief", n, m) for n, m in BELIEF.items()],
)
def test_an_old_path_forwards_a_moved_name_with_a_deprecation_warning(old, name, new):
    with pytest.warns(DeprecationWarning, match=f"{old} moved to {new}"):
        got = getattr(importlib.import_module(old), name)
    assert got is getattr(importlib.import_module(new), name)


def test_old_paths_refuse_names_that_never_were_there():
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        agents.tracking.nothing  # noqa: B018
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        agents.belief.nothing  # noqa: B018


def test_no_module_of_the_project_imports_a_moved_name_from_its_old_path():
    found = []
    for package in ("agents", "envs", "perception", "sampler", "brickpile", "experiments"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and node.module == "agents.tracking":
                    found.append(f"{path.relative_to(ROOT)}: agents.tracking")
                if isinstance(node, ast.ImportFrom) and node.module == "agents.belief":
                    found += [
                        f"{path.relative_to(ROOT)}: agents.belief.{a.name}"
                        for a in node.names
                        if a.name in BELIEF
                    ]
    assert found == []


def test_pipelines_and_trackers_are_belief_sources_and_a_pipeline_ignores_outcomes():
    pipeline = BeliefPipeline()
    assert isinstance(pipeline, BeliefSource) and isinstance(BeliefTracker(pipeline), BeliefSource)
    assert pipeline.observe(object()) is None

    class BuildOnly:
        def build(self, obs, info, seed=0):
            return None

    assert not isinstance(BuildOnly(), BeliefSource)
