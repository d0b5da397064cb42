"""The README's "Adding an agent" example runs as written and decides as it says."""

import re
from pathlib import Path

import pytest

import agents

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_agent_example_registers_a_working_agent(paper_belief, empty_belief):
    text = README.read_text()
    section = text.split("### Adding an agent", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    try:
        namespace: dict = {}
        exec(compile(code, "README.md", "exec"), namespace)
        assert "tallest-first" in agents.available_agents()
        d = namespace["agent"].decide(paper_belief)
        # The merged pair is invalid; of the two 40% bricks (same height) the first wins.
        assert d.segments == frozenset({0}) and d.existence == pytest.approx(0.4)
        assert (d.reason, d.hypothesis) == ("tallest", paper_belief.index[frozenset({0})])
        assert d.expected_utility == pytest.approx(0.4 * d.success)
        assert isinstance(namespace["agent"], agents.DecisionRule)
        stop = namespace["agent"].decide(empty_belief)
        assert stop.stop and stop.reason == "nothing to grasp"
    finally:
        agents._REGISTRY.pop("tallest-first", None)
