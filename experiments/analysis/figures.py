"""The comparison's figures, drawn from a run directory's saved files only (matplotlib, Agg).

- ``boxplot.png``: successes per episode for every agent (the paper's Fig. 5).
- ``scenes.png``: every agent's initial scenes, ordered from most to fewest bricks moved
  (Fig. 4).
- ``pipeline.png``: one decision: the RGB crop, the patches with their candidate connections,
  the three heaviest sampled compositions, and the grasps the agents chose (Figs. 1 and 6).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from experiments.analysis.statistics import agents_of, mann_whitney, successes_by_agent
from experiments.protocol import episode_key
from experiments.store import finished_keys, load_arrays

BOXPLOT_PNG = "boxplot.png"
SCENES_PNG = "scenes.png"
PIPELINE_PNG = "pipeline.png"

MAX_SCENES_PER_AGENT = 30
"""``scenes.png`` shows at most this many scenes per agent, spread evenly over the ranking."""

_COLUMNS = 10
_FINGER_HALF_SPREAD = 0.03
"""Half the drawn finger-closing segment (metres), for the grasp marker."""


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (chosen before pyplot is first imported)."""
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_boxplot(episodes: pd.DataFrame, path: Path, title: str | None = None) -> Path:
    """Box plot of successes per episode for every agent, with the episodes as dots."""
    plt = pyplot()
    succ = successes_by_agent(episodes)
    names = agents_of(episodes)
    fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(names), 4.0))
    ax.boxplot([succ[n] for n in names], tick_labels=names, widths=0.5)
    for i, n in enumerate(names, start=1):
        y = succ[n]
        # Deterministic spread of the dots: by rank within equal values.
        offsets = np.zeros(len(y))
        for value in np.unique(y):
            idx = np.flatnonzero(y == value)
            offsets[idx] = np.linspace(-0.15, 0.15, len(idx)) if len(idx) > 1 else 0.0
        ax.plot(i + offsets, y, "o", ms=3, alpha=0.5, color="tab:blue")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("bricks moved per scene")
    if title is None:
        title = f"Successful moves over {len(episodes)} episodes"
        pair = ("best-object", "best-composition")
        if all(n in succ for n in pair):
            p = mann_whitney(succ[pair[0]], succ[pair[1]])["p"]
            title += f"\n{pair[0]} vs {pair[1]}: Mann-Whitney p = {p:.3g}"
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _ranked(rows: pd.DataFrame, limit: int) -> pd.DataFrame:
    rows = rows.sort_values(["successes", "scene"], ascending=[False, True], kind="mergesort")
    if len(rows) > limit:
        rows = rows.iloc[np.unique(np.linspace(0, len(rows) - 1, limit).round().astype(int))]
    return rows


