"""One episode of the comparison: the acting agent clears a seeded scene, all agents decide.

At every step the belief is built once; every agent of the run decides on that same belief (the
non-acting ones as counterfactuals), and only the acting agent's grasp is executed. Agents are
created fresh per episode with seeds derived from (scene, acting agent, agent), so what one agent
does can never change another's results, and any episode re-runs identically on its own.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from experiments.protocol import ENV_ID, EpisodeSpec, RunConfig

CROP_MARGIN = 24
"""Pixels kept around the pile in saved crops."""

N_COMPOSITIONS = 3
"""Sampled compositions saved for the pipeline figure."""


def format_segments(segments: frozenset[int] | set[int]) -> str:
    """A segment set as a stable string, e.g. ``{2,5,9}`` (``{}`` when empty)."""
    return "{" + ",".join(str(s) for s in sorted(segments)) + "}"


def describe(decision: Any, belief: Any) -> str:
    """What a decision chose: ``stop``, a segment set, or ``obj<k>`` for a true object."""
    if decision.stop:
        return "stop"
    if decision.segments:
        return format_segments(decision.segments)
    truth = getattr(belief, "truth", None)
    if truth is not None and 0 <= decision.hypothesis < len(truth):
        return f"obj{truth[decision.hypothesis].object_id}"
    return f"#{decision.hypothesis}"


def _reduce(value: Any, how: str) -> float | int | bool | None:
    """A scalar from a diagnostic that may be per segment group."""
    if value is None:
        return None
    arr = np.asarray(value)
    if arr.size == 0:
        return None
    if arr.dtype == bool:
        return bool(arr.all())
    flat = arr.astype(np.float64).ravel()
    out = {"min": flat.min(), "max": flat.max(), "sum": flat.sum()}[how]
    return int(out) if np.issubdtype(arr.dtype, np.integer) else float(out)


def sampler_diagnostics(distribution: Any) -> dict[str, Any]:
    """The sampler's diagnostics of one belief, as scalars."""
    labels = np.asarray(getattr(distribution, "labels", np.zeros((0, 0))))
    return {
        "n_particles": int(labels.shape[0]) if labels.ndim == 2 else 0,
        "n_compositions": int(len(np.unique(labels, axis=0))) if labels.size else 0,
        "ess_min": _reduce(getattr(distribution, "ess_min", None), "min"),
        "n_generated": _reduce(getattr(distribution, "n_generated", None), "sum"),
        "cftp_horizon": _reduce(getattr(distribution, "cftp_horizon", None), "max"),
        "cftp_coalesced": _reduce(getattr(distribution, "cftp_coalesced", None), "min"),
    }


