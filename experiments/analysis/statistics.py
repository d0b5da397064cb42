"""Statistics of a comparison run, computed from its tables alone (no simulation).

Tests (``successes`` = bricks moved per episode):
- the paper's unpaired two-sided Mann-Whitney U test between every pair of agents;
- the Wilcoxon signed-rank test on the paired design (same scene, two agents);
- the mean paired difference in successes with a BCa bootstrap confidence interval.

Clutter-removal figures, as clearing benchmarks report them (:func:`clearing_metrics`, from
``episodes.csv`` alone): grasp success per attempt, percent of the pile cleared, completion
rate, action efficiency and picks per hour on the paper's robot (:data:`PICK_SECONDS`).
"""

from __future__ import annotations

import itertools
import math
import warnings
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as sst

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


PICK_SECONDS = 79.9
"""Seconds per executed grasp on the reference robot: the paper's measured average of one
complete object-moving operation (image processing, segmentation, sampling and moving the
object; Sec. V-c). The time model of :func:`clearing_metrics`: every attempt, successful or not,
takes this long, and a stop takes no time (the episode ends there)."""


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


def mean_ci(
    x: np.ndarray,
    rng: np.random.Generator,
    confidence_level: float = 0.95,
    n_resamples: int = 9999,
) -> dict[str, Any]:
    """``mean(x)`` with a BCa bootstrap confidence interval (percentile where BCa fails).

    Constant samples have the degenerate interval ``[m, m]``; fewer than two values have none
    (``None``). Returns ``value``, ``ci_low``, ``ci_high`` and the ``method`` used.
    """
    d = np.asarray(x, dtype=np.float64)
    if len(d) == 0:
        return {"value": None, "ci_low": None, "ci_high": None, "method": "none"}
    value = float(d.mean())
    if len(d) < 2:
        return {"value": value, "ci_low": None, "ci_high": None, "method": "none"}
    if np.all(d == d[0]):
        return {"value": value, "ci_low": value, "ci_high": value, "method": "degenerate"}
    # BCa, or the percentile interval where BCa is undefined (e.g. very few distinct values).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for method in ("BCa", "percentile"):
            ci = sst.bootstrap(
                (d,),
                np.mean,
                confidence_level=confidence_level,
                n_resamples=n_resamples,
                method=method,
                rng=rng,
            ).confidence_interval
            if np.isfinite(ci.low) and np.isfinite(ci.high):
                break
    return {"value": value, "ci_low": _float(ci.low), "ci_high": _float(ci.high), "method": method}


def paired_effect(
    x: np.ndarray,
    y: np.ndarray,
    rng: np.random.Generator,
    confidence_level: float = 0.95,
    n_resamples: int = 9999,
) -> dict[str, Any]:
    """Mean paired difference ``mean(x - y)`` with a BCa bootstrap confidence interval
    (:func:`mean_ci` of the differences)."""
    d = np.asarray(x, dtype=np.float64) - np.asarray(y, dtype=np.float64)
    return {
        "statistic": "mean paired difference in successes (a - b)",
        "n_pairs": len(d),
        "confidence_level": confidence_level,
        **mean_ci(d, rng, confidence_level, n_resamples),
    }


def _ratio(num: float, den: float) -> float | None:
    return float(num) / float(den) if den else None


def clearing_metrics(rows: pd.DataFrame, pick_seconds: float = PICK_SECONDS) -> dict[str, Any]:
    """The clutter-removal figures of a set of episodes (one agent's), pooled over them.

    A brick is *cleared* when it is no longer on the table at the end of the episode
    (``bricks_initial - bricks_left``: in the tray, or knocked off the table).

    ``attempts`` counts every action (grasps and, on BrickPile-v1, pushes); ``pushes`` (a
    column of runs since BrickPile-v1; 0 when absent) how many of them were pushes.

    Returns:
        ``grasp_success`` = successes / grasps (grasps = attempts - pushes: the share that put a
        brick in the tray); ``cleared_percent`` = 100 * cleared / bricks_initial;
        ``completion`` = share of episodes that cleared every brick within the move budget
        (``bricks_left == 0``); ``action_efficiency`` = cleared / attempts (bricks per action,
        pushes counted as actions, as VPG's action efficiency; above the grasp success when
        grasps clear two bricks); ``picks_per_hour`` = successes per hour when every action
        takes ``pick_seconds`` (:data:`PICK_SECONDS`), i.e.
        ``3600 / pick_seconds * successes / attempts``. ``None`` where a denominator is 0, and
        for the pile figures of a table without ``bricks_initial`` / ``bricks_left``.

    Raises:
        ValueError: For ``pick_seconds <= 0``.
    """
    if not pick_seconds > 0:
        raise ValueError(f"pick_seconds={pick_seconds} must be positive")
    successes = float(rows["successes"].sum())
    attempts = float(rows["attempts"].sum())
    pushes = float(rows["pushes"].fillna(0).sum()) if "pushes" in rows.columns else 0.0
    out: dict[str, Any] = {
        "grasp_success": _ratio(successes, attempts - pushes),
        "cleared_percent": None,
        "completion": None,
        "action_efficiency": None,
        "picks_per_hour": _ratio(successes, attempts * pick_seconds / 3600.0),
    }
    if {"bricks_initial", "bricks_left"} <= set(rows.columns):  # every run since they exist
        initial = float(rows["bricks_initial"].sum())
        cleared = initial - float(rows["bricks_left"].sum())
        out["cleared_percent"] = None if not initial else 100.0 * cleared / initial
        out["completion"] = _ratio(int((rows["bricks_left"] == 0).sum()), len(rows))
        out["action_efficiency"] = _ratio(cleared, attempts)
    return out


