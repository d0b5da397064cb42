"""The regime table and map of a sweep: one row (one point) per condition.

``regime.csv`` has, per condition (a compare run directory of the sweep):

- ``condition``, ``env`` (its env kwargs as JSON), ``n_bricks``, ``scenes`` (paired scenes);
- per agent ``<agent>``: ``mean_<agent>`` bricks moved per episode with its 95% BCa bootstrap
  interval ``mean_<agent>_lo`` / ``mean_<agent>_hi``; ``early_<agent>``, the share of its own
  episodes it finished early (stopped with bricks left); ``cf_early_<agent>``, the share of all
  the condition's episodes, whoever acted, in which its rule chose to stop at least once (the
  paper's "would have finished early"; over the episodes that asked it); ``existence_<agent>``,
  the median existence probability of the objects it chose (its own moves);
- per agent, the clutter-removal figures of its own episodes
  (:func:`experiments.analysis.statistics.clearing_metrics`): ``grasp_success_<agent>``,
  ``cleared_percent_<agent>``, ``completion_<agent>``, ``action_efficiency_<agent>`` and
  ``picks_per_hour_<agent>``;
- the paper's comparison: ``effect`` = mean paired (same scene) best-object − best-composition
  difference in bricks moved, ``effect_lo`` / ``effect_hi`` its 95% BCa interval, ``mw_p`` the
  two-sided Mann-Whitney U p-value, ``wilcoxon_p`` the paired test's;
- the mechanism: ``disagreement``, the share of decisions where Eq. 2 and Eq. 3 chose
  differently on the same belief; ``hstar_multi_share``, the share of the most likely
  composition h*'s objects that span two or more true objects (ground truth, pooled over
  decisions); ``pair_entropy``, the mean binary entropy (bits) of P(c_ij) over candidate
  connections (0: a certain segmenter, 1: coin flips); ``n_compositions``, the mean number
  of distinct sampled compositions per belief; ``chosen_multi_share``, the share of executed
  grasps whose object spans two or more true objects; ``chosen_object_share``, the share of
  executed grasps whose object is one true brick (``decisions.csv``'s ``chosen_is_object``;
  NaN for runs made before it); ``existence_ece``, the expected calibration error (10 bins) of
  those chosen objects' existence probability against being one true brick, with
  ``existence_ece_n`` (how many) and ``existence_ece_source`` (what it is computed over: the
  chosen hypotheses, all a run stores; ``not stored`` for runs made before the column; the
  calibration over every hypothesis is ``python -m experiments.evaluate.existence``);
- the paper's mechanism per decision: ``hstar_valid_share``, the share of decisions where h*
  holds an object with a valid grasp; ``missing_graspable``, the mean number of graspable
  objects (valid grasp, existence >= 0.05) that h* does not contain; ``missing_graspable_eu``,
  the mean of their best expected utility where there are any; and, with ``random`` among the
  agents, ``random_p``, the Mann-Whitney p-value of best object against random;
- ``perception`` and ``temperature``: the condition's segmenter and temperature on P(c_ij);
- the arm: ``grasp_success``, the share of executed grasps that moved a brick, and
  ``collided_share``, the share that ended ``collided`` (palm or arm hit the table, a wall or
  a brick).

``regime_map.png`` puts the effect (with its interval) against the paper's mechanism
(``missing_graspable``) and two measures of segmentation difficulty, ``pair_entropy`` (what the
robot's belief knows) and ``hstar_multi_share`` (what the ground truth says), one numbered
point per condition (the key below the panels names them, in the table's order), coloured by
best composition's early-finish rate.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments import store
from experiments.analysis.figures import pyplot
from experiments.analysis.statistics import (
    clearing_metrics,
    mann_whitney,
    mean_ci,
    paired_effect,
    paired_successes,
    successes_by_agent,
    wilcoxon_paired,
)
from experiments.protocol import RunConfig

REGIME_CSV = "regime.csv"
REGIME_MD = "regime.md"
REGIME_PNG = "regime_map.png"

PAIR = ("best-object", "best-composition")
"""The paper's comparison: Eq. 3 (best object) against Eq. 2 (best composition)."""

RANDOM = "random"
"""The floor best object is also tested against (``random_p``)."""