def top_compositions(
    labels: np.ndarray, weights: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` heaviest distinct label vectors of a particle set.

    Args:
        labels: (K, n) canonical labels per particle.
        weights: (K,) particle weights.
        k: How many to return at most.

    Returns:
        (m, n) int64 label vectors and (m,) total weights, heaviest first (ties: the
        lexicographically smaller label vector first), m = min(k, distinct).
    """
    labels = np.asarray(labels, dtype=np.int64)
    weights = np.asarray(weights, dtype=np.float64)
    if labels.ndim != 2 or labels.shape[0] != weights.shape[0]:
        raise ValueError(f"labels {labels.shape} and weights {weights.shape} do not match")
    if labels.shape[0] == 0:
        return np.zeros((0, labels.shape[1]), dtype=np.int64), np.zeros(0)
    uniq, inverse = np.unique(labels, axis=0, return_inverse=True)
    total = np.bincount(inverse.ravel(), weights=weights, minlength=len(uniq))
    order = np.lexsort((np.arange(len(uniq)), -total))[:k]
    return uniq[order], total[order]


def crop_box(segment_map: np.ndarray, margin: int = CROP_MARGIN) -> np.ndarray:
    """(4,) int ``[y0, y1, x0, x1]`` around the pixels with a segment (whole frame if none)."""
    h, w = segment_map.shape
    ys, xs = np.nonzero(segment_map >= 0)
    if len(ys) == 0:
        return np.array([0, h, 0, w], dtype=np.int64)
    return np.array(
        [
            max(ys.min() - margin, 0),
            min(ys.max() + 1 + margin, h),
            max(xs.min() - margin, 0),
            min(xs.max() + 1 + margin, w),
        ],
        dtype=np.int64,
    )


def pipeline_arrays(
    obs: Mapping[str, np.ndarray],
    info: Mapping[str, Any],
    belief: Any,
    decisions: Mapping[str, Any],
) -> dict[str, np.ndarray]:
    """What the figures need of one decision: the crop, patches, compositions, grasps."""
    graph = belief.graph
    seg = np.asarray(graph.segment_map)
    y0, y1, x0, x1 = box = crop_box(seg)
    dist = belief.distribution
    n = int(graph.n_segments)
    comps, comp_w = top_compositions(
        np.asarray(dist.labels).reshape(-1, n), np.asarray(dist.weights), N_COMPOSITIONS
    )
    names = list(decisions)
    chosen = np.zeros((len(names), n), dtype=bool)
    actions = np.full((len(names), 4), np.nan)
    for i, name in enumerate(names):
        d = decisions[name]
        chosen[i, sorted(d.segments)] = True
        if not d.stop:
            actions[i] = np.asarray(d.action, dtype=np.float64)
    cam = info["camera"]
    return {
        "crop_box": box,
        "rgb": np.ascontiguousarray(np.asarray(obs["rgb"])[y0:y1, x0:x1]),
        "segment_map": np.ascontiguousarray(seg[y0:y1, x0:x1]),
        "edges": np.asarray(graph.edges, dtype=np.int64).reshape(-1, 2),
        "compositions": comps,
        "composition_weights": comp_w,
        "agent_names": np.array(names, dtype=str),
        "chosen": chosen,
        "actions": actions,
        "intrinsics": np.asarray(cam["intrinsics"], dtype=np.float64),
        "cam_to_world": np.asarray(cam["cam_to_world"], dtype=np.float64),
    }


def _render_seconds(env: Any) -> float:
    """Seconds ``env`` spent rendering its last observation (0 if it does not say).

    ``BrickPile-v0`` renders inside ``reset`` and ``step`` and reports the time as
    ``last_render_seconds``, which tells the sensor render apart from pile settling and arm
    execution. For environments without it, render time is counted in the other stages.
    """
    return float(getattr(env.unwrapped, "last_render_seconds", 0.0))


def _on_table(info: Mapping[str, Any]) -> np.ndarray:
    return np.asarray(info["objects"]["on_table"], dtype=bool)


def _decision_row(
    spec: EpisodeSpec, step: int, seed: int, belief: Any, decisions: Mapping[str, Any], bricks: int
) -> dict[str, Any]:
    d = decisions[spec.agent]
    action = np.full(4, np.nan) if d.stop else np.asarray(d.action, dtype=np.float64)
    row: dict[str, Any] = {
        "agent": spec.agent,
        "scene": spec.scene,
        "step": step,
        "belief_seed": seed,
        "hypothesis": int(d.hypothesis),
        "segments": describe(d, belief),
        "stop": bool(d.stop),
        "existence": float(d.existence),
        "success": float(d.success),
        "expected_utility": float(d.expected_utility),
        "reason": d.reason,
        "action_x": float(action[0]),
        "action_y": float(action[1]),
        "action_z": float(action[2]),
        "action_yaw": float(action[3]),
        "bricks_before": bricks,
        "n_segments": int(belief.graph.n_segments),
        "n_edges": int(len(belief.graph.edges)),
        "n_hypotheses": len(belief.hypotheses),
    }
    row.update(sampler_diagnostics(belief.distribution))
    for name in spec.agents:
        other = decisions[name]
        row[f"cf_{name}_choice"] = describe(other, belief)
        row[f"cf_{name}_stop"] = bool(other.stop)
        row[f"cf_{name}_eu"] = float(other.expected_utility)
        row[f"cf_{name}_same"] = describe(other, belief) == row["segments"]
    return row


def run_episode(
    config: RunConfig, spec: EpisodeSpec
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Play one episode and record it.

    Args:
        config: The run's settings.
        spec: Which agent acts in which scene, and which agents decide alongside it.

    Returns:
        The record ``{"episode": row, "decisions": [row, ...]}`` and the arrays to keep
        (the initial crop and the first decision's pipeline).
    """
    import gymnasium

    import envs  # noqa: F401  (registers BrickPile-v0)
    from agents import build_belief, make_agent

    sampler_config = None
    if config.sampler:
        from sampler import SamplerConfig

        sampler_config = SamplerConfig.from_string(config.sampler)
    t_start = time.perf_counter()
    env = gymnasium.make(ENV_ID, **config.env_options())
    t_make = time.perf_counter() - t_start
    try:
        agents = {
            name: make_agent(
                name,
                seed=config.agent_seed(spec.scene, spec.agent, name),
                sampler_config=sampler_config,
                **spec.kwargs_for(name),
            )
            for name in spec.agents
        }
        scene_seed = config.scene_seed(spec.scene)
        t0 = time.perf_counter()
        obs, info = env.reset(seed=scene_seed)
        t_render = _render_seconds(env)
        t_reset = time.perf_counter() - t0 - t_render
        on_table = _on_table(info)
        bricks_initial = int(on_table.sum())
        rows: list[dict[str, Any]] = []
        arrays: dict[str, np.ndarray] = {}
        successes = attempts = 0
        finished_early = False
        cf_early = dict.fromkeys(spec.agents, 0)
        for step in range(config.max_moves):
            if not on_table.any():
                break
            seed = config.belief_seed(spec.scene, spec.agent, step)
            belief = build_belief(
                obs, info, sampler_config, seed=seed, prob_temperature=config.temperature
            )
            decisions, t_decide = {}, {}
            for name, agent in agents.items():
                t0 = time.perf_counter()
                decisions[name] = agent.decide(belief)
                t_decide[name] = time.perf_counter() - t0
            row = _decision_row(spec, step, seed, belief, decisions, int(on_table.sum()))
            for name, d in decisions.items():
                cf_early[name] += int(d.stop)
            if step == 0:
                arrays = pipeline_arrays(obs, info, belief, decisions)
            d = decisions[spec.agent]
            t_arm = t_next_render = 0.0
            terminated = truncated = False
            if d.stop:
                finished_early = True
                row.update(outcome="stop", reward=0.0, moved="[]", bricks_after=int(on_table.sum()))
            else:
                t0 = time.perf_counter()
                obs, reward, terminated, truncated, info = env.step(d.action)
                t_next_render = _render_seconds(env)
                t_arm = time.perf_counter() - t0 - t_next_render
                on_table = _on_table(info)
                attempts += 1
                successes += int(reward > 0)
                row.update(
                    outcome=str(info.get("outcome", "")),
                    reward=float(reward),
                    moved=str([int(m) for m in info.get("moved", [])]).replace(" ", ""),
                    bricks_after=int(on_table.sum()),
                )
            timings = dict(belief.timings)
            row.update(
                t_reset=t_reset,
                t_render=t_render,
                t_perception=float(timings.get("perception", 0.0)),
                t_sampler=float(timings.get("sampler", 0.0)),
                t_planning=float(timings.get("planning", 0.0)),
                t_decision=t_decide[spec.agent],
                t_counterfactual=sum(v for k, v in t_decide.items() if k != spec.agent),
                t_arm=t_arm,
            )
            rows.append(row)
            # The next decision's observation was rendered inside env.step.
            t_reset, t_render = 0.0, t_next_render
            if d.stop or terminated or truncated:
                break
        episode = {
            "agent": spec.agent,
            "scene": spec.scene,
            "seed": scene_seed,
            "successes": successes,
            "attempts": attempts,
            "finished_early": finished_early,
            "moves": len(rows),
            "bricks_initial": bricks_initial,
            "bricks_left": int(on_table.sum()),
            **{f"cf_early_{name}": count for name, count in cf_early.items()},
            "t_make_env": t_make,
            "t_episode": time.perf_counter() - t_start,
        }
        return {"episode": episode, "decisions": rows}, arrays
    finally:
        env.close()
