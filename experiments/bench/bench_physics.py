"""``physics="fast"`` or ``"sleep"`` against ``"full"``: the same grasp from the same state.

Run ``python -m experiments.bench.bench_physics [--mode fast|sleep] [--piles 55] [--first 0]
[--max-moves 6] [--name physics-check] [--records r.jsonl] [--out physics.json]``; shards of the
pile range (``--first``, ``--piles``) can run as separate processes, each appending its decisions to
``--records``, and ``--merge r1.jsonl r2.jsonl ...`` summarises them together. ``--push`` runs
BrickPile-v1's push cycle instead, sleep against full and against a grasp cycle
(``experiments.bench.push_physics``, which takes the remaining options).

Three environments are reset with the same seed (fresh 12-brick piles, seeds derived from
``--name``, disjoint from every shipped result): ``full`` (renders the observations), the mode under
test (``--mode``: ``physics="fast"`` by default, or ``"sleep"``; its entries are keyed ``"fast"`` in
the records and the summary, whichever mode it is) and ``full, perturbed`` (``"full"`` with every
arm joint moved by a random 1e-9 rad before the step: how often the full simulation agrees with
*itself* when the start differs in the ninth decimal, the floor any approximation is measured
against). The episode follows the full simulation: at each decision the oracle agent's rule
(``make_agent("oracle")``) picks a grasp on the ground-truth hypotheses
(``agents.planning.truth_hypotheses`` of the full environment's observation: what ``build_belief``
gives the oracle, without the perception and sampler it does not use); the other two environments
are restored to the full one's state (``snapshot`` / ``restore``: bit-identical), and the same
float64 action is stepped in all three. Reported:

* outcome agreement with ``full`` (same ``info["outcome"]``) of ``fast`` and of the perturbed
  full simulation, with 95% Wilson intervals; every disagreement of ``fast`` as its (full,
  fast, perturbed) outcomes and the legs fast skipped;
* success rate of each with its 95% Wilson interval, and the exact McNemar test of fast
  against full on the discordant successes;
* how often each free-space leg was skipped (else simulated: path not clear);
* wall seconds per grasp cycle (the step without its sensor render) and per step of each
  mode, median and total, and the ratio of totals; the full and fast steps of a decision run
  back to back, alternating which goes first, so the machine's load affects both alike;
* the grasp centre's distance at closing between the modes (how far the skipped legs moved it).

Target (issue 22): agreement >= 98%, the success rates within each other's interval.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import platform
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import binomtest  # noqa: E402

from agents import load_grasp_model, make_agent  # noqa: E402
from agents.planning import truth_hypotheses  # noqa: E402
from envs import BrickPileEnv  # noqa: E402
from envs.grasp import FAST_LEGS  # noqa: E402
from experiments.analysis.statistics import wilson_interval  # noqa: E402
from experiments.bench import PERTURB_RAD  # noqa: E402
from experiments.protocol import name_seed  # noqa: E402

MODES = ("full", "fast", "perturbed")


def wilson(k: int, n: int) -> list[float] | None:
    """The Wilson interval to 4 digits, as a JSON list."""
    ci = wilson_interval(k, n, digits=4)
    return None if ci is None else list(ci)


def _timed_step(env: BrickPileEnv, action: np.ndarray) -> tuple[tuple, float, float]:
    """Step ``env``: what ``step`` returned, wall seconds of the step and of its grasp cycle
    (the step without its sensor render)."""
    t0 = time.perf_counter()
    out = env.step(action)
    wall = time.perf_counter() - t0
    return out, wall, wall - env.last_render_seconds


def pile(envs: dict[str, BrickPileEnv], seed: int, flip: bool) -> list[dict[str, Any]]:
    """One episode on the pile of ``seed`` along the full simulation; a record per decision.

    ``flip``: the fast step goes first at the first decision (then alternately). Without a
    ``"perturbed"`` environment its entries are left out of the records.
    """
    full = envs["full"]
    modes = tuple(m for m in MODES if m in envs)
    obs, info = full.reset(seed=seed)
    for mode in modes[1:]:
        envs[mode].reset(seed=seed)
    rule = make_agent("oracle", seed=seed)
    utility = load_grasp_model()
    rng = np.random.default_rng(seed)
    records: list[dict[str, Any]] = []
    done = False
    while not done:
        truth = truth_hypotheses(obs["depth"], info, utility)
        decision = rule.decide(SimpleNamespace(truth=truth))
        if decision.stop:
            break
        action = np.asarray(decision.action, dtype=np.float64)
        snap = full.snapshot()
        for mode in modes[1:]:
            envs[mode].restore(snap)
        if "perturbed" in envs:
            other = envs["perturbed"]
            other.data.qpos[other.scene.arm_qpos] += PERTURB_RAD * rng.standard_normal(6)
            mujoco.mj_forward(other.scene.model, other.data)
        step = {}
        for mode in ("fast", "full", "perturbed") if flip else MODES:
            if mode in envs:
                step[mode] = _timed_step(envs[mode], action)
        flip = not flip
        infos = {m: step[m][0][4] for m in modes}
        close = {m: infos[m]["close_pose"][:3] for m in ("full", "fast")}
        records.append(
            {
                "seed": seed,
                "outcome": {m: str(infos[m]["outcome"]) for m in modes},
                "step_s": {m: step[m][1] for m in modes},
                "cycle_s": {m: step[m][2] for m in modes},
                "sim_s": {m: float(infos[m]["sim_seconds"]) for m in modes},
                "skipped": list(envs["fast"].controller.skipped_legs),
                "close_shift_m": float(np.linalg.norm(close["full"] - close["fast"])),
            }
        )
        obs, _, terminated, truncated, info = step["full"][0]
        done = terminated or truncated
    return records


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Agreement, success rates, skipped legs and times of :func:`pile`'s records."""
    n = len(records)
    agree = sum(r["outcome"]["full"] == r["outcome"]["fast"] for r in records)
    checked = [r for r in records if "perturbed" in r["outcome"]]
    floor = sum(r["outcome"]["full"] == r["outcome"]["perturbed"] for r in checked)
    wins = {m: sum(r["outcome"].get(m) == "success" for r in records) for m in MODES}
    counts = {m: sum(m in r["outcome"] for r in records) for m in MODES}
    present = [m for m in MODES if counts[m]]
    only_full = sum(r["outcome"]["full"] == "success" != r["outcome"]["fast"] for r in records)
    only_fast = sum(r["outcome"]["fast"] == "success" != r["outcome"]["full"] for r in records)
    discordant = only_full + only_fast
    mcnemar = binomtest(only_full, discordant).pvalue if discordant else 1.0
    skipped = collections.Counter(leg for r in records for leg in r["skipped"])
    reachable = sum(r["outcome"]["full"] != "unreachable" for r in records)
    times: dict[str, Any] = {}
    for key in ("step_s", "cycle_s", "sim_s"):
        vals = {m: np.array([r[key][m] for r in records if m in r[key]]) for m in present}
        times[key] = {
            **{f"{m}_median": round(float(np.median(vals[m])), 4) for m in present},
            **{f"{m}_total": round(float(vals[m].sum()), 2) for m in present},
            "ratio_of_totals_full_over_fast": round(
                float(vals["full"].sum() / max(vals["fast"].sum(), 1e-12)), 3
            ),
        }
    shift = np.array([r["close_shift_m"] for r in records if r["outcome"]["full"] != "unreachable"])
    return {
        "attempts": n,
        "piles": len({r["seed"] for r in records}),
        "agreement": agree / max(1, n),
        "agreement_ci95": wilson(agree, n),
        "perturbed_attempts": len(checked),
        "perturbed_agreement": floor / max(1, len(checked)),
        "perturbed_agreement_ci95": wilson(floor, len(checked)),
        "perturbed_disagreements": len(checked) - floor,
        "fast_disagreements_on_those": sum(
            r["outcome"]["full"] != r["outcome"]["fast"] for r in checked
        ),
        "disagreements": [
            {"seed": r["seed"], **r["outcome"], "skipped": r["skipped"]}
            for r in records
            if r["outcome"]["full"] != r["outcome"]["fast"]
        ],
        **{f"{m}_success_rate": wins[m] / counts[m] for m in present},
        **{f"{m}_success_ci95": wilson(wins[m], counts[m]) for m in present},
        "successes_only_full_only_fast": [only_full, only_fast],
        "mcnemar_exact_p": float(mcnemar),
        "outcomes": {
            m: dict(collections.Counter(r["outcome"][m] for r in records if m in r["outcome"]))
            for m in present
        },
        "reachable_attempts": reachable,
        "legs_skipped": dict(skipped),
        "times": times,
        "close_shift_mm_median_max": [
            round(1000 * float(np.median(shift)), 4) if shift.size else None,
            round(1000 * float(shift.max()), 4) if shift.size else None,
        ],
    }


