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
    make_agent("best-grasp-push", max_moves=12)  # BrickPile-v1: grasp or push, over the budget
    make_agent("best-grasp-push-tracked")  # the same on belief.tracked (remembers its pushes)
    make_agent("best-grasp-push-held")     # its first rule: pushes valued on the belief held still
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
from pathlib import Path
from typing import Any

from agents.belief import Belief, Frame, Hypothesis, LazyTruth
from agents.best_grasp_push import BestGraspPush, BestGraspPushHeld
from agents.detector import LearnedGrasp, load_detector
from agents.episode import BeliefSource
from agents.grasp import MAX_SPREAD, Grasp, plan_grasp, plan_grasps
from agents.pipeline import BeliefPipeline, build_belief
from agents.poses import BestGrasp, BestGraspHstar, PoseUtility, pose_candidates, pose_values
from agents.push_widest import PushWidest
from agents.rules import (
    Agent,
    BestComposition,
    BestObject,
    Decision,
    DecisionRule,
    OracleAgent,
    RandomAgent,
)
from agents.tracked_rules import BestCompositionTracked, BestGraspPushTracked, BestObjectTracked
from agents.tracker import BeliefTracker, TrackedBelief, episode_pipeline
from agents.utility import GraspSuccessModel, Utility, load_grasp_model
from brickpile.plugins import PluginRegistry, describe_source, file_digest

ENTRY_POINT_GROUP = "brickpile.agents"
"""Entry-point group through which installed packages offer agents by name."""

_REGISTRY: PluginRegistry[DecisionRule] = PluginRegistry(
    "agent", entry_point_group=ENTRY_POINT_GROUP
)


def register_agent(name: str, factory: Callable[..., DecisionRule]) -> None:
    """Make ``make_agent(name, **kwargs)`` call ``factory(**kwargs)``.

    Raises:
        ValueError: If the name is empty or already taken.
    """
    _REGISTRY.register(name, factory)


def available_agents() -> list[str]:
    """Names :func:`make_agent` accepts, sorted: registered ones and entry points (besides
    any ``module:Attribute`` import path)."""
    return _REGISTRY.names()


def agent_factory(name: str) -> Callable[..., DecisionRule]:
    """The factory behind an agent name, an import path ``module:Attribute`` or an entry point.

    Raises:
        ValueError: For an unknown name or an import path that does not resolve.
    """
    target = _REGISTRY.target(name)
    if not callable(target):
        raise ValueError(f"agent {name!r} is not a class or factory")
    return target


OFFERED_KWARGS = ("seed", "sampler_config")
"""Keyword arguments :func:`make_agent` passes only to a factory that takes them: every
run offers them, and an agent without randomness or sampler settings (a plain class with
``name`` and ``decide``) need not accept them."""


NAMED_KWARGS = ("max_moves",)
"""Keyword arguments :func:`make_agent` passes only to a factory whose signature names them
(not through ``**kwargs``): the episode's budget, which the experiments offer every agent and
only an agent that plans over it takes (``best-grasp-push``)."""


def _accepted(factory: Callable[..., Any], kwargs: dict[str, Any]) -> dict[str, Any]:
    """``kwargs`` without the :data:`OFFERED_KWARGS` that ``factory``'s signature lacks and
    the :data:`NAMED_KWARGS` it does not name."""
    import inspect

    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):  # no signature to read (a builtin): pass everything
        return {k: v for k, v in kwargs.items() if k not in NAMED_KWARGS}
    names = {p.name for p in params if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)}
    kwargs = {k: v for k, v in kwargs.items() if k in names or k not in NAMED_KWARGS}
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return kwargs
    return {k: v for k, v in kwargs.items() if k in names or k not in OFFERED_KWARGS}


def make_agent(name: str, **kwargs: Any) -> DecisionRule:
    """Create an agent by registered name, import path ``module:Attribute`` or entry point.

    Args:
        name: One of :func:`available_agents`, or e.g. ``"my_module:TallestFirst"``.
        **kwargs: Passed to the agent's factory (e.g. ``seed``, ``sampler_config``, and
            ``path`` for the learned ones); ``seed`` and ``sampler_config`` only when the
            factory takes them (:data:`OFFERED_KWARGS`), ``max_moves`` only when it names it
            (:data:`NAMED_KWARGS`).

    Raises:
        ValueError: For an unknown name or an import path that does not resolve.
    """
    factory = agent_factory(name)
    return factory(**_accepted(factory, kwargs))


def describe_agent(agent: DecisionRule, spec: str | None = None) -> dict[str, Any]:
    """What a run records of an agent, JSON-ready (``agents.json`` of a run directory).

    The agent's own ``describe()`` when it has one (the learned agents: their model file and
    its SHA-256); for brickpile's own rules their class (the code's commit is in ``env.json``);
    for any other agent its qualified name and the digest of the source file defining it (and
    of its factory's, when a function made it), so that an edited agent is noticed on resume.
    ``spec`` is the name the agent was made by (``make_agent``'s ``name``).
    """
    describe = getattr(agent, "describe", None)
    if callable(describe):
        record = dict(describe())
    else:
        record = describe_source(agent)
        if not record["kind"].startswith(f"{__name__}."):
            factory = agent_factory(spec) if spec is not None else None
            if factory is not None and not isinstance(factory, type):
                record["factory"] = describe_source(factory)
        else:
            record.pop("source_sha256", None)
    record["name"] = getattr(agent, "name", spec)
    if spec is not None:
        record["spec"] = spec
    return record


def describe_utility(utility: Utility | None) -> dict[str, Any]:
    """What a run records of its U(h, a): the shipped grasp-success model file and its SHA-256
    (``None``: the model :func:`load_grasp_model` loads), or a custom utility's own
    ``describe()``, else its qualified name and source digest."""
    if utility is None:
        from importlib import resources

        from agents.utility import DEFAULT_MODEL_FILE

        path = Path(str(resources.files(__name__).joinpath(DEFAULT_MODEL_FILE)))
        return {"kind": "agents.utility:GraspSuccessModel", "model": path.name,
                "model_sha256": file_digest(path)}  # fmt: skip
    describe = getattr(utility, "describe", None)
    return dict(describe()) if callable(describe) else describe_source(utility)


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
    PushWidest,
    BestGraspPush,
    BestGraspPushHeld,
    BestGraspPushTracked,
):
    register_agent(_cls.name, _cls)
register_agent("ppo", _policy_factory("ppo"))
register_agent("dqn", _policy_factory("dqn"))

__all__ = [
    "MAX_SPREAD",
    "Agent",
    "Belief",
    "BeliefPipeline",
    "BeliefSource",
    "BeliefTracker",
    "BestCompositionTracked",
    "BestObjectTracked",
    "TrackedBelief",
    "BestComposition",
    "BestGrasp",
    "BestGraspPush",
    "BestGraspPushHeld",
    "BestGraspPushTracked",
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
    "PushWidest",
    "RandomAgent",
    "Utility",
    "ENTRY_POINT_GROUP",
    "agent_factory",
    "available_agents",
    "build_belief",
    "describe_agent",
    "describe_utility",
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
