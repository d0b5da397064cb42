"""Learned baselines: a decision-level wrapper of BrickPile-v0 for stable-baselines3, and agents
that decide with a trained SB3 policy.

The wrapper's observation is a fixed-size table of the top-K object hypotheses of the current
belief, ranked by expected utility (P(exists) * U): for each, ``[existence, success, spread,
top, log1p(points), valid]``, zero rows for missing ones, flattened row by row to a (6K,)
vector. The action is ``Discrete(K + 1)``: grasp hypothesis k, or ``K`` = stop. Choosing an
empty or invalid slot also stops (reward 0), so a policy learns to pick real grasps. Each wrapper
step builds a belief (perception + sampler) and runs one real grasp in physics.
"""

from __future__ import annotations

from collections.abc import Generator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from agents.belief import Belief
from agents.episode import Event, episode_steps
from agents.pipeline import BeliefPipeline
from agents.rules import Agent, Decision
from agents.tracker import episode_pipeline, tracked_view

if TYPE_CHECKING:
    from perception import Segmenter
    from sampler import SamplerConfig

TOP_K = 8
N_FEATURES = 6

_ENV_AGENT = "decision-env"
"""The agent name of the decisions :class:`DecisionEnv` makes from its actions."""

_UNBOUNDED = 2**31 - 1
"""No move budget of the wrapper's own: the wrapped env truncates after its ``max_moves``."""


def ranked(belief: Belief, k: int = TOP_K) -> list[int]:
    """Indices of the top-``k`` hypotheses by expected utility (valid first, ties by order)."""
    hyps = belief.hypotheses
    order = sorted(
        range(len(hyps)), key=lambda i: (not hyps[i].grasp.valid, -hyps[i].expected_utility, i)
    )
    return order[:k]


def belief_features(belief: Belief, k: int = TOP_K) -> tuple[np.ndarray, list[int]]:
    """The (k, 6) float32 feature table of the top-k hypotheses and their indices."""
    rows = np.zeros((k, N_FEATURES), dtype=np.float32)
    idx = ranked(belief, k)
    for r, i in enumerate(idx):
        h = belief.hypotheses[i]
        g = h.grasp
        rows[r] = [
            h.probability,
            h.success,
            min(g.spread, 0.2),
            g.top,
            np.log1p(g.n_points),
            float(g.valid),
        ]
    return rows, idx


def chosen_hypothesis(belief: Belief, index: list[int], slot: int) -> int | None:
    """The hypothesis a slot of the feature table names, or ``None`` for stop.

    The last slot (``slot == top_k``), an empty slot (past the end of ``index``, or ``-1`` in
    it) and an invalid grasp all mean stop.
    """
    if slot >= len(index) or index[slot] < 0 or not belief.hypotheses[index[slot]].grasp.valid:
        return None
    return index[slot]


