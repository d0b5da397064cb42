"""Fit the seeing pose utility of ``best-grasp`` (``agents/pose_utility.json``) on its own attempts.

    python -m experiments.train.pose_utility --data runs/pose_utility --scenes 60 --collect-only \\
        --preset sim --shard 0/1          # and --preset osd, side by side
    python -m experiments.train.pose_utility --data runs/pose_utility --scenes 60 \\
        --out agents/pose_utility.json

1. **Collect** (resumable, shardable: ``experiments.train.grasp_data.collect``), per preset
   (:data:`PRESETS`: the ``sim`` segmenter in the default scene, and ``osd`` in the paper's
   condition, one colour in the bin; both with ``physics="sleep"``), 12-brick scenes seeded
   ``grasp_data.scene_seed("pose-utility-<preset>", i)``, never a comparison's scene seed
   (checked). At every step a belief is built at the paper's sampler settings, ``best-grasp``'s
   candidates are made (``agents.poses.pose_candidates``) and :data:`EXPLORE` + 2 of them tried
   from the same state as float64 commands: the geometry EU's best (the step-A agent's choice),
   the detector logit's best and :data:`EXPLORE` drawn uniformly among those over a patch. For
   each attempt the file keeps every (pose, object holding its patch) pair's attributes
   (``agents.poses.pose_pairs``), the objects' existences, the pose's detector logit, the
   geometry EU and the outcome. The episode goes on from one of the attempts that moved a brick.
2. **Fit** ``U(o, a) = sigmoid(w . f + b)`` (``agents.pose_utility.pose_features``) by maximum
   likelihood of each outcome under the mixture ``sum_o existence(o) U(o, a)`` (torch, float64,
   L-BFGS, CPU, one thread; L2 :data:`L2`) on the scenes with ``index % 5 != 4``; report the
   held-out scenes' reliability table (10 bins, ECE), ROC AUC and Brier score beside the
   geometry EU's; choose ``min_value`` on the training scenes (:func:`choose_min_value`).
   Attempts whose pose is possible on no object (its fingers into a fixture: U = 0 by the
   planner's rule, never chosen) are left out of both and counted apart.
3. **Write** the weights as JSON with the detector file's SHA-256.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.detector import DEFAULT_MODEL_FILE as DETECTOR_FILE
from agents.grasp import RAW_NAMES
from agents.pose_utility import FEATURE_NAMES_ALL, FORMAT, file_digest, pose_features
from experiments.train import grasp_data

PRESETS: dict[str, tuple[str, dict[str, Any]]] = {
    "sim": ("sim", {"physics": "sleep"}),
    "osd": ("osd", {"palette": 1, "layout": "bin", "physics": "sleep"}),
}
"""Per preset: the segmenter and the env arguments of its collection."""

EXPLORE = 2
"""Candidates drawn uniformly per state, besides the two greedy ones."""

SELECTORS = ("explore", "geometry", "detector")

HELD_OUT_EVERY = 5
L2 = 1e-3
"""L2 penalty on the standardised weights (per attempt, in the mean log-loss)."""

STOP_RATE = 0.05
"""``min_value`` leaves out the training attempts whose success rate is at most this."""

_PAIR_FIELDS = (*RAW_NAMES, "existence", "valid", "in_bounds", "fixture_blocked")


def name_of(preset: str) -> str:
    """The collection name (scene seeds) of a preset."""
    return f"pose-utility-{preset}"


def collect_scene(
    env: Any, name: str, index: int, max_moves: int, *, preset: str
) -> dict[str, np.ndarray]:
    """One scene's attempts (module docstring), arrays per attempt and per pair."""
    from agents import BeliefPipeline
    from agents.detector import load_detector
    from agents.pose_utility import pose_detector_logits
    from agents.poses import GeometryPoseUtility, pose_candidates, pose_pairs

    segmenter, _ = PRESETS[preset]
    pipeline = BeliefPipeline(segmenter=segmenter)
    detector = load_detector()
    seed = grasp_data.scene_seed(name, index)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    rows: list[dict[str, Any]] = []
    pairs_out: list[np.ndarray] = []
    pair_row: list[np.ndarray] = []
    for step in range(max_moves):
        belief = pipeline.build(obs, info, int(rng.integers(2**31 - 1)))
        cands = pose_candidates(belief)
        if not len(cands):
            break
        pairs = pose_pairs(belief, cands)
        u = GeometryPoseUtility()(pairs)
        eu = np.bincount(pairs.candidate, weights=pairs.existence * u, minlength=len(cands))
        logits = pose_detector_logits(
            belief.frame, cands.poses, cands.pose, cands.opening, detector
        )
        over = np.flatnonzero(cands.patch[cands.pose] >= 0)
        if not len(over):
            break
        picks = [(1, int(np.argmax(eu))), (2, int(over[np.argmax(logits[over])]))]
        rest = np.setdiff1d(over, [c for _, c in picks])
        picks += [
            (0, int(c)) for c in rng.choice(rest, size=min(EXPLORE, len(rest)), replace=False)
        ]
        seen, unique = set(), []
        for sel, c in picks:
            if c not in seen:
                seen.add(c)
                unique.append((sel, c))
        results, j = grasp_data.try_each(env, [cands.commands[c] for _, c in unique], rng)
        for (sel, c), result in zip(unique, results, strict=True):
            command = cands.commands[c]
            mine = pairs.candidate == c
            block = np.c_[
                pairs.raw[mine], pairs.existence[mine], pairs.valid[mine],
                pairs.in_bounds[mine], pairs.fixture_blocked[mine],
            ]  # fmt: skip
            pair_row.append(np.full(len(block), len(rows), np.int64))
            pairs_out.append(block)
            rows.append(
                {
                    "step": step,
                    "selector": sel,
                    "command": command,
                    "logit": float(logits[c]),
                    "geometry_eu": float(eu[c]),
                    "n_candidates": len(cands),
                    "reward": float(result[1]),
                    "outcome": result[4]["outcome"],
                    "continued": False,
                }
            )
        rows[len(rows) - len(unique) + j]["continued"] = True
        obs, _, terminated, truncated, info = results[j]
        if terminated or truncated:
            break
    n = len(rows)
    return {
        "scene": np.full(n, index, np.int64),
        "seed": np.full(n, seed, np.int64),
        "step": np.array([r["step"] for r in rows], np.int64),
        "selector": np.array([r["selector"] for r in rows], np.int64),
        "command": np.array([r["command"] for r in rows], np.float64).reshape(-1, 5),
        "logit": np.array([r["logit"] for r in rows], np.float64),
        "geometry_eu": np.array([r["geometry_eu"] for r in rows], np.float64),
        "n_candidates": np.array([r["n_candidates"] for r in rows], np.int64),
        "reward": np.array([r["reward"] for r in rows], np.float64),
        "outcome": np.array([r["outcome"] for r in rows], dtype="U16"),
        "continued": np.array([r["continued"] for r in rows], bool),
        "pair_attempt": np.concatenate(pair_row) if pair_row else np.zeros(0, np.int64),
        "pairs": (
            np.concatenate(pairs_out) if pairs_out else np.zeros((0, len(_PAIR_FIELDS)))
        ).astype(np.float64),
    }


