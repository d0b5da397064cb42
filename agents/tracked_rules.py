"""The rules that decide on the tracked belief: Eq. 3 and Eq. 2 on ``belief.tracked``."""

from __future__ import annotations

from agents.belief import Belief
from agents.rules import BestComposition, BestObject, Decision
from agents.tracker import TrackedBelief


def _needs_tracked(name: str, belief: Belief) -> Belief:
    tracked = belief.tracked if isinstance(belief, TrackedBelief) else None
    if tracked is None:
        raise ValueError(
            f"{name} decides on the tracked belief, but this belief has none: build beliefs "
            "with agents.BeliefTracker (agents.tracker.episode_pipeline)"
        )
    return tracked


class BestObjectTracked(BestObject):
    """Eq. 3 on the tracked belief."""

    name = "best-object-tracked"
    tracked = True

    def decide(self, belief: Belief) -> Decision:
        return super().decide(_needs_tracked(self.name, belief))


class BestCompositionTracked(BestComposition):
    """Eq. 2 on the tracked belief."""

    name = "best-composition-tracked"
    tracked = True

    def decide(self, belief: Belief) -> Decision:
        return super().decide(_needs_tracked(self.name, belief))
