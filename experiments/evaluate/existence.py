"""Is a hypothesis of existence 0.8 a true brick 80% of the time? The belief's calibration.

    python -m experiments.evaluate.existence [--scenes 20] [--presets sim,osd] \\
        [--temperatures 1,2,4] [--env layout=bin palette=1] [--sampler law=partition] \\
        [--csv out.csv]

For every scene (``BrickPile-v0`` reset on a held-out seed, no grasp played), every preset and
every temperature: the first frame's segment graph is sampled (the run's sampler settings and
seed keying: :meth:`experiments.protocol.RunConfig.belief_seed` of step 0, protocol 2), and
every object hypothesis of the composition distribution -- not only the chosen ones, which is
all a run stores -- is scored: its existence probability against "is a true brick" (its
pixels have intersection over union >= 0.5 with one brick's visible pixels,
``experiments.episode.true_object_iou``, from ``info["segmentation"]``). Printed: per preset and
temperature the hypotheses, the share that are true bricks, the mean existence and the
expected calibration error (10 equal-width bins, ``experiments.evaluate.quality``), then the
reliability table (per bin: the share of true bricks and the count). The frame is rendered and
segmented once per scene and preset; the temperatures only resample it. ``--sampler`` takes the
settings string of ``compare --sampler`` (default: the paper's), so that the same first frames
can be scored under either composition law (``law=partition``) with the same belief seeds.
``--csv out.csv`` also writes ``out.json``: what decides those rows (:func:`record`: settings,
seed, environment record with commit and versions, each preset's model digest).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments import store

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

BINS = 10
SEED_NAME = "existence-calibration"
"""The root seed is drawn from this name (held out: the shipped results use root seed 0)."""

DEFAULT_ENV = {"layout": "bin", "palette": 1}
"""The paper's condition: one colour of brick poured into the bin."""


def hypothesis_rows(
    graph: Any, segmentation: np.ndarray, temperature: float, seed: int, sampler: Any = None
) -> pd.DataFrame:
    """Every hypothesis of the distribution sampled on ``graph`` at ``temperature``: its
    ``existence`` and ``is_object`` (one true brick, IoU >= 0.5) and ``iou``, and whether the
    distribution is ``budget_dependent`` (``t_max="auto"``'s time budget stopped or shortened
    its run: then the rows of that belief may differ on another machine or under other load)."""
    from agents.planning import temper
    from experiments.episode import TRUE_OBJECT_IOU, true_object_iou, truth_overlap
    from sampler import sample_compositions

    dist = sample_compositions(
        graph.n_segments, graph.edges, temper(graph.prob, temperature), config=sampler, seed=seed
    )
    overlap = truth_overlap(graph.segment_map, segmentation, int(graph.n_segments))
    rows = []
    for segments, existence in dist.objects().items():
        iou = true_object_iou(segments, overlap)
        rows.append(
            {"existence": float(existence), "iou": iou, "is_object": iou >= TRUE_OBJECT_IOU}
        )
    columns = ["existence", "iou", "is_object"]
    return pd.DataFrame(rows, columns=columns).assign(budget_dependent=dist.budget_dependent)


def collect(
    scenes: int,
    presets: Sequence[str],
    temperatures: Sequence[float],
    env_kwargs: dict[str, Any],
    root_seed: int,
    sampler: Any = None,
) -> pd.DataFrame:
    """The hypotheses of every scene, preset and temperature (columns of
    :func:`hypothesis_rows` and ``scene``, ``preset``, ``temperature``), sampled with the
    ``sampler`` settings (a ``SamplerConfig``; ``None``: the paper's)."""
    import warnings

    import gymnasium

    import envs  # noqa: F401  (registers BrickPile-v0)
    from agents import BeliefPipeline
    from experiments.protocol import ENV_ID, RunConfig
    from sampler import SamplerConvergenceWarning

    config = RunConfig(seed=root_seed, env_kwargs=env_kwargs)
    pipelines = {p: BeliefPipeline(segmenter=p) for p in presets}
    env = gymnasium.make(ENV_ID, **config.env_options())
    frames = []
    try:
        for scene in range(scenes):
            obs, info = env.reset(seed=config.scene_seed(scene))
            for preset, pipeline in pipelines.items():
                graph, _ = pipeline.segment(obs, info)
                for t in temperatures:
                    with warnings.catch_warnings():  # a run records it (converged), not prints
                        warnings.simplefilter("ignore", SamplerConvergenceWarning)
                        rows = hypothesis_rows(
                            graph,
                            info["segmentation"],
                            t,
                            config.belief_seed(scene, "", 0),
                            sampler,
                        )
                    frames.append(rows.assign(scene=scene, preset=preset, temperature=float(t)))
    finally:
        env.close()
    return pd.concat(frames, ignore_index=True)


