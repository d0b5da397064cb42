"""The written report of a run: ``summary.json``, ``summary.md`` and the figures.

:func:`analyse` reads a run directory's tables (re-assembling them from ``episodes/`` when it
has one), computes the statistics and writes the summary and the figures, so a finished or
shipped run can be re-analysed without re-running it. What a run directory lacks (no
``decisions.csv``, no stored arrays) is skipped and said in the summary's ``missing`` list.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from experiments import store
from experiments.analysis.figures import draw_all
from experiments.analysis.statistics import summarize

SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{digits}g}" if abs(x) < 1e-3 and x != 0 else f"{x:.{digits}f}"
    return str(x)


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}%"


def _pct_of(x: float | None) -> str:
    return "–" if x is None else f"{x:.1f}%"


def summary_markdown(summary: dict[str, Any]) -> str:
    """``summary.md``: the per-agent table, the tests and the counterfactual early finishes."""
    lines = [
        "# Comparison summary",
        "",
        "| agent | episodes | mean moved | median | total | attempts | finished early "
        "| would stop on others' beliefs |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in summary["agents"]:
        lines.append(
            f"| {r['agent']} | {r['episodes']} | {r['mean']:.2f} | {r['median']:.1f} "
            f"| {r['total']:.0f} | {r['attempts']} | {r['finished_early']} "
            f"| {r['would_stop_on_others']} |"
        )
    lines += _clutter_lines(summary)
    lines += _counterfactual_lines(summary)
    lines += _tests_lines(summary)
    lines += _repeat_lines(summary)
    lines += _calibration_lines(summary)
    lines += _missing_lines(summary)
    lines += _timing_lines(summary)
    return "\n".join(lines) + "\n"


def _clutter_lines(summary: dict[str, Any]) -> list[str]:
    """Clutter-removal figures per agent."""
    lines: list[str] = []
    if summary["agents"] and "grasp_success" in summary["agents"][0]:
        pick = summary.get("pick_seconds")
        lines += [
            "",
            "Clutter removal, pooled over each agent's episodes (cleared: off the table at the "
            f"end; picks per hour at {pick:g} s per attempt, the paper's robot):",
            "",
            "| agent | grasp success | pile cleared | completed | bricks cleared per attempt "
            "| picks per hour |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for r in summary["agents"]:
            lines.append(
                f"| {r['agent']} | {_pct(r['grasp_success'])} | {_pct_of(r['cleared_percent'])} "
                f"| {_pct(r['completion'])} | {_fmt(r['action_efficiency'], 2)} "
                f"| {_fmt(r['picks_per_hour'], 1)} |"
            )
    return lines


def _counterfactual_lines(summary: dict[str, Any]) -> list[str]:
    """Counterfactual early finishes: acting agent x agent asked."""
    lines: list[str] = []
    cf = summary["counterfactual_early"]
    if cf:
        names = sorted({k for v in cf.values() for k in v})
        asked = summary.get("counterfactual_asked", {})
        total = {r["agent"]: r["episodes"] for r in summary["agents"]}

        def cell(acting: str, name: str) -> str:
            count = str(cf[acting].get(name, 0))
            n = asked.get(acting, {}).get(name, total.get(acting))
            return count if n == total.get(acting) else f"{count} ({n} of {total[acting]} asked)"

        lines += [
            "",
            "Early finishes (stops with bricks left) on the acting agent's beliefs: "
            "row = acting agent, column = agent asked (diagonal: real early finishes).",
            "",
            "| acting \\ asked | " + " | ".join(names) + " |",
            "|---|" + "---:|" * len(names),
        ]
        for acting in cf:
            lines.append(f"| {acting} | " + " | ".join(cell(acting, n) for n in names) + " |")
    return lines


def _tests_lines(summary: dict[str, Any]) -> list[str]:
    """Mann-Whitney, Wilcoxon and the paired difference per pair of agents."""
    lines: list[str] = []
    if summary["mann_whitney"]:
        lines += [
            "",
            "| a | b | Mann-Whitney U | p | rank-biserial | Wilcoxon W | p (paired) "
            "| mean diff a−b [95% CI] |",
            "|---|---|---:|---:|---:|---:|---:|---|",
        ]
        for mw, wx, ef in zip(
            summary["mann_whitney"], summary["wilcoxon"], summary["effect_size"], strict=True
        ):
            ci = (
                f"{_fmt(ef['value'], 2)} [{_fmt(ef['ci_low'], 2)}, {_fmt(ef['ci_high'], 2)}]"
                if ef["value"] is not None
                else "–"
            )
            note = f" ({wx['note']})" if wx.get("note") else ""
            lines.append(
                f"| {mw['a']} | {mw['b']} | {mw['U']:.1f} | {_fmt(mw['p'])} "
                f"| {mw['rank_biserial']:.2f} | {_fmt(wx['statistic'])} "
                f"| {_fmt(wx['p'])}{note} | {ci} |"
            )
    return lines


def _repeat_lines(summary: dict[str, Any]) -> list[str]:
    """Decisions right after a failed grasp that repeat it."""
    lines: list[str] = []
    rep = summary.get("repeated_failures") or {}
    if any(v["post_failure"] for v in rep.values()):
        lines += [
            "",
            "Decisions right after a failed grasp that repeat it (within 1 cm and 0.15 rad):",
            "",
            "| agent | after a failure | repeated | share [95% Wilson] |",
            "|---|---:|---:|---|",
        ]
        for name, v in rep.items():
            share = (
                f"{_pct(v['share'])} [{_pct(v['ci_low'])}, {_pct(v['ci_high'])}]"
                if v["share"] is not None
                else "–"
            )
            lines.append(f"| {name} | {v['post_failure']} | {v['repeated']} | {share} |")
    return lines


def _calibration_lines(summary: dict[str, Any]) -> list[str]:
    """Calibration of the executed grasps' predicted value."""
    lines: list[str] = []
    calibration = summary.get("value_calibration") or {}
    if calibration:
        lines += [
            "",
            "Calibration of the executed grasps' predicted value (`expected_utility`: EU for the "
            "Eq. 3 rules, existence x U for best-object) against their reward, 10 equal-width "
            "bins (empty bins left out); ECE = count-weighted mean |predicted - realised|:",
        ]
        for name, v in calibration.items():
            if not v["bins"]:
                note = v.get("note", "no grasps")
                lines += ["", f"{name}: {v['grasps']} grasps, {note}."]
                continue
            lines += [
                "",
                f"{name}: {v['grasps']} grasps, predicted {v['predicted_mean']:.3f}, realised "
                f"{v['realised_mean']:.3f}, ECE {_fmt(v['ece'])}",
                "",
                "| predicted in | grasps | mean predicted | realised |",
                "|---|---:|---:|---:|",
            ]
            for b in v["bins"]:
                if b["n"]:
                    lines.append(
                        f"| [{b['low']:.1f}, {b['high']:.1f}) | {b['n']} "
                        f"| {_fmt(b['predicted'])} | {_fmt(b['realised'])} |"
                    )
    return lines


