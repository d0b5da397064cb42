"""Benchmark of the fitted Kinect depth model (``envs.sensor.kinect_depth``) against its first,
whole-image NumPy/SciPy version (:mod:`experiments.bench.sensor_reference`, the naive
reference the tests check it against bit for bit).

Run ``python -m experiments.bench.bench_sensor [--frames 6] [--repeats 10]``. Clean depth frames
of ``--frames`` BrickPile-v0 scenes (half "pile", half "bin", 480 x 640) are put through both
versions alternately, ``--repeats`` times each; reported per version: median and minimum wall
milliseconds per frame, and the same in CPU time of the calling thread (what is left when other
processes take the cores), their ratios, and whether the outputs are identical. Then whole
sensor captures (RGB, depth, labels and both noise models, ``Renderers.sensor``) with the fitted
model, the reference inside the same capture, and no noise.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from envs import BrickPileEnv  # noqa: E402
from envs.sensor import KinectSensor, kinect_depth  # noqa: E402
from experiments.bench.sensor_reference import kinect_depth as reference  # noqa: E402


def clean_frames(n: int) -> tuple[list[np.ndarray], float]:
    """Clean depth of ``n`` scenes (seeds 0.., alternately pile and bin) and the focal length."""
    frames, fx = [], 0.0
    for layout in ("pile", "bin"):
        env = BrickPileEnv(sensor="ideal", layout=layout)
        for seed in range((n + (layout == "pile")) // 2):
            obs, info = env.reset(seed=seed)
            frames.append(obs["depth"])
            fx = float(info["camera"]["intrinsics"][0, 0])
        env.close()
    return frames, fx


def _time(fn: Callable[[], Any]) -> tuple[float, float, Any]:
    wall, cpu = time.perf_counter(), time.thread_time()
    out = fn()
    return time.perf_counter() - wall, time.thread_time() - cpu, out


def bench_model(frames: list[np.ndarray], fx: float, repeats: int) -> dict[str, Any]:
    """Per-frame wall and CPU seconds of both versions, measured alternately; identical?"""
    params, rng_range = KinectSensor(), (0.5, 4.0)
    versions = {"numba": kinect_depth, "reference": reference}
    times: dict[str, dict[str, list[float]]] = {k: {"wall": [], "cpu": []} for k in versions}
    identical = True
    for fn in versions.values():  # warm-up: numba compilation or cache load
        fn(frames[0], fx, rng_range, params, np.random.default_rng(0))
    for rep in range(repeats):
        for i, depth in enumerate(frames):
            outs = []
            for name, fn in versions.items():
                rng = np.random.default_rng(1000 * rep + i)
                wall, cpu, out = _time(lambda f=fn, d=depth, r=rng: f(d, fx, rng_range, params, r))
                times[name]["wall"].append(wall)
                times[name]["cpu"].append(cpu)
                outs.append(out)
            identical &= bool(np.array_equal(outs[0], outs[1]))
    return {"times": times, "identical": identical}


def bench_capture(repeats: int) -> dict[str, list[float]]:
    """Wall seconds of whole sensor captures at 480 x 640: fitted model, reference, clean."""

    class _Reference(KinectSensor):
        def depth(self, depth, fx, depth_range, rng):  # type: ignore[no-untyped-def]
            return reference(depth, fx, depth_range, self, rng)

    env = BrickPileEnv()
    env.reset(seed=0)
    cam, data, renderers = env.scene.spec.camera, env.data, env.renderers
    cases = {"numba": KinectSensor(), "reference": _Reference(), "clean": None}
    out: dict[str, list[float]] = {k: [] for k in cases}
    for rep in range(repeats + 1):
        for key, model in cases.items():
            rng = np.random.default_rng(rep)
            wall, _, _ = _time(lambda m=model, r=rng: renderers.sensor(data, cam, (480, 640), m, r))
            if rep:  # the first round warms the GL context and the kernels
                out[key].append(wall)
    env.close()
    return out


def _ms(values: list[float]) -> str:
    arr = 1e3 * np.asarray(values)
    return f"median {np.median(arr):6.1f} ms, min {arr.min():6.1f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=6, help="scenes (half pile, half bin)")
    parser.add_argument("--repeats", type=int, default=10, help="passes over the frames")
    args = parser.parse_args()
    if args.frames < 1 or args.repeats < 1:
        parser.error("--frames and --repeats must be at least 1")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}, "
        f"load average {load:.1f}"
    )
    frames, fx = clean_frames(args.frames)
    result = bench_model(frames, fx, args.repeats)
    t = result["times"]
    n = len(t["numba"]["wall"])
    print(f"Kinect depth model, 480 x 640, {n} frames per version, measured alternately:")
    for name in ("numba", "reference"):
        print(f"  {name:9s} wall {_ms(t[name]['wall'])}; CPU {_ms(t[name]['cpu'])}")
    for clock in ("wall", "cpu"):
        ratio = np.median(t["reference"][clock]) / np.median(t["numba"][clock])
        print(f"  reference / numba, median {clock}: {ratio:.2f}x")
    print(f"  outputs identical: {result['identical']}")
    captures = bench_capture(args.repeats)
    print("whole sensor capture (RGB + depth + labels + noise), 480 x 640:")
    for name in ("numba", "reference", "clean"):
        print(f"  {name:9s} {_ms(captures[name])}")


if __name__ == "__main__":
    main()