def record(
    scenes: int,
    presets: Sequence[str],
    temperatures: Sequence[float],
    env_kwargs: dict[str, Any],
    root_seed: int,
    sampler: Any = None,
) -> dict[str, Any]:
    """What decides the hypotheses :func:`collect` scores, JSON-ready (written beside
    ``--csv``): the scenes, presets, temperatures and root seed, the sampler's settings string,
    the environment's record (resolved arguments, commit, package versions:
    ``experiments.store.env_record``) and each preset's perception record (settings and model
    digest, as a run's ``perception.json``)."""
    from experiments.protocol import RunConfig, sampler_string

    config = RunConfig(seed=root_seed, env_kwargs=env_kwargs, sampler=sampler)
    perception = {
        p: json.loads(
            json.dumps(RunConfig(perception=p).pipeline().describe()["perception"], default=_native)
        )
        for p in presets
    }
    return {
        "scenes": int(scenes),
        "presets": list(presets),
        "temperatures": [float(t) for t in temperatures],
        "root_seed": int(root_seed),
        "seed_name": SEED_NAME,
        "sampler": sampler_string(config.sampler),
        "env": store.env_record(config),
        "perception": perception,
    }


def _native(x: Any) -> Any:
    return x.tolist() if isinstance(x, np.ndarray | np.generic) else str(x)


def calibration(rows: pd.DataFrame, bins: int = BINS) -> dict[str, Any]:
    """Hypotheses, share of true bricks, mean existence, ECE and the reliability table."""
    from experiments.evaluate.quality import expected_calibration_error, reliability_table

    p = rows["existence"].to_numpy(dtype=np.float64)
    y = rows["is_object"].to_numpy(dtype=np.float64)
    return {
        "hypotheses": len(rows),
        "true_share": float(y.mean()) if len(y) else float("nan"),
        "mean_existence": float(p.mean()) if len(p) else float("nan"),
        "ece": expected_calibration_error(p, y, bins),
        "table": reliability_table(p, y, bins),
    }


def report(rows: pd.DataFrame, bins: int = BINS) -> str:
    """The two markdown tables: calibration per preset and temperature, and reliability."""
    groups = [(k, calibration(g, bins)) for k, g in rows.groupby(["preset", "temperature"])]
    lines = [
        "| preset | temperature | scenes | hypotheses | true bricks | mean existence | ECE |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for (preset, t), c in groups:
        n = rows[(rows["preset"] == preset) & (rows["temperature"] == t)]["scene"].nunique()
        lines.append(
            f"| `{preset}` | {t:g} | {n} | {c['hypotheses']} | {100 * c['true_share']:.1f}% "
            f"| {c['mean_existence']:.3f} | {c['ece']:.3f} |"
        )
    head = " | ".join(f"`{p}` T={t:g}" for (p, t), _ in groups)
    lines += ["", f"| existence | {head} |", "|---|" + "---:|" * len(groups)]
    for b in range(bins):
        lo, hi = groups[0][1]["table"][b, :2]
        cells = []
        for _, c in groups:
            _, _, count, _, freq = c["table"][b]
            cells.append("–" if count == 0 else f"{100 * freq:.0f}% ({int(count)})")
        lines.append(
            f"| [{lo:.1f}, {hi:.1f}{']' if b == bins - 1 else ')'} | {' | '.join(cells)} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    from experiments.compare import parse_env
    from experiments.protocol import name_seed
    from sampler import SamplerConfig

    p = argparse.ArgumentParser(
        prog="python -m experiments.evaluate.existence",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenes", type=int, default=20, help="scenes (default: 20)")
    p.add_argument("--presets", default="sim,osd", help="perception presets (default: sim,osd)")
    p.add_argument("--temperatures", default="1,2,4", help="temperatures (default: 1,2,4)")
    p.add_argument("--env", nargs="+", default=[], metavar="KEY=VALUE",
                   help="BrickPile-v0 arguments (default: layout=bin palette=1)")  # fmt: skip
    p.add_argument("--sampler", default="",
                   help="sampler settings, e.g. law=partition (default: the paper's)")  # fmt: skip
    p.add_argument("--csv", default=None, help="write every hypothesis' row to this file")
    args = p.parse_args(argv)
    try:
        if args.scenes < 1:
            raise ValueError(f"--scenes {args.scenes} must be at least 1")
        presets = [x.strip() for x in args.presets.split(",") if x.strip()]
        temperatures = [float(x) for x in args.temperatures.split(",") if x.strip()]
        env_kwargs = parse_env(args.env) if args.env else dict(DEFAULT_ENV)
        sampler = SamplerConfig.from_string(args.sampler.strip())
    except ValueError as exc:
        p.error(str(exc))
    t0 = time.perf_counter()
    rows = collect(args.scenes, presets, temperatures, env_kwargs, name_seed(SEED_NAME), sampler)
    if args.csv:
        store.atomic_write_text(Path(args.csv), rows.to_csv(index=False))
        made = record(args.scenes, presets, temperatures, env_kwargs, name_seed(SEED_NAME), sampler)
        text = json.dumps(made, sort_keys=True, indent=2) + "\n"
        store.atomic_write_text(Path(args.csv).with_suffix(".json"), text)
    spelled = args.sampler.strip() or "the paper's"
    print(f"env {env_kwargs}, sampler {spelled}, "
          f"{args.scenes} scenes, first frame, every hypothesis; "
          f"{time.perf_counter() - t0:.0f} s")  # fmt: skip
    print(report(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