def load(directory: Path, scenes: int | None = None) -> dict[str, np.ndarray]:
    """The attempts of one preset's directory, with ``pair_attempt`` renumbered across scenes."""
    parts: dict[str, list[np.ndarray]] = {}
    files = grasp_data.scene_files(directory)
    if scenes is not None:
        lacking = sorted(set(range(scenes)) - set(files))
        if lacking:
            raise ValueError(
                f"{directory} lacks {len(lacking)} of scenes 0..{scenes - 1} (first: "
                f"{grasp_data.scene_path(directory, lacking[0]).name}): collect them first"
            )
        files = {i: f for i, f in files.items() if i < scenes}
    offset = 0
    for path in files.values():
        with np.load(path) as data:
            for key in data.files:
                value = data[key] + offset if key == "pair_attempt" else data[key]
                parts.setdefault(key, []).append(value)
            offset += len(data["reward"])
    if not parts:
        raise ValueError(f"{directory} holds no collected scenes (scene_*.npz)")
    return {k: np.concatenate(v) for k, v in parts.items()}


def pair_features(data: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pair: features, existence, and whether the pose is possible (in bounds, fixtures
    clear)."""
    pairs = data["pairs"]
    raw = pairs[:, : len(RAW_NAMES)]
    existence = pairs[:, len(RAW_NAMES)]
    possible = (pairs[:, len(RAW_NAMES) + 2] > 0) & ~(pairs[:, len(RAW_NAMES) + 3] > 0)
    logit = data["logit"][data["pair_attempt"]]
    return pose_features(raw, logit), existence, possible


def fit_mixture(
    x: np.ndarray,
    existence: np.ndarray,
    attempt: np.ndarray,
    labels: np.ndarray,
    fitted: np.ndarray,
    l2: float = L2,
) -> tuple[np.ndarray, float]:
    """Weights (w, b) of ``sigmoid(x w + b)`` maximising the mean log-likelihood of ``labels``
    of the ``fitted`` attempts under ``P = sum over the attempt's pairs (x, existence,
    attempt) of existence * sigmoid(x w + b)``, minus ``l2 |w|^2`` (x standardised already).
    Torch float64, L-BFGS, one thread: deterministic."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        xt = torch.tensor(x, dtype=torch.float64)
        et = torch.tensor(existence, dtype=torch.float64)
        at = torch.tensor(attempt, dtype=torch.int64)
        yt = torch.tensor(labels, dtype=torch.float64)
        ft = torch.tensor(np.asarray(fitted, dtype=bool))
        w = torch.zeros(x.shape[1], dtype=torch.float64, requires_grad=True)
        b = torch.zeros(1, dtype=torch.float64, requires_grad=True)
        opt = torch.optim.LBFGS([w, b], lr=1.0, max_iter=500, line_search_fn="strong_wolfe")

        def loss_fn():
            opt.zero_grad()
            u = torch.sigmoid(xt @ w + b)
            p = torch.zeros(len(yt), dtype=torch.float64).index_add(0, at, et * u)
            p = p.clamp(1e-9, 1 - 1e-9)[ft]
            y = yt[ft]
            loss = -(y * torch.log(p) + (1 - y) * torch.log1p(-p)).mean() + l2 * (w * w).sum()
            loss.backward()
            return loss

        opt.step(loss_fn)
        return w.detach().numpy().copy(), float(b.detach().numpy()[0])
    finally:
        torch.set_num_threads(threads)


def mixture_prediction(
    u: np.ndarray, existence: np.ndarray, attempt: np.ndarray, n: int
) -> np.ndarray:
    """Per attempt: sum over its pairs of existence * U."""
    return np.bincount(attempt, weights=existence * u, minlength=n)


def reliability(prob: np.ndarray, labels: np.ndarray) -> dict[str, Any]:
    """10-bin reliability table, ECE, ROC AUC and Brier score (``experiments.evaluate.quality``)."""
    from experiments.evaluate.quality import probability_quality, reliability_table

    q = probability_quality(prob, labels > 0)
    table = [
        {"low": float(lo), "high": float(hi), "n": int(n), "predicted": float(p),
         "realised": float(o)}
        for lo, hi, n, p, o in reliability_table(prob, labels, 10)
        if n > 0
    ]  # fmt: skip
    return {"n": int(len(labels)), "success_rate": float(np.mean(labels > 0)),
            "predicted_mean": float(np.mean(prob)), **q, "table": table}  # fmt: skip


def choose_min_value(prob: np.ndarray, labels: np.ndarray, rate: float = STOP_RATE) -> float:
    """The largest predicted value t such that the attempts predicted below or at t succeeded
    in at most ``rate`` of cases (``experiments.train.grasp_detector.choose_threshold``)."""
    from experiments.train.grasp_detector import choose_threshold

    return choose_threshold(prob, labels > 0, rate)


def fit_and_report(data: dict[str, dict[str, np.ndarray]]) -> tuple[dict[str, Any], dict]:
    """Fit on the training scenes of every preset together; the report per preset."""
    xs, es, ats, ys, held, pres, possible_all, geo = [], [], [], [], [], [], [], []
    offset = 0
    for k, (_, d) in enumerate(sorted(data.items())):
        x, e, possible = pair_features(d)
        n = len(d["reward"])
        xs.append(x)
        es.append(e)
        possible_all.append(possible)
        ats.append(d["pair_attempt"] + offset)
        ys.append((d["reward"] > 0).astype(np.float64))
        held.append(d["scene"] % HELD_OUT_EVERY == HELD_OUT_EVERY - 1)
        pres.append(np.full(n, k))
        geo.append(d["geometry_eu"])
        offset += n
    x, e, attempt = np.concatenate(xs), np.concatenate(es), np.concatenate(ats)
    possible = np.concatenate(possible_all)
    y, held_a, preset_a = np.concatenate(ys), np.concatenate(held), np.concatenate(pres)
    geometry = np.concatenate(geo)
    # Attempts whose pose is possible on no object holding its patch (fingers into a fixture:
    # U = 0 by the planner's rule, a pose best-grasp never takes) are left out of the fit and
    # reported apart: under the mixture they would weigh a success at P = 0 without bound.
    reachable = np.bincount(attempt, weights=possible.astype(np.float64), minlength=len(y)) > 0
    fitted = ~held_a & reachable
    train_pair = fitted[attempt] & possible
    mean = x[train_pair].mean(axis=0)
    scale = np.maximum(x[train_pair].std(axis=0), 1e-6)
    z = (x - mean) / scale
    w, b = fit_mixture(z[train_pair], e[train_pair], attempt[train_pair], y, fitted, L2)
    u = np.where(possible, 1.0 / (1.0 + np.exp(-(z @ w + b))), 0.0)
    pred = mixture_prediction(u, e, attempt, len(y))
    min_value = choose_min_value(pred[fitted], y[fitted])
    test = held_a & reachable
    names = sorted(data)
    report: dict[str, Any] = {
        "attempts": int(len(y)),
        "pairs": int(len(x)),
        "held_out_attempts": int(test.sum()),
        "impossible_attempts": int((~reachable).sum()),
        "impossible_success_rate": float(y[~reachable].mean()) if (~reachable).any() else None,
        "min_value": min_value,
        "held_out": reliability(pred[test], y[test]),
        "held_out_geometry_eu": reliability(geometry[test], y[test]),
        "held_out_with_impossible": reliability(pred[held_a], y[held_a]),
        "train": reliability(pred[fitted], y[fitted]),
    }
    for k, name in enumerate(names):
        m = test & (preset_a == k)
        report[f"held_out_{name}"] = reliability(pred[m], y[m])
        report[f"held_out_{name}_geometry_eu"] = reliability(geometry[m], y[m])
        report[f"attempts_{name}"] = int(np.sum(preset_a == k))
    model = {
        "format": FORMAT,
        "feature_names": list(FEATURE_NAMES_ALL),
        "mean": mean.tolist(),
        "scale": scale.tolist(),
        "coef": w.tolist(),
        "intercept": b,
        "min_value": min_value,
    }
    return model, report


def report_markdown(report: dict[str, Any]) -> str:
    """The held-out reliability tables (seeing utility and geometry EU, both presets pooled and
    apart) as Markdown, as BENCHMARKS.md shows them."""
    lines = []
    keys = [("held_out", "held_out_geometry_eu", "both presets")]
    keys += [
        (f"held_out_{p}", f"held_out_{p}_geometry_eu", p)
        for p in sorted(PRESETS)
        if f"held_out_{p}" in report
    ]
    for seeing, geometry, label in keys:
        a, b = report[seeing], report[geometry]
        lines += [
            f"Held-out attempts, {label}: {a['n']} attempts, {a['success_rate']:.3f} moved a "
            "brick; "
            f"seeing U: ECE {a['ece']:.3f}, AUC {a['auc']:.3f}, Brier {a['brier']:.3f}; "
            f"geometry EU (step A): ECE {b['ece']:.3f}, AUC {b['auc']:.3f}, Brier {b['brier']:.3f}",
            "",
            "| predicted in | seeing: n | predicted | realised "
            "| geometry: n | predicted | realised |",
            "|---|---:|---:|---:|---:|---:|---:|",
        ]
        rows_a = {round(r["low"], 1): r for r in a["table"]}
        rows_b = {round(r["low"], 1): r for r in b["table"]}
        for k in range(10):
            lo = round(0.1 * k, 1)
            ra, rb = rows_a.get(lo), rows_b.get(lo)
            cell_a = (
                f"{ra['n']} | {ra['predicted']:.3f} | {ra['realised']:.3f}" if ra else "0 | – | –"
            )
            cell_b = (
                f"{rb['n']} | {rb['predicted']:.3f} | {rb['realised']:.3f}" if rb else "0 | – | –"
            )
            lines.append(f"| [{lo:.1f}, {lo + 0.1:.1f}) | {cell_a} | {cell_b} |")
        lines.append("")
    return "\n".join(lines)


def write_model(out: Path, model: dict[str, Any], report: dict[str, Any], command: str) -> None:
    """The JSON file, naming the detector file beside it and its SHA-256."""
    out = Path(out)
    detector = out.parent / DETECTOR_FILE
    if not detector.is_file():
        raise ValueError(f"{out.parent} lacks the detector file {DETECTOR_FILE} the logits need")
    data = {
        **model,
        "detector": DETECTOR_FILE,
        "detector_sha256": file_digest(detector),
        "meta": {"command": command, "report": report},
    }
    out.write_text(json.dumps(data, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    from experiments.train.grasp_detector import check_disjoint

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("runs/pose_utility"))
    parser.add_argument("--scenes", type=int, default=None, help="scenes 0..S-1 per preset")
    parser.add_argument("--preset", choices=sorted(PRESETS), action="append")
    parser.add_argument("--shard", default="0/1")
    parser.add_argument("--collect-only", action="store_true")
    parser.add_argument("--no-collect", action="store_true")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.scenes is not None and args.scenes < 1:
        parser.error(f"--scenes={args.scenes} must be at least 1")
    try:
        shard = grasp_data.parse_shard(args.shard)
    except ValueError as err:
        parser.error(str(err))
    presets = args.preset or sorted(PRESETS)
    for preset in presets:
        check_disjoint(name_of(preset))
    if not args.no_collect:
        if args.scenes is None:
            parser.error("collecting needs --scenes")
        for preset in presets:
            grasp_data.collect(
                args.data / preset, 0, name_of(preset), log=sys.stderr, shard=shard,
                scene=functools.partial(collect_scene, preset=preset), scenes=args.scenes,
                env_kwargs=PRESETS[preset][1],
            )  # fmt: skip
    if args.collect_only:
        return 0
    t0 = time.perf_counter()
    data = {p: load(args.data / p, args.scenes) for p in presets}
    model, report = fit_and_report(data)
    report["seconds"] = round(time.perf_counter() - t0, 1)
    if args.out:
        command = "python -m experiments.train.pose_utility " + " ".join(argv or sys.argv[1:])
        write_model(args.out, model, report, command.strip())
    print(json.dumps(report, indent=2))
    print(report_markdown(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