def _mean_or_nan(values: pd.Series) -> float:
    values = pd.to_numeric(values, errors="coerce").dropna()
    return float(values.mean()) if len(values) else float("nan")


def condition_row(
    name: str, config: RunConfig, tables: store.RunTables, seed: int = 0
) -> dict[str, Any]:
    """One row of ``regime.csv`` from a condition's run tables (columns: module docstring)."""
    rng = np.random.default_rng(seed)
    episodes, decisions = tables.episodes, tables.decisions
    row: dict[str, Any] = {
        "condition": name,
        "env": json.dumps(config.env_kwargs, sort_keys=True),
        "perception": config.perception,
        "temperature": config.temperature,
        "n_bricks": config.n_bricks,
        "scenes": int(episodes["scene"].nunique()) if len(episodes) else 0,
    }
    succ = successes_by_agent(episodes)
    for agent, x in succ.items():
        ci = mean_ci(x, rng)
        mine = episodes[episodes["agent"] == agent]
        row[f"mean_{agent}"] = ci["value"]
        row[f"mean_{agent}_lo"] = ci["ci_low"]
        row[f"mean_{agent}_hi"] = ci["ci_high"]
        row[f"early_{agent}"] = float(mine["finished_early"].astype(bool).mean())
        col = f"cf_early_{agent}"
        asked = episodes[col].dropna() if col in episodes else ()  # episodes that asked it
        row[f"cf_early_{agent}"] = float((asked > 0).mean()) if len(asked) else None
        row.update({f"{k}_{agent}": v for k, v in clearing_metrics(mine).items()})
        chosen = (
            decisions[(decisions["agent"] == agent) & ~decisions["stop"].astype(bool)]
            if len(decisions)
            else decisions
        )
        row[f"existence_{agent}"] = (
            float(chosen["existence"].median()) if len(chosen) else float("nan")
        )
    a, b = PAIR
    if a in succ and b in succ:
        x, y = paired_successes(episodes, a, b)
        eff = paired_effect(x, y, rng)
        row.update(effect=eff["value"], effect_lo=eff["ci_low"], effect_hi=eff["ci_high"])
        row["mw_p"] = mann_whitney(succ[a], succ[b])["p"]
        row["wilcoxon_p"] = wilcoxon_paired(x, y)["p"]
    ca, cb = f"cf_{a}_choice", f"cf_{b}_choice"
    if len(decisions) and ca in decisions and cb in decisions:
        both = decisions[decisions[ca].notna() & decisions[cb].notna()]  # both were asked
        row["disagreement"] = (
            float((both[ca].astype(str) != both[cb].astype(str)).mean()) if len(both) else np.nan
        )
    else:
        row["disagreement"] = float("nan")
    if len(decisions) and "hstar_multi" in decisions:
        multi = pd.to_numeric(decisions["hstar_multi"], errors="coerce")
        objects = pd.to_numeric(decisions["hstar_objects"], errors="coerce")
        known = multi.notna() & objects.notna()
        total = objects[known].sum()
        row["hstar_multi_share"] = float(multi[known].sum() / total) if total else float("nan")
    else:
        row["hstar_multi_share"] = float("nan")
    row.update(_outcome_columns(decisions))
    for col in ("pair_entropy", "n_compositions"):
        row[col] = _mean_or_nan(decisions[col]) if len(decisions) and col in decisions else np.nan
    row.update(_mechanism_columns(decisions))
    row.update(existence_columns(decisions))
    if a in succ and RANDOM in succ:
        row["random_p"] = mann_whitney(succ[a], succ[RANDOM])["p"]
    return row


def _mechanism_columns(decisions: pd.DataFrame) -> dict[str, float]:
    """The paper's mechanism pooled over the condition's decisions (``NaN`` for runs made
    before the columns existed)."""
    nan = float("nan")
    if not len(decisions) or "missing_graspable" not in decisions:
        return {"hstar_valid_share": nan, "missing_graspable": nan, "missing_graspable_eu": nan}
    valid = decisions["hstar_valid"].map({True: 1.0, False: 0.0, "True": 1.0, "False": 0.0})
    return {
        "hstar_valid_share": _mean_or_nan(valid),
        "missing_graspable": _mean_or_nan(decisions["missing_graspable"]),
        "missing_graspable_eu": _mean_or_nan(decisions["missing_graspable_eu"]),
    }


