"""The comparison's settings and its seeds: what one run is, and what one episode is.

Every random number of a run comes from ``RunConfig.seed`` through
:class:`numpy.random.SeedSequence`, keyed by what the number is for (the scene, an agent in an
episode, the belief of one step). The keys use names, never positions in ``--agents``, so any
subset of episodes re-runs identically whatever else is in the run.

How the belief of a step is keyed is the run's protocol version (``RunConfig.protocol``,
recorded in ``config.json``): version 2 (:data:`PROTOCOL`, every new run) keys it by (scene,
step), so every agent of a scene decides first on the same belief (common random numbers: the
step-0 counterfactuals are exact, and paired agents differ at step 0 by their rule alone);
version 1 (:data:`LEGACY_PROTOCOL`, every run whose ``config.json`` has no ``protocol``: all
shipped runs made before it) keyed it by (scene, acting agent, step). A run keeps its version
when resumed or replayed.
"""

from __future__ import annotations

import hashlib
import json
import zlib
from dataclasses import asdict, dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from sampler.config import SamplerConfig

if TYPE_CHECKING:
    from agents import BeliefPipeline

_SCENE, _AGENT, _BELIEF = 0, 1, 2
"""First spawn-key element: which kind of seed is derived."""

ENV_ID = "BrickPile-v0"
"""The Gymnasium environment a comparison runs in unless its ``env_id`` says otherwise (every
run whose ``config.json`` records no ``env_id``: all runs made before BrickPile-v1)."""

ENV_IDS = ("BrickPile-v0", "BrickPile-v1")
"""The environments a run may name (``--env-id``; a sweep's ``env_id``)."""

PROTOCOL = 2
"""The protocol version of new runs: the belief seed of a step is keyed by (scene, step)."""

LEGACY_PROTOCOL = 1
"""The version of runs whose ``config.json`` records none: keyed by (scene, acting agent,
step)."""

PROTOCOLS = (LEGACY_PROTOCOL, PROTOCOL)

RUN_FIELDS = ("n_bricks", "max_moves", "depth_noise")
"""Env constructor kwargs that are run settings of their own (``RunConfig`` fields)."""


def _name_key(name: str) -> int:
    """A stable integer for a name (CRC-32; Python's ``hash`` is salted per process)."""
    return zlib.crc32(name.encode("utf-8"))


def name_seed(name: str, *parts: int | str) -> int:
    """A seed named rather than numbered: the first 4 bytes (little endian) of the SHA-256 of
    ``"name/part/..."``, top bit cleared (a seed in ``[0, 2**31)``).

    Sets of scenes outside the comparison are named this way (``name_seed("grasp-detector", i)``,
    ``name_seed("osd-config/tune", i)``), so they never depend on, or collide by construction
    with, a run's :func:`derive_seed` seeds.
    """
    text = "/".join([name, *(str(p) for p in parts)])
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little") & 0x7FFFFFFF


def derive_seed(root: int, *key: int | str) -> int:
    """A 32-bit seed derived from ``root`` and a key path.

    Args:
        root: The run's ``--seed`` (a non-negative integer).
        *key: The path, e.g. ``(0, 3)``; strings are turned into stable integers.

    Returns:
        A seed in ``[0, 2**32)``, the same on every machine for the same arguments.

    Raises:
        ValueError: If ``root`` or an integer key is negative.
    """
    if root < 0:
        raise ValueError(f"seed={root} must be non-negative")
    ints = []
    for k in key:
        if isinstance(k, str):
            ints.append(_name_key(k))
        elif k < 0:
            raise ValueError(f"seed key {k} must be non-negative")
        else:
            ints.append(int(k))
    seq = np.random.SeedSequence(entropy=int(root), spawn_key=tuple(ints))
    return int(seq.generate_state(1, dtype=np.uint32)[0])


