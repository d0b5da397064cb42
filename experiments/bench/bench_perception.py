"""Time per 640x480 frame of each perception stage on simulated brick piles.

Stages: cloud (validation, back-projection, table cut, crop, normals), patches (region
growing, reassignment, plane fits), features (touching pairs, groups, pair features),
classifier (both SVMs on all scored pairs) and graph assembly. The baseline, measured in the
same run, is a plain vectorised-NumPy back-projection of the full frame (what the cloud stage
replaces)::

    python -m experiments.bench.bench_perception            # 5 scenes x 5 repeats
    python -m experiments.bench.bench_perception --full     # 30 scenes x 10 repeats
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from functools import partial

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from experiments.evaluate.perception import brick_frames  # noqa: E402
from perception import load_default_model, segment  # noqa: E402
from perception.cloud import build_cloud  # noqa: E402
from perception.config import DEFAULT_CONFIG  # noqa: E402
from perception.features import pair_features  # noqa: E402
from perception.patches import grow_patches  # noqa: E402
from perception.pipeline import Frame, pair_probabilities  # noqa: E402


def _numpy_backproject(depth: np.ndarray, camera: dict) -> np.ndarray:
    k, t = np.asarray(camera["intrinsics"]), np.asarray(camera["cam_to_world"])
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(k).T
    pts = rays * depth[..., None]
    out = pts @ t[:3, :3].T + t[:3, 3]
    out[depth == 0] = np.nan
    return out.astype(np.float32)


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best * 1e3, out


def run(scenes: int, repeats: int, first_seed: int) -> dict[str, float]:
    model = load_default_model()
    rows = []
    frames = list(brick_frames(range(first_seed, first_seed + scenes)))
    segment(*frames[0][:2], frames[0][3], model)  # compile / warm up
    for rgb, depth, _, cam in frames:
        t_base, _ = _best(partial(_numpy_backproject, depth, cam), repeats)
        t_cloud, cloud = _best(partial(build_cloud, rgb, depth, cam), repeats)
        t_patch, patches = _best(partial(grow_patches, cloud), repeats)
        t_feat, feats = _best(partial(pair_features, cloud, patches), repeats)
        frame = Frame(depth.shape, cloud, patches, feats)
        t_clf, _ = _best(partial(pair_probabilities, frame, model, DEFAULT_CONFIG), repeats)
        t_all, graph = _best(partial(segment, rgb, depth, cam, model), repeats)
        v0, v1, u0, u1 = cloud.box
        rows.append(
            [
                t_base,
                t_cloud,
                t_patch,
                t_feat,
                t_clf,
                t_all,
                graph.n_segments,
                len(graph.edges),
                (v1 - v0) * (u1 - u0),
            ]
        )
    r = np.median(np.array(rows), axis=0)
    return dict(
        zip(
            [
                "numpy_backproject_ms",
                "cloud_ms",
                "patches_ms",
                "features_ms",
                "classifier_ms",
                "segment_total_ms",
                "segments",
                "edges",
                "crop_px",
            ],
            r.tolist(),
            strict=True,
        )
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="30 scenes x 10 repeats")
    parser.add_argument("--first-seed", type=int, default=200_000)
    args = parser.parse_args(argv)
    scenes, repeats = (30, 10) if args.full else (5, 5)
    res = run(scenes, repeats, args.first_seed)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}"
    )
    print(
        f"scenes {scenes} (seeds {args.first_seed}..{args.first_seed + scenes - 1}), "
        f"best of {repeats} per stage, median over scenes"
    )
    for key, value in res.items():
        print(f"  {key:22s} {value:9.2f}")
    print(f"  total / 50 ms budget   {res['segment_total_ms'] / 50:9.2f}")
    print(f"  cloud / numpy backproj {res['cloud_ms'] / res['numpy_backproject_ms']:9.2f}")


if __name__ == "__main__":
    main()
