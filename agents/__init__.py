"""brickpile agents: decision rules over a distribution of object compositions.

Every agent sees the same :class:`Belief` (segment graph, composition distribution, every object
hypothesis with its planned grasp and utility) and returns a :class:`Decision`::

    from agents import build_belief, make_agent, available_agents, Decision
    belief = build_belief(obs, info, sampler_config=None, seed=0)
    pipeline = BeliefPipeline(segmenter="osd", temperature=2.0)   # any perception.Segmenter
    belief = pipeline.build(obs, info, seed=0)
    agent = make_agent("best-object")      # "best-composition", "random", "oracle", "ppo",
                                           # "learned-grasp" (decides on belief.frame), ...
    tracker = BeliefTracker(pipeline)      # one per episode: the belief across its frames;
    belief = tracker.build(obs, info, 0)   # tracker.observe(outcome) after each grasp, and
    make_agent("best-object-tracked")      # "best-composition-tracked" decide on belief.tracked
    decision = agent.decide(belief)        # decision.action: (5,) grasp + opening, None: stop
    decision = agent.act(obs, info)        # build_belief + decide

Add an agent by subclassing :class:`Agent` (or any object with ``name`` and ``decide``: the
:class:`DecisionRule` protocol) and calling :func:`register_agent` (this process only). Rules
build their result with :meth:`Decision.grasp` or :meth:`Decision.finish`. Other processes,
such as ``experiments.compare --agents`` and its workers, find an agent by an import path
``module:Attribute`` (a class or factory taking the keyword arguments of :func:`make_agent`),
or by name through the ``brickpile.agents`` entry-point group of an installed package::

    [project.entry-points."brickpile.agents"]
    tallest-first = "my_package.agents:TallestFirst"
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from agents.belief import Belief, Frame, Hypothesis, LazyTruth
from agents.detector import LearnedGrasp, load_detector
from agents.grasp import MAX_SPREAD, Grasp, plan_grasp, plan_grasps
from agents.pipeline import BeliefPipeline, build_belief
from agents.poses import BestGrasp, BestGraspHstar, PoseUtility, pose_candidates, pose_values
from agents.rules import (
    Agent,
    BestComposition,
    BestObject,
    Decision,
    DecisionRule,
    OracleAgent,
    RandomAgent,
)
from agents.tracking import (
    BeliefTracker,
    BestCompositionTracked,
    BestObjectTracked,
    TrackedBelief,
    episode_pipeline,
)
from agents.utility import GraspSuccessModel, Utility, load_grasp_model
from brickpile.plugins import entry_point_names, entry_point_target, import_target

_REGISTRY: dict[str, Callable[..., DecisionRule]] = {}

ENTRY_POINT_GROUP = "brickpile.agents"
"""Entry-point group through which installed packages offer agents by name."""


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
    """Names :func:`make_agent` accepts, sorted: registered ones and entry points (besides
    any ``module:Attribute`` import path)."""
    return sorted(set(_REGISTRY) | entry_point_names(ENTRY_POINT_GROUP))


def _import_factory(path: str) -> Callable[..., DecisionRule]:
    target = import_target(path, "agent")
    if not callable(target):
        raise ValueError(f"agent {path!r} is not a class or factory")
    return target


def agent_factory(name: str) -> Callable[..., DecisionRule]:
    """The factory behind an agent name, an import path ``module:Attribute`` or an entry point.

    Raises:
        ValueError: For an unknown name or an import path that does not resolve.
    """
    if name in _REGISTRY:
        return _REGISTRY[name]
    if ":" in name:
        return _import_factory(name)
    target = entry_point_target(ENTRY_POINT_GROUP, name)
    if target is not None:
        return target
    raise ValueError(
        f"unknown agent {name!r}; available: {', '.join(available_agents())}, or an import "
        "path module:Attribute"
    )


def make_agent(name: str, **kwargs: Any) -> DecisionRule:
    """Create an agent by registered name, import path ``module:Attribute`` or entry point.

    Args:
        name: One of :func:`available_agents`, or e.g. ``"my_module:TallestFirst"``.
        **kwargs: Passed to the agent's factory (e.g. ``seed``, ``sampler_config``, and
            ``path`` for the learned ones).

    Raises:
        ValueError: For an unknown name or an import path that does not resolve.
    """
    return agent_factory(name)(**kwargs)


def _policy_factory(algo: str) -> Callable[..., DecisionRule]:
    def make(path: str | None = None, **kwargs: Any) -> DecisionRule:
        from agents.learned import PolicyAgent

        if path is None:
            raise ValueError(
                f"make_agent({algo!r}) needs path=... to a trained model "
                f"(python -m experiments.train.baseline --algo {algo})"
            )
        return PolicyAgent(path, algo=algo, **kwargs)

    return make


for _cls in (
    BestComposition,
    BestObject,
    RandomAgent,
    OracleAgent,
    BestObjectTracked,
    BestCompositionTracked,
    LearnedGrasp,
    BestGrasp,
    BestGraspHstar,
):
    register_agent(_cls.name, _cls)
register_agent("ppo", _policy_factory("ppo"))
register_agent("dqn", _policy_factory("dqn"))

__all__ = [
    "MAX_SPREAD",
    "Agent",
    "Belief",
    "BeliefPipeline",
    "BeliefTracker",
    "BestCompositionTracked",
    "BestObjectTracked",
    "TrackedBelief",
    "BestComposition",
    "BestGrasp",
    "BestGraspHstar",
    "BestObject",
    "Decision",
    "DecisionRule",
    "Frame",
    "Grasp",
    "GraspSuccessModel",
    "Hypothesis",
    "LazyTruth",
    "LearnedGrasp",
    "OracleAgent",
    "PoseUtility",
    "RandomAgent",
    "Utility",
    "ENTRY_POINT_GROUP",
    "agent_factory",
    "available_agents",
    "build_belief",
    "episode_pipeline",
    "load_detector",
    "load_grasp_model",
    "make_agent",
    "plan_grasp",
    "plan_grasps",
    "pose_candidates",
    "pose_values",
    "register_agent",
]
