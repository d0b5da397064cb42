"""A stable-baselines3 policy for :class:`agents.learned.DecisionEnv` that scores every slot with
one shared network.

The observation is K rows of the same six features (``agents.learned.belief_features``). An MLP
over the flattened table must learn the same thing K times, once per position; here one small
MLP scores each row (the same weights for every slot), the stop action has a learned logit of
its own, and the categorical policy is the softmax over the K scores and the stop logit. The
policy is therefore equivariant to the order of the rows: permuting the rows permutes the
action probabilities alike (tested), which is what lets it learn from a few thousand grasps
instead of many times more. The value function is an ordinary MLP over the whole table.

Importing this module imports torch; ``agents.learned`` does not.
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn

from agents.learned import N_FEATURES

SCORER_HIDDEN = 32
"""Hidden units of the shared row scorer."""

VALUE_HIDDEN = 64
"""Hidden units of each of the value MLP's two layers (SB3's default width)."""


class SlotScorer(nn.Module):
    """The policy's latent: one logit per slot from the shared scorer, plus the stop logit; the
    value's latent: an MLP over the whole table."""

    def __init__(self, n_slots: int, n_features: int = N_FEATURES) -> None:
        super().__init__()
        self.n_slots, self.n_features = int(n_slots), int(n_features)
        self.scorer = nn.Sequential(
            nn.Linear(n_features, SCORER_HIDDEN), nn.Tanh(), nn.Linear(SCORER_HIDDEN, 1)
        )
        self.stop = nn.Parameter(torch.zeros(1))
        self.value = nn.Sequential(
            nn.Linear(n_slots * n_features, VALUE_HIDDEN),
            nn.Tanh(),
            nn.Linear(VALUE_HIDDEN, VALUE_HIDDEN),
            nn.Tanh(),
        )
        self.latent_dim_pi = self.n_slots + 1
        self.latent_dim_vf = VALUE_HIDDEN

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        rows = features.reshape(-1, self.n_slots, self.n_features)
        scores = self.scorer(rows).squeeze(-1)
        return torch.cat([scores, self.stop.expand(scores.shape[0], 1)], dim=1)

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return self.value(features)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)


class SlotPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` whose action logits are :class:`SlotScorer`'s (no mixing layer).

    Use with ``PPO(SlotPolicy, env)`` on a ``DecisionEnv`` (``Discrete(K + 1)`` actions over K
    rows of ``N_FEATURES``).

    Raises:
        ValueError: If the spaces are not a DecisionEnv's.
    """

    def __init__(self, observation_space: Any, action_space: Any, *args: Any, **kwargs: Any):
        n = getattr(action_space, "n", None)
        shape = getattr(observation_space, "shape", None)
        if n is None or shape is None or shape != ((int(n) - 1) * N_FEATURES,):
            raise ValueError(
                f"SlotPolicy needs a DecisionEnv's spaces (Discrete(K + 1), Box(({N_FEATURES}K,)));"
                f" got {action_space} and {observation_space}"
            )
        super().__init__(observation_space, action_space, *args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = SlotScorer(int(self.action_space.n) - 1)

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        # the scorer's logits are the policy's: drop the linear layer that would mix the slots,
        # and start near the uniform policy as SB3 does with its 0.01-gain output layer
        self.action_net = nn.Identity()
        last = self.mlp_extractor.scorer[-1]
        nn.init.orthogonal_(last.weight, gain=0.01)
        nn.init.zeros_(last.bias)
        self.optimizer = self.optimizer_class(
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )
