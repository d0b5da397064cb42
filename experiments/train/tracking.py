"""Fitting and checking the belief tracker's constants on held-out simulated episodes.

    python -m experiments.train.tracking                  # 4 scenes per condition
    python -m experiments.train.tracking --scenes 8 --conditions one-colour-bin
    python -m experiments.train.tracking --scenes 8 --seed-name bench-tracking-fit  # the fit

``best-object-tracked`` plays each scene (seeds from the name :data:`SEED_NAME`, disjoint from
the shipped results' root seed 0). At every decision from step 1 on, every candidate
connection (i, j) of the frame's graph is scored twice -- the single-frame P(c_ij) and the
tracked one, on the same pairs -- against the truth: whether the two patches' majority true
objects (``info["segmentation"]``, read here and only here) are one. Reported per condition:
the Brier score of both, their paired difference with a 95% bootstrap interval over episodes,
a reliability table (10 bins of predicted probability: pairs, mean prediction, observed
frequency, for both), the Brier score of the appearance evidence alone (the tracked rule
without its motion term), per motion event of the previous frame's edges (one patch moved
while its neighbour stayed, both moved together, none) the share that were one object and the
log likelihood ratio it implies (what the tracker's ``LLR_*`` constants stand for; fit them on
``--seed-name`` seeds other than the evaluation's), and the decision cost: the single-frame
belief (perception, sampler, planning) against the tracked one, both in the same run: as the
comparison makes it beside the single-frame belief (the same plus the tracker's own time: its
evidence, a second sampler run and the planning of the objects the first lacks), and as a
tracker with ``single_frame=False`` makes it when every agent decides on it (perception, the
evidence, one sampler and planner run), fed the same frames and outcomes, its decisions checked
equal to the first's.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import BeliefTracker, make_agent
from agents.episode import episode_steps, for_each_turn
from experiments.protocol import LEGACY_PROTOCOL, RunConfig, name_seed

SEED_NAME = "bench-tracking-calibration"
"""Name the run's root seed is drawn from (held out: the shipped results use root seed 0)."""

CONDITIONS: dict[str, dict[str, Any]] = {
    "default": {},
    "one-colour-bin": {"palette": 1, "layout": "bin"},
}
"""Env settings of the conditions (as in the regime sweep)."""

N_BINS = 10
"""Bins of the reliability table."""

N_BOOT = 2000
"""Bootstrap resamples (episodes) of the Brier difference's interval."""


def majority_objects(segment_map: np.ndarray, truth: np.ndarray, n: int) -> np.ndarray:
    """(n,) each patch's most frequent true object (-1 for a patch with no object pixel)."""
    seg = np.asarray(segment_map).ravel()
    obj = np.asarray(truth).ravel()
    keep = (seg >= 0) & (obj >= 0)
    out = np.full(n, -1, dtype=np.int64)
    if not keep.any():
        return out
    k = int(obj[keep].max()) + 1
    counts = np.bincount(seg[keep] * k + obj[keep], minlength=n * k).reshape(n, k)
    has = counts.sum(axis=1) > 0
    out[has] = counts[has].argmax(axis=1)
    return out


def episode_pairs(config: RunConfig, scene: int, weight: float | None = None) -> dict[str, Any]:
    """Play one scene with ``best-object-tracked``; the scored pairs and the costs."""
    env = gymnasium.make(config.env_id, **config.env_options())
    agent = make_agent("best-object-tracked")
    single, tracked, appearance, label = [], [], [], []
    cost_single, cost_tracked, cost_only = [], [], []
    events: list[tuple[float, float]] = []  # (motion LLR, one object) per previous edge
    tracker = _Twin(BeliefTracker(config.pipeline(), weight))
    previous: dict[str, Any] = {}

    def on_turn(turn):
        belief = turn.belief
        only = tracker.shadow_belief
        cost_only.append(only.timings.get("perception", 0.0) + only.track.seconds)
        if turn.step >= 1 and tracker.motion_evidence is not None:
            events.extend(motion_events(*tracker.motion_evidence, previous["truth"]))
        previous["truth"] = turn.info["segmentation"]
        t = belief.timings
        base = t.get("perception", 0.0) + t.get("sampler", 0.0) + t.get("planning", 0.0)
        cost_single.append(base)
        cost_tracked.append(base + belief.track.seconds)
        if turn.step >= 1 and len(belief.graph.edges):
            ok, same = edge_truth(belief.graph, turn.info["segmentation"])
            e = np.asarray(belief.graph.edges)[ok]
            appearance.extend(belief.track.appearance[ok].tolist())
            single.extend(belief.graph.prob[e[:, 0], e[:, 1]].tolist())
            tracked.extend(belief.tracked.graph.prob[e[:, 0], e[:, 1]].tolist())
            label.extend(same.tolist())
        decision = agent.decide(belief)
        alone = agent.decide(only)
        if (decision.hypothesis, decision.expected_utility) != (
            alone.hypothesis,
            alone.expected_utility,
        ):
            raise RuntimeError(
                f"scene {scene} step {turn.step}: the tracked-only belief decides "
                "otherwise than the tracked belief beside the single-frame one"
            )
        return decision

    try:
        steps = episode_steps(
            env,
            tracker,
            seed=config.scene_seed(scene),
            belief_seed=lambda step: config.belief_seed(scene, agent.name, step),
            max_moves=config.max_moves,
        )
        for_each_turn(steps, on_turn)
    finally:
        env.close()
    return {
        "single": np.array(single),
        "tracked": np.array(tracked),
        "appearance": 1.0 / (1.0 + np.exp(-np.array(appearance))),
        "label": np.array(label),
        "cost_single": np.array(cost_single[1:]),  # step 0 compiles and warms caches
        "cost_tracked": np.array(cost_tracked[1:]),
        "cost_tracked_only": np.array(cost_only[1:]),
        "events": np.array(events, dtype=np.float64).reshape(-1, 2),
    }