def counterfactual_early(episodes: pd.DataFrame) -> dict[str, dict[str, int]]:
    """Per acting agent, how often each agent stopped (or would have) with bricks left.

    ``result[acting][other]`` sums ``cf_early_<other>`` over ``acting``'s episodes that asked
    ``other`` (an empty cell: the episode was played before ``other`` was in the run, see
    :func:`counterfactual_asked`): the paper's "would have finished early" counts
    (``other == acting``: its real early finishes).
    """
    cols = sorted(c for c in episodes.columns if c.startswith("cf_early_"))
    out: dict[str, dict[str, int]] = {}
    for agent in agents_of(episodes):
        rows = episodes[episodes["agent"] == agent]
        out[agent] = {c[len("cf_early_") :]: int(rows[c].dropna().sum()) for c in cols}
    return out


def counterfactual_asked(episodes: pd.DataFrame) -> dict[str, dict[str, int]]:
    """``result[acting][other]``: how many of ``acting``'s episodes asked ``other`` (have a
    ``cf_early_<other>`` value); fewer than its episodes when ``other`` joined the run later."""
    cols = sorted(c for c in episodes.columns if c.startswith("cf_early_"))
    return {
        agent: {
            c[len("cf_early_") :]: int(episodes.loc[episodes["agent"] == agent, c].notna().sum())
            for c in cols
        }
        for agent in agents_of(episodes)
    }


def counterfactual_gaps(episodes: pd.DataFrame) -> list[str]:
    """In words, the counterfactual cells a run lacks (empty: every episode asked every agent).

    Episodes played before an agent was added to the run never asked it; its counts on them
    are unknown, not 0.
    """
    gaps = []
    total = episodes["agent"].value_counts().to_dict() if len(episodes) else {}
    for acting, row in counterfactual_asked(episodes).items():
        for other, asked in row.items():
            if asked < total[acting]:
                gaps.append(
                    f"the decisions {other} would have made in {total[acting] - asked} of the "
                    f"{total[acting]} episodes of {acting} (played before {other} was in the "
                    f"run): its counterfactual early finishes count only the {asked} that asked it"
                )
    return gaps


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


REPEAT_COLUMNS = ("agent", "scene", "step", "stop", "reward", "action_x", "action_y", "action_yaw")
"""Columns of ``decisions.csv`` that :func:`repeated_failures` reads."""


def wilson_interval(
    successes: int, trials: int, digits: int | None = None
) -> tuple[float, float] | None:
    """The 95% Wilson score interval of a success share (SciPy's ``binomtest``), rounded to
    ``digits`` when given; ``None`` for no trials."""
    if trials == 0:
        return None
    ci = sst.binomtest(int(successes), int(trials)).proportion_ci(method="wilson")
    if digits is None:
        return float(ci.low), float(ci.high)
    return round(float(ci.low), digits), round(float(ci.high), digits)


