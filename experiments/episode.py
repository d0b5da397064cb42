"""One episode of the comparison: the acting agent clears a seeded scene, all agents decide.

At every step the belief is built once; every agent of the run decides on that same belief (the
non-acting ones as counterfactuals), and only the acting agent's grasp is executed. Agents are
created fresh per episode with seeds derived from (scene, acting agent, agent), so what one agent
does can never change another's results, and any episode re-runs identically on its own.
"""

from __future__ import annotations

import functools
import time
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from threadpoolctl import threadpool_limits

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import (
    Belief,
    Decision,
    describe_agent,
    describe_utility,
    episode_pipeline,
    make_agent,
)
from agents.episode import Outcome, Turn, episode_steps, for_each_turn
from agents.tracker import same_grasp
from brickpile.plugins import describe_source
from experiments.protocol import EpisodeSpec, RunConfig
from sampler import CompositionDistribution, SamplerConvergenceWarning

CROP_MARGIN = 24
"""Pixels kept around the pile in saved crops."""

N_COMPOSITIONS = 3
"""Sampled compositions saved for the pipeline figure."""

SPAN_MIN_SHARE = 0.1
"""A true brick counts as part of a hypothesis when it holds at least this share of the
hypothesis' pixels (so a sliver at a patch edge from depth noise does not make a merge)."""


def format_segments(segments: frozenset[int] | set[int]) -> str:
    """A segment set as a stable string, e.g. ``{2,5,9}`` (``{}`` when empty)."""
    return "{" + ",".join(str(s) for s in sorted(segments)) + "}"


def describe(decision: Decision, belief: Belief) -> str:
    """What a decision chose: ``stop``, a segment set, or ``obj<k>`` for a true object."""
    if decision.stop:
        return "stop"
    if decision.segments:
        return format_segments(decision.segments)
    if belief.truth is not None and 0 <= decision.hypothesis < len(belief.truth):
        return f"obj{belief.truth[decision.hypothesis].object_id}"
    return f"#{decision.hypothesis}"


def sampler_diagnostics(distribution: CompositionDistribution) -> dict[str, Any]:
    """The sampler's diagnostics of one belief, as scalars."""
    labels = np.asarray(distribution.labels)
    return {
        "n_particles": int(distribution.n_particles),
        "n_compositions": int(len(np.unique(labels, axis=0))) if labels.size else 0,
        "ess_min": float(distribution.ess_min),
        "n_generated": int(distribution.n_generated),
        "cftp_horizon": int(distribution.cftp_horizon),
        "cftp_coalesced": bool(distribution.cftp_coalesced),
        "converged": bool(distribution.converged),
    }


def true_bricks_spanned(
    segments: frozenset[int], segment_map: np.ndarray, truth: np.ndarray
) -> int:
    """How many true objects a hypothesis covers (each with >= ``SPAN_MIN_SHARE`` of it).

    Args:
        segments: The hypothesis' segment ids.
        segment_map: (H, W) segment id per pixel, -1 outside every segment.
        truth: (H, W) true object index per pixel (``info["segmentation"]``), -1 elsewhere.
    """
    inside = np.isin(segment_map, np.fromiter(segments, dtype=np.int64, count=len(segments)))
    ids = truth[inside]
    ids = ids[ids >= 0]
    if ids.size == 0:
        return 0
    counts = np.bincount(ids)
    return int(np.count_nonzero(counts >= SPAN_MIN_SHARE * ids.size))


TRUE_OBJECT_IOU = 0.5
"""A hypothesis *is* a true brick when its pixels and that brick's visible pixels overlap with
at least this intersection over union (so at most one brick can qualify)."""


