"""Fixtures of the agents' tests."""

import pytest
from agents_cases import empty_case, paper_case


@pytest.fixture
def paper_belief():
    """The paper's case: two 2x4 bricks side by side, merged in 60% of the particles."""
    return paper_case()


@pytest.fixture
def empty_belief():
    """Nothing on the table: every rule must stop."""
    return empty_case()
