"""One episode as a generator: observe -> belief -> decide -> act -> record.

:func:`episode_steps` is the one loop every consumer of episodes shares (the comparison's
recorder, the video, the learning environment). It yields a :class:`Turn` whenever a decision is
due and expects the :class:`~agents.rules.Decision` back (``generator.send(decision)``); it then
executes it and yields the :class:`Outcome` (resume it with ``next``). It ends after
``max_moves`` decisions, a stop, the env's termination or truncation, or when no brick is left::

    steps = episode_steps(env, BeliefPipeline(), seed=0, belief_seed=lambda step: step)
    for_each_turn(steps, lambda turn: agent.decide(turn.belief))

:func:`for_each_turn` drives the generator with callbacks for consumers that decide inside the
loop; an RL environment drives it from its own ``reset``/``step`` instead.

The env is any Gymnasium env with ``BrickPile-v0``'s observation and info (``BrickPile-v1``
too: :func:`env_action` sends the agents' grasps in its layout); nothing here imports the
simulator.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from brickpile.interface import grasp_v1

if TYPE_CHECKING:
    from agents.belief import Belief
    from agents.rules import Decision


@runtime_checkable
class BeliefSource(Protocol):
    """What an episode builds its beliefs with: :class:`agents.BeliefPipeline` (each frame on
    its own) or :class:`agents.BeliefTracker` (the episode's frames and outcomes so far).

    ``build`` makes the belief of one observation, ``describe`` what a run records of the
    settings, and ``observe`` takes the :class:`Outcome` of each executed decision
    (:func:`episode_steps` calls it after every grasp; a pipeline ignores it).
    """

    def build(
        self, obs: Mapping[str, np.ndarray], info: Mapping[str, Any], seed: int = 0
    ) -> Belief: ...  # pragma: no cover - protocol

    def describe(self) -> dict[str, Any]: ...  # pragma: no cover - protocol

    def observe(self, outcome: Outcome) -> None: ...  # pragma: no cover - protocol


@dataclass(frozen=True)
class Turn:
    """A decision is due.

    Attributes:
        step: Index of the decision in the episode (0-based).
        seed: The belief's sampler seed.
        obs: The observation the belief was built from.
        info: Its info.
        belief: The belief.
        bricks: Bricks on the table (``info["objects"]["on_table"]``), -1 if not reported.
        reset_seconds: Wall time of ``env.reset`` without its render (step 0 only, else 0).
        render_seconds: Wall time of rendering this observation.
    """

    step: int
    seed: int
    obs: Mapping[str, np.ndarray]
    info: Mapping[str, Any]
    belief: Belief
    bricks: int
    reset_seconds: float
    render_seconds: float


@dataclass(frozen=True)
class Outcome:
    """What a decision led to.

    Attributes:
        step: The decision's index.
        decision: The decision that was sent.
        reward: The env's reward (0 for a stop).
        terminated: The env's ``terminated`` (``False`` for a stop).
        truncated: The env's ``truncated`` (``False`` for a stop).
        obs: The observation after the grasp (the turn's for a stop).
        info: Its info (the turn's for a stop).
        bricks: Bricks on the table afterwards, -1 if not reported.
        arm_seconds: Wall time of ``env.step`` without the render that ends it.
        render_seconds: Wall time of that render.
    """

    step: int
    decision: Decision
    reward: float
    terminated: bool
    truncated: bool
    obs: Mapping[str, np.ndarray]
    info: Mapping[str, Any]
    bricks: int
    arm_seconds: float
    render_seconds: float

    @property
    def ends(self) -> bool:
        """Whether the episode ends with this outcome (stop, termination or truncation)."""
        return self.decision.stop or self.terminated or self.truncated


def bricks_on_table(info: Mapping[str, Any]) -> int:
    """How many bricks ``info`` reports on the table, -1 when it reports none."""
    objects = info.get("objects")
    if not isinstance(objects, Mapping) or "on_table" not in objects:
        return -1
    return int(np.count_nonzero(objects["on_table"]))


def env_action(env: Any, action: np.ndarray) -> np.ndarray:
    """``action`` in ``env``'s layout: a 5-entry grasp ``[x, y, z, yaw, opening]`` (what every
    grasp decision carries) becomes ``brickpile.interface.grasp_v1(action)`` when the env
    takes BrickPile-v1's 7-entry actions; anything else is sent as it is (a 7-entry action is
    already v1's, and v0 refuses it naming the layout)."""
    act = np.asarray(action, dtype=np.float64)
    if act.shape == (5,) and getattr(env.action_space, "shape", None) == (7,):
        return grasp_v1(act)
    return act


def _render_seconds(env: Any) -> float:
    """Seconds the env spent rendering its last observation (``BrickPile-v0`` reports it as
    ``last_render_seconds``; 0 for envs that do not)."""
    return float(getattr(env.unwrapped, "last_render_seconds", 0.0))


Event = Turn | Outcome


def episode_steps(
    env: Any,
    pipeline: BeliefSource,
    *,
    seed: int | None,
    belief_seed: Callable[[int], int],
    max_moves: int,
    options: Mapping[str, Any] | None = None,
) -> Generator[Event, Decision | None, None]:
    """Play one episode, yielding each :class:`Turn` and each :class:`Outcome`.

    Args:
        env: A ``BrickPile-v0`` env (or one with the same observation and info).
        pipeline: Builds each turn's belief, and is given each grasp's :class:`Outcome`
            (:class:`BeliefSource`).
        seed: The seed of ``env.reset``.
        belief_seed: The sampler seed of the belief of decision ``step``.
        max_moves: Decisions at most.
        options: ``env.reset`` options.

    Raises:
        ValueError: If ``max_moves < 1`` or a turn is answered with something other than a
            ``Decision``.
    """
    if isinstance(max_moves, bool) or not isinstance(max_moves, int) or max_moves < 1:
        raise ValueError(f"max_moves={max_moves!r} must be a positive integer")
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed, options=dict(options) if options else None)
    render = _render_seconds(env)
    reset = time.perf_counter() - t0 - render
    bricks = bricks_on_table(info)
    for step in range(max_moves):
        if bricks == 0:
            return
        belief_seed_ = int(belief_seed(step))
        belief = pipeline.build(obs, info, belief_seed_)
        decision = yield Turn(step, belief_seed_, obs, info, belief, bricks, reset, render)
        if not hasattr(decision, "stop"):
            raise ValueError(f"turn {step} was answered with {decision!r}, not a Decision")
        if decision.stop:
            yield Outcome(step, decision, 0.0, False, False, obs, info, bricks, 0.0, 0.0)
            return
        t0 = time.perf_counter()
        obs, reward, terminated, truncated, info = env.step(env_action(env, decision.action))
        render = _render_seconds(env)
        arm = time.perf_counter() - t0 - render
        reset, bricks = 0.0, bricks_on_table(info)
        outcome = Outcome(
            step, decision, float(reward), bool(terminated), bool(truncated), obs, info, bricks,
            arm, render,
        )  # fmt: skip
        pipeline.observe(outcome)  # a BeliefTracker takes in what the robot knows of its step
        yield outcome
        if outcome.ends:
            return


def for_each_turn(
    steps: Generator[Event, Decision | None, None],
    on_turn: Callable[[Turn], Decision],
    on_outcome: Callable[[Outcome], None] | None = None,
) -> None:
    """Drive :func:`episode_steps` to its end: ``on_turn`` decides each turn, ``on_outcome``
    sees each outcome."""
    reply: Decision | None = None
    while True:
        try:
            event = steps.send(reply)
        except StopIteration:
            return
        if isinstance(event, Turn):
            reply = on_turn(event)
        else:
            reply = None
            if on_outcome is not None:
                on_outcome(event)