def truth_overlap(
    segment_map: np.ndarray, truth: np.ndarray, n_segments: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel counts behind :func:`true_object_iou`, computed once per belief.

    Args:
        segment_map: (H, W) segment id per pixel, -1 outside every segment.
        truth: (H, W) true object index per pixel (``info["segmentation"]``), -1 elsewhere.
        n_segments: Segments of the belief (default: the largest id + 1).

    Returns:
        ``(counts, segment_pixels, object_pixels)``: (n_segments, n_objects) pixels of each
        segment on each true object, each segment's pixels, each true object's visible pixels.
    """
    seg = np.asarray(segment_map, dtype=np.int64).ravel()
    obj = np.asarray(truth, dtype=np.int64).ravel()
    if seg.shape != obj.shape:
        raise ValueError(
            f"segment map {np.shape(segment_map)} and truth {np.shape(truth)} differ in shape"
        )
    n_seg = int(seg.max(initial=-1)) + 1 if n_segments is None else int(n_segments)
    n_obj = int(obj.max(initial=-1)) + 1
    segment_pixels = np.bincount(seg[seg >= 0], minlength=n_seg)[:n_seg]
    object_pixels = np.bincount(obj[obj >= 0], minlength=n_obj)
    both = (seg >= 0) & (obj >= 0)
    counts = np.bincount(seg[both] * n_obj + obj[both], minlength=n_seg * n_obj)
    return counts[: n_seg * n_obj].reshape(n_seg, n_obj), segment_pixels, object_pixels


def true_object_iou(
    segments: frozenset[int] | set[int],
    overlap: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> float:
    """The best intersection over union of a hypothesis' pixels with one true object's visible
    pixels (0 for no segment or no overlap).

    Args:
        segments: The hypothesis' segment ids.
        overlap: :func:`truth_overlap` of the belief's segment map and the truth.
    """
    counts, segment_pixels, object_pixels = overlap
    ids = np.fromiter(segments, dtype=np.int64, count=len(segments))
    if not ids.size or not counts.shape[1]:
        return 0.0
    inter = counts[ids].sum(axis=0)
    union = segment_pixels[ids].sum() + object_pixels - inter
    iou = np.divide(inter, union, out=np.zeros(len(inter)), where=union > 0)
    return float(iou.max())


def pair_entropy(prob: np.ndarray, edges: np.ndarray) -> float:
    """Mean binary entropy (bits) of ``P(c_ij)`` over the candidate connections (0 if none).

    0 when the segmenter is certain about every connection, 1 when every one is a coin flip.
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    if not len(edges):
        return 0.0
    p = np.clip(np.asarray(prob, dtype=np.float64)[edges[:, 0], edges[:, 1]], 1e-12, 1 - 1e-12)
    return float(np.mean(-(p * np.log2(p) + (1 - p) * np.log2(1 - p))))


def segmentation_columns(
    belief: Belief, decision: Decision, truth: np.ndarray | None
) -> dict[str, Any]:
    """How the most likely composition h* and the chosen object overlap the true objects.

    Columns (``None`` when ``truth`` is missing): ``hstar_objects`` (objects in h*),
    ``hstar_multi`` (of those, how many span two or more true objects: under-segmented),
    ``hstar_multi_share`` (their share), ``hstar_existence_median`` (median existence
    probability of h*'s objects), ``chosen_true_objects`` (true objects the chosen hypothesis
    spans; 0 when stopping), ``chosen_is_object`` (the chosen hypothesis is one true brick:
    :func:`true_object_iou` >= :data:`TRUE_OBJECT_IOU`; ``None`` when stopping or when the
    choice has no patches, the oracle's true objects) and ``pair_entropy``
    (:func:`pair_entropy`). The truth is analysis only: no agent sees it.
    """
    hstar = [belief.hypotheses[i] for i in belief.most_likely]
    row: dict[str, Any] = {
        "hstar_objects": len(hstar),
        "hstar_existence_median": (
            float(np.median([h.probability for h in hstar])) if hstar else None
        ),
        "pair_entropy": pair_entropy(belief.graph.prob, belief.graph.edges),
        "hstar_multi": None,
        "hstar_multi_share": None,
        "chosen_true_objects": None,
        "chosen_is_object": None,
    }
    if truth is None:
        return row
    seg = np.asarray(belief.graph.segment_map)
    truth = np.asarray(truth)
    multi = sum(true_bricks_spanned(h.segments, seg, truth) >= 2 for h in hstar)
    row["hstar_multi"] = int(multi)
    row["hstar_multi_share"] = multi / len(hstar) if hstar else None
    row["chosen_true_objects"] = (
        true_bricks_spanned(decision.segments, seg, truth) if decision.segments else 0
    )
    if decision.segments and not decision.stop:
        overlap = truth_overlap(seg, truth, int(belief.graph.n_segments))
        row["chosen_is_object"] = true_object_iou(decision.segments, overlap) >= TRUE_OBJECT_IOU
    return row


def mechanism_columns(belief: Belief) -> dict[str, Any]:
    """The paper's mechanism at one decision (columns of ``decisions.csv``).

    ``hstar_valid``: the most likely composition h* holds an object with a valid grasp (else
    best composition stops); ``missing_graspable``: objects with a valid grasp and existence
    >= ``agents.belief.MISSING_MIN_EXISTENCE`` that h* does not contain
    (``Belief.missing_graspable``); ``missing_graspable_eu``: the best expected utility among
    them (``None`` when there are none).
    """
    missing = belief.missing_graspable()
    return {
        "hstar_valid": any(belief.hypotheses[i].grasp.valid for i in belief.most_likely),
        "missing_graspable": len(missing),
        "missing_graspable_eu": (
            max(belief.hypotheses[i].expected_utility for i in missing) if missing else None
        ),
    }


def tracker_columns(belief: Belief, decision: Decision) -> dict[str, Any]:
    """The belief tracker's figures at one decision (none when the run has no tracker).

    ``track_carried``: edges with appearance evidence carried from earlier frames;
    ``track_motion``: edges motion evidence changed this step; ``track_outcome``: previous
    edges the last outcome settled; ``track_discounted``: hypotheses whose U a failed grasp
    lowered; ``repeated_failed``: the decision is a grasp that repeats an earlier failed grasp
    of the episode (``agents.tracker.same_grasp``; a BrickPile-v1 action compared by its grasp
    entries, a push never); ``t_tracking``: seconds the tracking took.
    """
    track = getattr(belief, "track", None)
    if track is None:
        return {}
    grasp = None if decision.primitive != "grasp" else _action5(decision.action)[:4]
    repeated = grasp is not None and any(same_grasp(grasp, f) for f in track.failed)
    return {
        "track_carried": track.carried,
        "track_motion": track.motion,
        "track_outcome": track.outcome_pairs,
        "track_discounted": track.discounted,
        "track_failed_before": len(track.failed),
        "repeated_failed": bool(repeated),
        "t_tracking": track.seconds,
    }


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
    belief: Belief,
    decisions: Mapping[str, Decision],
) -> dict[str, np.ndarray]:
    """What the figures need of one decision: the crop, patches, compositions, grasps."""
    graph = belief.graph
    seg = np.asarray(graph.segment_map)
    y0, y1, x0, x1 = box = crop_box(seg)
    n = int(graph.n_segments)
    top = belief.distribution.compositions()[:N_COMPOSITIONS]
    comps = np.array([labels for labels, _ in top], dtype=np.int64).reshape(len(top), n)
    comp_w = np.array([w for _, w in top], dtype=np.float64)
    names = list(decisions)
    chosen = np.zeros((len(names), n), dtype=bool)
    actions = np.full((len(names), 5), np.nan)
    for i, name in enumerate(names):
        d = decisions[name]
        chosen[i, sorted(d.segments)] = True
        if not d.stop:
            actions[i] = _action5(d.action)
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


