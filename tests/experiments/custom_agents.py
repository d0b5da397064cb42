"""A custom agent outside the registry, loaded by import path (``custom_agents:TallestFirst``)."""

from __future__ import annotations

from agents import Agent, Decision


class TallestFirst(Agent):
    """Grasp the valid hypothesis that most surely exists, the highest top among equals."""

    name = "tallest-first"

    def decide(self, belief):
        hyps = belief.hypotheses
        valid = [i for i, h in enumerate(hyps) if h.grasp.valid]
        if not valid:
            return Decision.finish(self.name, reason="nothing to grasp")
        i = max(valid, key=lambda i: (hyps[i].probability, hyps[i].grasp.top))
        return Decision.grasp(self.name, hyps, i, reason="tallest")


class Boom:
    """A plain class (no constructor arguments) whose ``decide`` raises."""

    name = "boom"

    def decide(self, belief):
        raise RuntimeError("boom")


class Nothing:
    """A plain class whose ``decide`` returns no Decision."""

    name = "nothing"

    def decide(self, belief):
        return None