class DecisionEnv(gym.Env):
    """``BrickPile-v0`` (or ``-v1``) at the level of decisions: choose one of the top-K
    hypotheses or stop.

    Args:
        env_kwargs: Keyword arguments for ``gymnasium.make(env_id, ...)``.
        sampler_config: ``sampler.SamplerConfig`` for the beliefs (``None``: the paper's).
        top_k: Number of hypotheses offered per decision.
        perception: The segmenter: a ``perception.Segmenter`` or a name
            ``perception.make_segmenter`` resolves (``None``: the ``"sim"`` preset).
        temperature: Temperature on the pair probabilities.
        pipeline: A whole :class:`~agents.pipeline.BeliefPipeline` instead of the three
            arguments above, or an ``agents.BeliefTracker``: each episode then gets a fresh
            one and the policy sees the tracked belief.
        shuffle: Present the top-K rows in an order drawn from ``np_random`` at every step
            instead of by expected utility (the action still names a row), so the slot index
            says nothing and a policy must read the rows to choose well: a fixed slot is then
            a random choice among the top K.
        env_id: ``"BrickPile-v0"`` (default) or ``"BrickPile-v1"`` (its grasps are sent in the
            v1 layout, ``agents.episode.env_action``).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        env_kwargs: Mapping[str, Any] | None = None,
        sampler_config: SamplerConfig | None = None,
        top_k: int = TOP_K,
        *,
        perception: Segmenter | str | None = None,
        temperature: float = 1.0,
        pipeline: BeliefPipeline | None = None,
        shuffle: bool = False,
        env_id: str = "BrickPile-v0",
    ) -> None:
        if env_id not in ("BrickPile-v0", "BrickPile-v1"):
            raise ValueError(f"env_id={env_id!r} is not one of BrickPile-v0, BrickPile-v1")
        if not isinstance(shuffle, bool):
            raise ValueError(f"shuffle={shuffle!r} must be True or False")
        self._shuffle = shuffle
        if pipeline is not None and (
            sampler_config is not None or perception is not None or temperature != 1.0
        ):
            raise ValueError("give either pipeline or sampler_config/perception/temperature")
        if pipeline is None:
            pipeline = BeliefPipeline(
                segmenter=perception, sampler=sampler_config, temperature=temperature
            )
        import envs  # noqa: F401  (registers BrickPile-v0 and -v1)

        self._pipeline = pipeline
        self._env = gym.make(env_id, **dict(env_kwargs or {}))
        self._k = int(top_k)
        self.observation_space = gym.spaces.Box(0.0, np.inf, (self._k * N_FEATURES,), np.float32)
        self.action_space = gym.spaces.Discrete(self._k + 1)
        self._belief: Belief | None = None
        self._index: list[int] = []
        self._steps: Generator[Event, Decision | None, None] | None = None
        self._episode: Any = pipeline

    def _draw_seed(self, step: int = 0) -> int:
        return int(self.np_random.integers(2**31 - 1))

    def _observe(self, belief: Belief) -> np.ndarray:
        belief = tracked_view(belief)  # the tracked belief when the pipeline is a tracker
        self._belief = belief
        table, index = belief_features(belief, self._k)
        if self._shuffle:
            order = self.np_random.permutation(self._k)
            table = table[order]
            index = [index[r] if r < len(index) else -1 for r in order.tolist()]
        self._index = index
        return table.ravel()

    def _empty(self) -> np.ndarray:
        self._belief = None
        return np.zeros(self._k * N_FEATURES, np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        env_seed = int(self.np_random.integers(2**31 - 1))
        self._episode = episode_pipeline(self._pipeline)  # a fresh tracker per episode
        self._steps = episode_steps(
            self._env, self._episode, seed=env_seed, belief_seed=self._draw_seed,
            max_moves=_UNBOUNDED,
        )  # fmt: skip
        turn = next(self._steps, None)
        return (self._empty() if turn is None else self._observe(turn.belief)), {}

    def step(self, action: int):
        if self._belief is None or self._steps is None:
            raise RuntimeError("call reset() before step()")
        a = int(action)
        if not 0 <= a <= self._k:
            raise ValueError(f"action {action} is outside 0..{self._k}")
        chosen = chosen_hypothesis(self._belief, self._index, a)
        if chosen is None:
            decision = Decision.finish(_ENV_AGENT, f"slot {a}")
        else:
            decision = Decision.grasp(_ENV_AGENT, self._belief.hypotheses, chosen)
        outcome = self._steps.send(decision)
        if decision.stop:
            self._steps.close()
            return self._empty(), 0.0, True, False, {"stop": True}
        turn = next(self._steps, None)
        # At the episode's end the last frame's belief is still the final observation.
        belief = (
            self._episode.build(outcome.obs, outcome.info, self._draw_seed())
            if turn is None
            else turn.belief
        )
        info = {"outcome": outcome.info.get("outcome")}
        return self._observe(belief), outcome.reward, outcome.terminated, outcome.truncated, info

    def close(self) -> None:
        self._env.close()


class PolicyAgent(Agent):
    """Decides with a trained stable-baselines3 policy over :func:`belief_features`.

    Args:
        path: A model file saved by ``python -m experiments.train.baseline``.
        algo: ``"ppo"`` or ``"dqn"``.
        sampler_config: Used by :meth:`act`.
        seed: Seed of the agent's generator.
    """

    def __init__(
        self,
        path: str | Path,
        algo: str = "ppo",
        sampler_config: SamplerConfig | None = None,
        seed: int = 0,
    ) -> None:
        super().__init__(sampler_config, seed)
        import stable_baselines3 as sb3

        classes = {"ppo": sb3.PPO, "dqn": sb3.DQN}
        if algo not in classes:
            raise ValueError(f"algo must be one of {sorted(classes)}, got {algo!r}")
        path = Path(path)
        if not path.exists():
            raise ValueError(f"no trained {algo} model at {path}")
        self.name = algo
        self.path = path
        try:
            self.model = classes[algo].load(path, device="cpu")
        except Exception as exc:  # sb3 fails in many ways on a file of another algorithm
            raise ValueError(
                f"cannot load {path} as a {algo} model ({type(exc).__name__}: {exc}); was it "
                f"saved by experiments.train.baseline --algo {algo}?"
            ) from None
        self._k = int(self.model.action_space.n) - 1

    def describe(self) -> dict[str, Any]:
        """What a run records of this agent: its algorithm, model file and the file's SHA-256
        (a resumed run whose model file changed is refused)."""
        from brickpile.plugins import file_digest

        return {
            "kind": "agents.learned:PolicyAgent",
            "algo": self.name,
            "path": str(self.path),
            "model_sha256": file_digest(self.path.resolve()),
        }

    def decide(self, belief: Belief) -> Decision:
        table, index = belief_features(belief, self._k)
        action, _ = self.model.predict(table.ravel(), deterministic=True)
        a = int(action)
        i = chosen_hypothesis(belief, index, a)
        if i is None:
            return Decision.finish(self.name, "policy chose to stop")
        return Decision.grasp(self.name, belief.hypotheses, i, reason=f"policy slot {a}")
