"""The comparison's figures, drawn from a run directory's saved files only (matplotlib, Agg).

- ``boxplot.png``: successes per episode for every agent (the paper's Fig. 5).
- ``scenes.png``: every scene's initial pile once (all agents play the same pile), ordered from
  most to fewest bricks moved, with the bricks each agent moved (Fig. 4).
- ``pipeline.png``: one decision, image to grasp: the RGB crop, the patches with their
  candidate connections, the three heaviest sampled compositions, and the object and grasp
  every agent chose (Figs. 1 and 6). Every figure is explained in ``experiments/README.md``.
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

MAX_SCENES = 30
"""``scenes.png`` shows at most this many scenes, spread evenly over the ranking."""

_COLUMNS = 6
_THUMB_INCHES = 2.4
"""Thumbnail size in ``scenes.png`` (at 100 dpi: 240 px, about 3 px per cm of table)."""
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


def scene_order(episodes: pd.DataFrame, limit: int) -> pd.DataFrame:
    """Bricks moved per scene (rows) and agent (columns), most moved on average first.

    At most ``limit`` scenes, spread evenly over the ranking; ties by scene index.
    """
    table = episodes.pivot_table(index="scene", columns="agent", values="successes")
    table = table.reindex(columns=agents_of(episodes))
    mean = table.mean(axis=1)
    order = sorted(table.index, key=lambda s: (-mean[s], s))
    if len(order) > limit:
        picks = np.unique(np.linspace(0, len(order) - 1, limit).round().astype(int))
        order = [order[k] for k in picks]
    return table.loc[order]


def _scene_crop(out: Path, scene: int, agents: list[str]) -> np.ndarray | None:
    """The initial RGB crop of a scene from whichever agent's episode stored it."""
    for agent in agents:
        arrays = load_arrays(out, episode_key(agent, scene))
        if arrays is not None and "rgb" in arrays:
            return arrays["rgb"]
    return None


def draw_scenes(out: Path, episodes: pd.DataFrame, path: Path, limit: int = MAX_SCENES) -> Path:
    """Every scene's initial pile once (all agents play the same one), with each agent's result."""
    plt = pyplot()
    table = scene_order(episodes, limit)
    names = list(table.columns)
    cols = max(1, min(_COLUMNS, len(table)))
    n_rows = max(1, math.ceil(len(table) / cols))
    fig, axes = plt.subplots(
        n_rows,
        cols,
        figsize=(_THUMB_INCHES * cols, (_THUMB_INCHES + 0.35) * n_rows + 0.9),
        squeeze=False,
    )
    for ax in axes.ravel():
        ax.axis("off")
    for k, (scene, moved) in enumerate(table.iterrows()):
        ax = axes[k // cols, k % cols]
        crop = _scene_crop(out, int(scene), names)
        if crop is not None:
            ax.imshow(crop)
        counts = " / ".join("–" if np.isnan(v) else str(int(v)) for v in moved)
        ax.set_title(f"scene {int(scene)}: {counts}", fontsize=9, pad=3)
    fig.suptitle(
        "Initial piles, most bricks moved first (every agent plays the same pile: a paired "
        "design)\nunder each pile, bricks moved by: " + " / ".join(names),
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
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


_AGENT_STYLES = (
    ("tab:red", "o", "-"),
    ("tab:blue", "s", "--"),
    ("tab:green", "^", "-."),
    ("tab:orange", "D", ":"),
    ("tab:purple", "v", "-"),
    ("tab:brown", "P", "--"),
)
"""Colour, marker and line style per agent in ``pipeline.png``; markers grow with the index,
so grasps at the same place show as concentric shapes."""


def _grasp_pixels(arrays: dict[str, np.ndarray], action: np.ndarray) -> np.ndarray:
    """(3, 2) crop pixels of a grasp's centre and its two finger-closing ends."""
    x, y, z, yaw = action[:4]
    d = _FINGER_HALF_SPREAD * np.array([np.cos(yaw), np.sin(yaw), 0.0])
    centre = np.array([x, y, z])
    uv = project(
        np.array([centre, centre - d, centre + d]), arrays["intrinsics"], arrays["cam_to_world"]
    )
    y0, _, x0, _ = arrays["crop_box"]
    return uv - [x0, y0]


def draw_pipeline(
    out: Path, episodes: pd.DataFrame, decisions: pd.DataFrame, path: Path
) -> Path | None:
    """One decision from image to grasp: RGB, patches, three compositions, the chosen grasps.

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
    fig, grid = plt.subplots(2, 3, figsize=(12.0, 8.6), squeeze=False)
    axes = grid.ravel()
    for ax in axes:
        ax.axis("off")
    axes[0].imshow(arrays["rgb"])
    axes[0].set_title("1. camera image (RGB crop)", fontsize=10)
    axes[1].imshow(_paint(seg, n))
    centres = segment_centres(seg, n)
    for i, j in arrays["edges"]:
        axes[1].plot(centres[[i, j], 0], centres[[i, j], 1], "-", lw=0.8, color="k", alpha=0.6)
    axes[1].set_title(
        f"2. {n} surface patches, {len(arrays['edges'])} candidate connections", fontsize=10
    )
    for k in range(3):
        ax = axes[2 + k]
        if k >= len(comps):
            continue
        labels, w = comps[k], weights[k]
        per_pixel = np.where(seg >= 0, np.asarray(labels)[np.clip(seg, 0, None)], -1)
        ax.imshow(_paint(per_pixel, int(labels.max()) + 1 if len(labels) else 1))
        ax.set_title(
            f"3.{k + 1} composition {k + 1}: weight {w:.3f}, {len(np.unique(labels))} objects",
            fontsize=10,
        )
    ax = axes[5]
    ax.imshow(arrays["rgb"])
    handles = []
    for i, name in enumerate(arrays["agent_names"]):
        colour, marker, style = _AGENT_STYLES[i % len(_AGENT_STYLES)]
        mask = np.isin(seg, np.flatnonzero(arrays["chosen"][i]))
        if mask.any():
            ax.contour(mask, levels=[0.5], colors=[colour], linewidths=1.5, linestyles=[style])
        act = arrays["actions"][i]
        if np.all(np.isfinite(act[:4])):
            uv = _grasp_pixels(arrays, act)
            ax.plot(uv[1:, 0], uv[1:, 1], style, color=colour, lw=2)
            (h,) = ax.plot(
                uv[0, 0],
                uv[0, 1],
                marker,
                ms=7 + 3 * i,
                mfc="none",
                mew=2,
                color=colour,
                ls=style,
                label=str(name),
            )
        else:
            (h,) = ax.plot([], [], "x", color=colour, ms=9, label=f"{name}: stops")
        handles.append(h)
    ax.set_title(
        "4. the agents' choices: outline = object,\nmarker = grasp centre, line = fingers' closing",
        fontsize=10,
    )
    fig.legend(handles=handles, loc="lower center", ncol=min(4, len(handles)), fontsize=10)
    fig.suptitle(
        f"Scene {scene}, first decision (step 0) of {agent}'s episode: all agents decide on "
        "the same belief",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0.04 + 0.03 * math.ceil(len(handles) / 4), 1, 0.96))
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
