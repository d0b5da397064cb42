"""Agents outside the registry: by import path and through the brickpile.agents entry points."""

from __future__ import annotations

import sys

import pytest

import agents

AGENT_MODULE = """
from agents import Agent, Decision


class FirstValid(Agent):
    name = "first-valid"

    def decide(self, belief):
        valid = [i for i, h in enumerate(belief.hypotheses) if h.grasp.valid]
        if not valid:
            return Decision.finish(self.name, reason="nothing valid")
        return Decision.grasp(self.name, belief.hypotheses, valid[0], reason="first")
"""


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """A module and an installed distribution offering it as the entry point 'first-valid'."""
    (tmp_path / "my_agents.py").write_text(AGENT_MODULE)
    dist = tmp_path / "my_agents-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-agents\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[brickpile.agents]\nfirst-valid = my_agents:FirstValid\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("my_agents", None)


def test_import_path_and_entry_point_make_the_same_agent(plugin_dir, paper_belief):
    assert "first-valid" in agents.available_agents()
    by_path = agents.make_agent("my_agents:FirstValid", seed=3)
    by_name = agents.make_agent("first-valid", seed=3)
    assert type(by_path) is type(by_name) and type(by_name).__name__ == "FirstValid"
    d = by_name.decide(paper_belief)
    valid = [i for i, h in enumerate(paper_belief.hypotheses) if h.grasp.valid]
    assert d.hypothesis == valid[0] and d.reason == "first"


def test_bad_import_paths_say_what_is_wrong(plugin_dir):
    with pytest.raises(ValueError, match="cannot import 'no_such_module'"):
        agents.make_agent("no_such_module:X")
    with pytest.raises(ValueError, match="'my_agents' has no attribute 'Nope'"):
        agents.make_agent("my_agents:Nope")
    with pytest.raises(ValueError, match="not of the form module:Attribute"):
        agents.make_agent("my_agents:")
    with pytest.raises(ValueError, match="unknown agent 'nosuch'.*import path"):
        agents.make_agent("nosuch")
