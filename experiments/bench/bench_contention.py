"""What two workers contend for: each stage of an episode alone, then beside a twin.

    python -m experiments.bench.bench_contention                  # every stage, 6 reps, 2 rounds
    python -m experiments.bench.bench_contention --stages physics,belief --reps 10

A stage is one unit of an episode's work, run in a spawned worker with the thread limits
``compare --jobs 2`` gives its workers (:func:`experiments.runner.worker_threads`):

* ``mj_step``: 2 simulated s of the settled 12-brick pile with the parked arm, ``mj_step`` only;
* ``grasp``: one whole grasp cycle (an oracle grasp on the highest graspable brick; the env made
  with ``render_sensor=False``, so the step is physics, IK and control alone);
* ``render``: one 480 x 640 sensor capture (RGB + depth + labels, the fitted Kinect noise);
* ``belief``: ``build_belief`` on a stored observation (perception, the sampler at the paper's
  settings, planning).

Worker 0 runs the same inputs (seeds ``0 .. reps - 1``) alone and beside worker 1 (seeds of its
own), started together at a barrier; rounds alternate alone / together. Printed per stage: the
median wall and CPU seconds per unit of worker 0 alone and together, and the median of the
per-unit ratios together / alone (paired by seed). A CPU ratio near 1 says the two cores do not
slow each other's work; above 1, the same instructions cost more CPU time beside a twin
(shared cache, memory bandwidth or the hypervisor). The machine's steal time over each phase
(``/proc/stat``) is printed as well.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import pickle
import platform
import time
from collections.abc import Callable, Sequence

import numpy as np

STAGES = ("mj_step", "grasp", "render", "belief")
_TWIN_SEED = 1000  # worker 1's seeds start here: other piles, the same kind of work
_WARMUP_SEED = 10_000


def _steal() -> float:
    """Seconds of CPU time the hypervisor has taken from this VM since boot (0 if unknown)."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def _units(stage: str, seeds: Sequence[int]) -> list[Callable[[], None]]:
    """Prepared units of ``stage`` for ``seeds``: each call does the timed work once."""
    from envs import BrickPileEnv

    if stage in ("mj_step", "grasp"):
        import mujoco

        from envs.oracle import oracle_grasp

        env = BrickPileEnv(render_sensor=False)
        out: list[Callable[[], None]] = []
        for seed in seeds:

            def unit(seed: int = seed) -> None:
                # The reset (untimed) happens in _prepare through this closure's first part.
                if stage == "mj_step":
                    n = int(2.0 / env.scene.model.opt.timestep)
                    mujoco.mj_step(env.scene.model, env.data, nstep=n)
                else:
                    o = env.ground_truth()
                    cands = [i for i in range(len(o["pos"])) if oracle_grasp(o, i)[1] <= 0.04]
                    i = max(cands, key=lambda k: o["pos"][k, 2])
                    env.step(oracle_grasp(o, i)[0])

            unit.reset = lambda seed=seed: env.reset(seed=seed)  # type: ignore[attr-defined]
            out.append(unit)
        return out
    env = BrickPileEnv()
    if stage == "render":
        from envs.sensor import KinectSensor

        rng = np.random.default_rng(0)
        cam = env.scene.spec.camera
        out = []
        for seed in seeds:

            def unit() -> None:
                env.renderers.sensor(env.data, cam, (480, 640), noise=KinectSensor(), rng=rng)

            unit.reset = lambda seed=seed: env.reset(seed=seed)  # type: ignore[attr-defined]
            out.append(unit)
        return out
    if stage == "belief":
        from agents import build_belief

        frames = [pickle.dumps(env.reset(seed=seed)) for seed in seeds]
        out = []
        for frame in frames:

            def unit(frame: bytes = frame) -> None:
                obs, info = pickle.loads(frame)
                build_belief(obs, info, seed=0)

            unit.reset = lambda: None  # type: ignore[attr-defined]
            out.append(unit)
        return out
    raise ValueError(f"unknown stage {stage!r}; expected one of {', '.join(STAGES)}")


def _worker(index: int, stage: str, seeds: list[int], barrier, queue) -> None:  # noqa: ANN001
    units = _units(stage, [_WARMUP_SEED, *seeds])
    units[0].reset()
    units[0]()  # warm-up: numba cache, GL context, tables
    rows = []
    barrier.wait()
    for unit in units[1:]:
        unit.reset()
        wall, cpu = time.perf_counter(), time.process_time()
        unit()
        rows.append((time.perf_counter() - wall, time.process_time() - cpu))
    queue.put((index, rows))


def _phase(stage: str, reps: int, together: bool) -> tuple[np.ndarray, float]:
    """(reps, 2) wall and CPU seconds per unit of worker 0; steal seconds over the phase."""
    from experiments.runner import worker_threads

    ctx = multiprocessing.get_context("spawn")
    n = 2 if together else 1
    barrier, queue = ctx.Barrier(n), ctx.Queue()
    seeds = [list(range(reps)), list(range(_TWIN_SEED, _TWIN_SEED + reps))]
    procs = [
        ctx.Process(target=_worker, args=(k, stage, seeds[k], barrier, queue)) for k in range(n)
    ]
    steal = _steal()
    with worker_threads():  # spawned children read the limits as they start
        for p in procs:
            p.start()
    results = dict(queue.get() for _ in procs)
    for p in procs:
        p.join()
        if p.exitcode != 0:
            raise RuntimeError(f"a {stage} worker exited with {p.exitcode}")
    steal = _steal() - steal
    return np.asarray(results[0]), steal


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stages", default=",".join(STAGES))
    parser.add_argument("--reps", type=int, default=6)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args(argv)
    stages = [s.strip() for s in args.stages.split(",") if s.strip()]
    unknown = [s for s in stages if s not in STAGES]
    if unknown:
        parser.error(f"unknown stage(s) {unknown}; expected some of {', '.join(STAGES)}")
    if args.reps < 1 or args.rounds < 1:
        parser.error("--reps and --rounds must be at least 1")
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cpus, load "
        f"{os.getloadavg()[0]:.1f}; {args.reps} units x {args.rounds} rounds per phase"
    )
    print(
        "| stage | wall alone | wall together | CPU alone | CPU together | wall ratio "
        "| CPU ratio | steal s alone / together |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for stage in stages:
        alone, together, steal = [], [], [0.0, 0.0]
        for _ in range(args.rounds):
            for k, flag in enumerate((False, True)):
                rows, s = _phase(stage, args.reps, flag)
                (together if flag else alone).append(rows)
                steal[k] += s
        a, t = np.concatenate(alone), np.concatenate(together)
        ratio = np.median(t / a, axis=0)
        print(
            f"| {stage} | {np.median(a[:, 0]):.3f} s | {np.median(t[:, 0]):.3f} s "
            f"| {np.median(a[:, 1]):.3f} s | {np.median(t[:, 1]):.3f} s "
            f"| {ratio[0]:.3f}x | {ratio[1]:.3f}x | {steal[0]:.1f} / {steal[1]:.1f} |",
            flush=True,
        )
    print(f"load at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