EXISTENCE_SOURCE = "chosen hypotheses of executed grasps (decisions.csv)"
"""What ``existence_ece`` is computed over: a run stores the existence and ``chosen_is_object``
of the chosen hypothesis only, so the calibration over every hypothesis of a belief is
measured by ``python -m experiments.evaluate.existence`` instead (BENCHMARKS.md)."""


def existence_columns(decisions: pd.DataFrame) -> dict[str, Any]:
    """``existence_ece``: the expected calibration error (10 bins) of the chosen hypotheses'
    existence against ``chosen_is_object``, pooled over every agent's executed grasps on
    patches, with ``existence_ece_n`` (the hypotheses) and ``existence_ece_source`` (what it is
    computed over); NaN, 0 and ``"not stored"`` for runs made before ``chosen_is_object``."""
    from experiments.evaluate.quality import expected_calibration_error

    none = {
        "existence_ece": float("nan"),
        "existence_ece_n": 0,
        "existence_ece_source": "not stored",
    }
    if not len(decisions) or "chosen_is_object" not in decisions:
        return none
    known = decisions["chosen_is_object"].map({True: 1.0, False: 0.0, "True": 1.0, "False": 0.0})
    rows = decisions[known.notna() & ~decisions["stop"].astype(bool)]
    if not len(rows):
        return none
    p = rows["existence"].to_numpy(dtype=np.float64)
    y = known[rows.index].to_numpy(dtype=np.float64)
    return {
        "existence_ece": expected_calibration_error(p, y),
        "existence_ece_n": len(rows),
        "existence_ece_source": EXISTENCE_SOURCE,
    }


def _outcome_columns(decisions: pd.DataFrame) -> dict[str, float]:
    """Grasp outcomes pooled over the condition's executed grasps, and the chosen objects."""
    nan = float("nan")
    if not len(decisions) or "outcome" not in decisions:
        return {
            "grasp_success": nan,
            "collided_share": nan,
            "chosen_multi_share": nan,
            "chosen_object_share": nan,
        }
    grasps = decisions[~decisions["stop"].astype(bool)]
    outcome = grasps["outcome"].astype(str)
    chosen = pd.to_numeric(grasps.get("chosen_true_objects"), errors="coerce").dropna()
    return {
        "grasp_success": float((outcome == "success").mean()) if len(grasps) else nan,
        "collided_share": float((outcome == "collided").mean()) if len(grasps) else nan,
        "chosen_multi_share": float((chosen >= 2).mean()) if len(chosen) else nan,
        "chosen_object_share": share_true(grasps.get("chosen_is_object")),
    }


def share_true(values: pd.Series | None) -> float:
    """The share of ``True`` among the known values of a boolean column as stored (``True`` /
    ``False`` / empty, or strings when read from CSV); NaN when none is known or the column is
    absent (a run made before it)."""
    if values is None:
        return float("nan")
    known = values.map({True: 1.0, False: 0.0, "True": 1.0, "False": 0.0}).dropna()
    return float(known.mean()) if len(known) else float("nan")


def regime_table(conditions: Sequence[tuple[str, Path]], seed: int = 0) -> pd.DataFrame:
    """``regime.csv``'s table from the conditions' run directories, in the given order."""
    rows = []
    for name, out in conditions:
        rows.append(condition_row(name, store.load_config(out), store.load_tables(out), seed))
    return pd.DataFrame(rows)


