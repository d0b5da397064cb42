"""Statistics of a comparison run, from its saved tables alone.

``python -m experiments.stats OUT`` reads ``OUT/episodes.csv`` and ``OUT/decisions.csv`` and
writes ``summary.json``, ``summary.md`` and the figures again, so a finished run can be
re-analysed without re-running it.

Tests (``successes`` = bricks moved per episode):
- the paper's unpaired two-sided Mann-Whitney U test between every pair of agents;
- the Wilcoxon signed-rank test on the paired design (same scene, two agents);
- the mean paired difference in successes with a BCa bootstrap confidence interval.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as sst

SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"

TIMING_COLUMNS = (
    "t_reset",
    "t_render",
    "t_perception",
    "t_sampler",
    "t_planning",
    "t_decision",
    "t_counterfactual",
    "t_arm",
)
"""Per-decision stage timings recorded in ``decisions.csv`` (seconds)."""


def _float(x: Any) -> float | None:
    """A JSON-safe float (``None`` for NaN)."""
    if x is None:
        return None
    x = float(x)
    return None if math.isnan(x) else x


def agents_of(episodes: pd.DataFrame) -> list[str]:
    """The agents of an episode table, sorted by name."""
    return sorted(episodes["agent"].unique().tolist()) if len(episodes) else []


def successes_by_agent(episodes: pd.DataFrame) -> dict[str, np.ndarray]:
    """Per agent, the successes of its episodes ordered by scene."""
    out = {}
    for agent in agents_of(episodes):
        rows = episodes[episodes["agent"] == agent].sort_values("scene")
        out[agent] = rows["successes"].to_numpy(dtype=np.float64)
    return out


def paired_successes(episodes: pd.DataFrame, a: str, b: str) -> tuple[np.ndarray, np.ndarray]:
    """Successes of ``a`` and ``b`` on the scenes both played, ordered by scene."""
    left = episodes[episodes["agent"] == a][["scene", "successes"]]
    right = episodes[episodes["agent"] == b][["scene", "successes"]]
    both = left.merge(right, on="scene", suffixes=("_a", "_b")).sort_values("scene")
    return (
        both["successes_a"].to_numpy(dtype=np.float64),
        both["successes_b"].to_numpy(dtype=np.float64),
    )


def mann_whitney(x: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    """Two-sided Mann-Whitney U test of ``x`` against ``y``.

    Returns:
        ``U`` (scipy's statistic for ``x``), ``p``, the sizes and the rank-biserial correlation
        ``2 U / (n_x n_y) - 1`` (positive when ``x`` tends to be larger).
    """
    res = sst.mannwhitneyu(x, y, alternative="two-sided")
    u = float(res.statistic)
    return {
        "U": u,
        "p": _float(res.pvalue),
        "n_a": len(x),
        "n_b": len(y),
        "rank_biserial": 2.0 * u / (len(x) * len(y)) - 1.0,
    }


def wilcoxon_paired(x: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    """Two-sided Wilcoxon signed-rank test on paired ``x - y`` (zero differences dropped).

    All-zero differences give ``statistic=None``, ``p=1.0`` and a ``note`` saying so: there is
    no evidence of any difference, and scipy's statistic is undefined there.
    """
    d = np.asarray(x, dtype=np.float64) - np.asarray(y, dtype=np.float64)
    nonzero = int(np.count_nonzero(d))
    out: dict[str, Any] = {"n_pairs": len(d), "n_nonzero": nonzero}
    if len(d) == 0:
        return {**out, "statistic": None, "p": None, "note": "no scene played by both"}
    if nonzero == 0:
        return {**out, "statistic": None, "p": 1.0, "note": "all paired differences are zero"}
    res = sst.wilcoxon(d, zero_method="wilcox", alternative="two-sided")
    return {**out, "statistic": float(res.statistic), "p": _float(res.pvalue), "note": ""}


def paired_effect(
    x: np.ndarray,
    y: np.ndarray,
    rng: np.random.Generator,
    confidence_level: float = 0.95,
    n_resamples: int = 9999,
) -> dict[str, Any]:
    """Mean paired difference ``mean(x - y)`` with a BCa bootstrap confidence interval.

    Constant differences have the degenerate interval ``[d, d]``; fewer than two pairs have
    none (``None``).
    """
    d = np.asarray(x, dtype=np.float64) - np.asarray(y, dtype=np.float64)
    out: dict[str, Any] = {
        "statistic": "mean paired difference in successes (a - b)",
        "n_pairs": len(d),
        "confidence_level": confidence_level,
    }
    if len(d) == 0:
        return {**out, "value": None, "ci_low": None, "ci_high": None, "method": "none"}
    value = float(d.mean())
    if len(d) < 2:
        return {**out, "value": value, "ci_low": None, "ci_high": None, "method": "none"}
    if np.all(d == d[0]):
        return {**out, "value": value, "ci_low": value, "ci_high": value, "method": "degenerate"}
    method = "BCa"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ci = sst.bootstrap(
            (d,),
            np.mean,
            confidence_level=confidence_level,
            n_resamples=n_resamples,
            method="BCa",
            rng=rng,
        ).confidence_interval
        if not (np.isfinite(ci.low) and np.isfinite(ci.high)):
            method = "percentile"
            ci = sst.bootstrap(
                (d,),
                np.mean,
                confidence_level=confidence_level,
                n_resamples=n_resamples,
                method="percentile",
                rng=rng,
            ).confidence_interval
    return {
        **out,
        "value": value,
        "ci_low": _float(ci.low),
        "ci_high": _float(ci.high),
        "method": method,
    }


def counterfactual_early(episodes: pd.DataFrame) -> dict[str, dict[str, int]]:
    """Per acting agent, how often each agent stopped (or would have) with bricks left.

    ``result[acting][other]`` sums ``cf_early_<other>`` over ``acting``'s episodes: the
    paper's "would have finished early" counts (``other == acting``: its real early finishes).
    """
    cols = sorted(c for c in episodes.columns if c.startswith("cf_early_"))
    out: dict[str, dict[str, int]] = {}
    for agent in agents_of(episodes):
        rows = episodes[episodes["agent"] == agent]
        out[agent] = {c[len("cf_early_") :]: int(rows[c].fillna(0).sum()) for c in cols}
    return out


def timing_summary(decisions: pd.DataFrame) -> dict[str, Any]:
    """Mean seconds per decision of every stage, and the stages' share of the cycle."""
    cols = [c for c in TIMING_COLUMNS if c in decisions.columns]
    if not len(decisions) or not cols:
        return {"decisions": 0}
    means = {c[2:]: float(decisions[c].mean()) for c in cols}
    cycle = sum(means.values())
    return {
        "decisions": len(decisions),
        "mean_seconds": means,
        "cycle_seconds": cycle,
        "share": {k: (v / cycle if cycle > 0 else None) for k, v in means.items()},
    }


def summarize(
    episodes: pd.DataFrame, decisions: pd.DataFrame | None = None, seed: int = 0
) -> dict[str, Any]:
    """Everything ``summary.json`` holds.

    Args:
        episodes: The episode table (``agent, scene, successes, attempts, finished_early``, and
            ``cf_early_<agent>`` columns).
        decisions: The decision table, for stage timings (``None``: left out).
        seed: Seed of the bootstrap's generator.

    Returns:
        ``agents`` (per-agent figures), ``mann_whitney``, ``wilcoxon``, ``effect_size``,
        ``counterfactual_early`` and ``timings``.
    """
    rng = np.random.default_rng(seed)
    succ = successes_by_agent(episodes)
    cf = counterfactual_early(episodes)
    agents = []
    for agent, x in succ.items():
        rows = episodes[episodes["agent"] == agent]
        others = {k: v for k, v in cf[agent].items() if k != agent}
        agents.append(
            {
                "agent": agent,
                "episodes": len(x),
                "mean": float(x.mean()),
                "median": float(np.median(x)),
                "std": float(x.std(ddof=1)) if len(x) > 1 else 0.0,
                "min": float(x.min()),
                "max": float(x.max()),
                "total": float(x.sum()),
                "attempts": int(rows["attempts"].sum()),
                "finished_early": int(rows["finished_early"].astype(bool).sum()),
                "counterfactual_early": others,
                "would_stop_on_others": sum(
                    row.get(agent, 0) for acting, row in cf.items() if acting != agent
                ),
            }
        )
    mw, wx, eff = [], [], []
    for a, b in itertools.combinations(succ, 2):
        mw.append({"a": a, "b": b, **mann_whitney(succ[a], succ[b])})
        x, y = paired_successes(episodes, a, b)
        wx.append({"a": a, "b": b, **wilcoxon_paired(x, y)})
        eff.append({"a": a, "b": b, **paired_effect(x, y, rng)})
    return {
        "agents": agents,
        "mann_whitney": mw,
        "wilcoxon": wx,
        "effect_size": eff,
        "counterfactual_early": cf,
        "timings": timing_summary(decisions) if decisions is not None else {},
    }


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{digits}g}" if abs(x) < 1e-3 and x != 0 else f"{x:.{digits}f}"
    return str(x)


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
    cf = summary["counterfactual_early"]
    if cf:
        names = sorted({k for v in cf.values() for k in v})
        lines += [
            "",
            "Early finishes (stops with bricks left) on the acting agent's beliefs: "
            "row = acting agent, column = agent asked (diagonal: real early finishes).",
            "",
            "| acting \\ asked | " + " | ".join(names) + " |",
            "|---|" + "---:|" * len(names),
        ]
        for acting, row in cf.items():
            lines.append(f"| {acting} | " + " | ".join(str(row.get(n, 0)) for n in names) + " |")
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
    return "\n".join(lines) + "\n"


