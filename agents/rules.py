"""Decision rules over a belief: the paper's Eq. 2 and Eq. 3, random, and the oracle.

Every rule returns a :class:`Decision`; ``decision.action is None`` means "stop" (the paper's
early finish). Ties are broken deterministically: hypotheses are ordered by existence
probability (descending) and then by their sorted segment ids, and the first best one wins.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.belief import Belief, Hypothesis, build_belief


@dataclass(frozen=True)
class Decision:
    """One agent's choice on one belief.

    Attributes:
        agent: Name of the agent that decided.
        action: (4,) grasp ``[x, y, z, yaw]`` for ``BrickPile-v0``, or ``None`` to stop.
        hypothesis: Index of the chosen hypothesis in ``belief.hypotheses`` (in ``belief.truth``
            for the oracle), or -1 when stopping.
        segments: Segment ids of the chosen hypothesis.
        existence: Its existence probability.
        success: Its grasp's success probability U.
        expected_utility: The value the rule maximised.
        reason: Why the rule chose this, or why it stopped.
    """

    agent: str
    action: np.ndarray | None
    hypothesis: int
    segments: frozenset[int]
    existence: float
    success: float
    expected_utility: float
    reason: str

    @property
    def stop(self) -> bool:
        """Whether the agent chose to stop."""
        return self.action is None


def _stop(agent: str, reason: str) -> Decision:
    return Decision(agent, None, -1, frozenset(), 0.0, 0.0, 0.0, reason)


def _choose(
    agent: str, hyps: Sequence[Hypothesis], index: int, value: float, reason: str
) -> Decision:
    h = hyps[index]
    return Decision(
        agent,
        h.grasp.action.copy(),
        index,
        h.segments,
        h.probability,
        h.success,
        float(value),
        reason,
    )


def _argmax(candidates: Sequence[int], values: Sequence[float]) -> int:
    """The first candidate of the largest value (candidates come in tie-break order)."""
    best = int(np.argmax(np.asarray(values, dtype=np.float64)))
    return candidates[best]


class Agent:
    """Base class for agents: ``decide`` on a belief, or ``act`` on an observation.

    Subclasses implement :meth:`decide`. ``act`` builds the belief with the agent's sampler
    settings and a fresh seed from the agent's generator, then decides.

    Args:
        sampler_config: ``sampler.SamplerConfig`` used by :meth:`act` (``None``: the paper's).
        seed: Seed of the agent's generator (the belief seeds, and the random agent's choices).
    """

    name = "agent"

    def __init__(self, sampler_config: Any = None, seed: int = 0) -> None:
        self.sampler_config = sampler_config
        self.rng = np.random.default_rng(seed)

    def decide(self, belief: Belief) -> Decision:  # pragma: no cover - abstract
        raise NotImplementedError

    def act(self, obs: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> Decision:
        """Build a belief from the observation and decide on it."""
        seed = int(self.rng.integers(2**31 - 1))
        return self.decide(build_belief(obs, info, self.sampler_config, seed=seed))


class BestComposition(Agent):
    """Eq. 2: the best grasp in the most likely composition h*; stop if h* has none."""

    name = "best-composition"

    def decide(self, belief: Belief) -> Decision:
        hyps = belief.hypotheses
        valid = [i for i in belief.most_likely if hyps[i].grasp.valid]
        if not valid:
            return _stop(self.name, "no valid grasp in the most likely composition")
        i = _argmax(valid, [hyps[j].success for j in valid])
        return _choose(self.name, hyps, i, hyps[i].success, "best grasp in h*")


class BestObject(Agent):
    """Eq. 3: the grasp maximising P(object exists) * U; stop only if no hypothesis has one."""

    name = "best-object"

    def decide(self, belief: Belief) -> Decision:
        hyps = belief.hypotheses
        valid = [i for i, h in enumerate(hyps) if h.grasp.valid]
        if not valid:
            return _stop(self.name, "no valid grasp in any hypothesis")
        i = _argmax(valid, [hyps[j].expected_utility for j in valid])
        return _choose(self.name, hyps, i, hyps[i].expected_utility, "max expected utility")


class RandomAgent(Agent):
    """A uniformly random valid grasp from a particle drawn by weight."""

    name = "random"

    def decide(self, belief: Belief) -> Decision:
        hyps = belief.hypotheses
        if not any(h.grasp.valid for h in hyps):
            return _stop(self.name, "no valid grasp in any hypothesis")
        weights = np.asarray(belief.distribution.weights, dtype=np.float64)
        # Draw particles until one holds a valid grasp; some particle does, so this ends.
        while True:
            k = int(self.rng.choice(len(weights), p=weights))
            valid = [i for i in belief.particle_objects(k) if hyps[i].grasp.valid]
            if valid:
                i = valid[int(self.rng.integers(len(valid)))]
                return _choose(self.name, hyps, i, hyps[i].success, f"random from particle {k}")


class OracleAgent(Agent):
    """Plans on the ground-truth segmentation: the best grasp over the true objects."""

    name = "oracle"

    def decide(self, belief: Belief) -> Decision:
        if belief.truth is None:
            raise ValueError("the oracle needs info['segmentation'] in the belief (truth=None)")
        truth = belief.truth
        valid = [i for i, h in enumerate(truth) if h.grasp.valid]
        if not valid:
            return _stop(self.name, "no valid grasp on any true object")
        i = _argmax(valid, [truth[j].success for j in valid])
        return _choose(self.name, truth, i, truth[i].success, f"true object {truth[i].object_id}")
