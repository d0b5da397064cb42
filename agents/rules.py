"""Decision rules over a belief: the paper's Eq. 2 and Eq. 3, random, and the oracle.

Every rule returns a :class:`Decision`; ``decision.action is None`` means "stop" (the paper's
early finish). Ties are broken deterministically: hypotheses are ordered by existence
probability (descending) and then by their sorted segment ids, and the first best one wins.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from agents.belief import Belief, Hypothesis
from agents.pipeline import BeliefPipeline
from brickpile.interface import in_v1_action_bounds

if TYPE_CHECKING:
    from sampler import SamplerConfig

NO_PATCH = "no patch: the segmenter found no surface above the table"
"""The reason of every rule over patches that stops on a belief with no patch (a frame whose
segmenter found nothing, e.g. a pixel preset at a small ``image_size``)."""


def _no_patch(belief: Belief) -> bool:
    return int(belief.graph.n_segments) == 0


@dataclass(frozen=True)
class Decision:
    """One agent's choice on one belief.

    Build one with :meth:`grasp` (take a hypothesis of the belief) or :meth:`finish` (stop).

    Attributes:
        agent: Name of the agent that decided.
        action: (5,) grasp ``[x, y, z, yaw, pre-close opening]`` to send to ``BrickPile-v0``
            (the planned grasp's :attr:`agents.grasp.Grasp.command`; on ``BrickPile-v1`` the
            episode loop sends it in v1's layout), a (7,) ``BrickPile-v1`` push (:meth:`push`),
            or ``None`` to stop.
        hypothesis: Index of the chosen hypothesis in ``belief.hypotheses`` (in ``belief.truth``
            for the oracle), or -1 when stopping.
        segments: Segment ids of the chosen hypothesis.
        existence: Its existence probability.
        success: Its grasp's success probability U.
        expected_utility: The value the rule maximised.
        reason: Why the rule chose this, or why it stopped.
        n_candidates: How many candidate grasps the rule weighed (``None``: not counted).
    """

    agent: str
    action: np.ndarray | None
    hypothesis: int
    segments: frozenset[int]
    existence: float
    success: float
    expected_utility: float
    reason: str
    n_candidates: int | None = None

    @property
    def stop(self) -> bool:
        """Whether the agent chose to stop."""
        return self.action is None

    @property
    def primitive(self) -> str:
        """``"stop"``, ``"grasp"`` (a 4- or 5-entry grasp, or a 7-entry BrickPile-v1 action
        whose primitive entry is below 0.5) or ``"push"`` (a 7-entry action at 0.5 or above)."""
        if self.action is None:
            return "stop"
        act = np.asarray(self.action, dtype=np.float64).ravel()
        return "push" if act.shape == (7,) and act[0] >= 0.5 else "grasp"

    @classmethod
    def grasp(
        cls,
        agent: str,
        hypotheses: Sequence[Hypothesis],
        index: int,
        *,
        value: float | None = None,
        reason: str = "",
    ) -> Decision:
        """Grasp ``hypotheses[index]`` with its planned grasp.

        Args:
            agent: Name of the deciding agent.
            hypotheses: ``belief.hypotheses`` (or ``belief.truth`` for an oracle).
            index: The chosen hypothesis.
            value: The value the rule maximised (default: the hypothesis' expected utility).
            reason: Why.

        Raises:
            ValueError: If ``index`` is out of range or the hypothesis has no valid grasp.
        """
        if not 0 <= index < len(hypotheses):
            raise ValueError(f"hypothesis index {index} is outside [0, {len(hypotheses)})")
        h = hypotheses[index]
        if not h.grasp.valid:
            raise ValueError(f"hypothesis {index} has no valid grasp (spread {h.grasp.spread})")
        return cls(
            agent=agent,
            action=h.grasp.command,
            hypothesis=int(index),
            segments=h.segments,
            existence=h.probability,
            success=h.success,
            expected_utility=float(h.expected_utility if value is None else value),
            reason=reason,
        )

    @classmethod
    def push(
        cls,
        agent: str,
        action: np.ndarray,
        *,
        hypothesis: int = -1,
        segments: frozenset[int] = frozenset(),
        existence: float = 0.0,
        value: float = 0.0,
        reason: str = "",
        n_candidates: int | None = None,
    ) -> Decision:
        """Push (BrickPile-v1): ``action`` is its 7-entry ``[1, x, y, z, yaw, opening,
        length]`` (``brickpile.interface.push_v1``); ``hypothesis`` / ``segments`` name what
        it pushes, if anything; ``value`` is what the rule maximised.

        Raises:
            ValueError: Unless ``action`` is a push inside BrickPile-v1's bounds.
        """
        act = np.asarray(action, dtype=np.float64).ravel()
        if not in_v1_action_bounds(act) or act[0] < 0.5:
            raise ValueError(f"{act.tolist()} is not a BrickPile-v1 push inside its bounds")
        return cls(
            agent, act, int(hypothesis), frozenset(segments), float(existence), 0.0,
            float(value), reason, n_candidates,
        )  # fmt: skip

    @classmethod
    def finish(cls, agent: str, reason: str = "", *, n_candidates: int | None = None) -> Decision:
        """Stop: the paper's early finish (``action`` None, ``hypothesis`` -1)."""
        return cls(agent, None, -1, frozenset(), 0.0, 0.0, 0.0, reason, n_candidates)


@runtime_checkable
class DecisionRule(Protocol):
    """What the experiments need of an agent: a ``name`` and ``decide(belief) -> Decision``.

    :class:`Agent` subclasses satisfy it; so does any object with these two members (as
    stable-baselines3's ``PolicyPredictor`` is anything with ``predict``). ``make_agent``
    returns one.
    """

    name: str

    def decide(self, belief: Belief) -> Decision: ...


def _argmax(candidates: Sequence[int], values: Sequence[float]) -> int:
    """The first candidate of the largest value (candidates come in tie-break order)."""
    best = int(np.argmax(np.asarray(values, dtype=np.float64)))
    return candidates[best]


class Agent:
    """Base class for agents: ``decide`` on a belief, or ``act`` on an observation.

    Subclasses implement :meth:`decide`. ``act`` builds the belief with the agent's pipeline
    and a fresh seed from the agent's generator, then decides.

    Args:
        sampler_config: ``sampler.SamplerConfig`` used by :meth:`act` (``None``: the paper's).
        seed: Seed of the agent's generator (the belief seeds, and the random agent's choices).
        pipeline: The belief pipeline of :meth:`act` (``None``: the default one with
            ``sampler_config``).
    """

    name: str = "agent"

    def __init__(
        self,
        sampler_config: SamplerConfig | None = None,
        seed: int = 0,
        *,
        pipeline: BeliefPipeline | None = None,
    ) -> None:
        if pipeline is not None and sampler_config is not None:
            raise ValueError("give either pipeline or sampler_config, not both")
        self.sampler_config = sampler_config
        self.pipeline = pipeline if pipeline is not None else BeliefPipeline(sampler=sampler_config)
        self.rng = np.random.default_rng(seed)

    def decide(self, belief: Belief) -> Decision:  # pragma: no cover - abstract
        raise NotImplementedError

    def act(self, obs: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> Decision:
        """Build a belief from the observation and decide on it."""
        seed = int(self.rng.integers(2**31 - 1))
        return self.decide(self.pipeline.build(obs, info, seed))


class BestComposition(Agent):
    """Eq. 2: the best grasp in the most likely composition h*; stop if h* has none."""

    name = "best-composition"

    def decide(self, belief: Belief) -> Decision:
        if _no_patch(belief):
            return Decision.finish(self.name, NO_PATCH)
        hyps = belief.hypotheses
        valid = [i for i in belief.most_likely if hyps[i].grasp.valid]
        if not valid:
            return Decision.finish(self.name, "no valid grasp in the most likely composition")
        i = _argmax(valid, [hyps[j].success for j in valid])
        return Decision.grasp(self.name, hyps, i, value=hyps[i].success, reason="best grasp in h*")


class BestObject(Agent):
    """Eq. 3: the grasp maximising P(object exists) * U; stop only if no hypothesis has one."""

    name = "best-object"

    def decide(self, belief: Belief) -> Decision:
        if _no_patch(belief):
            return Decision.finish(self.name, NO_PATCH)
        hyps = belief.hypotheses
        valid = [i for i, h in enumerate(hyps) if h.grasp.valid]
        if not valid:
            return Decision.finish(self.name, "no valid grasp in any hypothesis")
        i = _argmax(valid, [hyps[j].expected_utility for j in valid])
        return Decision.grasp(
            self.name, hyps, i, value=hyps[i].expected_utility, reason="max expected utility"
        )


class RandomAgent(Agent):
    """A uniformly random valid grasp from a particle drawn by weight."""

    name = "random"

    def decide(self, belief: Belief) -> Decision:
        if _no_patch(belief):
            return Decision.finish(self.name, NO_PATCH)
        hyps = belief.hypotheses
        if not any(h.grasp.valid for h in hyps):
            return Decision.finish(self.name, "no valid grasp in any hypothesis")
        weights = np.asarray(belief.distribution.weights, dtype=np.float64)
        # Draw particles until one holds a valid grasp; some particle does, so this ends.
        while True:
            k = int(self.rng.choice(len(weights), p=weights))
            valid = [i for i in belief.particle_objects(k) if hyps[i].grasp.valid]
            if valid:
                i = valid[int(self.rng.integers(len(valid)))]
                return Decision.grasp(
                    self.name, hyps, i, value=hyps[i].success, reason=f"random from particle {k}"
                )


class OracleAgent(Agent):
    """Plans on the ground-truth segmentation: the best grasp over the true objects."""

    name = "oracle"

    def decide(self, belief: Belief) -> Decision:
        if belief.truth is None:
            raise ValueError("the oracle needs info['segmentation'] in the belief (truth=None)")
        truth = belief.truth
        valid = [i for i, h in enumerate(truth) if h.grasp.valid]
        if not valid:
            return Decision.finish(self.name, "no valid grasp on any true object")
        i = _argmax(valid, [truth[j].success for j in valid])
        return Decision.grasp(
            self.name, truth, i, value=truth[i].success, reason=f"true object {truth[i].object_id}"
        )