def write_summary(out: Path, summary: dict[str, Any]) -> None:
    """Write ``summary.json`` and ``summary.md`` into ``out``."""
    from experiments.store import atomic_write_text

    out = Path(out)
    atomic_write_text(out / SUMMARY_JSON, json.dumps(summary, indent=2, allow_nan=False) + "\n")
    atomic_write_text(out / SUMMARY_MD, summary_markdown(summary))


def analyse(out: Path, *, figures: bool = True, seed: int = 0) -> dict[str, Any]:
    """Summary and figures of a run directory, from its saved files only."""
    from experiments.store import read_tables

    episodes, decisions = read_tables(out)
    summary = summarize(episodes, decisions, seed=seed)
    write_summary(out, summary)
    if figures:
        from experiments.figures import draw_all

        draw_all(out, episodes, decisions)
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m experiments.stats OUT [--no-figures]``."""
    parser = argparse.ArgumentParser(
        prog="python -m experiments.stats",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("out", type=Path, help="a run directory written by experiments.compare")
    parser.add_argument("--no-figures", action="store_true", help="only the summary files")
    args = parser.parse_args(argv)
    try:
        summary = analyse(args.out, figures=not args.no_figures)
    except (FileNotFoundError, ValueError) as exc:
        parser.exit(2, f"error: {exc}\n")
    print(summary_markdown(summary), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
