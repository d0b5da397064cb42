"""Steps per second of ``BrickPile-v0`` and of ``DecisionEnv``, per ``physics`` mode.

    python -m experiments.bench.bench_steps                        # full and sleep, 4 episodes
    python -m experiments.bench.bench_steps --physics full,fast,sleep --episodes 8

In one process, for each mode in turn (same seeds, back to back):

* raw ``BrickPile-v0`` at ``image_size=(60, 80)`` (12 bricks, 6 moves): every step an oracle
  grasp on the highest graspable brick of the ground truth (``envs.oracle.oracle_grasp``, as
  ``bench_env``), so each step runs a real grasp cycle; steps per second over the steps alone
  and with the resets counted;
* ``agents.DecisionEnv`` (the RL baseline's environment: 480 x 640 frames, a belief per step at
  the paper's sampler settings) stepped with action 0, the top row by expected utility;
* with ``--vec N``: the same ``DecisionEnv`` in N ``SubprocVecEnv`` workers (``forkserver``, one
  thread each, as ``experiments.train.baseline --n-envs N`` steps it), transitions per second
  over ``--episodes`` x 6 vector steps after one warm-up episode (automatic resets included).

Printed as a Markdown table with each mode's ratio to the first mode's steps per second.
Numba kernels and GL contexts are warmed up on one episode first.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Sequence

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import envs  # noqa: E402, F401  (registers BrickPile-v0)
from envs.conditions import physics_modes  # noqa: E402
from envs.oracle import oracle_grasp  # noqa: E402

RAW_IMAGE_SIZE = (60, 80)  # the raw-environment target is stated at this size
_WARMUP_SEED = 10_000
_HEIGHT_TOL = 0.04  # oracle_grasp's distance bound for a graspable brick, as bench_env


def _oracle_action(env: gym.Env) -> np.ndarray | None:
    objects = env.unwrapped.ground_truth()
    cands = [
        i
        for i in range(len(objects["pos"]))
        if objects["on_table"][i] and oracle_grasp(objects, i)[1] <= _HEIGHT_TOL
    ]
    if not cands:
        return None
    i = max(cands, key=lambda k: objects["pos"][k, 2])
    # A full 5-entry action inside env.action_space: the grasp and the env's own pre-close angle
    # (what a 4-entry action gets).
    preclose = env.unwrapped.config["preclose"]
    return np.append(oracle_grasp(objects, i)[0], preclose).astype(np.float64)


def _play(env: gym.Env, seeds: Sequence[int], choose) -> dict[str, float]:  # noqa: ANN001
    """Episodes of ``env`` on a warm-up seed, then ``seeds``, stepping ``choose(env)`` (None
    ends the episode): steps, seconds of steps and of resets, the warm-up left out."""
    steps, t_steps, t_resets = 0, 0.0, 0.0
    for k, seed in enumerate([_WARMUP_SEED, *seeds]):
        t = time.perf_counter()
        env.reset(seed=seed)
        if k:
            t_resets += time.perf_counter() - t
        done = False
        while not done:
            action = choose(env)
            if action is None:
                break
            t = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            if k:
                t_steps += time.perf_counter() - t
                steps += 1
            done = terminated or truncated
    env.close()
    return {"steps": steps, "step_s": t_steps, "reset_s": t_resets}


def raw_steps(physics: str, seeds: Sequence[int]) -> dict[str, float]:
    """Raw env, oracle grasps (each checked to lie in ``env.action_space``)."""
    env = gym.make("BrickPile-v0", image_size=RAW_IMAGE_SIZE, physics=physics, max_moves=6)

    def choose(env: gym.Env) -> np.ndarray | None:
        action = _oracle_action(env)
        assert action is None or env.action_space.contains(action), action
        return action

    return _play(env, seeds, choose)


def decision_steps(physics: str, seeds: Sequence[int]) -> dict[str, float]:
    """DecisionEnv with the top-EU row (action 0)."""
    from agents.learned import DecisionEnv

    return _play(DecisionEnv(env_kwargs={"physics": physics, "max_moves": 6}), seeds, lambda _: 0)


def vec_decision_steps(physics: str, n_envs: int, vector_steps: int) -> dict[str, float]:
    """DecisionEnv in ``n_envs`` SubprocVecEnv workers: transitions and their seconds."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from agents.learned import DecisionEnv
    from experiments.runner import worker_threads

    with worker_threads():  # read by the workers as they start
        venv = make_vec_env(
            DecisionEnv,
            n_envs=n_envs,
            seed=0,
            env_kwargs={"env_kwargs": {"physics": physics, "max_moves": 6}},
            vec_env_cls=SubprocVecEnv,
            vec_env_kwargs={"start_method": "forkserver"},
        )
    actions = np.zeros(n_envs, dtype=np.int64)
    venv.reset()
    for _ in range(6):  # warm-up: an episode's worth of steps in every worker
        venv.step(actions)
    t = time.perf_counter()
    for _ in range(vector_steps):
        venv.step(actions)
    seconds = time.perf_counter() - t
    venv.close()
    return {"steps": n_envs * vector_steps, "step_s": seconds, "reset_s": 0.0}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--physics", default="full,sleep", help="modes, comma-separated")
    parser.add_argument("--episodes", type=int, default=4, help="episodes per mode and env")
    parser.add_argument("--no-decision-env", action="store_true", help="raw env only")
    parser.add_argument("--vec", type=int, default=0, help="also DecisionEnv in N workers")
    args = parser.parse_args(argv)
    try:
        modes = physics_modes(args.physics)
    except ValueError as err:
        parser.error(str(err))
    if args.episodes < 1:
        parser.error(f"--episodes={args.episodes} must be at least 1")
    if args.vec < 0 or args.vec == 1:
        parser.error(f"--vec={args.vec}: give 2 or more workers (or leave it out)")
    seeds = list(range(args.episodes))
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, load {os.getloadavg()[0]:.1f}; {args.episodes} episodes "
        "of <= 6 moves per mode and env"
    )
    print("| env | physics | steps | steps/s (steps only) | steps/s (with resets) | vs first |")
    print("|---|---|---:|---:|---:|---:|")
    benches = [("BrickPile-v0 60x80, oracle grasps", raw_steps)]
    if not args.no_decision_env:
        benches.append(("DecisionEnv, top row", decision_steps))
    if args.vec:
        benches.append(
            (
                f"DecisionEnv x {args.vec} SubprocVecEnv workers (with resets)",
                lambda mode, seeds: vec_decision_steps(mode, args.vec, 6 * len(seeds)),
            )
        )
    for label, bench in benches:
        first = None
        for mode in modes:
            r = bench(mode, seeds)
            rate = r["steps"] / max(r["step_s"], 1e-12)
            first = first or rate
            print(
                f"| {label} | {mode} | {r['steps']} | {rate:.2f} "
                f"| {r['steps'] / max(r['step_s'] + r['reset_s'], 1e-12):.2f} "
                f"| {rate / first:.2f}x |",
                flush=True,
            )
    print(f"load at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
