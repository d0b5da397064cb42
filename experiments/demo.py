"""The main job behind ``make demo``: a small comparison where the rules differ.

The paper's condition -- one colour of brick poured into a bin, the pair model trained on real
household scenes (``--perception osd``), the sleeping physics (``physics=sleep``, the same grasp
outcomes about twice as fast) -- with best object (Eq. 3 over object hypotheses), best
composition (Eq. 2), ``best-grasp`` (Eq. 3 over grasp poses: what the fingers meet in every
composition), random and ``learned-grasp`` (a grasp detector that uses no segmentation) on the
same seeded scenes, into
``runs/demo`` (resumed if present). It prints one table, two sentences of what it shows, and the
figure it drew. Extra arguments go to ``experiments.compare``, e.g.
``python -m experiments.demo --scenes 10 --out runs/demo10``.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from experiments import compare
from experiments.analysis.figures import BOXPLOT_PNG

AGENTS = ("best-grasp", "best-object", "best-composition", "random", "learned-grasp")
OUT = "runs/demo"
DEMO_ARGS = (
    "--agents",
    ",".join(AGENTS),
    "--scenes",
    "6",
    "--seed",
    "0",
    "--perception",
    "osd",
    "--env",
    "palette=1",
    "layout=bin",
    "physics=sleep",
    "--out",
    OUT,
    "--jobs",
    "2",
    "--quiet",
)


def demo_table(summary: dict[str, Any]) -> str:
    """The demo's one table: per agent, bricks moved per scene, grasp success and early
    finishes (stops with bricks left), from a run's ``summary.json``."""
    lines = [
        "| agent | bricks moved per scene | grasp success | finished early |",
        "|---|---:|---:|---:|",
    ]
    for r in summary["agents"]:
        success = r.get("grasp_success")
        cell = "-" if success is None else f"{100 * success:.0f}%"
        lines.append(
            f"| {r['agent']} | {r['mean']:.2f} | {cell} | "
            f"{r['finished_early']} of {r['episodes']} |"
        )
    return "\n".join(lines)


def _beat(a: float, b: float) -> str:
    return "beat" if a > b else "did not beat"


def demo_sentences(summary: dict[str, Any]) -> str:
    """Two sentences of what the table shows, with its numbers (needs best object and best
    composition in the run; random and learned-grasp are named when present)."""
    rows = {r["agent"]: r for r in summary["agents"]}
    bo, bc = rows["best-object"], rows["best-composition"]
    first = (
        f"Best composition grasps only objects of the single most likely segmentation, and "
        f"with a segmenter trained on other objects that segmentation often holds nothing "
        f"graspable: it finished early in {bc['finished_early']} of {bc['episodes']} scenes "
        f"and moved {bc['mean']:.2f} bricks per scene, while best object, which weighs every "
        f"object hypothesis by the probability that it exists, moved {bo['mean']:.2f}."
    )
    parts = []
    if "best-grasp" in rows:
        bg = rows["best-grasp"]
        parts.append(
            f"best-grasp, which asks Eq. 3 of grasp poses (the fingers close on whatever object "
            f"each composition puts under them), moved {bg['mean']:.2f} and finished early in "
            f"{bg['finished_early']} of {bg['episodes']}"
        )
    if "random" in rows:
        parts.append(f"random moved {rows['random']['mean']:.2f}")
    if "learned-grasp" in rows:
        lg = rows["learned-grasp"]["mean"]
        parts.append(
            f"learned-grasp, which uses no segmentation at all, moved {lg:.2f} and "
            f"{_beat(lg, max(bo['mean'], bc['mean']))} both rules that decide over segmentations"
        )
    second = ("Beside them, " + "; ".join(parts) + ".") if parts else ""
    return f"{first} {second}".strip()


def _value(args: Sequence[str], option: str, default: str) -> str:
    """The last value given to ``option`` in ``args`` (argparse's rule), else ``default``."""
    value = default
    for i, arg in enumerate(args):
        if arg == option and i + 1 < len(args):
            value = args[i + 1]
        elif arg.startswith(option + "="):
            value = arg.split("=", 1)[1]
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo comparison (later arguments override the defaults) and print its table."""
    args = [*DEMO_ARGS, *(sys.argv[1:] if argv is None else argv)]
    out = Path(_value(args, "--out", OUT))
    report = io.StringIO()
    with contextlib.redirect_stdout(report):
        code = compare.main(args)
    if code != 0:
        print(report.getvalue(), end="")
        return code
    summary = json.loads((out / "summary.json").read_text())
    print(report.getvalue().splitlines()[0])  # episodes played, seconds
    print()
    print(demo_table(summary))
    print()
    if {"best-object", "best-composition"} <= {r["agent"] for r in summary["agents"]}:
        print(demo_sentences(summary))
        print()
    figure = out / BOXPLOT_PNG
    if figure.exists():
        print(f"Figure: {figure} (bricks moved per scene, one box per agent).")
    print(f"Every table of the run: {out / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