def _action5(action: np.ndarray) -> np.ndarray:
    """A decision's action as 5 entries ``[x, y, z, yaw, opening]``; a 4-entry action (a custom
    agent's, which the env runs with its ``preclose``) gets NaN as its opening; a 7-entry
    BrickPile-v1 action gives its entries 1-5, with NaN as the opening of a push (unused)."""
    act = np.asarray(action, dtype=np.float64).ravel()
    if act.shape == (7,):
        return np.r_[act[1:5], np.nan if act[0] >= 0.5 else act[5]]
    return np.r_[act, np.nan] if act.shape == (4,) else act


def action_columns(decision: Decision) -> dict[str, Any]:
    """decisions.csv's columns of a decision's action: ``primitive`` (``grasp``, ``push``,
    ``stop``), ``action_x`` .. ``action_opening`` (a push's start, height and direction of
    travel; its opening NaN; all NaN for a stop) and ``push_length`` (m; NaN unless a push)."""
    action = np.full(5, np.nan) if decision.stop else _action5(decision.action)
    primitive = decision.primitive
    length = float(np.asarray(decision.action).ravel()[6]) if primitive == "push" else np.nan
    return {
        "primitive": primitive,
        "action_x": float(action[0]),
        "action_y": float(action[1]),
        "action_z": float(action[2]),
        "action_yaw": float(action[3]),
        "action_opening": float(action[4]),
        "push_length": length,
    }


