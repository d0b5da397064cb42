"""The rules that decide on the tracked belief (``belief.tracked``, ``agents.BeliefTracker``):
Eq. 3 and Eq. 2, and best-grasp-push, whose push is then remembered: the motion evidence of
what it moved (``agents.correspondence.PUSH_LLRS``) stays in the pair probabilities it decides
on next, where a single frame's belief keeps only the separation the push left."""

from __future__ import annotations

from agents.belief import Belief
from agents.best_grasp_push import BestGraspPush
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


class BestGraspPushTracked(BestGraspPush):
    """best-grasp-push on the tracked belief: the same valuation, budget and rules
    (``agents.best_grasp_push``; it still never pushes twice in a row). BrickPile-v1 only."""

    name = "best-grasp-push-tracked"
    tracked = True

    def decide(self, belief: Belief) -> Decision:
        return super().decide(_needs_tracked(self.name, belief))
