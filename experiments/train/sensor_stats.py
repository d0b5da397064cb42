"""Depth-sensor statistics measured the same way on real Kinect frames and on simulated ones.

``python -m experiments.train.sensor_stats --osd DIR [--scenes 12] [--out stats.json]`` reads the
labelled Kinect v1 frames of the Object Segmentation Database (``DIR/learn``, ``DIR/test``: uint16
``*_depth.png`` in mm and ``*_labels.png``, 0 where depth is missing, 1 for the table and
background, object parts >= 2), renders ``--scenes`` BrickPile-v0 piles with each simulated
sensor, and prints one Markdown table of:

* **plane noise**: the residual standard deviation of local plane fits (1/z linear in the
  pixel coordinates, exact for a plane) on 16 x 16 px blocks of table/background, by range,
  and the residuals' lag-1 correlation along rows;
* **depth step**: the spacing of the distinct depth values, as ``c`` in ``step = c z^2``;
* **edges**: at boundaries between two labels (along rows and columns), by the size of the
  depth step across them, the share with an invalid gap between the two surfaces, and across
  15-60 mm steps the mean number of pixels at intermediate depth (the ramp of smoothing).

In simulation the labels come from ``info["segmentation"]`` (the table and background are 1,
object ``i`` is ``2 + i``).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

_BLOCK = 16
_RANGE_BINS = (0.6, 0.8, 1.0, 1.2, 1.4, 1.6)
_STEP_BINS_MM = (5, 10, 20, 30, 50, 100, 300, 5000)
_RAMP_MM = (15, 60)
# Edge runs: at most this many invalid pixels between the two surfaces, and this many valid
# pixels of each label on either side.
_MAX_GAP = 12
_SIDE = 3


def plane_noise(depth: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(k, 3) rows of (median z m, residual std m, lag-1 correlation) per planar 16 px block.

    Blocks must be wholly valid and labelled 1; blocks with a residual over 6 robust sigmas
    (not a plane) are skipped.
    """
    b = _BLOCK
    uu, vv = np.meshgrid(np.arange(b), np.arange(b))
    a = np.stack([uu.ravel(), vv.ravel(), np.ones(b * b)], axis=1)
    pinv = np.linalg.pinv(a)
    rows = []
    h, w = depth.shape
    for v0 in range(0, h - b + 1, b):
        for u0 in range(0, w - b + 1, b):
            z = depth[v0 : v0 + b, u0 : u0 + b].astype(np.float64)
            if not (np.all(z > 0) and np.all(labels[v0 : v0 + b, u0 : u0 + b] == 1)):
                continue
            fit = 1.0 / (a @ (pinv @ (1.0 / z.ravel())))
            r = z.ravel() - fit
            mad = 1.4826 * np.median(np.abs(r - np.median(r)))
            if np.abs(r).max() > 6.0 * max(mad, 1e-3):
                continue
            grid = r.reshape(b, b)
            rho = np.mean(grid[:, 1:] * grid[:, :-1]) / max(grid.var(), 1e-18)
            rows.append((float(np.median(z)), float(r.std()), float(rho)))
    return np.array(rows).reshape(-1, 3)