def _decision_row(
    spec: EpisodeSpec,
    step: int,
    seed: int,
    belief: Belief,
    decisions: Mapping[str, Decision],
    bricks: int,
    truth: np.ndarray | None,
) -> dict[str, Any]:
    d = decisions[spec.agent]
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
        **action_columns(d),
        "bricks_before": bricks,
        "n_segments": int(belief.graph.n_segments),
        "n_edges": int(len(belief.graph.edges)),
        "n_hypotheses": len(belief.hypotheses),
        "n_candidates": d.n_candidates,
    }
    row.update(sampler_diagnostics(belief.distribution))
    row.update(segmentation_columns(belief, d, truth))
    row.update(mechanism_columns(belief))
    row.update(tracker_columns(belief, d))
    for name in spec.agents:
        other = decisions[name]
        row[f"cf_{name}_choice"] = describe(other, belief)
        row[f"cf_{name}_stop"] = bool(other.stop)
        row[f"cf_{name}_eu"] = float(other.expected_utility)
        row[f"cf_{name}_same"] = describe(other, belief) == row["segments"]
    return row


def agents_record(config: RunConfig, specs: Sequence[EpisodeSpec]) -> dict[str, Any]:
    """What a run's ``agents.json`` holds: every agent of ``specs`` as
    ``agents.describe_agent`` records it (made as the episodes make it: a learned agent's
    model file and SHA-256, a custom agent's qualified name and source digest) and the
    utility of the run's pipeline (``agents.describe_utility``: the shipped model's digest)."""
    kwargs = {name: spec.kwargs_for(name) for spec in specs for name in spec.agents}
    agents = {
        name: describe_agent(
            make_agent(
                name,
                seed=0,
                sampler_config=config.sampler,
                **{"max_moves": config.max_moves, **kw},
            ),
            name,
        )
        for name, kw in kwargs.items()
    }
    return {"agents": agents, "utility": describe_utility(config.pipeline().utility)}


class AgentFailed(RuntimeError):
    """An agent's ``decide`` raised or returned something other than a ``Decision``; the
    message names the agent (its name in the run and its class's import path), the episode
    and the step."""


