"""BrickPile-v1's push: ``physics="sleep"`` against ``"full"``, and a push cycle's cost against a
grasp cycle's under the same physics mode.

Run ``python -m experiments.bench.bench_physics --push [--piles 20] [--pushes 4] [--name
push-check] [--no-perturbed] [--out push.json]`` (``bench_physics`` hands ``--push`` runs to this
module).

Fresh 12-brick piles (seeds derived from ``--name``, disjoint from every shipped result), no
sensor render. On each pile ``--pushes`` pushes are made along the full simulation: each pushes
a brick chosen at random (a generator seeded by the pile's seed) through its centre, from 6 cm
before it along a random direction, at its centre's height less 4 mm (at least 4 mm above the
table), 4-10 cm long. At each decision the ``sleep`` environment (and a ``perturbed`` full one,
every arm joint moved by a random 1e-9 rad: how often the full simulation agrees with *itself*,
the floor an approximation is measured against, as in ``bench_physics``) is restored to the full
one's state (``snapshot`` / ``restore``, bit-identical) and steps the same float64 push. Then,
from that same state again, each of ``full`` and ``sleep`` steps the oracle grasp of the
highest brick (``envs.oracle.oracle_grasp``), and is restored: the grasp cycles cost the same
piles in the same states as the pushes. Within a decision the modes' order alternates.

Reported: outcome agreement with ``full`` (95% Wilson), agreement of the set of bricks each
moved (``info["pushed"]``), the largest difference of a brick's displacement between the
modes (median and 90th percentile over pushes), and wall seconds per push and grasp cycle per
mode (medians, totals, and the ratios push / grasp and full / sleep of totals).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from brickpile.interface import grasp_v1, push_v1  # noqa: E402
from envs import BrickPileV1Env  # noqa: E402
from envs.oracle import oracle_grasp  # noqa: E402
from experiments.analysis.statistics import wilson_interval  # noqa: E402
from experiments.bench import PERTURB_RAD  # noqa: E402
from experiments.protocol import name_seed  # noqa: E402

MODES = ("full", "sleep", "perturbed")
# The push of a chosen brick: start this far before its centre, length range (m).
_BACK = 0.06
_LENGTH = (0.04, 0.10)


def _wilson(k: int, n: int) -> list[float] | None:
    ci = wilson_interval(k, n, digits=4)
    return None if ci is None else list(ci)


def choose_push(objects: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """A push through the centre of a random brick in play (module docstring)."""
    i = int(rng.choice(np.flatnonzero(objects["on_table"])))
    yaw = float(rng.uniform(-np.pi, np.pi))
    length = float(rng.uniform(*_LENGTH))
    centre = objects["pos"][i]
    x, y = np.clip(centre[:2] - _BACK * np.array([np.cos(yaw), np.sin(yaw)]), -0.3, 0.3)
    z = max(0.004, float(centre[2]) - 0.004)
    return push_v1(x, y, z, yaw, length)


def _timed(env: BrickPileV1Env, action: np.ndarray) -> tuple[tuple, float]:
    t0 = time.perf_counter()
    out = env.step(action)
    return out, time.perf_counter() - t0


def pile(envs: dict[str, BrickPileV1Env], seed: int, pushes: int, flip: bool) -> list[dict]:
    """``pushes`` decisions on the pile of ``seed`` along the full simulation; one record each."""
    full = envs["full"]
    modes = tuple(m for m in MODES if m in envs)
    _, info = full.reset(seed=seed)
    for mode in modes[1:]:
        envs[mode].reset(seed=seed)
    rng = np.random.default_rng(seed)
    records = []
    for _ in range(pushes):
        objects = info["objects"]
        if not objects["on_table"].any():
            break
        push = choose_push(objects, rng)
        highest = int(np.argmax(np.where(objects["on_table"], objects["pos"][:, 2], -1)))
        grasp = grasp_v1(oracle_grasp(objects, highest)[0])
        snap = full.snapshot()
        order = ("sleep", "full") if flip else ("full", "sleep")
        flip = not flip
        grasp_s: dict[str, float] = {}
        grasp_outcome: dict[str, str] = {}
        for mode in order:
            envs[mode].restore(snap)
            out, wall = _timed(envs[mode], grasp)
            grasp_s[mode], grasp_outcome[mode] = wall, str(out[4]["outcome"])
        for mode in modes:
            envs[mode].restore(snap)
        if "perturbed" in envs:
            other = envs["perturbed"]
            other.data.qpos[other.scene.arm_qpos] += PERTURB_RAD * rng.standard_normal(6)
            mujoco.mj_forward(other.scene.model, other.data)
        step = {m: _timed(envs[m], push) for m in (*order, *modes[2:])}
        infos = {m: step[m][0][4] for m in modes}
        disp = {m: infos[m]["displacement"] for m in modes}
        records.append(
            {
                "seed": seed,
                "action": push.tolist(),
                "outcome": {m: str(infos[m]["outcome"]) for m in modes},
                "pushed": {m: list(infos[m]["pushed"]) for m in modes},
                "disp_diff_m": {
                    m: float(np.linalg.norm(disp[m] - disp["full"], axis=1).max())
                    for m in modes[1:]
                },
                "largest_shift_m": float(np.linalg.norm(disp["full"], axis=1).max()),
                "push_s": {m: step[m][1] for m in modes},
                "push_sim_s": {m: float(infos[m]["sim_seconds"]) for m in modes},
                "grasp_s": grasp_s,
                "grasp_outcome": grasp_outcome,
            }
        )
        _, _, terminated, truncated, info = step["full"][0]
        if terminated or truncated:
            break
    return records


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(records)
    others = [m for m in MODES[1:] if records and m in records[0]["outcome"]]
    out: dict[str, Any] = {"pushes": n, "piles": len({r["seed"] for r in records})}
    outcomes: dict[str, dict[str, int]] = {}
    for m in ("full", *others):
        outcomes[m] = {}
        for r in records:
            outcomes[m][r["outcome"][m]] = outcomes[m].get(r["outcome"][m], 0) + 1
    out["outcomes"] = outcomes
    moved_any = sum(bool(r["pushed"]["full"]) for r in records)
    out["full pushes that moved a brick"] = moved_any
    out["median largest shift, full (m)"] = float(
        np.median([r["largest_shift_m"] for r in records])
    )
    for m in others:
        agree = sum(r["outcome"][m] == r["outcome"]["full"] for r in records)
        same = sum(r["pushed"][m] == r["pushed"]["full"] for r in records)
        diff = np.array([r["disp_diff_m"][m] for r in records])
        out[m] = {
            "outcome agreement": [agree, n, round(agree / n, 4), _wilson(agree, n)],
            "same bricks moved": [same, n, round(same / n, 4), _wilson(same, n)],
            "displacement difference (m), median / p90 / max": [
                round(float(np.median(diff)), 5),
                round(float(np.percentile(diff, 90)), 5),
                round(float(diff.max()), 5),
            ],
        }
    cost: dict[str, Any] = {}
    for m in ("full", "sleep"):
        push = np.array([r["push_s"][m] for r in records])
        grasp = np.array([r["grasp_s"][m] for r in records])
        cost[m] = {
            "push cycle s, median": round(float(np.median(push)), 4),
            "grasp cycle s, median": round(float(np.median(grasp)), 4),
            "push / grasp, totals": round(float(push.sum() / grasp.sum()), 3),
            "push sim s, median": round(float(np.median([r["push_sim_s"][m] for r in records])), 2),
        }
    cost["full / sleep, push totals"] = round(
        sum(r["push_s"]["full"] for r in records) / sum(r["push_s"]["sleep"] for r in records), 3
    )
    cost["full / sleep, grasp totals"] = round(
        sum(r["grasp_s"]["full"] for r in records) / sum(r["grasp_s"]["sleep"] for r in records), 3
    )
    out["cost"] = cost
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        prog="python -m experiments.bench.bench_physics --push",
        description=__doc__.splitlines()[0],
    )
    parser.add_argument("--piles", type=int, default=20)
    parser.add_argument("--pushes", type=int, default=4, help="pushes per pile")
    parser.add_argument("--name", default="push-check", help="seed collection name")
    parser.add_argument("--no-perturbed", action="store_true", help="skip the perturbed full run")
    parser.add_argument("--out", type=Path, default=None, help="write records and summary (JSON)")
    args = parser.parse_args(argv)
    if args.piles < 1 or args.pushes < 1:
        parser.error("--piles and --pushes must be at least 1")
    envs = {
        "full": BrickPileV1Env(render_sensor=False, physics="full", max_moves=100),
        "sleep": BrickPileV1Env(render_sensor=False, physics="sleep", max_moves=100),
    }
    if not args.no_perturbed:
        envs["perturbed"] = BrickPileV1Env(render_sensor=False, physics="full", max_moves=100)
    t0 = time.perf_counter()
    records: list[dict[str, Any]] = []
    for k in range(args.piles):
        records += pile(envs, name_seed(args.name, k), args.pushes, flip=bool(k % 2))
    for env in envs.values():
        env.close()
    summary = summarise(records)
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    summary["machine"] = {"python": platform.python_version(), "load": os.getloadavg()}
    print(json.dumps(summary, indent=1))
    if args.out is not None:
        args.out.write_text(json.dumps({"summary": summary, "records": records}, indent=1))
    return summary


if __name__ == "__main__":
    main(sys.argv[1:])