class _Twin:
    """A tracker (single-frame belief beside the tracked one) and a tracked-only shadow fed
    the same frames and outcomes; which of them builds first alternates by step."""

    def __init__(self, tracker: BeliefTracker) -> None:
        self.main = tracker
        self.shadow = tracker.fresh(single_frame=False)
        self.shadow_belief: Any = None
        self.motion_evidence: Any = None

    def build(self, obs: Any, info: Any, seed: int = 0) -> Any:
        first_main = len(self.main.history) % 2 == 0
        if not first_main:
            self.shadow_belief = self.shadow.build(obs, info, seed)
        belief = self.main.build(obs, info, seed)
        if first_main:
            self.shadow_belief = self.shadow.build(obs, info, seed)
        self.motion_evidence = self.main.motion_evidence
        return belief

    def describe(self) -> dict[str, Any]:
        return self.main.describe()

    def observe(self, outcome: Any) -> None:
        self.main.observe(outcome)
        self.shadow.observe(outcome)


def edge_truth(graph: Any, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(E,) bool: the edges of ``graph`` whose two patches both have a true object
    (``truth``: the frame's segmentation), and for those, 1.0 where the two are one object."""
    e = np.asarray(graph.edges, dtype=np.int64).reshape(-1, 2)
    owner = majority_objects(graph.segment_map, truth, graph.n_segments)
    ok = (owner[e[:, 0]] >= 0) & (owner[e[:, 1]] >= 0)
    e = e[ok]
    return ok, (owner[e[:, 0]] == owner[e[:, 1]]).astype(float)


def motion_events(graph: Any, llr: np.ndarray, truth: np.ndarray) -> list[tuple[float, float]]:
    """(motion LLR, 1.0 if one object) for every edge of the previous frame's ``graph`` whose
    two patches both have a true object (``truth``: that frame's segmentation)."""
    ok, same = edge_truth(graph, truth)
    e = np.asarray(graph.edges, dtype=np.int64).reshape(-1, 2)[ok]
    return list(zip(llr[e[:, 0], e[:, 1]].tolist(), same.tolist(), strict=True))


def fitted_llrs(events: np.ndarray) -> list[dict[str, Any]]:
    """Per motion event (the tracker's LLR value, 0 = no event): previous edges, the share that
    were one object, and the log likelihood ratio that share implies against all edges'
    (logit P(one | event) - logit P(one)), which is what the tracker's constant should be."""
    if not len(events):
        return []
    base = float(events[:, 1].mean())
    out = []
    for value in sorted(set(events[:, 0].tolist())):
        m = events[:, 0] == value
        share = float(events[m, 1].mean())
        fit = None
        if 0.0 < share < 1.0 and 0.0 < base < 1.0:
            fit = float(np.log(share / (1 - share)) - np.log(base / (1 - base)))
        out.append({"llr": value, "pairs": int(m.sum()), "one_object": share, "fitted": fit})
    return out


def reliability(p: np.ndarray, y: np.ndarray) -> list[tuple[int, float, float]]:
    """Per bin of predicted probability: pairs, mean prediction, observed frequency."""
    b = np.minimum((p * N_BINS).astype(int), N_BINS - 1)
    out = []
    for k in range(N_BINS):
        m = b == k
        n = int(m.sum())
        out.append(
            (
                n,
                float(p[m].mean()) if n else float("nan"),
                float(y[m].mean()) if n else float("nan"),
            )
        )
    return out


def summarise(name: str, episodes: Sequence[dict[str, Any]], rng: np.random.Generator) -> dict:
    """Brier scores, their bootstrap interval, the reliability table and the costs."""
    p1 = np.concatenate([e["single"] for e in episodes])
    p2 = np.concatenate([e["tracked"] for e in episodes])
    pa = np.concatenate([e["appearance"] for e in episodes])
    y = np.concatenate([e["label"] for e in episodes])
    d = [(e["tracked"] - e["label"]) ** 2 - (e["single"] - e["label"]) ** 2 for e in episodes]
    sums = np.array([x.sum() for x in d])
    counts = np.array([len(x) for x in d])
    boot = []
    for _ in range(N_BOOT):
        idx = rng.integers(len(episodes), size=len(episodes))
        boot.append(sums[idx].sum() / max(counts[idx].sum(), 1))
    c1 = np.concatenate([e["cost_single"] for e in episodes])
    c2 = np.concatenate([e["cost_tracked"] for e in episodes])
    c3 = np.concatenate([e["cost_tracked_only"] for e in episodes])
    return {
        "condition": name,
        "episodes": len(episodes),
        "pairs": int(len(y)),
        "positive_share": float(y.mean()) if len(y) else float("nan"),
        "brier_single": float(np.mean((p1 - y) ** 2)),
        "brier_tracked": float(np.mean((p2 - y) ** 2)),
        "brier_appearance_only": float(np.mean((pa - y) ** 2)),
        "brier_diff_ci": [float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))],
        "changed_pairs": int(np.count_nonzero(p1 != p2)),
        "reliability_single": reliability(p1, y),
        "reliability_tracked": reliability(p2, y),
        "decisions": int(len(c1)),
        "cost_single_median": float(np.median(c1)),
        "cost_tracked_median": float(np.median(c2)),
        "cost_ratio_total": float(c2.sum() / c1.sum()),
        "cost_tracked_only_median": float(np.median(c3)),
        "cost_ratio_tracked_only": float(c3.sum() / c1.sum()),
        "motion_events": fitted_llrs(np.concatenate([e["events"] for e in episodes])),
    }