def decide(name: str, agent: Any, belief: Belief, spec: EpisodeSpec, step: int) -> Decision:
    """``agent.decide(belief)``, checked: what it raises or returns is blamed on it.

    Raises:
        AgentFailed: Naming ``name``, the agent's class, the episode and the step, with the
            agent's exception as its cause.
    """
    kind = describe_source(agent)["kind"]
    where = f"agent {name!r} ({kind}) in episode {spec.key}, step {step}"
    try:
        decision = agent.decide(belief)
    except Exception as exc:
        raise AgentFailed(f"{where}: decide raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(decision, Decision):
        raise AgentFailed(
            f"{where}: decide returned {decision!r}, not an agents.Decision (build one with "
            "Decision.grasp or Decision.finish)"
        )
    return decision


@functools.cache
def played_commit() -> str | None:
    """The git commit of the code playing the episodes (``episodes.csv``'s ``commit``: a
    folder extended later, at another commit, says per row which code played it), with
    ``+changes`` when ``envs/`` or ``perception/`` differ from it; ``None`` outside a git
    checkout. Looked up once per process."""
    from experiments.train.pair_model import source_version

    source = source_version()
    if not source:
        return None
    return source["commit"] + ("+changes" if source.get("uncommitted_changes") else "")


EPISODE_BLAS_THREADS = 1
"""BLAS/OpenMP threads while an episode plays. OpenBLAS splits a matrix product differently
for different thread counts, which changes the last bits of the pair probabilities (measured:
``pair_entropy`` 0.15022023602537388 with 2 threads, ...393 with 1); one thread everywhere
makes an episode bit-identical in this process, a spawned worker or a Ray task."""


def run_episode(
    config: RunConfig, spec: EpisodeSpec
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Play one episode and record it (with :data:`EPISODE_BLAS_THREADS` BLAS threads).

    Args:
        config: The run's settings.
        spec: Which agent acts in which scene, and which agents decide alongside it.

    Returns:
        The record ``{"episode": row, "decisions": [row, ...]}`` and the arrays to keep
        (the initial crop and the first decision's pipeline).
    """
    with threadpool_limits(limits=EPISODE_BLAS_THREADS), warnings.catch_warnings():
        # Recorded per decision instead (the ``converged`` column).
        warnings.simplefilter("ignore", SamplerConvergenceWarning)
        return _play_episode(config, spec)


def _play_episode(
    config: RunConfig, spec: EpisodeSpec
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    t_start = time.perf_counter()
    env = gymnasium.make(config.env_id, **config.env_options())
    t_make = time.perf_counter() - t_start
    try:
        agents = {
            name: make_agent(
                name,
                seed=config.agent_seed(spec.scene, spec.agent, name),
                sampler_config=config.sampler,
                # The budget, for an agent that plans over it (agents.NAMED_KWARGS).
                **{"max_moves": config.max_moves, **spec.kwargs_for(name)},
            )
            for name in spec.agents
        }
        scene_seed = config.scene_seed(spec.scene)
        pipeline = episode_pipeline(config.pipeline(), agents.values())
        # What the belief columns of decisions.csv describe: the frame's own belief, or the
        # tracked one when every agent of the episode decides on it (no single-frame belief).
        belief_kind = "frame" if getattr(pipeline, "single_frame", True) else "tracked"
        steps = episode_steps(
            env,
            pipeline,
            seed=scene_seed,
            belief_seed=lambda step: config.belief_seed(spec.scene, spec.agent, step),
            max_moves=config.max_moves,
        )
        rows: list[dict[str, Any]] = []
        arrays: dict[str, np.ndarray] = {}
        cf_early = dict.fromkeys(spec.agents, 0)
        first: list[Turn] = []
        pending: dict[str, Any] = {}

        def on_turn(turn: Turn) -> Decision:
            if not first:
                first.append(turn)
            belief = turn.belief
            decisions, t_decide = {}, {}
            for name, agent in agents.items():
                t0 = time.perf_counter()
                decisions[name] = decide(name, agent, belief, spec, turn.step)
                t_decide[name] = time.perf_counter() - t0
            row = _decision_row(
                spec, turn.step, turn.seed, belief, decisions, turn.bricks,
                turn.info.get("segmentation"),
            )  # fmt: skip
            row["belief"] = belief_kind
            for name, d in decisions.items():
                cf_early[name] += int(d.stop)
            if turn.step == 0:
                arrays.update(pipeline_arrays(turn.obs, turn.info, belief, decisions))
            timings = belief.timings
            pending["row"] = row
            pending["times"] = {
                "t_reset": turn.reset_seconds,
                "t_render": turn.render_seconds,
                "t_perception": float(timings.get("perception", 0.0)),
                "t_sampler": float(timings.get("sampler", 0.0)),
                "t_planning": float(timings.get("planning", 0.0)),
                "t_decision": t_decide[spec.agent],
                "t_counterfactual": sum(v for k, v in t_decide.items() if k != spec.agent),
            }
            return decisions[spec.agent]

        def on_outcome(outcome: Outcome) -> None:
            row = pending.pop("row")
            if outcome.decision.stop:
                row.update(outcome="stop", reward=0.0, moved="[]")
            else:
                info = outcome.info
                row.update(
                    outcome=str(info.get("outcome", "")),
                    reward=outcome.reward,
                    moved=str([int(m) for m in info.get("moved", [])]).replace(" ", ""),
                )
            row.update(bricks_after=outcome.bricks, **pending.pop("times"))
            row["t_arm"] = outcome.arm_seconds
            rows.append(row)

        for_each_turn(steps, on_turn, on_outcome)
        bricks_initial = first[0].bricks if first else 0
        episode = _episode_row(spec, scene_seed, rows, bricks_initial, cf_early)
        episode.update(t_make_env=t_make, t_episode=time.perf_counter() - t_start)
        return {"episode": episode, "decisions": rows}, arrays
    finally:
        env.close()


def _episode_row(
    spec: EpisodeSpec,
    scene_seed: int,
    rows: list[dict[str, Any]],
    bricks_initial: int,
    cf_early: dict[str, int],
) -> dict[str, Any]:
    """The row of ``episodes.csv`` from the episode's decision rows (timings added after)."""
    return {
        "agent": spec.agent,
        "scene": spec.scene,
        "commit": played_commit(),
        "seed": scene_seed,
        "successes": sum(int(r["reward"] > 0) for r in rows),
        "attempts": sum(r["outcome"] != "stop" for r in rows),
        "pushes": sum(r["primitive"] == "push" for r in rows),
        "finished_early": any(r["stop"] for r in rows),
        "moves": len(rows),
        # No turn at all only when nothing was left on the table after the drop.
        "bricks_initial": bricks_initial,
        "bricks_left": rows[-1]["bricks_after"] if rows else 0,
        **{f"cf_early_{name}": count for name, count in cf_early.items()},
    }