def main(argv: list[str] | None = None) -> int:
    if "--push" in (sys.argv[1:] if argv is None else argv):  # BrickPile-v1's push cycle
        from experiments.bench.push_physics import main as push_main

        push_main([a for a in (sys.argv[1:] if argv is None else argv) if a != "--push"])
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--mode", choices=("fast", "sleep"), default="fast", help="the physics under test"
    )
    parser.add_argument("--piles", type=int, default=55)
    parser.add_argument("--max-moves", type=int, default=6)
    parser.add_argument("--name", default="physics-check")
    parser.add_argument(
        "--no-perturbed", action="store_true", help="leave out the perturbed full reference"
    )
    parser.add_argument(
        "--fast-legs",
        default=",".join(FAST_LEGS),
        help=f"legs the fast mode skips (default: {','.join(FAST_LEGS)}; also: via,return)",
    )
    parser.add_argument("--first", type=int, default=0, help="index of the first pile")
    parser.add_argument("--records", type=Path, help="append each decision's record (JSONL)")
    parser.add_argument("--merge", type=Path, nargs="+", help="summarise these record files")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    if args.piles < 1 or args.first < 0:
        parser.error(f"--piles={args.piles} must be >= 1 and --first={args.first} >= 0")
    command = "python -m experiments.bench.bench_physics " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    if args.merge:
        lines = [ln for f in args.merge for ln in f.read_text().splitlines() if ln.strip()]
        report = {"command": command, "agent": "oracle", **summarise(list(map(json.loads, lines)))}
        print(json.dumps(report, indent=2), flush=True)
        if args.out:
            args.out.write_text(json.dumps(report, indent=2) + "\n")
        return 0
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; load average at start "
        + " ".join(f"{x:.2f}" for x in os.getloadavg()),
        flush=True,
    )
    t0 = time.perf_counter()
    envs = {
        "full": BrickPileEnv(max_moves=args.max_moves),
        "fast": BrickPileEnv(max_moves=args.max_moves, physics=args.mode, render_sensor=False),
    }
    envs["fast"].controller.fast_legs = tuple(args.fast_legs.split(","))  # used by "fast" only
    if not args.no_perturbed:
        envs["perturbed"] = BrickPileEnv(max_moves=args.max_moves, render_sensor=False)
    records: list[dict[str, Any]] = []
    for i in range(args.first, args.first + args.piles):
        new = pile(envs, name_seed(args.name, i), flip=i % 2 == 1)
        records += new
        if args.records:
            with args.records.open("a") as f:
                f.writelines(json.dumps(r) + "\n" for r in new)
        done = summarise(records)
        print(
            f"pile {i + 1} of {args.first + 1}-{args.first + args.piles}: "
            f"{done['attempts']} attempts, agreement "
            f"{done['agreement']:.3f} (perturbed full {done['perturbed_agreement']:.3f}), "
            f"cycle ratio {done['times']['cycle_s']['ratio_of_totals_full_over_fast']}",
            flush=True,
        )
    for env in envs.values():
        env.close()
    report: dict[str, Any] = {
        "command": command,
        "agent": "oracle",
        "mode": args.mode,
        **summarise(records),
        "seconds": round(time.perf_counter() - t0, 1),
        "load_average_at_end": [round(x, 2) for x in os.getloadavg()],
    }
    print(json.dumps(report, indent=2), flush=True)
    if args.out:
        args.out.write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