def markdown(s: dict) -> str:
    """One condition's figures as Markdown."""
    lo, hi = s["brier_diff_ci"]
    lines = [
        f"**{s['condition']}**: {s['episodes']} episodes, {s['pairs']} pairs at steps >= 1 "
        f"({100 * s['positive_share']:.1f}% one object; {s['changed_pairs']} changed by tracking)",
        "",
        f"Brier single-frame {s['brier_single']:.4f}, tracked {s['brier_tracked']:.4f} "
        f"(tracked - single {s['brier_tracked'] - s['brier_single']:+.4f}, 95% bootstrap "
        f"interval over episodes {lo:+.4f} .. {hi:+.4f}); appearance evidence alone (mean "
        f"log-odds over the frames, no motion) {s['brier_appearance_only']:.4f}",
        "",
        "| P bin | pairs | single: mean P | single: observed | pairs | tracked: mean P | "
        "tracked: observed |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, (a, b) in enumerate(zip(s["reliability_single"], s["reliability_tracked"], strict=True)):
        lines.append(
            f"| {k / N_BINS:.1f}-{(k + 1) / N_BINS:.1f} | {a[0]} | {a[1]:.3f} | {a[2]:.3f} | "
            f"{b[0]} | {b[1]:.3f} | {b[2]:.3f} |"
        )
    lines += [
        "",
        f"Decision cost ({s['decisions']} decisions at steps >= 1): single-frame belief median "
        f"{s['cost_single_median']:.3f} s, tracked {s['cost_tracked_median']:.3f} s; "
        f"tracked / single (totals) {s['cost_ratio_total']:.2f}x; tracked alone "
        f"(single_frame=False) median {s['cost_tracked_only_median']:.3f} s, "
        f"{s['cost_ratio_tracked_only']:.2f}x",
        "",
        "| motion event (tracker's LLR) | previous edges | one object | LLR the share implies |",
        "|---|---:|---:|---:|",
    ]
    for ev in s["motion_events"]:
        fit = "-" if ev["fitted"] is None else f"{ev['fitted']:+.2f}"
        lines.append(f"| {ev['llr']:+.1f} | {ev['pairs']} | {ev['one_object']:.3f} | {fit} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=4, help="scenes per condition (4)")
    parser.add_argument("--conditions", default=",".join(CONDITIONS), help="comma-separated")
    parser.add_argument("--json", default=None, help="also write the figures to this file")
    parser.add_argument("--seed-name", default=SEED_NAME, help=f"seed name ({SEED_NAME})")
    parser.add_argument(
        "--current-weight", type=float, default=None, help="BeliefTracker's current_weight"
    )
    args = parser.parse_args(argv)
    names = [c for c in args.conditions.split(",") if c]
    unknown = sorted(set(names) - set(CONDITIONS))
    if unknown or args.scenes < 1:
        raise SystemExit(f"unknown conditions {unknown} or --scenes < 1")
    rng = np.random.default_rng(name_seed(args.seed_name + "/bootstrap"))
    print(f"# experiments.train.tracking on {platform.node()} ({os.cpu_count()} cores, shared)")
    out = []
    for name in names:
        config = RunConfig(
            seed=name_seed(f"{args.seed_name}/{name}"),
            env_kwargs=CONDITIONS[name],
            protocol=LEGACY_PROTOCOL,  # the keying BENCHMARKS.md's figures were measured with
        )
        t0 = time.perf_counter()
        episodes = [
            episode_pairs(config, scene, args.current_weight) for scene in range(args.scenes)
        ]
        summary = summarise(name, episodes, rng)
        summary["seconds"] = time.perf_counter() - t0
        out.append(summary)
        print(markdown(summary), "\n", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