def depth_step(depths: list[np.ndarray]) -> float:
    """``c`` of the depth step ``c z^2`` (1/m): spacing of distinct values in mm, 0.6-1.6 m."""
    mm = np.concatenate([np.rint(d[d > 0] * 1000.0).astype(np.int64) for d in depths])
    counts = np.bincount(mm)
    present = np.flatnonzero(counts >= max(20, counts.max() // 2000))
    gaps, mids = np.diff(present), present[:-1]
    keep = (mids >= 600) & (mids < 1600) & (gaps < 20)
    if not keep.any():
        return float("nan")
    z = mids[keep] / 1000.0
    return float(np.median(gaps[keep] / 1000.0 / z**2))


def edge_transitions(depth: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(k, 2) rows of (depth step m, invalid pixels between) at label boundaries."""
    out = []
    for d, lab in ((depth, labels), (depth.T, labels.T)):
        for z, row in zip(d, lab, strict=True):
            valid = np.flatnonzero(z > 0)
            if valid.size < 2:
                continue
            a, b = valid[:-1], valid[1:]
            for i in np.flatnonzero((row[a] != row[b]) & (b - a - 1 <= _MAX_GAP)):
                ua, ub = a[i], b[i]
                if ua - _SIDE + 1 < 0 or ub + _SIDE > z.size:
                    continue
                left, right = z[ua - _SIDE + 1 : ua + 1], z[ub : ub + _SIDE]
                if np.any(left <= 0) or np.any(right <= 0):
                    continue
                if np.any(row[ua - _SIDE + 1 : ua + 1] != row[ua]):
                    continue
                if np.any(row[ub : ub + _SIDE] != row[ub]):
                    continue
                out.append((abs(float(np.median(left) - np.median(right))), ub - ua - 1))
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def edge_ramps(depth: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Pixels at intermediate depth (20-80% of the step) across valid 15-60 mm label steps."""
    lo, hi = _RAMP_MM[0] / 1000.0, _RAMP_MM[1] / 1000.0
    out = []
    for d, lab in ((depth, labels), (depth.T, labels.T)):
        for z, row in zip(d, lab, strict=True):
            for u in np.flatnonzero((row[:-1] != row[1:]) & (z[:-1] > 0) & (z[1:] > 0)):
                if u < 7 or u + 9 > z.size:
                    continue
                seg = z[u - 7 : u + 9]
                if np.any(seg <= 0):
                    continue
                left, right = np.median(seg[:3]), np.median(seg[-3:])
                if not lo <= abs(left - right) < hi:
                    continue
                t = (seg[3:-3] - left) / (right - left)
                out.append(int(np.sum((t > 0.2) & (t < 0.8))))
    return np.array(out, dtype=np.int64)


def summarise(frames: list[tuple[np.ndarray, np.ndarray]]) -> dict[str, object]:
    """Every statistic of the module docstring over ``frames`` of (depth m, labels)."""
    planes = np.concatenate([plane_noise(d, lab) for d, lab in frames])
    edges = np.concatenate([edge_transitions(d, lab) for d, lab in frames])
    ramps = np.concatenate([edge_ramps(d, lab) for d, lab in frames])
    noise = {}
    for lo, hi in zip(_RANGE_BINS[:-1], _RANGE_BINS[1:], strict=True):
        m = (planes[:, 0] >= lo) & (planes[:, 0] < hi)
        if m.sum() >= 5:
            noise[f"{lo:.1f}-{hi:.1f}"] = {
                "blocks": int(m.sum()),
                "sigma_mm": float(np.median(planes[m, 1]) * 1000.0),
            }
    gaps = {}
    for lo, hi in zip((0, *_STEP_BINS_MM[:-1]), _STEP_BINS_MM, strict=True):
        m = (edges[:, 0] * 1000.0 >= lo) & (edges[:, 0] * 1000.0 < hi)
        if m.sum() >= 20:
            gaps[f"{lo}-{hi}"] = {
                "edges": int(m.sum()),
                "gap_share": float(np.mean(edges[m, 1] > 0)),
            }
    return {
        "plane_noise": noise,
        "lag1_correlation": float(np.median(planes[:, 2])) if len(planes) else float("nan"),
        "depth_step_c": depth_step([d for d, _ in frames]),
        "edge_gap": gaps,
        "ramp_px": float(ramps.mean()) if ramps.size else float("nan"),
        "ramp_edges": int(ramps.size),
    }


def real_frames(osd: Path) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(depth m, labels) of every labelled OSD frame under ``osd``."""
    import cv2

    files = sorted(osd.glob("*/*_depth.png"))
    if not files:
        raise ValueError(f"no */*_depth.png frames under {osd}")
    for f in files:
        depth = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        labels = cv2.imread(str(f).replace("_depth.png", "_labels.png"), cv2.IMREAD_UNCHANGED)
        if depth is None or labels is None or depth.dtype != np.uint16:
            raise ValueError(f"{f} or its labels are not uint16 PNG images")
        yield depth.astype(np.float64) / 1000.0, labels.astype(np.int64)


def sim_frames(
    sensor: str, scenes: int, **env_kwargs: object
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(depth m, labels) of ``scenes`` BrickPile-v0 resets (seeds 0..scenes-1) with ``sensor``."""
    from envs import BrickPileEnv

    env = BrickPileEnv(sensor=sensor, **env_kwargs)
    frames = []
    for seed in range(scenes):
        obs, info = env.reset(seed=seed)
        seg = info["segmentation"]
        frames.append((obs["depth"].astype(np.float64), np.where(seg >= 0, seg + 2, 1)))
    env.close()
    return frames


def table(stats: dict[str, dict[str, object]]) -> str:
    """One Markdown table with a column per source."""
    names = list(stats)
    lines = ["| statistic | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]

    def row(label: str, get) -> None:  # noqa: ANN001
        lines.append(f"| {label} | " + " | ".join(get(stats[n]) for n in names) + " |")

    ranges = sorted({k for s in stats.values() for k in s["plane_noise"]})
    for r in ranges:
        row(
            f"plane noise sigma, {r} m (mm)",
            lambda s, r=r: (
                f"{s['plane_noise'][r]['sigma_mm']:.2f}" if r in s["plane_noise"] else "—"
            ),
        )
    row("plane residual lag-1 correlation", lambda s: f"{s['lag1_correlation']:.2f}")
    row("depth step c in c z^2 (1/m)", lambda s: f"{s['depth_step_c']:.5f}")
    steps = sorted(
        {k for s in stats.values() for k in s["edge_gap"]}, key=lambda k: int(k.split("-")[0])
    )
    for k in steps:
        row(
            f"edges with an invalid gap, {k} mm step",
            lambda s, k=k: (
                f"{s['edge_gap'][k]['gap_share']:.2f} ({s['edge_gap'][k]['edges']})"
                if k in s["edge_gap"]
                else "—"
            ),
        )
    row(
        "ramp across 15-60 mm steps (px at 20-80%)",
        lambda s: f"{s['ramp_px']:.2f} ({s['ramp_edges']})",
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--osd", type=Path, required=True, help="folder of the OSD frames")
    parser.add_argument("--scenes", type=int, default=12, help="simulated piles per sensor")
    parser.add_argument("--sensors", default="kinect,nguyen", help="simulated sensors to measure")
    parser.add_argument("--out", type=Path, help="also write the statistics as JSON here")
    args = parser.parse_args(argv)
    stats = {"real (OSD)": summarise(list(real_frames(args.osd)))}
    for name in args.sensors.split(","):
        stats[f"sim {name}"] = summarise(sim_frames(name, args.scenes))
    print(table(stats))
    if args.out is not None:
        args.out.write_text(json.dumps(stats, indent=1))


if __name__ == "__main__":
    main()