def repeated_failures(decisions: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """Per agent, how often the decision right after a failed grasp repeats that grasp.

    A post-failure decision is one whose previous decision in the episode was a grasp with
    reward 0; it repeats the failure when it is a grasp within ``agents.tracker.same_grasp``'s
    tolerances (1 cm, 0.15 rad) of it. Returns ``{agent: {"post_failure", "repeated", "share",
    "ci_low", "ci_high"}}`` (Wilson 95% interval; share and interval ``None`` when no decision
    followed a failure); ``{}`` when the table lacks :data:`REPEAT_COLUMNS`.
    """
    from agents.tracker import same_grasp

    if decisions is None or not set(REPEAT_COLUMNS) <= set(decisions.columns):
        return {}
    out: dict[str, dict[str, Any]] = {}
    for agent, rows in decisions.groupby("agent", sort=False):
        n = k = 0
        for _, ep in rows.sort_values(["scene", "step"]).groupby("scene", sort=False):
            prev = None
            for r in ep.itertuples(index=False):
                if prev is not None and not bool(prev.stop) and not float(prev.reward) > 0:
                    n += 1
                    a = (r.action_x, r.action_y, 0.0, r.action_yaw)
                    b = (prev.action_x, prev.action_y, 0.0, prev.action_yaw)
                    k += int(not bool(r.stop) and same_grasp(a, b))
                prev = r
        ci = wilson_interval(k, n)
        out[str(agent)] = {
            "post_failure": n,
            "repeated": k,
            "share": k / n if n else None,
            "ci_low": ci[0] if ci else None,
            "ci_high": ci[1] if ci else None,
        }
    return out


CALIBRATION_BINS = 10
"""Equal-width bins of the chosen grasps' predicted value in :func:`value_calibration`."""

CALIBRATION_COLUMNS = ("agent", "stop", "expected_utility", "reward")
"""Columns of ``decisions.csv`` that :func:`value_calibration` reads."""


def value_calibration(
    decisions: pd.DataFrame | None, bins: int = CALIBRATION_BINS
) -> dict[str, dict[str, Any]]:
    """Per acting agent: its executed grasps' predicted value (``expected_utility``: EU for
    the Eq. 3 rules, P(exists) * U for best-object; pushes, ``primitive`` "push", left out:
    their value is the next grasp's, their reward 0) against their reward (a brick moved), in
    ``bins`` equal-width bins of the prediction, with the expected calibration error
    (``experiments.evaluate.quality.expected_calibration_error``: the count-weighted mean
    |predicted - realised| over the bins). Agents whose values leave [0, 1] are reported without
    bins (``note``). Empty without the columns."""
    from experiments.evaluate.quality import expected_calibration_error, reliability_table

    if decisions is None or not set(CALIBRATION_COLUMNS) <= set(decisions.columns):
        return {}
    out: dict[str, dict[str, Any]] = {}
    for agent, rows in decisions.groupby("agent", sort=True):
        done = rows[~rows["stop"].astype(bool)]
        if "primitive" in done.columns:  # a push's value is not a grasp's success
            done = done[done["primitive"] != "push"]
        value = done["expected_utility"].to_numpy(dtype=np.float64)
        moved = (done["reward"].to_numpy(dtype=np.float64) > 0).astype(np.float64)
        entry: dict[str, Any] = {"grasps": int(len(done)), "ece": None, "bins": []}
        if not len(done):
            out[str(agent)] = entry
            continue
        if not np.all((value >= 0.0) & (value <= 1.0)):
            out[str(agent)] = {**entry, "note": "values outside [0, 1]"}
            continue
        for lo, hi, n, p, o in reliability_table(value, moved, bins):
            entry["bins"].append(
                {"low": float(lo), "high": float(hi), "n": int(n), "predicted": _float(p),
                 "realised": _float(o)}
            )  # fmt: skip
        entry["ece"] = _float(expected_calibration_error(value, moved, bins))
        entry["predicted_mean"] = float(value.mean())
        entry["realised_mean"] = float(moved.mean())
        out[str(agent)] = entry
    return out


def pair_generator(seed: int, a: str, b: str) -> np.random.Generator:
    """The bootstrap generator of the pair ``a``, ``b``: its own stream, keyed by ``seed`` and
    the two names (in either order), so that a pair's interval does not depend on which other
    agents a run holds. (Before, one generator served the pairs in turn, and an agent added to
    a run moved every later pair's interval in its last digits.)"""
    from experiments.protocol import derive_seed

    return np.random.default_rng(derive_seed(seed, *sorted((a, b))))


def summarize(
    episodes: pd.DataFrame, decisions: pd.DataFrame | None = None, seed: int = 0
) -> dict[str, Any]:
    """Everything ``summary.json`` holds.

    Args:
        episodes: The episode table (``agent, scene, successes, attempts, finished_early``, and
            ``cf_early_<agent>`` columns).
        decisions: The decision table, for stage timings (``None``: left out).
        seed: Root seed of the bootstrap's generators (one per pair, :func:`pair_generator`).

    Returns:
        ``agents`` (per-agent figures, :func:`clearing_metrics` among them),
        ``mann_whitney``, ``wilcoxon``, ``effect_size``, ``counterfactual_early``,
        ``counterfactual_asked`` (:func:`counterfactual_asked`), ``counterfactual_missing``
        (:func:`counterfactual_gaps`), ``pick_seconds``, ``timings`` and
        ``repeated_failures`` (:func:`repeated_failures`) and ``value_calibration``
        (:func:`value_calibration`).
    """
    succ = successes_by_agent(episodes)
    cf = counterfactual_early(episodes)
    asked = counterfactual_asked(episodes)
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
                **clearing_metrics(rows),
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
        eff.append({"a": a, "b": b, **paired_effect(x, y, pair_generator(seed, a, b))})
    return {
        "agents": agents,
        "mann_whitney": mw,
        "wilcoxon": wx,
        "effect_size": eff,
        "counterfactual_early": cf,
        "counterfactual_asked": asked,
        "counterfactual_missing": counterfactual_gaps(episodes),
        "pick_seconds": PICK_SECONDS,
        "timings": timing_summary(decisions) if decisions is not None else {},
        "repeated_failures": repeated_failures(decisions) if decisions is not None else {},
        "value_calibration": value_calibration(decisions),
    }
