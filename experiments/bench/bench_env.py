"""Benchmark of the BrickPile-v0 environment: reset, one grasp step, sensor render, physics speed.

Run ``python -m experiments.bench.bench_env`` (small default: 5 resets and 5 oracle grasp steps) or
``--full`` (30 of each). Reported, as median and 90th percentile wall seconds:

* ``reset``: pile generation (pour into the box, settle, lift the box, settle) plus the sensor
  render, and the same without the render (``render_sensor=False``);
* ``step``: one whole grasp cycle on the highest graspable brick of a 12-brick pile (oracle
  grasp), including the re-render of the observation;
* sensor render: RGB + depth + labels at 640x480 with the fitted Kinect model (the default
  ``sensor="kinect"``), with the Nguyen et al. ``"nguyen"`` model, without noise, and
  without it but with shadows on (the baseline the sensor's shadows-off setting is measured
  against);
* simulated seconds per wall second: the 12-brick scene with the arm, stepped idle and during
  grasp cycles, against dm_control's own Jaco with 5 Duplo bricks
  (``reassemble_5_bricks_random_order_features``) stepped in the same run.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from envs import BrickPileEnv  # noqa: E402
from envs.oracle import oracle_grasp  # noqa: E402
from envs.sensor import KinectSensor, NguyenSensor  # noqa: E402


def _stats(values: list[float]) -> str:
    arr = np.asarray(values)
    return f"median {np.median(arr):.3f} s, p90 {np.percentile(arr, 90):.3f} s (n={arr.size})"


def bench_reset(n: int) -> dict[str, list[float]]:
    """Wall times of ``reset`` with and without the sensor render."""
    out: dict[str, list[float]] = {"reset": [], "reset_no_render": [], "settle_sim": []}
    for render, key in ((True, "reset"), (False, "reset_no_render")):
        env = BrickPileEnv(render_sensor=render)
        env.reset(seed=10_000)  # warm-up: GL context, numba cache
        for seed in range(n):
            t = time.perf_counter()
            _, info = env.reset(seed=seed)
            out[key].append(time.perf_counter() - t)
            if render:
                out["settle_sim"].append(info["sim_seconds"])
        env.close()
    return out


def bench_step(n: int) -> dict[str, list[float]]:
    """Wall and simulated times of oracle grasp steps on fresh 12-brick piles."""
    env = BrickPileEnv()
    env.reset(seed=10_000)
    walls, sims, moved = [], [], []
    for seed in range(n):
        _, info = env.reset(seed=seed)
        o = info["objects"]
        cands = [i for i in range(len(o["pos"])) if oracle_grasp(o, i)[1] <= 0.04]
        i = max(cands, key=lambda k: o["pos"][k, 2])
        t = time.perf_counter()
        _, reward, _, _, info = env.step(oracle_grasp(o, i)[0])
        walls.append(time.perf_counter() - t)
        sims.append(info["sim_seconds"])
        moved.append(reward)
    env.close()
    return {"step": walls, "step_sim": sims, "success": moved}


def bench_render(n: int) -> dict[str, list[float]]:
    """Sensor capture times (RGB + depth + labels): noisy, clean, and clean with shadows."""
    env = BrickPileEnv()
    env.reset(seed=0)
    scene, data = env.scene, env.data
    renderers = env.renderers  # the env's own renderers (one GL context)
    rng = np.random.default_rng(0)
    cam = scene.spec.camera
    cases = {
        "render_kinect": dict(noise=KinectSensor(), rng=rng),
        "render_noise": dict(noise=NguyenSensor(), rng=rng),
        "render_clean": dict(noise=None, rng=None),
        "render_shadows": dict(noise=None, rng=None, shadows=True),
    }
    out: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(n + 1):
        for key, kwargs in cases.items():
            t = time.perf_counter()
            renderers.sensor(data, cam, (480, 640), **kwargs)
            out[key].append(time.perf_counter() - t)
    env.close()
    return {k: v[1:] for k, v in out.items()}


def bench_physics(seconds: float) -> dict[str, float]:
    """Simulated seconds per wall second: BrickPile idle pile vs dm_control Jaco + 5 Duplo."""
    env = BrickPileEnv(render_sensor=False)
    env.reset(seed=0)
    model, data = env.scene.model, env.data
    n = int(seconds / model.opt.timestep)
    t = time.perf_counter()
    mujoco.mj_step(model, data, nstep=n)
    ours = n * model.opt.timestep / (time.perf_counter() - t)
    env.close()
    from dm_control import manipulation

    dm = manipulation.load("reassemble_5_bricks_random_order_features", seed=0)
    dm.reset()
    physics = dm.physics
    n = int(seconds / physics.model.opt.timestep)
    t = time.perf_counter()
    for _ in range(n):
        physics.step()
    theirs = n * physics.model.opt.timestep / (time.perf_counter() - t)
    return {"brickpile": ours, "dm_control": theirs}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="30 resets and steps instead of 5")
    args = parser.parse_args()
    n = 30 if args.full else 5
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}, "
        f"mujoco {mujoco.__version__}, MUJOCO_GL={os.environ.get('MUJOCO_GL')}"
    )
    resets = bench_reset(n)
    print(f"reset (pile + sensor render): {_stats(resets['reset'])}")
    print(f"reset without render:         {_stats(resets['reset_no_render'])}")
    print(f"  simulated settling time: median {np.median(resets['settle_sim']):.2f} s")
    steps = bench_step(n)
    print(f"step (grasp cycle + render):  {_stats(steps['step'])}")
    sim = np.asarray(steps["step_sim"])
    print(
        f"  simulated per step: median {np.median(sim):.2f} s; "
        f"sim s / wall s in steps: {sim.sum() / np.sum(steps['step']):.1f}; "
        f"oracle successes {int(np.sum(steps['success']))}/{n}"
    )
    renders = bench_render(n)
    print(f"sensor render, kinect model:  {_stats(renders['render_kinect'])}")
    print(f"sensor render, nguyen model:  {_stats(renders['render_noise'])}")
    print(f"sensor render, clean:         {_stats(renders['render_clean'])}")
    ratio = np.median(renders["render_shadows"]) / np.median(renders["render_clean"])
    print(
        f"sensor render, shadows on:    {_stats(renders['render_shadows'])} "
        f"(baseline; shadows off is {ratio:.1f}x faster)"
    )
    phys = bench_physics(2.0 if not args.full else 5.0)
    print(
        f"physics, sim s / wall s: brickpile 12 bricks + Jaco {phys['brickpile']:.1f}, "
        f"dm_control Jaco + 5 Duplo {phys['dm_control']:.1f}, "
        f"ratio {phys['brickpile'] / phys['dm_control']:.1f}x"
    )


if __name__ == "__main__":
    main()