def _missing_lines(summary: dict[str, Any]) -> list[str]:
    """What the run directory lacks."""
    lines: list[str] = []
    for what in summary.get("missing", ()):
        lines += ["", f"Not in this run directory: {what}."]
    return lines


def _timing_lines(summary: dict[str, Any]) -> list[str]:
    """Mean seconds per decision and stage."""
    lines: list[str] = []
    t = summary.get("timings") or {}
    if t.get("decisions"):
        lines += [
            "",
            f"Mean seconds per decision over {t['decisions']} decisions "
            f"(cycle {t['cycle_seconds']:.2f} s):",
            "",
            "| stage | seconds | share |",
            "|---|---:|---:|",
        ]
        for k, v in t["mean_seconds"].items():
            share = t["share"][k]
            lines.append(
                f"| {k} | {v:.3f} | {100 * share:.0f}% |"
                if share is not None
                else f"| {k} | {v:.3f} | – |"
            )
    return lines


def write_summary(out: Path, summary: dict[str, Any]) -> None:
    """Write ``summary.json`` and ``summary.md`` into ``out``."""
    out = Path(out)
    text = json.dumps(summary, indent=2, allow_nan=False) + "\n"
    store.atomic_write_text(out / SUMMARY_JSON, text)
    store.atomic_write_text(out / SUMMARY_MD, summary_markdown(summary))


def analyse(out: Path, *, figures: bool = True, seed: int | None = None) -> dict[str, Any]:
    """Summary and figures of a run directory, from its saved files only.

    ``seed`` roots the bootstrap's generators; ``None`` takes the run's own root seed from its
    ``config.json`` (what ``compare`` passes), so that re-analysing a run gives the summary the
    run wrote (0 for a directory without one).

    Episode files are checked first (nothing is rewritten when one is damaged); when the run
    has them, the tables are re-assembled from them (keeping table-only rows), so the summary
    always covers every episode of the run.

    Raises:
        FileNotFoundError: If the run has no tables and no episode files.
        store.DamagedRunError: Naming a damaged file and what to do.
    """
    out = Path(out)
    store.check_episodes(out)
    if store.finished_keys(out):
        store.assemble_tables(out)
    tables = store.load_tables(out)
    if seed is None:
        seed = store.load_config(out).seed if (out / store.CONFIG_FILE).exists() else 0
    summary = summarize(tables.episodes, tables.decisions, seed=seed)
    summary["missing"] = [*tables.missing, *summary["counterfactual_missing"]]
    write_summary(out, summary)
    if figures:
        draw_all(out, tables.episodes, tables.decisions)
    return summary