def _fmt(x: Any, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return "–"
    return f"{x:.{digits}f}" if isinstance(x, float) else str(x)


def regime_markdown(table: pd.DataFrame) -> str:
    """``regime.md``: the paper's comparison per condition, for reading beside the paper."""
    a, b = PAIR
    lines = [
        "| condition | env | bricks | scenes | best object [95% CI] | best composition [95% CI] "
        "| BO − BC [95% CI] | Mann-Whitney p | BC early (real / cf) | BO early (real / cf) "
        "| disagreement | h* multi-brick share | pair entropy | grasps: success / collided |",
        "|---|---|---:|---:|---|---|---|---:|---|---|---:|---:|---:|---|",
    ]
    for _, r in table.iterrows():
        r = r.to_dict()

        def ci(prefix: str, r: dict[str, Any] = r) -> str:
            return (
                f"{_fmt(r.get(prefix))} [{_fmt(r.get(prefix + '_lo'))}, "
                f"{_fmt(r.get(prefix + '_hi'))}]"
            )

        lines.append(
            f"| {r['condition']} | `{r['env']}` | {r['n_bricks']} | {r['scenes']} "
            f"| {ci(f'mean_{a}')} "
            f"| {ci(f'mean_{b}')} | {ci('effect')} | {_fmt(r.get('mw_p'), 3)} "
            f"| {_fmt(r.get(f'early_{b}'))} / {_fmt(r.get(f'cf_early_{b}'))} "
            f"| {_fmt(r.get(f'early_{a}'))} / {_fmt(r.get(f'cf_early_{a}'))} "
            f"| {_fmt(r.get('disagreement'))} | {_fmt(r.get('hstar_multi_share'))} "
            f"| {_fmt(r.get('pair_entropy'))} "
            f"| {_fmt(r.get('grasp_success'))} / {_fmt(r.get('collided_share'))} |"
        )
    return "\n".join(lines) + "\n"


def condition_names(table: pd.DataFrame) -> list[str]:
    """The conditions in the order the regime map numbers them (1, 2, ...)."""
    return [str(name) for name in table["condition"]]


def draw_regime_map(table: pd.DataFrame, path: Path) -> Path:
    """The effect against segmentation difficulty, one labelled point per condition."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15.0, 4.6), sharey=True)
    b = PAIR[1]

    def column(name: str) -> pd.Series:  # NaN for every condition where the table lacks it
        return pd.to_numeric(table.get(name, pd.Series(np.nan, index=table.index)), errors="coerce")

    colour, effect = column(f"cf_early_{b}"), column("effect")
    lo, hi = column("effect_lo"), column("effect_hi")
    measures = (
        (
            "missing_graspable",
            "graspable objects missing from h* per decision\n(the paper's mechanism)",
        ),
        ("pair_entropy", "mean pair entropy of P(c_ij), bits\n(how uncertain the belief is)"),
        ("hstar_multi_share", "share of h*'s objects spanning ≥ 2 true bricks\n(ground truth)"),
    )
    scatter = None
    for ax, (col, label) in zip(axes, measures, strict=True):
        x = pd.to_numeric(table[col], errors="coerce") if col in table else effect * np.nan
        yerr = np.vstack([(effect - lo).fillna(0), (hi - effect).fillna(0)])
        ax.errorbar(x, effect, yerr=yerr, fmt="none", ecolor="0.6", elinewidth=1, capsize=3)
        scatter = ax.scatter(
            x, effect, c=colour.fillna(0), cmap="viridis", vmin=0, vmax=1, s=45, zorder=3
        )
        for k, (xi, yi) in enumerate(zip(x, effect, strict=True)):
            if np.isfinite(xi) and np.isfinite(yi):
                ax.annotate(
                    str(k + 1),
                    (xi, yi),
                    xytext=(4, 3),
                    textcoords="offset points",
                    fontsize=8,
                    clip_on=False,
                )
        ax.margins(x=0.25, y=0.1)
        ax.axhline(0.0, color="k", lw=0.8, ls="--")
        ax.set_xlabel(label, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("best object − best composition\n(bricks moved per scene, 95% CI)")
    if scatter is not None:
        bar = fig.colorbar(scatter, ax=list(axes), shrink=0.9)
        bar.set_label("best composition: share of episodes\nwith a stop (real or counterfactual)")
    fig.suptitle("Regime map: where Eq. 3 beats Eq. 2, one point per condition", fontsize=11)
    # Numbers at the points, names in one key below: conditions that lie close together would
    # print their names over each other.
    key = "   ".join(f"{k + 1} {name}" for k, name in enumerate(condition_names(table)))
    fig.text(0.45, -0.04, key, ha="center", va="top", fontsize=8, wrap=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def write_regime(conditions: Sequence[tuple[str, Path]], out: Path, seed: int = 0) -> pd.DataFrame:
    """Write ``regime.csv``, ``regime.md`` and ``regime_map.png`` into ``out``; return the table."""
    out = Path(out)
    table = regime_table(conditions, seed)
    store.atomic_write_text(out / REGIME_CSV, table.to_csv(index=False))
    store.atomic_write_text(out / REGIME_MD, regime_markdown(table))
    draw_regime_map(table, out / REGIME_PNG)
    return table