def draw_scenes(
    out: Path, episodes: pd.DataFrame, path: Path, limit: int = MAX_SCENES_PER_AGENT
) -> Path:
    """Initial RGB crops of every agent's scenes ordered by success (best first)."""
    plt = pyplot()
    blocks = []
    for agent in agents_of(episodes):
        rows = _ranked(episodes[episodes["agent"] == agent], limit)
        blocks.append((agent, rows))
    cols = max(1, min(_COLUMNS, max((len(r) for _, r in blocks), default=1)))
    n_rows = sum(max(1, math.ceil(len(r) / cols)) for _, r in blocks)
    fig, axes = plt.subplots(n_rows, cols, figsize=(1.5 * cols, 1.35 * n_rows + 0.3), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    r0 = 0
    for agent, rows in blocks:
        for i, (_, ep) in enumerate(rows.iterrows()):
            ax = axes[r0 + i // cols, i % cols]
            arrays = load_arrays(out, episode_key(ep["agent"], ep["scene"]))
            if arrays is not None and "rgb" in arrays:
                ax.imshow(arrays["rgb"])
            ax.set_title(f"s{int(ep['scene'])}: {int(ep['successes'])}", fontsize=7, pad=2)
        axes[r0, 0].text(
            -0.1,
            0.5,
            agent,
            transform=axes[r0, 0].transAxes,
            rotation=90,
            ha="right",
            va="center",
            fontsize=8,
        )
        r0 += max(1, math.ceil(len(rows) / cols))
    fig.suptitle("Initial scenes per agent, most bricks moved first", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)


def pick_pipeline_episode(episodes: pd.DataFrame, decisions: pd.DataFrame) -> tuple[str, int]:
    """The episode whose first decision ``pipeline.png`` shows.

    Prefers a first decision where best-object and best-composition chose differently (the
    paper's Fig. 6 situation), then any episode; ties by (agent, scene).
    """
    first = decisions[decisions["step"] == 0] if len(decisions) else decisions
    a, b = "cf_best-object_choice", "cf_best-composition_choice"
    if len(first) and a in first.columns and b in first.columns:
        differ = first[first[a].astype(str) != first[b].astype(str)]
        if len(differ):
            row = differ.sort_values(["agent", "scene"]).iloc[0]
            return str(row["agent"]), int(row["scene"])
    row = episodes.sort_values(["agent", "scene"]).iloc[0]
    return str(row["agent"]), int(row["scene"])


def _palette(n: int, seed: int = 7) -> np.ndarray:
    """(n, 3) distinct-looking colours, the same every time."""
    rng = np.random.default_rng(seed)
    return rng.uniform(0.15, 0.95, size=(max(n, 1), 3))


def _paint(labels_per_pixel: np.ndarray, n_labels: int) -> np.ndarray:
    """RGB image of a label image (-1 white), with black label boundaries."""
    colours = _palette(n_labels)
    img = np.ones((*labels_per_pixel.shape, 3))
    inside = labels_per_pixel >= 0
    img[inside] = colours[labels_per_pixel[inside]]
    lab = labels_per_pixel
    edge = np.zeros(lab.shape, dtype=bool)
    edge[:-1] |= lab[:-1] != lab[1:]
    edge[:, :-1] |= lab[:, :-1] != lab[:, 1:]
    edge[1:] |= lab[1:] != lab[:-1]
    edge[:, 1:] |= lab[:, 1:] != lab[:, :-1]
    img[edge & inside] = 0.0
    return img


def segment_centres(segment_map: np.ndarray, n: int) -> np.ndarray:
    """(n, 2) mean pixel (x, y) of every segment in an image (NaN for absent ones)."""
    ys, xs = np.nonzero(segment_map >= 0)
    ids = segment_map[ys, xs]
    count = np.bincount(ids, minlength=n)[:n].astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        cx = np.bincount(ids, weights=xs, minlength=n)[:n] / count
        cy = np.bincount(ids, weights=ys, minlength=n)[:n] / count
    return np.stack([cx, cy], axis=1)


def project(points: np.ndarray, intrinsics: np.ndarray, cam_to_world: np.ndarray) -> np.ndarray:
    """(m, 2) pixel coordinates of (m, 3) table-frame points (OpenCV camera)."""
    world_to_cam = np.linalg.inv(cam_to_world)
    p = (world_to_cam[:3, :3] @ np.asarray(points, dtype=np.float64).T).T + world_to_cam[:3, 3]
    uv = (intrinsics @ p.T).T
    return uv[:, :2] / uv[:, 2:3]


def draw_pipeline(
    out: Path, episodes: pd.DataFrame, decisions: pd.DataFrame, path: Path
) -> Path | None:
    """RGB, patches, three compositions and the chosen grasps of one first decision.

    Returns ``None`` (and draws nothing) if no episode saved its pipeline arrays.
    """
    agent, scene = pick_pipeline_episode(episodes, decisions)
    arrays = load_arrays(out, episode_key(agent, scene))
    if arrays is None or "segment_map" not in arrays:
        return None
    plt = pyplot()
    seg = arrays["segment_map"].astype(np.int64)
    n = int(arrays["chosen"].shape[1])
    comps, weights = arrays["compositions"], arrays["composition_weights"]
    fig, axes = plt.subplots(
        1, 3 + len(comps), figsize=(3.0 * (3 + len(comps)), 3.2), squeeze=False
    )
    axes = axes[0]
    for ax in axes:
        ax.axis("off")
    axes[0].imshow(arrays["rgb"])
    axes[0].set_title(f"RGB ({agent}, scene {scene})", fontsize=8)
    axes[1].imshow(_paint(seg, n))
    centres = segment_centres(seg, n)
    for i, j in arrays["edges"]:
        axes[1].plot(centres[[i, j], 0], centres[[i, j], 1], "-", lw=0.6, color="k", alpha=0.6)
    axes[1].set_title(f"{n} patches, {len(arrays['edges'])} candidate connections", fontsize=8)
    for k, (labels, w) in enumerate(zip(comps, weights, strict=True)):
        per_pixel = np.where(seg >= 0, np.asarray(labels)[np.clip(seg, 0, None)], -1)
        axes[2 + k].imshow(_paint(per_pixel, int(labels.max()) + 1 if len(labels) else 1))
        axes[2 + k].set_title(
            f"composition {k + 1}: weight {w:.3f}, {len(np.unique(labels))} objects", fontsize=8
        )
    ax = axes[2 + len(comps)]
    ax.imshow(arrays["rgb"])
    y0, _, x0, _ = arrays["crop_box"]
    colours = ["tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple"]
    for i, name in enumerate(arrays["agent_names"]):
        c = colours[i % len(colours)]
        mask = np.isin(seg, np.flatnonzero(arrays["chosen"][i]))
        if mask.any():
            ax.contour(mask, levels=[0.5], colors=[c], linewidths=1.0)
        act = arrays["actions"][i]
        if np.all(np.isfinite(act)):
            x, y, z, yaw = act
            d = _FINGER_HALF_SPREAD * np.array([np.cos(yaw), np.sin(yaw), 0.0])
            uv = project(
                np.array([[x, y, z], [x, y, z] - d, [x, y, z] + d]),
                arrays["intrinsics"],
                arrays["cam_to_world"],
            ) - [x0, y0]
            ax.plot(uv[1:, 0], uv[1:, 1], "-", color=c, lw=2)
            ax.plot(uv[0, 0], uv[0, 1], "+", color=c, ms=9, label=str(name))
        else:
            ax.plot([], [], "x", color=c, label=f"{name}: stop")
    ax.legend(fontsize=6, loc="lower right")
    ax.set_title("chosen grasps (outline: chosen object)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def draw_all(out: Path, episodes: pd.DataFrame, decisions: pd.DataFrame) -> list[Path]:
    """Draw every figure of a run into its directory; returns the files written.

    ``scenes.png`` and ``pipeline.png`` need the arrays stored with the episodes: a run
    directory without them (shipped tables only) keeps whatever figures it has.
    """
    out = Path(out)
    written = [draw_boxplot(episodes, out / BOXPLOT_PNG)]
    if not finished_keys(out):
        return written
    written.append(draw_scenes(out, episodes, out / SCENES_PNG))
    if len(decisions):
        pipeline = draw_pipeline(out, episodes, decisions, out / PIPELINE_PNG)
        if pipeline is not None:
            written.append(pipeline)
    return written
