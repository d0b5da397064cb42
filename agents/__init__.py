"""brickpile agents: decision rules over a distribution of object compositions.

Every agent sees the same :class:`Belief` (segment graph, composition distribution, every object
hypothesis with its planned grasp and utility) and returns a :class:`Decision`::

    from agents import build_belief, make_agent, available_agents, Decision
    belief = build_belief(obs, info, sampler_config=None, seed=0)
    agent = make_agent("best-object")      # "best-composition", "random", "oracle", "ppo", ...
    decision = agent.decide(belief)        # decision.action: (4,) grasp, or None to stop
    decision = agent.act(obs, info)        # build_belief + decide

Add an agent by subclassing :class:`Agent` (or any object with ``name`` and ``decide``: the
:class:`DecisionRule` protocol) and calling :func:`register_agent`. Rules build their result
with :meth:`Decision.grasp` or :meth:`Decision.finish`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from agents.belief import Belief, Hypothesis, build_belief
from agents.grasp import MAX_SPREAD, Grasp, plan_grasp, plan_grasps
from agents.rules import (
    Agent,
    BestComposition,
    BestObject,
    Decision,
    DecisionRule,
    OracleAgent,
    RandomAgent,
)
from agents.utility import GraspSuccessModel, Utility, load_grasp_model

_REGISTRY: dict[str, Callable[..., DecisionRule]] = {}


def register_agent(name: str, factory: Callable[..., DecisionRule]) -> None:
    """Make ``make_agent(name, **kwargs)`` call ``factory(**kwargs)``.

    Raises:
        ValueError: If the name is empty or already taken.
    """
    if not name or not isinstance(name, str):
        raise ValueError(f"agent name must be a non-empty string, got {name!r}")
    if name in _REGISTRY:
        raise ValueError(f"agent {name!r} is already registered")
    _REGISTRY[name] = factory


def available_agents() -> list[str]:
    """Names :func:`make_agent` accepts, sorted."""
    return sorted(_REGISTRY)


def make_agent(name: str, **kwargs: Any) -> DecisionRule:
    """Create a registered agent.

    Args:
        name: One of :func:`available_agents`.
        **kwargs: Passed to the agent's factory (e.g. ``seed``, ``sampler_config``, and
            ``path`` for the learned ones).

    Raises:
        ValueError: For an unknown name.
    """
    if name not in _REGISTRY:
        raise ValueError(f"unknown agent {name!r}; available: {', '.join(available_agents())}")
    return _REGISTRY[name](**kwargs)


def _policy_factory(algo: str) -> Callable[..., DecisionRule]:
    def make(path: str | None = None, **kwargs: Any) -> DecisionRule:
        from agents.learned import PolicyAgent

        if path is None:
            raise ValueError(
                f"make_agent({algo!r}) needs path=... to a trained model "
                f"(python -m experiments.train_baseline --algo {algo})"
            )
        return PolicyAgent(path, algo=algo, **kwargs)

    return make


for _cls in (BestComposition, BestObject, RandomAgent, OracleAgent):
    register_agent(_cls.name, _cls)
register_agent("ppo", _policy_factory("ppo"))
register_agent("dqn", _policy_factory("dqn"))

__all__ = [
    "MAX_SPREAD",
    "Agent",
    "Belief",
    "BestComposition",
    "BestObject",
    "Decision",
    "DecisionRule",
    "Grasp",
    "GraspSuccessModel",
    "Hypothesis",
    "OracleAgent",
    "RandomAgent",
    "Utility",
    "available_agents",
    "build_belief",
    "load_grasp_model",
    "make_agent",
    "plan_grasp",
    "plan_grasps",
    "register_agent",
]
