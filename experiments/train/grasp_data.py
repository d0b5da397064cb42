"""Simulated grasp attempts for fitting U(h, a), collected exactly as the agents send grasps.

Each scene is a fresh 12-brick ``BrickPile-v0`` pile whose seed is derived from a name. At every
step of its episode the real pipeline builds a belief (``agents.build_belief``: perception, the
sampler, the grasp planner), and the grasps that the agents would send are tried one after the other
from the same simulation state (:meth:`envs.BrickPileEnv.snapshot` / ``restore``): the choices of
best-object (Eq. 3), best-composition (Eq. 2), the random agent, the oracle and one more uniformly
drawn hypothesis of a random particle, as the float64 actions ``decide`` returns, and the grasp of
every other valid ground-truth object (``truth``): the counterfactuals that say which of the objects
in one state a model should rank first (why they are needed is measured in BENCHMARKS.md, "Grasps").
The belief is built with a flat utility (every valid grasp 1), so the choices do not depend on the
model being fitted. Attempts with the same command are tried once, under the last selector of that
order. The episode then goes on from one of the attempts that moved a brick, drawn uniformly
(:func:`continuation`; the best-object attempt if none did).

Each scene is written as one ``.npz`` (atomic rename) as soon as it is done, so a collection
can be interrupted and resumed: finished scenes are skipped.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.belief import Belief, Hypothesis
from agents.grasp import RAW_NAMES, Grasp
from agents.hand import grasp_frame
from agents.pipeline import build_belief
from experiments.protocol import name_seed

GRASP_FIELDS = (*RAW_NAMES, "existence", "n_segments")
"""Per-attempt grasp and hypothesis attributes stored: the grasp's :data:`agents.grasp.RAW_NAMES`,
then ``existence`` = P(object exists) and ``n_segments`` = segments in the hypothesis (0 for a
ground-truth object)."""

SELECTORS = ("best-object", "best-composition", "random", "oracle", "particle", "truth")
"""Who chose an attempt's grasp; ``truth``: every other valid ground-truth object's grasp, tried
from the same state (the counterfactuals among which the oracle ranks)."""

MAP_SIZE = 32
MAP_CELL = 0.004
"""Height maps: MAP_SIZE x MAP_SIZE cells of MAP_CELL metres (12.8 cm square) in the grasp
frame (x along the closing direction), centred on the grasp."""

_SAMPLER = {"n_ess": 50, "n_start": 20, "n_particles": 500}
"""Sampler settings of the collection (a small budget: enough hypotheses, ~0.3 s per belief)."""

_BRICKS = 12
_MAX_MOVES = 6
_ABOVE_TABLE = 0.005


def scene_seed(name: str, index: int) -> int:
    """The reset seed of scene ``index`` of the collection ``name``
    (:func:`experiments.protocol.name_seed` of both)."""
    return name_seed(name, index)


class _Flat:
    """U = 1 for every valid grasp: choices independent of the model being fitted."""

    def __call__(self, grasp: Grasp, segments: frozenset[int], graph: Any) -> float:
        return 1.0 if grasp.valid else 0.0


def grasp_fields(h: Hypothesis) -> np.ndarray:
    """The stored :data:`GRASP_FIELDS` of a hypothesis and its planned grasp."""
    return np.r_[h.grasp.raw(), h.probability, len(h.segments)]


def height_maps(cloud: np.ndarray, own: np.ndarray, action: np.ndarray) -> np.ndarray:
    """(2, MAP_SIZE, MAP_SIZE) float32: the scene's and the hypothesis' heights above the grasp
    centre (m; max per cell, -0.03 where empty), in the grasp frame of ``action``."""
    out = np.full((2, MAP_SIZE, MAP_SIZE), -0.03, np.float32)
    for k, pts in enumerate((cloud, own)):
        if len(pts) == 0:
            continue
        local = grasp_frame(pts, action)
        idx = np.floor(local[:, :2] / MAP_CELL + MAP_SIZE / 2).astype(np.int64)
        keep = np.all((idx >= 0) & (idx < MAP_SIZE), axis=1)
        height = np.clip(-local[keep, 2], -0.03, 0.06).astype(np.float32)
        np.maximum.at(out[k], (idx[keep, 0], idx[keep, 1]), height)
    return out


def _choices(belief: Belief, rng: np.random.Generator) -> list[tuple[str, Hypothesis]]:
    from agents import make_agent

    picks: list[tuple[str, Hypothesis]] = []
    for name in ("random", "oracle", "best-composition", "best-object"):
        if name == "oracle" and belief.truth is None:
            continue
        d = make_agent(name, seed=int(rng.integers(2**31 - 1))).decide(belief)
        if d.stop:
            continue
        pool = belief.truth if name == "oracle" else belief.hypotheses
        picks.append((name, pool[d.hypothesis]))
    valid = [h for h in belief.hypotheses if h.grasp.valid]
    if valid:
        picks.insert(0, ("particle", valid[int(rng.integers(len(valid)))]))
    truths = [("truth", h) for h in (belief.truth or ()) if h.grasp.valid]
    picks = truths + picks
    seen, out = set(), []
    for name, h in reversed(picks):  # keep the later (best-object first) of duplicates
        key = tuple(np.round(h.grasp.command, 6))
        if key not in seen:
            seen.add(key)
            out.append((name, h))
    return out[::-1]


def continuation(rewards: list[float], rng: np.random.Generator) -> int:
    """Which of a decision's attempts the episode goes on from: one drawn uniformly among those
    that moved a brick, else the last (best-object's).

    Going on from a success, as a good agent would, brings the collection to the states such an
    agent meets later in its episode: fewer bricks, the easy ones gone (continuing from the flat
    utility's best-object choice, which succeeds about half the time, kept the piles fuller and
    U ranked the oracle's late decisions worse; measured in the history of BENCHMARKS.md).
    """
    won = [k for k, r in enumerate(rewards) if r > 0]
    if not won:
        return len(rewards) - 1
    return won[int(rng.integers(len(won)))]


def try_each(
    env: Any, commands: Sequence[np.ndarray], rng: np.random.Generator
) -> tuple[list, int]:
    """Send every command from the same simulation state, then go on from one of them.

    Each command is stepped from the state the env is in now (restored between the attempts);
    :func:`continuation` picks the attempt the episode goes on from, and the env is left in the
    state after it.

    Returns:
        Every attempt's ``env.step`` result, in order, and the index of the continued one.
    """
    start = env.snapshot()
    after = []
    for k, command in enumerate(commands):
        if k:
            env.restore(start)
        result = env.step(command)
        after.append((env.snapshot(), result))
    j = continuation([float(result[1]) for _, result in after], rng)
    env.restore(after[j][0])
    return [result for _, result in after], j


def collect_scene(
    env: Any, name: str, index: int, max_moves: int = _MAX_MOVES
) -> dict[str, np.ndarray]:
    """Run one scene's episode and every attempt on it; arrays of per-attempt records."""
    from perception import backproject
    from sampler import SamplerConfig

    seed = scene_seed(name, index)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    rows: list[dict[str, Any]] = []
    for step in range(max_moves):
        belief = build_belief(
            obs, info, SamplerConfig(**_SAMPLER), seed=int(rng.integers(2**31 - 1)), utility=_Flat()
        )
        picks = _choices(belief, rng)
        if not picks:
            break
        cloud = backproject(obs["depth"], info["camera"]).reshape(-1, 3)
        cloud = cloud[np.isfinite(cloud[:, 2]) & (cloud[:, 2] > _ABOVE_TABLE)]
        results, j = try_each(env, [h.grasp.command for _, h in picks], rng)
        for (selector, h), result in zip(picks, results, strict=True):
            g = h.grasp
            own = _hypothesis_points(belief, h, obs, info)
            out_info = result[4]
            rows.append(
                {
                    "step": step,
                    "selector": SELECTORS.index(selector),
                    "action": g.command,
                    "fields": grasp_fields(h),
                    "maps": height_maps(cloud, own, g.action).astype(np.float16),
                    "reward": float(result[1]),
                    "outcome": out_info["outcome"],
                    "touched": len(set(out_info["touched"]) - {out_info["target"]}),
                    "continued": False,
                }
            )
        rows[len(rows) - len(picks) + j]["continued"] = True
        result = results[j]
        obs, info = result[0], result[4]
        if result[2] or result[3]:
            break
    return {
        "scene": np.full(len(rows), index, np.int64),
        "seed": np.full(len(rows), seed, np.int64),
        "step": np.array([r["step"] for r in rows], np.int64),
        "selector": np.array([r["selector"] for r in rows], np.int64),
        "action": np.array([r["action"] for r in rows], np.float64).reshape(-1, 5),
        "fields": np.array([r["fields"] for r in rows], np.float64).reshape(-1, len(GRASP_FIELDS)),
        "maps": np.array([r["maps"] for r in rows], np.float16).reshape(-1, 2, MAP_SIZE, MAP_SIZE),
        "reward": np.array([r["reward"] for r in rows], np.float64),
        "outcome": np.array([r["outcome"] for r in rows], dtype="U16"),
        "neighbours_touched": np.array([r["touched"] for r in rows], np.int64),
        "continued": np.array([r["continued"] for r in rows], bool),
    }


def _hypothesis_points(belief: Belief, h: Hypothesis, obs: Any, info: Any) -> np.ndarray:
    if h.segments:
        return np.concatenate([np.asarray(belief.graph.points[s]) for s in sorted(h.segments)])
    from perception import backproject

    seg = np.asarray(info["segmentation"])
    cloud = backproject(obs["depth"], info["camera"])
    mine = (seg == h.object_id) & np.isfinite(cloud[..., 2]) & (cloud[..., 2] > _ABOVE_TABLE)
    return cloud[mine]


def parse_shard(text: str) -> tuple[int, int]:
    """``"K/N"`` as ``(K, N)``, the ``shard`` of :func:`collect` (the trainers' ``--shard``).

    Raises:
        ValueError: Unless it is two non-negative integers with ``K < N``, naming the text.
    """
    k, sep, n = str(text).partition("/")
    if not (sep and k.isdigit() and n.isdigit() and int(k) < int(n)):
        raise ValueError(f"--shard {text!r} is not K/N with 0 <= K < N (e.g. 0/2)")
    return int(k), int(n)


def collect(
    directory: Path,
    attempts: int,
    name: str,
    log: Any = None,
    n_bricks: int = _BRICKS,
    max_moves: int = _MAX_MOVES,
    shard: tuple[int, int] = (0, 1),
    scene: Callable[[Any, str, int, int], dict[str, np.ndarray]] | None = None,
    scenes: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> int:
    """Collect scenes into ``directory`` until it holds at least ``attempts`` attempts.

    ``scene(env, name, index, max_moves)`` plays one scene and returns its per-attempt arrays
    (with a ``reward`` entry); ``None``: :func:`collect_scene`, the attempts for U.

    Scenes already written are kept (resumable). ``shard=(k, n)``: this process takes the scene
    indices ``k, k + n, ...`` and stops when the directory (all shards' scenes) holds enough, so
    ``n`` processes can fill one directory side by side; which scenes they end with then
    depends on their speeds, the fit from a given directory does not. ``scenes``: collect
    exactly the scenes ``0 .. scenes - 1`` instead (this shard's share of them, ``attempts``
    ignored), so a collection made by any number of shards is the one a single process makes.
    ``env_kwargs``: further ``BrickPileEnv`` arguments (e.g. ``layout="bin"``). Returns the
    number of attempts held.
    """
    k, n_shards = shard
    if not (n_shards >= 1 and 0 <= k < n_shards):
        raise ValueError(f"shard {k}/{n_shards}: need 0 <= K < N")
    if scenes is not None and (
        isinstance(scenes, bool) or not isinstance(scenes, int) or scenes < 1
    ):
        raise ValueError(f"scenes={scenes!r} must be a positive integer")
    from envs import BrickPileEnv

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    env = BrickPileEnv(n_bricks=n_bricks, max_moves=max_moves, **(env_kwargs or {}))
    held, index, t0 = count_attempts(directory), k, time.perf_counter()
    try:
        while index < scenes if scenes is not None else held < attempts:
            path = scene_path(directory, index)
            if not path.exists():
                arrays = (scene or collect_scene)(env, name, index, max_moves)
                tmp = path.with_suffix(".tmp.npz")
                np.savez_compressed(tmp, **arrays)
                os.replace(tmp, path)
                held = count_attempts(directory)
                if log is not None:
                    print(
                        f"scene {index}: {len(arrays['reward'])} attempts, {held} held, "
                        f"{time.perf_counter() - t0:.0f} s",
                        file=log,
                        flush=True,
                    )
            index += n_shards
    finally:
        env.close()
    return held


def scene_path(directory: Path, index: int) -> Path:
    """The file of scene ``index`` in a collection directory."""
    return Path(directory) / f"scene_{index:05d}.npz"


def scene_files(directory: Path) -> dict[int, Path]:
    """The finished scene files of a collection directory by scene index, in index order
    (temporary files of scenes being written are not among them)."""
    found = {}
    for path in Path(directory).glob("scene_*.npz"):
        stem = path.name[len("scene_") : -len(".npz")]
        if stem.isdigit():
            found[int(stem)] = path
    return dict(sorted(found.items()))


def count_attempts(directory: Path) -> int:
    """Attempts held in a collection directory."""
    total = 0
    for path in scene_files(directory).values():
        with np.load(path) as data:
            total += len(data["reward"])
    return total


def load(directory: Path, scenes: int | None = None) -> dict[str, np.ndarray]:
    """All attempts of a collection directory, concatenated (scenes in index order);
    ``scenes``: those of the scenes ``0 .. scenes - 1`` only, every one of which must be held.

    Raises:
        ValueError: If the directory holds no scenes, or lacks one of the first ``scenes``.
    """
    parts: dict[str, list[np.ndarray]] = {}
    files = scene_files(directory)
    if scenes is not None:
        lacking = sorted(set(range(scenes)) - set(files))
        if lacking:
            raise ValueError(
                f"{directory} lacks {len(lacking)} of scenes 0..{scenes - 1} (first: "
                f"{scene_path(directory, lacking[0]).name}): collect them first"
            )
        files = {i: f for i, f in files.items() if i < scenes}
    for path in files.values():
        with np.load(path) as data:
            for key in data.files:
                parts.setdefault(key, []).append(data[key])
    if not parts:
        raise ValueError(f"{directory} holds no collected scenes (scene_*.npz)")
    return {k: np.concatenate(v) for k, v in parts.items()}