@dataclass(frozen=True)
class RunConfig:
    """Everything that decides a run's results, stored as ``config.json`` in ``--out``.

    Attributes:
        seed: Root of every seed of the run.
        n_bricks: Bricks dropped on the table per scene.
        max_moves: Moves per episode at most (the paper: 6).
        depth_noise: Whether the simulated Kinect adds depth noise.
        sampler: The sampler's settings (``None``: the paper's). A ``--sampler`` string such as
            ``"n_ess=100"`` is parsed once, here (``SamplerConfig.from_string``); settings equal
            to the paper's are stored as ``None``.
        env_kwargs: Further keyword arguments for ``gymnasium.make``.
        temperature: Temperature on the pair probabilities before sampling
            (``agents.planning.temper``; 1 leaves them unchanged).
        perception: The segmenter: a preset name (``"sim"``, ``"osd"``, ...), an import path
            ``module:Attribute`` or an entry-point name (``perception.make_segmenter``).
        protocol: How belief seeds are keyed (:data:`PROTOCOLS`; the module's docstring).
            New runs get :data:`PROTOCOL`; a ``config.json`` without the key reads back as
            :data:`LEGACY_PROTOCOL`.
        env_id: The Gymnasium id of the environment (:data:`ENV_IDS`; ``BrickPile-v1`` adds
            pushes, and the agents' grasps are sent in its layout); a ``config.json`` without
            it reads back as :data:`ENV_ID`.
    """

    seed: int = 0
    n_bricks: int = 12
    max_moves: int = 6
    depth_noise: bool = True
    sampler: SamplerConfig | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    temperature: float = 1.0
    perception: str = "sim"
    protocol: int = PROTOCOL
    env_id: str = ENV_ID

    def __post_init__(self) -> None:
        sampler = self.sampler
        if isinstance(sampler, str):
            sampler = SamplerConfig.from_string(sampler)
        elif sampler is not None and not isinstance(sampler, SamplerConfig):
            raise ValueError(f"sampler={sampler!r} must be a SamplerConfig or a settings string")
        object.__setattr__(self, "sampler", None if sampler == SamplerConfig() else sampler)
        if not isinstance(self.perception, str) or not self.perception.strip():
            raise ValueError(f"perception={self.perception!r} must be a non-empty name")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed={self.seed!r} must be a non-negative integer")
        if not isinstance(self.n_bricks, int) or self.n_bricks < 1:
            raise ValueError(f"n_bricks={self.n_bricks!r} must be a positive integer")
        if not isinstance(self.max_moves, int) or self.max_moves < 1:
            raise ValueError(f"max_moves={self.max_moves!r} must be a positive integer")
        if not (isinstance(self.temperature, int | float) and 0 < self.temperature < float("inf")):
            raise ValueError(f"temperature={self.temperature!r} must be a positive number")
        if isinstance(self.protocol, bool) or self.protocol not in PROTOCOLS:
            raise ValueError(
                f"protocol={self.protocol!r} must be one of {', '.join(map(str, PROTOCOLS))}"
            )
        if self.env_id not in ENV_IDS:
            raise ValueError(f"env_id={self.env_id!r} is not one of {', '.join(ENV_IDS)}")
        if not isinstance(self.env_kwargs, dict):
            raise ValueError(f"env_kwargs={self.env_kwargs!r} must be a dict")
        owned = sorted(set(self.env_kwargs) & {*RUN_FIELDS, "max_episode_steps"})
        if owned:
            raise ValueError(
                f"env kwargs {', '.join(owned)} are run settings: set them as such "
                "(e.g. --n-bricks), not as env kwargs"
            )
        # Stored as JSON: normalise now (tuples -> lists, sorted keys) so that a config read
        # back from config.json equals the one it was written from.
        try:
            normal = json.loads(json.dumps(self.env_kwargs, sort_keys=True, allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"env_kwargs must be JSON values: {exc}") from None
        object.__setattr__(self, "env_kwargs", normal)

    def to_json(self) -> str:
        """The settings as sorted, indented JSON (the sampler as its settings string)."""
        data = asdict(self)
        data["sampler"] = sampler_string(self.sampler)
        return json.dumps(data, sort_keys=True, indent=2)

    def pipeline(self) -> BeliefPipeline:
        """The belief pipeline of the run's episodes."""
        from agents import BeliefPipeline

        return BeliefPipeline(
            segmenter=self.perception, sampler=self.sampler, temperature=self.temperature
        )

    @classmethod
    def from_json(cls, text: str) -> RunConfig:
        """Read what :meth:`to_json` wrote (no ``protocol``: :data:`LEGACY_PROTOCOL`, the
        keying of every run made before versions were recorded)."""
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ValueError("a run's settings are a JSON object")
        data.setdefault("protocol", LEGACY_PROTOCOL)
        return cls(**data)

    def scene_seed(self, scene: int) -> int:
        """The seed of ``env.reset`` for a scene: the same for every agent (paired design)."""
        return derive_seed(self.seed, _SCENE, scene)

    def agent_seed(self, scene: int, acting: str, agent: str) -> int:
        """The seed of ``agent``'s generator in the episode where ``acting`` moves the arm."""
        return derive_seed(self.seed, _AGENT, scene, acting, agent)

    def belief_seed(self, scene: int, acting: str, step: int) -> int:
        """The sampler's seed for the belief of one step of one episode.

        Protocol 2: the same for every acting agent of a scene (``acting`` is not used), so
        every agent's first decision is made on the same belief. Protocol 1: keyed by the
        acting agent too.
        """
        if self.protocol == LEGACY_PROTOCOL:
            return derive_seed(self.seed, _BELIEF, scene, acting, step)
        return derive_seed(self.seed, _BELIEF, scene, step)

    def env_options(self) -> dict[str, Any]:
        """Keyword arguments for ``gymnasium.make(self.env_id, ...)``; ``depth_noise=False`` is
        ``sensor="ideal"`` (the env's sensor chooses the depth model).

        Raises:
            ValueError: If ``depth_noise=False`` meets another sensor in ``env_kwargs``.
        """
        options = {"n_bricks": self.n_bricks, "max_moves": self.max_moves, **self.env_kwargs}
        if not self.depth_noise and options.setdefault("sensor", "ideal") != "ideal":
            raise ValueError(
                f"depth_noise=False means sensor='ideal', not sensor={options['sensor']!r}"
            )
        return options


def sampler_string(config: SamplerConfig | None) -> str:
    """The settings that differ from the paper's as ``"name=value,..."`` (empty for none), the
    form ``SamplerConfig.from_string`` reads back."""
    if config is None:
        return ""
    default = SamplerConfig()
    return ",".join(
        f"{f.name}={getattr(config, f.name)}"
        for f in fields(config)
        if getattr(config, f.name) != getattr(default, f.name)
    )


def episode_key(agent: str, scene: int) -> str:
    """File-name-safe identity of an episode, e.g. ``best-object__s00003``."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in agent)
    return f"{safe}__s{int(scene):05d}"


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode: ``agent`` moves the arm in ``scene``; ``agents`` all decide every step.

    Attributes:
        agent: The acting agent.
        scene: Scene index (0-based).
        agents: Every agent asked at each decision (the acting one included), in run order.
        agent_kwargs: Extra ``make_agent`` keyword arguments per agent (e.g. ``path`` for ppo).
    """

    agent: str
    scene: int
    agents: tuple[str, ...]
    agent_kwargs: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()

    @property
    def key(self) -> str:
        """File-name-safe identity of the episode (:func:`episode_key`)."""
        return episode_key(self.agent, self.scene)

    def kwargs_for(self, agent: str) -> dict[str, Any]:
        """The extra ``make_agent`` keyword arguments of one agent."""
        return dict(dict(self.agent_kwargs).get(agent, ()))


def episode_specs(
    agents: tuple[str, ...], n_scenes: int, agent_kwargs: dict[str, dict[str, Any]] | None = None
) -> list[EpisodeSpec]:
    """Every (scene, acting agent) pair of a run, scene-major so early results cover all agents.

    Raises:
        ValueError: If there are no agents, an agent is repeated, or ``n_scenes < 1``.
    """
    if not agents:
        raise ValueError("at least one agent is needed")
    if len(set(agents)) != len(agents):
        raise ValueError(f"agents {list(agents)} contain a repeated name")
    if n_scenes < 1:
        raise ValueError(f"scenes={n_scenes} must be at least 1")
    kw = tuple(sorted((a, tuple(sorted(v.items()))) for a, v in (agent_kwargs or {}).items()))
    return [EpisodeSpec(a, s, tuple(agents), kw) for s in range(n_scenes) for a in agents]
