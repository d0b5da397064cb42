"""The result tables of README.md and results/README.md, written from the shipped folders.

    python -m experiments.claims            # rewrite every generated block
    python -m experiments.claims --check    # exit 1 naming each cell that differs, else 0

A generated block is the text between two marker lines::

    <!-- begin generated: KEY -->
    | ... the table ... |
    <!-- end generated: KEY -->

Prose stays hand-written outside the markers; inside, every cell comes from the tables of a
results folder (``regime.csv``, ``summary.json``, ``episodes.csv``, ``decisions.csv``,
``env.json``, ``config.json``), never from prose: the commit of a folder is its ``env.json``'s,
and of a row the ``commit`` its episodes recorded (``episodes.csv``, runs made since the column
exists). An agent that was not asked in every episode of a folder was added by a later
invocation, whose commit a folder made before the column does not record: its rows say
``not recorded``.

:data:`REGISTRY` maps each KEY to its folder (under ``results/``) and a function of that
folder returning a :class:`Table`; another folder's table is one :func:`register` away.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments import store
from experiments.analysis.statistics import (
    mann_whitney,
    paired_effect,
    successes_by_agent,
    wilcoxon_paired,
)
from experiments.protocol import sampler_string

ROOT = Path(__file__).resolve().parents[1]
"""The repository: the documents and ``results/`` are read from here by default."""

DOCUMENTS = ("README.md", "results/README.md")
"""The documents whose generated blocks are written and checked (relative to the root)."""

RESULTS = "results"

BEGIN = "<!-- begin generated: {key} -->"
END = "<!-- end generated: {key} -->"
_MARKER = re.compile(r"^<!-- (begin|end) generated: ([A-Za-z0-9_.-]+) -->$")

NOT_RECORDED = "not recorded"


@dataclass(frozen=True)
class Table:
    """A markdown table: its header, one alignment per column (``"l"`` or ``"r"``) and rows
    of cells (strings without ``|``)."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    align: str = ""

    def __post_init__(self) -> None:
        width = len(self.header)
        for row in self.rows:
            if len(row) != width:
                raise ValueError(f"row {row!r} has {len(row)} cells, the header {width}")
        if self.align and len(self.align) != width:
            raise ValueError(f"align {self.align!r} has not {width} columns")

    def markdown(self) -> str:
        """The table as markdown lines (no trailing newline)."""
        align = self.align or "l" * len(self.header)
        rule = "|" + "|".join("---:" if a == "r" else "---" for a in align) + "|"
        lines = ["| " + " | ".join(self.header) + " |", rule]
        lines += ["| " + " | ".join(row) + " |" for row in self.rows]
        return "\n".join(lines)


TableFunction = Callable[[Path], Table]


@dataclass(frozen=True)
class Entry:
    """A registered table: the folder under ``results/`` it is made from, and how."""

    folder: str
    make: TableFunction


REGISTRY: dict[str, Entry] = {}
"""KEY -> the folder and the function writing the block of that KEY."""


def register(key: str, folder: str) -> Callable[[TableFunction], TableFunction]:
    """Register ``function(folder path) -> Table`` as the block ``key`` (a decorator).

    Raises:
        ValueError: If ``key`` is taken or not a marker-safe name.
    """
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", key):
        raise ValueError(f"key {key!r} must be letters, digits, '_', '.' or '-'")
    if key in REGISTRY:
        raise ValueError(f"key {key!r} is registered already")

    def add(function: TableFunction) -> TableFunction:
        REGISTRY[key] = Entry(folder, function)
        return function

    return add


# --- formatting -------------------------------------------------------------------------------

MINUS = "−"


def _nan(x: Any) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def num(x: Any, digits: int = 2, sign: bool = False) -> str:
    """A number with ``digits`` decimals, a typographic minus and, with ``sign``, a plus."""
    if _nan(x):
        return "–"
    text = f"{float(x):+.{digits}f}" if sign else f"{float(x):.{digits}f}"
    if text.lstrip("+-").strip("0.") == "":  # -0.00 and +0.00 alike
        text = ("+" if sign else "") + text.lstrip("+-")
    return text.replace("-", MINUS)


def interval(value: Any, low: Any, high: Any, sign: bool = False) -> str:
    """``value [low, high]``."""
    return f"{num(value, sign=sign)} [{num(low, sign=sign)}, {num(high, sign=sign)}]"


def pct(x: Any, digits: int = 0) -> str:
    """A share as a percentage."""
    return "–" if _nan(x) else f"{100 * float(x):.{digits}f}%"


def pval(p: Any) -> str:
    """A p value: two decimals from 0.1, three from 0.01, one significant digit below, and
    ``< 1e-4`` (or the power of ten) below 1e-4."""
    if _nan(p):
        return "–"
    p = float(p)
    if p >= 0.995:
        return "1.0"
    if p >= 0.1:
        return f"{p:.2f}"
    if p >= 0.01:
        return f"{p:.3f}"
    if p >= 1e-4:
        return f"{p:.1g}" if p >= 1e-3 else f"{p:.4f}".rstrip("0")
    if p == 0:
        return "< 1e-300"
    exponent = math.floor(math.log10(p)) + 1
    return f"< 1e{exponent}" if exponent < -4 else "< 1e-4"


def p_is(p: Any) -> str:
    """``p = x`` or ``p < x``."""
    text = pval(p)
    return f"p {text}" if text.startswith("<") else f"p = {text}"


def share_of(k: int, n: int) -> str:
    """``k / n (x.x%)``."""
    return f"{k} / {n} ({pct(k / n, 1) if n else '–'})"


# --- reading the folders ----------------------------------------------------------------------


def regime(folder: Path) -> pd.DataFrame:
    """A sweep's ``regime.csv``, indexed by condition."""
    return pd.read_csv(Path(folder) / "regime.csv").set_index("condition")


def summary(folder: Path) -> dict[str, Any]:
    """A run's ``summary.json``."""
    return json.loads((Path(folder) / "summary.json").read_text(encoding="utf-8"))


def agent_summary(s: dict[str, Any], agent: str) -> dict[str, Any]:
    """The ``agents`` entry of one agent."""
    for row in s["agents"]:
        if row["agent"] == agent:
            return row
    raise KeyError(f"no agent {agent!r} in the summary")


def pair(s: dict[str, Any], section: str, a: str, b: str) -> tuple[dict[str, Any], float]:
    """The ``section`` entry (``effect_size``, ``wilcoxon``, ``mann_whitney``) of ``a`` against
    ``b``, and the sign that turns it into ``a − b`` (the summary stores each pair once)."""
    for row in s[section]:
        if (row["a"], row["b"]) == (a, b):
            return row, 1.0
        if (row["a"], row["b"]) == (b, a):
            return row, -1.0
    raise KeyError(f"no {section} entry for {a} and {b}")


def effect(s: dict[str, Any], a: str, b: str) -> str:
    """The mean paired difference ``a − b`` with its interval."""
    row, sign = pair(s, "effect_size", a, b)
    lo, hi = sorted((sign * row["ci_low"], sign * row["ci_high"]))
    return interval(sign * row["value"], lo, hi, sign=True)


def commits(folder: Path) -> dict[str, str]:
    """Per agent of a run folder, the commit(s) its episodes were played at (short ids).

    From ``episodes.csv``'s ``commit`` where recorded; else the folder's ``env.json`` commit
    for agents asked in every episode, and :data:`NOT_RECORDED` for agents added later.
    """
    folder = Path(folder)
    episodes = pd.read_csv(folder / store.EPISODES_CSV)
    env = json.loads((folder / store.ENV_FILE).read_text(encoding="utf-8"))
    first = (env.get("source") or {}).get("commit")
    out: dict[str, str] = {}
    for agent in sorted(episodes["agent"].unique()):
        mine = episodes[episodes["agent"] == agent]
        recorded = mine["commit"].dropna() if "commit" in mine else pd.Series(dtype=str)
        asked = episodes.get(f"cf_early_{agent}")
        if len(recorded) == len(mine) and len(mine):
            out[agent] = ", ".join(f"`{c[:7]}`" for c in sorted(set(recorded)))
        elif asked is not None and asked.isna().any():
            out[agent] = NOT_RECORDED
        else:
            out[agent] = f"`{first[:7]}`" if first else NOT_RECORDED
    return out


def folder_commit(folder: Path) -> str:
    """The commits of a folder's agents, joined (one when all agree)."""
    values = sorted(set(commits(folder).values()))
    return "; ".join(values)


# --- the blocks -------------------------------------------------------------------------------

BO, BC, RANDOM = "best-object", "best-composition", "random"

PAPER_LABELS = {
    "sim": "`sim`: pair model trained on simulated objects",
    "osd": "`osd`: trained on real household scenes (the paper's setup)",
    "real": "`real`: the same model, real-frame pixel settings",
}


@register("readme-paper", "paper")
def readme_paper(folder: Path) -> Table:
    """README: the paper's condition with the three perception presets."""
    t = regime(folder)
    rows = []
    for name, label in PAPER_LABELS.items():
        r = t.loc[name]
        rows.append(
            (
                label,
                str(int(r["scenes"])),
                num(r[f"mean_{BO}"]),
                num(r[f"mean_{BC}"]),
                interval(r["effect"], r["effect_lo"], r["effect_hi"], sign=True),
                pval(r["mw_p"]),
                pval(r["wilcoxon_p"]),
                pct(r[f"early_{BC}"]),
                num(r[f"mean_{RANDOM}"]),
                pval(r["random_p"]),
            )
        )
    header = (
        "perception", "scenes", "best object (Eq. 3)", "best composition (Eq. 2)",
        "BO − BC, paired [95% CI]", "Mann-Whitney p", "Wilcoxon p (paired)",
        "best composition finishes early", "random", "BO vs random, MW p",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrrrlrrrrr")


@register("paper", "paper")
def paper_full(folder: Path) -> Table:
    """results/README: the paper's condition, every column."""
    t = regime(folder)
    rows = []
    for name in PAPER_LABELS:
        r = t.loc[name]
        rows.append(
            (
                f"`{name}`",
                str(int(r["scenes"])),
                num(r[f"mean_{BO}"]),
                num(r[f"mean_{BC}"]),
                interval(r["effect"], r["effect_lo"], r["effect_hi"], sign=True),
                pval(r["mw_p"]),
                pval(r["wilcoxon_p"]),
                pct(r[f"early_{BC}"]),
                pct(r[f"early_{BO}"]),
                num(r[f"mean_{RANDOM}"]),
                pval(r["random_p"]),
                pct(r["hstar_valid_share"]),
                num(r["missing_graspable"]),
                pct(r["grasp_success"]),
                folder_commit(Path(folder) / name),
            )
        )
    header = (
        "perception", "scenes", "best object", "best composition", "BO − BC, paired [95% CI]",
        "Mann-Whitney p", "Wilcoxon p (paired)", "BC early", "BO early", "random",
        "BO vs random, MW p", "h* holds a valid grasp",
        "graspable objects missing from h* per decision", "grasps that moved a brick", "commit",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrrrlrrrrrrrrrl")


def _condition_cells(r: pd.Series) -> tuple[str, ...]:
    return (
        str(int(r["scenes"])),
        num(r[f"mean_{BO}"]),
        num(r[f"mean_{BC}"]),
        interval(r["effect"], r["effect_lo"], r["effect_hi"], sign=True),
        pval(r["mw_p"]),
        pval(r["wilcoxon_p"]),
        pct(r[f"early_{BC}"]),
        pct(r[f"early_{BO}"]),
        num(r[f"mean_{RANDOM}"]),
        pval(r["random_p"]),
    )


_CONDITION_HEADER = (
    "scenes", "best object", "best composition", "BO − BC [95% CI]", "Mann-Whitney p",
    "Wilcoxon p", "BC early", "BO early", "random", "BO vs random, MW p",
)  # fmt: skip

LEAD_CONDITIONS = {
    "osd-t1-bin-1colour": "as trained (temperature 1), one colour",
    "osd-t1-bin-4colour": "as trained, four colours",
    "osd-t4-bin-1colour": "softened (temperature 4), one colour",
}
"""The perception axis' N = 100 conditions, as the README names them."""


@register("readme-perception", "perception_regime")
def readme_perception(folder: Path) -> Table:
    """README: the N = 100 conditions of the perception axis (seed 0)."""
    t = regime(folder)
    rows = [(label, *_condition_cells(t.loc[name])) for name, label in LEAD_CONDITIONS.items()]
    return Table(("bin, `osd` model", *_CONDITION_HEADER), tuple(rows), "lrrrlrrrrrr")


@register("perception-regime", "perception_regime")
def perception_regime(folder: Path) -> Table:
    """results/README: every condition of the perception axis."""
    t = regime(folder)
    rows = []
    for name, r in t.iterrows():
        rows.append(
            (
                f"`{name}`",
                *_condition_cells(r),
                pct(r["hstar_valid_share"]),
                num(r["missing_graspable"]),
                pct(r["grasp_success"]),
            )
        )
    header = (
        "condition", *_CONDITION_HEADER, "h* holds a valid grasp",
        "graspable objects missing from h*", "grasps that moved a brick",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrrrlrrrrrrrrr")


@register("n100", "n100")
def n100(folder: Path) -> Table:
    """results/README: the paper's comparison against the shipped N = 100 run."""
    s = summary(folder)
    bo, bc = agent_summary(s, BO), agent_summary(s, BC)
    mw, _ = pair(s, "mann_whitney", BO, BC)
    w, _ = pair(s, "wilcoxon", BO, BC)
    n = bo["episodes"]
    rows = (
        ("best object (Eq. 3), bricks moved per scene", "higher (Fig. 5)",
         f"mean {num(bo['mean'])}, median {bo['median']:g}"),
        ("best composition (Eq. 2)", "lower", f"mean {num(bc['mean'])}, median {bc['median']:g}"),
        ("BO − BC, paired [95% CI]", "—", f"{effect(s, BO, BC)}, Wilcoxon {p_is(w['p'])}"),
        ("Mann-Whitney U, best object vs best composition (two-sided)", "p = 0.029",
         f"U = {min(mw['U'], n * n - mw['U']):g}, {p_is(mw['p'])}"),
        ("early finishes, best composition (real / counterfactual)", "10 / 23",
         f"{bc['finished_early']} / {bc['would_stop_on_others']}"),
        ("oracle (true segmentation)", "—", f"mean {num(agent_summary(s, 'oracle')['mean'])}"),
        ("random valid grasp from a random particle", "—",
         f"mean {num(agent_summary(s, RANDOM)['mean'])}"),
        ("grasps that moved a brick: best object / oracle / random", "—",
         " / ".join(pct(agent_summary(s, a)["grasp_success"]) for a in (BO, "oracle", RANDOM))),
        ("commit (`env.json`)", "—", folder_commit(folder)),
    )  # fmt: skip
    return Table(
        (
            "",
            "paper (10 scenes per method, real robot)",
            f"brickpile ({n} paired scenes per agent)",
        ),
        rows,
    )


REGIME_ENV = {
    "default": "`{}`",
    "one-colour": "`palette=1`",
    "bin": '`layout="bin"`',
    "one-colour-bin": '`palette=1, layout="bin"`',
    "two-colour-bin": '`palette=2, layout="bin"`',
    "one-colour-bin-ideal": '`palette=1, layout="bin", sensor="ideal"`',
    "one-colour-bin-20": '`palette=1, layout="bin"`, 20 bricks',
}


@register("regime", "regime")
def regime_map(folder: Path) -> Table:
    """results/README: the physical regime map."""
    t = regime(folder)
    rows = []
    for name, r in t.iterrows():
        env = json.loads(r["env"])
        spelled = ", ".join(f"{k}={json.dumps(v)}" for k, v in env.items())
        rows.append(
            (
                str(name),
                f"`{spelled}`" if spelled else "`{}`",
                str(int(r["n_bricks"])),
                str(int(r["scenes"])),
                num(r[f"mean_{BO}"]),
                num(r[f"mean_{BC}"]),
                interval(r["effect"], r["effect_lo"], r["effect_hi"], sign=True),
                pval(r["mw_p"]),
                pval(r["wilcoxon_p"]),
                f"{pct(r[f'early_{BC}'])} / {pct(r[f'cf_early_{BC}'])}",
                pct(r[f"early_{BO}"]),
                pct(r["disagreement"]),
                pct(r["hstar_multi_share"]),
                f"{pct(r['grasp_success'])} / {pct(r['collided_share'])}",
            )
        )
    header = (
        "condition", "env", "bricks", "scenes", "best object", "best composition",
        "BO − BC [95% CI]", "Mann-Whitney p", "Wilcoxon p", "BC early (real / cf)",
        "BO early (real)", "rules disagree", "h* objects spanning ≥ 2 bricks",
        "grasps: success / collided",
    )  # fmt: skip
    return Table(header, tuple(rows), "llrrrrlrrlrrrl")


TRACKED = {
    "default": "default (four colours, open table, `sim` model)",
    "sim-bin-1colour": "one colour, bin, `sim` model",
    "osd-bin-1colour": "one colour, bin, `osd` model as trained (the paper's condition)",
}
TRACKED_AGENT = "best-object-tracked"


def _tracked_rows(folder: Path, full: bool) -> tuple[tuple[str, ...], ...]:
    rows = []
    for name, label in TRACKED.items():
        s = summary(Path(folder) / name)
        w, _ = pair(s, "wilcoxon", TRACKED_AGENT, BO)
        rep = s["repeated_failures"]

        def repeats(agent: str, rep: dict = rep) -> str:
            r = rep[agent]
            return share_of(r["repeated"], r["post_failure"])

        cells = [
            label,
            num(agent_summary(s, BO)["mean"]),
            num(agent_summary(s, TRACKED_AGENT)["mean"]),
            effect(s, TRACKED_AGENT, BO),
            pval(w["p"]),
            repeats(BO),
            repeats(TRACKED_AGENT),
        ]
        if full:
            cells.append(folder_commit(Path(folder) / name))
        rows.append(tuple(cells))
    return tuple(rows)


_TRACKED_HEADER = (
    "condition", "best object", "tracked", "tracked − BO, paired [95% CI]", "Wilcoxon p",
    "repeats of a failed grasp: BO", "tracked",
)  # fmt: skip


@register("readme-tracked", "tracked")
def readme_tracked(folder: Path) -> Table:
    """README: best object on the tracked belief against one frame."""
    return Table(_TRACKED_HEADER, _tracked_rows(folder, full=False), "lrrlrll")


@register("tracked", "tracked")
def tracked(folder: Path) -> Table:
    """results/README: the same, with each folder's commit."""
    return Table((*_TRACKED_HEADER, "commit"), _tracked_rows(folder, full=True), "lrrlrlll")


LEARNED = {
    "default": "default (`sim` model)",
    "osd-bin-1colour": "paper's condition (`osd` model, one-colour bin)",
}
DETECTOR = "learned-grasp"


def _moved(s: dict[str, Any], agent: str) -> str:
    a = agent_summary(s, agent)
    return share_of(int(a["total"]), int(a["attempts"]))


@register("learned", "learned")
def learned(folder: Path) -> Table:
    """README and results/README: best object against the segmentation-free detector."""
    rows = []
    for name, label in LEARNED.items():
        s = summary(Path(folder) / name)
        w, _ = pair(s, "wilcoxon", BO, DETECTOR)
        rows.append(
            (
                label,
                num(agent_summary(s, BO)["mean"]),
                num(agent_summary(s, DETECTOR)["mean"]),
                num(agent_summary(s, RANDOM)["mean"]),
                effect(s, BO, DETECTOR),
                pval(w["p"]),
                _moved(s, DETECTOR),
                _moved(s, BO),
                commits(Path(folder) / name)[DETECTOR],
            )
        )
    header = (
        "condition", "best object", "learned-grasp", "random", "BO − learned-grasp [95% CI]",
        "Wilcoxon p", "learned-grasp's attempts that moved a brick", "best object's", "commit",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrrrlrlll")


@register("ppo", "learned/default")
def ppo(folder: Path) -> Table:
    """results/README: the PPO slot policy in the default condition."""
    s = summary(folder)
    c = commits(folder)
    rows = []
    for agent in ("ppo", BO, RANDOM):
        vs_bo = "" if agent == BO else effect(s, agent, BO)
        if agent == "ppo":
            vs_bo += f", Wilcoxon {p_is(pair(s, 'wilcoxon', agent, BO)[0]['p'])}"
        vs_random = ""
        if agent != RANDOM:
            vs_random = effect(s, agent, RANDOM)
            vs_random += f", {p_is(pair(s, 'wilcoxon', agent, RANDOM)[0]['p'])}"
        rows.append(
            (agent, num(agent_summary(s, agent)["mean"]), vs_bo, vs_random, _moved(s, agent),
             c[agent])
        )  # fmt: skip
    header = (
        "agent", "bricks per scene", "paired vs best object [95% CI]", "vs random",
        "its attempts that moved a brick", "commit",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrllll")


def _run_folders(results: Path) -> list[Path]:
    """Every folder under ``results`` holding a run's ``env.json`` (links followed)."""
    found = [
        Path(top) for top, _, files in os.walk(results, followlinks=True) if store.ENV_FILE in files
    ]
    return sorted(found)


@register("commits", ".")
def commit_table(results: Path) -> Table:
    """results/README: every shipped run folder (a sweep's conditions as one row when they
    agree), its commit(s), seed, protocol and size."""
    groups: dict[tuple[str, ...], list[tuple[int, int]]] = {}
    for folder in _run_folders(results):
        config = store.load_config(folder)
        episodes = pd.read_csv(folder / store.EPISODES_CSV)
        by_agent = commits(folder)
        later = sorted(a for a, c in by_agent.items() if c == NOT_RECORDED)
        first = sorted({c for c in by_agent.values() if c != NOT_RECORDED})
        relative = folder.relative_to(results)
        sweep = (folder.parent / "regime.csv").exists()
        name = f"`{(relative.parent if sweep else relative).as_posix()}/`"
        key = (name, ", ".join(first) or NOT_RECORDED, ", ".join(later) or "—",
               str(config.seed), str(config.protocol))  # fmt: skip
        groups.setdefault(key, []).append((int(episodes["scene"].nunique()), len(episodes)))
    rows = []
    for key, sizes in groups.items():
        scenes = sorted({n for n, _ in sizes})
        span = str(scenes[0]) if len(scenes) == 1 else f"{scenes[0]}–{scenes[-1]}"
        rows.append((*key, str(len(sizes)), span, str(sum(e for _, e in sizes))))
    header = (
        "folder", "commit (episodes, else `env.json`)", "agents added later (commit not recorded)",
        "seed", "protocol", "runs", "scenes", "episodes",
    )  # fmt: skip
    return Table(header, tuple(rows), "lllrrrrr")


def _scene_slice(folder: Path, first: int) -> dict[str, np.ndarray]:
    """Per agent, its successes on scenes ``first`` and later, ordered by scene."""
    episodes = pd.read_csv(Path(folder) / store.EPISODES_CSV)
    return successes_by_agent(episodes[episodes["scene"] >= first])


CHOSEN_ON = 30
"""Scenes of the 30-scene perception map that chose the N = 100 conditions (0-29)."""


@register("perception-heldout", "perception_regime")
def perception_heldout(folder: Path) -> Table:
    """results/README: the N = 100 conditions on the 70 scenes that did not choose them."""
    rows = []
    for name in LEAD_CONDITIONS:
        succ = _scene_slice(Path(folder) / name, CHOSEN_ON)
        x, y = succ[BO], succ[BC]
        eff = paired_effect(x, y, np.random.default_rng(0))
        rows.append(
            (
                f"`{name}`",
                str(len(x)),
                num(x.mean()),
                num(y.mean()),
                interval(eff["value"], eff["ci_low"], eff["ci_high"], sign=True),
                pval(mann_whitney(x, y)["p"]),
                pval(wilcoxon_paired(x, y)["p"]),
                num(succ[RANDOM].mean()),
                pval(mann_whitney(x, succ[RANDOM])["p"]),
            )
        )
    header = (
        "condition (scenes 30-99)", "scenes", "best object", "best composition",
        "BO − BC [95% CI]", "Mann-Whitney p", "Wilcoxon p", "random", "BO vs random, MW p",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrrrlrrrr")


def auc(score: pd.Series, outcome: pd.Series) -> float:
    """Area under the ROC curve of ``score`` for a binary ``outcome`` (ties count half):
    0.5 is no information."""
    score = pd.to_numeric(score, errors="coerce").to_numpy(dtype=np.float64)
    positive = np.asarray(outcome, dtype=bool)
    n1, n0 = int(positive.sum()), int((~positive).sum())
    if not n1 or not n0:
        return float("nan")
    ranks = pd.Series(score).rank(method="average").to_numpy()
    return float((ranks[positive].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


T4 = "osd-t4-bin-1colour"


def _t4_cells(folder: Path) -> tuple[str, ...]:
    r = regime(folder).loc[T4]
    decisions = pd.read_csv(Path(folder) / T4 / store.DECISIONS_CSV)
    bool_col = {True: True, False: False, "True": True, "False": False}
    stop = decisions["stop"].map(bool_col).astype(bool)
    mine = decisions[(decisions["agent"] == BO) & ~stop]
    moved = mine["reward"] > 0
    stops = decisions[(decisions["agent"] == BC) & stop]
    return (
        f"{num(r[f'mean_{BO}'])} against {num(r[f'mean_{RANDOM}'])}, "
        f"Mann-Whitney {p_is(r['random_p'])}",
        share_of(int(moved.sum()), len(mine)),
        num(auc(mine["existence"], moved)),
        num(auc(mine["success"], moved)),
        num(auc(mine["expected_utility"], moved)),
        f"{stops['scene'].nunique()} of "
        f"{decisions.loc[decisions['agent'] == BC, 'scene'].nunique()}",
        num(pd.to_numeric(stops[f"cf_{BO}_eu"], errors="coerce").median(), 3),
    )


T4_MEASURES = (
    "best object against random (bricks per scene)",
    "best object's grasps that moved a brick",
    "AUC for a moved brick: the chosen object's existence",
    "AUC: its grasp's U",
    "AUC: existence × U (what best object ranks by)",
    "best composition's episodes with a stop",
    "best object's expected utility at those stops (median)",
)


@register("t4-mechanism", "perception_regime")
def t4_mechanism(folder: Path) -> Table:
    """results/README: what best object's gain at temperature 4 is made of, on seed 0 and, where
    played, on the confirmation seed (``results/confirm``)."""
    columns = [("seed 0", _t4_cells(folder))]
    fresh = Path(folder).parent / "confirm"
    if (fresh / T4 / store.DECISIONS_CSV).exists():
        columns.append(("seed 3101 (confirmation)", _t4_cells(fresh)))
    rows = tuple(
        (measure, *(cells[i] for _, cells in columns)) for i, measure in enumerate(T4_MEASURES)
    )
    return Table((f"`{T4}`", *(name for name, _ in columns)), rows, "l" + "r" * len(columns))


CONFIRM_TARGETS = {
    # condition: (best composition early at least, best object early at most, BO vs random:
    # "above" (MW p < 0.01) or "level" (MW p >= 0.05))
    "osd-t1-bin-1colour": (0.30, None, "level"),
    "osd-t1-bin-4colour": (0.20, None, "above"),
    "osd-t4-bin-1colour": (0.50, 0.30, "level"),
}
"""The targets written into results/README.md before the confirmation run was started."""


def holm(p: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p values (in the given order)."""
    order = sorted(range(len(p)), key=lambda i: p[i])
    adjusted = [0.0] * len(p)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p) - rank) * p[i]))
        adjusted[i] = running
    return adjusted


def _yes(ok: bool) -> str:
    return "yes" if ok else "**no**"


CONFIRM_SCENES = 100
"""The scenes per condition the targets were written for; fewer give an interim verdict."""


@register("confirm", "confirm")
def confirm(folder: Path) -> Table:
    """results/README and README: the N = 100 conditions on seed 0 (chosen) and on the
    confirmation seed, and whether each pre-registered target is met. The Holm correction is
    over the three conditions of the targets; one not (yet) played counts as p = 1, the
    correction's most conservative case for the others."""
    chosen = regime(Path(folder).parent / "perception_regime")
    fresh = regime(folder)
    names = [n for n in CONFIRM_TARGETS if n in fresh.index and fresh.loc[n, "scenes"] > 0]
    p = [float(fresh.loc[n, "wilcoxon_p"]) if n in names else 1.0 for n in CONFIRM_TARGETS]
    adjusted = dict(zip(CONFIRM_TARGETS, holm(p), strict=True))
    rows = []
    for name in names:
        bc_min, bo_max, vs_random = CONFIRM_TARGETS[name]
        for label, t in (("0 (chose it)", chosen), ("3101 (confirmation)", fresh)):
            rows.append((f"`{name}`", label, *_condition_cells(t.loc[name]), "", "", "", ""))
        r = fresh.loc[name]
        ahead = r["effect_lo"] > 0 and adjusted[name] < 0.05
        early = r[f"early_{BC}"] >= bc_min and (bo_max is None or r[f"early_{BO}"] <= bo_max)
        floor = r["random_p"] < 0.01 if vs_random == "above" else r["random_p"] >= 0.05
        verdicts = [_yes(ahead), _yes(early), _yes(floor)]
        if int(r["scenes"]) < CONFIRM_SCENES:
            verdicts = [f"{v} (interim: {int(r['scenes'])} scenes)" for v in verdicts]
        rows[-1] = (*rows[-1][:-4], pval(adjusted[name]), *verdicts)
    header = (
        "condition", "seed", *_CONDITION_HEADER, "Wilcoxon p, Holm (3 conditions)",
        "BO ahead: confirmed", "early finishes: target met", "BO vs random: as claimed",
    )  # fmt: skip
    return Table(header, tuple(rows), "llrrrlrrrrrrrlll")


POSES = {
    "osd-bin-1colour": ("paper's condition", "0"),
    "osd-bin-1colour-confirm": ("paper's condition", "7013 (confirmation)"),
    "osd-bin-4colour": ("`osd`, four-colour bin", "0"),
}
"""The folders of ``results/poses`` played in a bin with the `osd` model: condition and seed."""

BG, BG_HSTAR, DETECTOR_AGENT = "best-grasp", "best-grasp-hstar", "learned-grasp"

LEFT_MANY = 6
"""An episode the agent ended itself (a stop, not the move budget) with at least this many
bricks on the table counts as giving up: with 12 bricks and 6 moves every episode that runs
its budget ends with 6 or more, so only stops are counted."""


def _mean_or_dash(s: dict[str, Any], agent: str) -> str:
    try:
        return num(agent_summary(s, agent)["mean"])
    except KeyError:
        return "-"


def _effect_or_dash(s: dict[str, Any], a: str, b: str) -> str:
    try:
        return effect(s, a, b)
    except KeyError:
        return "-"


def _left_many(folder: Path, agent: str) -> str:
    episodes = pd.read_csv(Path(folder) / "episodes.csv")
    mine = episodes[episodes["agent"] == agent]
    gave_up = mine["finished_early"].astype(bool) & (mine["bricks_left"] >= LEFT_MANY)
    return share_of(int(gave_up.sum()), len(mine))


def _ece(s: dict[str, Any], agent: str) -> str:
    return num(s["value_calibration"][agent]["ece"], 3)


def _folder_commits(folder: Path) -> str:
    return ", ".join(sorted({c for v in commits(folder).values() for c in v.split(", ")}))


_POSES_HEADER = (
    "scenes", "best-grasp", "best-grasp-hstar", "best object", "best composition", "random",
    "learned-grasp", "BG − BO [95% CI]", "Mann-Whitney p (BG, BO)", "BG − learned-grasp [95% CI]",
    "BG stops with ≥ 6 left", "BO stops with ≥ 6 left", "ECE of BG's chosen value", "ECE of BO's",
    "commits",
)  # fmt: skip


def _poses_cells(folder: Path) -> tuple[str, ...]:
    """One set of results/poses: the cells of :data:`_POSES_HEADER` (``-`` for an agent not
    played on that set)."""
    s = summary(folder)
    mw, _ = pair(s, "mann_whitney", BG, BO)
    return (
        str(int(agent_summary(s, BG)["episodes"])),
        num(agent_summary(s, BG)["mean"]),
        *(_mean_or_dash(s, a) for a in (BG_HSTAR, BO, BC, RANDOM, DETECTOR_AGENT)),
        effect(s, BG, BO),
        pval(mw["p"]),
        _effect_or_dash(s, BG, DETECTOR_AGENT),
        _left_many(folder, BG),
        _left_many(folder, BO),
        _ece(s, BG),
        _ece(s, BO),
        _folder_commits(folder),
    )


@register("poses", "poses")
def poses(folder: Path) -> Table:
    """results/README and README: Eq. 3 over grasp poses with the `osd` model in the bin: the
    paper's condition on the scenes of seed 0 and on the confirmation seed, and the four-colour
    bin."""
    rows = []
    for name, (condition, seed) in POSES.items():
        sub = Path(folder) / name
        if (sub / "summary.json").exists():
            rows.append((condition, seed, *_poses_cells(sub)))
    return Table(("condition", "seed", *_POSES_HEADER), tuple(rows), "ll" + "rrrrrrr" + "l" * 8)


@register("poses-default", "poses/default")
def poses_default(folder: Path) -> Table:
    """results/README and README: best-grasp beside the other agents in the default condition
    (the `sim` model, four colours, open table), where the rules over hypotheses do well."""
    return Table(_POSES_HEADER, (_poses_cells(Path(folder)),), "rrrrrrr" + "l" * 8)


POSES_SCENES = 100
"""The scenes per set the targets of results/poses were written for; fewer give an interim
verdict."""


def _gave_up_share(folder: Path, agent: str) -> float:
    episodes = pd.read_csv(Path(folder) / "episodes.csv")
    mine = episodes[episodes["agent"] == agent]
    return float((mine["finished_early"].astype(bool) & (mine["bricks_left"] >= LEFT_MANY)).mean())


def _signed_effect(s: dict[str, Any], a: str, b: str) -> tuple[float, float, float]:
    row, sign = pair(s, "effect_size", a, b)
    lo, hi = sorted((sign * row["ci_low"], sign * row["ci_high"]))
    return sign * row["value"], lo, hi


def _played_sets(
    folder: Path, names: Iterable[str], agent: str, scenes: int
) -> Iterator[tuple[str, Path, dict[str, Any], str]]:
    """``(name, its folder, its summary, note)`` for each set of ``names`` played in
    ``folder``; the note says "interim" when ``agent`` has fewer than ``scenes`` episodes."""
    for name in names:
        sub = Path(folder) / name
        if not (sub / "summary.json").exists():
            continue
        s = summary(sub)
        n = int(agent_summary(s, agent)["episodes"])
        yield name, sub, s, "" if n >= scenes else f" (interim: {n} scenes)"


def _paper_checks(s: dict[str, Any], folder: Path) -> list[tuple[str, str, bool]]:
    """The targets written for the paper's condition (both sets) against one set."""
    d, _, _ = _signed_effect(s, BG, BO)
    mw, _ = pair(s, "mann_whitney", BG, BO)
    return [
        ("best-grasp ≥ best object + 1.5, MW p < 0.01", effect(s, BG, BO) + f", MW {p_is(mw['p'])}",
         d >= 1.5 and mw["p"] < 0.01),
        *_shared_checks(s, folder, stretch=True),
    ]  # fmt: skip


def _bin4_checks(s: dict[str, Any], folder: Path) -> list[tuple[str, str, bool]]:
    """The targets written for the four-colour bin (before it ran) against its set."""
    d, lo, _ = _signed_effect(s, BG, BO)
    mw, _ = pair(s, "mann_whitney", BG, BO)
    return [
        ("BG − BO: 95% CI lower bound ≥ −0.1", effect(s, BG, BO), lo >= -0.1),
        ("stretch: BG ahead of best object, MW p < 0.01", f"MW {p_is(mw['p'])}",
         d > 0 and mw["p"] < 0.01),
        *_shared_checks(s, folder, stretch=False),
    ]  # fmt: skip


def _shared_checks(s: dict[str, Any], folder: Path, stretch: bool) -> list[tuple[str, str, bool]]:
    """The targets every bin set shares: level with learned-grasp, rarely giving up, ECE."""
    dl, lol, _ = _signed_effect(s, BG, DETECTOR_AGENT)
    wl, _ = pair(s, "wilcoxon", BG, DETECTOR_AGENT)
    gave_up = _gave_up_share(folder, BG)
    ece = float(s["value_calibration"][BG]["ece"])
    checks = [("BG − learned-grasp: 95% CI above −0.3", effect(s, BG, DETECTOR_AGENT), lol > -0.3)]
    if stretch:
        checks.append(("stretch: BG ahead of learned-grasp, Wilcoxon p < 0.01",
                       f"Wilcoxon {p_is(wl['p'])}", dl > 0 and wl["p"] < 0.01))  # fmt: skip
    checks += [
        ("BG stops with ≥ 6 bricks left in ≤ 10%", pct(gave_up, 1), gave_up <= 0.10),
        ("ECE of BG's chosen value ≤ 0.05", num(ece, 3), ece <= 0.05),
    ]
    return checks


POSES_TARGETS = {
    "osd-bin-1colour": _paper_checks,
    "osd-bin-1colour-confirm": _paper_checks,
    "osd-bin-4colour": _bin4_checks,
}
"""Which targets of results/README each bin set of results/poses is held to."""


@register("poses-targets", "poses")
def poses_targets(folder: Path) -> Table:
    """results/README: each target of results/poses (written before the set it is held to
    ran, for every set but the paper's condition's seed 0) against what each set gives."""
    rows = []
    for name, sub, s, note in _played_sets(folder, POSES_TARGETS, BG, POSES_SCENES):
        condition, seed = POSES[name]
        for target, value, ok in POSES_TARGETS[name](s, sub):
            rows.append((condition, seed, target, value, _yes(ok) + note))
    default = Path(folder) / "default"
    if (default / "summary.json").exists():
        s = summary(default)
        n = int(agent_summary(s, BG)["episodes"])
        note = "" if n >= POSES_SCENES else f" (interim: {n} scenes)"
        _, lo, _ = _signed_effect(s, BG, BO)
        rows.append(("default", "0", "BG − BO: 95% CI lower bound ≥ −0.1",
                     effect(s, BG, BO), _yes(lo >= -0.1) + note))  # fmt: skip
    return Table(("condition", "seed", "target", "measured", "met"), tuple(rows), "lllll")


PUSH = {
    "osd-bin-1colour-m12": ("paper's condition", 12, "0"),
    "osd-bin-1colour-m12-confirm": ("paper's condition", 12, "8123 (confirmation)"),
    "default-m12": ("default", 12, "0"),
    "default-m12-confirm": ("default", 12, "8123 (confirmation)"),
    "osd-bin-1colour-m6": ("paper's condition", 6, "0"),
    "osd-bin-1colour-m6-confirm": ("paper's condition", 6, "8123 (confirmation)"),
    "default-m6": ("default", 6, "0"),
    "default-m6-confirm": ("default", 6, "8123 (confirmation)"),
    "osd-bin-1colour-m12-sequence-dev": ("paper's condition", 12, "99 (development)"),
    "osd-bin-1colour-m12-sequence-confirm": ("paper's condition", 12, "4517 (confirmation)"),
    "default-m12-sequence-dev": ("default", 12, "99 (development)"),
    "default-m12-sequence-confirm": ("default", 12, "4517 (confirmation)"),
}
"""The folders of ``results/push`` (BrickPile-v1): condition, move budget and seed."""

PUSH_TARGET_MOVES = 12
"""The budget the targets of results/push were written for (the 6-move sets have none)."""

BGP, PUSH_WIDEST, BGP_HELD = "best-grasp-push", "push-widest", "best-grasp-push-held"


def _valuation(folder: Path) -> str:
    """How the set's best-grasp-push valued a push (``agents.best_grasp_push``): its record's
    ``valuation``; the first sets' records have none, their rule is the held one."""
    record = json.loads((Path(folder) / store.AGENTS_FILE).read_text(encoding="utf-8"))
    return str(record["agents"][BGP].get("valuation", "held"))


def _pushes_per_episode(folder: Path, agent: str) -> str:
    episodes = pd.read_csv(Path(folder) / "episodes.csv")
    mine = episodes[episodes["agent"] == agent]
    if not len(mine):
        return "-"  # the agent was not played in this set
    return num(mine["pushes"].fillna(0).mean() if "pushes" in mine.columns else 0.0)


def _agent_cell(s: dict[str, Any], agent: str, key: str, show: Callable[[Any], str]) -> str:
    """``show`` of one agent's summary entry ``key``, or "-" for an agent the set did not play."""
    try:
        return show(agent_summary(s, agent)[key])
    except KeyError:
        return "-"


def _push_cells(folder: Path) -> tuple[str, ...]:
    s = summary(folder)
    mw, _ = pair(s, "mann_whitney", BGP, BG)
    agents = (BGP, BG, PUSH_WIDEST)
    return (
        str(int(agent_summary(s, BGP)["episodes"])),
        *(_mean_or_dash(s, a) for a in agents),
        effect(s, BGP, BG),
        pval(mw["p"]),
        _effect_or_dash(s, BGP, PUSH_WIDEST),
        *(_pushes_per_episode(folder, a) for a in (BGP, PUSH_WIDEST)),
        *(_agent_cell(s, a, "completion", pct) for a in agents),
        *(_agent_cell(s, a, "action_efficiency", num) for a in agents),
        _folder_commits(folder),
    )


@register("push", "push")
def push(folder: Path) -> Table:
    """results/README and README: best-grasp-push against best-grasp and push-widest on
    BrickPile-v1, each set of results/push (condition, move budget, seed)."""
    rows = []
    for name, (condition, moves, seed) in PUSH.items():
        sub = Path(folder) / name
        if (sub / "summary.json").exists():
            rows.append((condition, str(moves), seed, _valuation(sub), *_push_cells(sub)))
    header = (
        "condition", "moves", "seed", "valuation", "scenes", "best-grasp-push", "best-grasp",
        "push-widest",
        "BGP − BG [95% CI]", "Mann-Whitney p (BGP, BG)", "BGP − push-widest [95% CI]",
        "pushes per episode (BGP)", "pushes per episode (push-widest)", "completed (BGP)",
        "completed (BG)", "completed (push-widest)", "bricks per action (BGP)",
        "bricks per action (BG)", "bricks per action (push-widest)", "commits",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrllrrrrlllrrrrrrrrl")


PUSH_SCENES = 100
"""The scenes per set the targets of results/push were written for."""


@register("push-targets", "push")
def push_targets(folder: Path) -> Table:
    """results/README: each target of results/push (written before its sets ran) against
    what each set gives; fewer scenes than :data:`PUSH_SCENES` give an interim verdict."""
    rows = []
    written = [  # the development sets chose the rule: no target is judged on them
        n
        for n, (_, moves, seed) in PUSH.items()
        if moves == PUSH_TARGET_MOVES and "dev" not in seed
    ]
    for name, _sub, s, note in _played_sets(folder, written, BGP, PUSH_SCENES):
        condition, _, seed = PUSH[name]
        d, lo, _ = _signed_effect(s, BGP, BG)
        mw, _ = pair(s, "mann_whitney", BGP, BG)
        if condition == "default":
            checks = [("BGP − BG: 95% CI lower bound ≥ −0.1", effect(s, BGP, BG), lo >= -0.1)]
        else:
            dw, _, _ = _signed_effect(s, BGP, PUSH_WIDEST)
            checks = [
                ("best-grasp-push ≥ best-grasp + 0.5, MW p < 0.01",
                 effect(s, BGP, BG) + f", MW {p_is(mw['p'])}", d >= 0.5 and mw["p"] < 0.01),
                ("best-grasp-push ahead of push-widest", effect(s, BGP, PUSH_WIDEST), dw > 0),
            ]  # fmt: skip
        for target, value, ok in checks:
            rows.append((condition, seed, _valuation(_sub), target, value, _yes(ok) + note))
    header = ("condition", "seed", "valuation", "target", "measured", "met")
    return Table(header, tuple(rows), "llllll")


@register("push-valuation", "push")
def push_valuation(folder: Path) -> Table:
    """results/README: on each set that played both, best-grasp-push as it values pushes now
    (against the grasping sequence) beside the same rule held still (the first sets')."""
    rows = []
    for name, (condition, moves, seed) in PUSH.items():
        sub = Path(folder) / name
        if not (sub / "summary.json").exists():
            continue
        s = summary(sub)
        if BGP_HELD not in {row["agent"] for row in s["agents"]}:
            continue
        rows.append((
            condition, str(moves), seed, str(int(agent_summary(s, BGP)["episodes"])),
            *(_mean_or_dash(s, a) for a in (BGP, BGP_HELD, BG)),
            effect(s, BGP, BGP_HELD), effect(s, BGP_HELD, BG),
            *(_pushes_per_episode(sub, a) for a in (BGP, BGP_HELD)),
        ))  # fmt: skip
    header = (
        "condition", "moves", "seed", "scenes", "sequence", "held", "best-grasp",
        "sequence − held [95% CI]", "held − best-grasp [95% CI]", "pushes per episode (sequence)",
        "pushes per episode (held)",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrlrrrrllrr")


STOPPED = "best-grasp stops"
"""How a best-grasp-push push that replaced best-grasp's stop begins its reason's summary
(``agents.best_grasp_push``, ``valuation="sequence"``)."""


def _push_rows(folder: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """A set's best-grasp-push decisions in scene and step order with the one after each
    (``next_primitive``, ``next_outcome``; NaN after an episode's last), and its episodes."""
    decisions = pd.read_csv(Path(folder) / store.DECISIONS_CSV, low_memory=False)
    mine = decisions[decisions["agent"] == BGP].sort_values(["scene", "step"])
    after = mine.groupby("scene")[["primitive", "outcome"]].shift(-1)
    mine = mine.assign(next_primitive=after["primitive"], next_outcome=after["outcome"])
    return mine, pd.read_csv(Path(folder) / store.EPISODES_CSV)


def _share(mask: pd.Series) -> str:
    """The share of True in ``mask`` as a percentage, "–" when it is empty."""
    return pct(mask.mean()) if len(mask) else "–"


@register("push-stops", "push")
def push_stops(folder: Path) -> Table:
    """results/README: where best-grasp-push pushed in each set of the sequence valuation:
    how many of its pushes replaced best-grasp's stop, what the env said of them, what it did
    next, and in how many scenes it moved more or fewer bricks than best-grasp."""
    rows = []
    for name, (condition, moves, seed) in PUSH.items():
        sub = Path(folder) / name
        if not (sub / "summary.json").exists() or _valuation(sub) != "sequence":
            continue
        mine, episodes = _push_rows(sub)
        pushes = mine[mine["primitive"] == "push"]
        n = len(pushes)
        moved = episodes.pivot(index="scene", columns="agent", values="successes")
        diff = moved[BGP] - moved[BG]
        rows.append((
            condition, str(moves), seed, str(int(pushes["scene"].nunique())), str(len(moved)),
            str(n), _share(pushes["reason"].str.contains(STOPPED, regex=False)),
            _share(pushes["outcome"] == "collided"),
            _share(pushes["next_primitive"] == "push"), _share(pushes["next_outcome"] == "success"),
            _share(pushes["next_primitive"] == "stop"), str(int((diff > 0).sum())),
            str(int((diff < 0).sum())),
        ))  # fmt: skip
    header = (
        "condition", "moves", "seed", "episodes with a push", "scenes", "pushes",
        "replacing a stop", "collided", "next: a push", "next: a grasp that moved a brick",
        "next: a stop", "scenes BGP > BG", "scenes BGP < BG",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrlrrrrrrrrrr")


SAMPLER_LAW = {
    "osd-t1-pile-1colour": "osd T=1, pile",
    "osd-t1-bin-1colour": "osd T=1, bin (the paper's)",
    "osd-t2-pile-1colour": "osd T=2, pile",
    "osd-t2-bin-1colour": "osd T=2, bin",
    "osd-t4-pile-1colour": "osd T=4, pile",
    "osd-t4-bin-1colour": "osd T=4, bin",
}
"""The conditions of results/sampler_law (``experiments/configs/sampler_law.toml``); each is
run twice, its name ending in ``-paper`` (Algorithms 1-3) and ``-partition`` (the closed-form
law sampled by Swendsen-Wang cuts)."""

LAWS = ("paper", "partition")
LAW_AGENTS = (BO, BC)


def _played_laws(folder: Path) -> Iterator[tuple[str, str, str, Path]]:
    """``(condition, its label, law, run folder)`` for each run of results/sampler_law."""
    for name, label in SAMPLER_LAW.items():
        for law in LAWS:
            sub = Path(folder) / f"{name}-{law}"
            if (sub / "summary.json").exists():
                yield name, label, law, sub


def _decisions(folder: Path) -> pd.DataFrame:
    return pd.read_csv(Path(folder) / "decisions.csv", low_memory=False)


def _converged_share(decisions: pd.DataFrame) -> float:
    """The share of beliefs (decisions with a belief) whose sampler met its ESS target."""
    from experiments.analysis.regime import share_true

    return share_true(decisions["converged"])


@register("sampler-law", "sampler_law")
def sampler_law(folder: Path) -> Table:
    """results/README: best object and best composition under each composition law, the six
    one-colour conditions of the paper's segmenter (30 paired scenes of seed 0 each)."""
    from experiments.analysis.regime import existence_columns

    sweep = regime(folder) if (Path(folder) / "regime.csv").exists() else None
    rows = []
    for _, label, law, sub in _played_laws(folder):
        s, decisions = summary(sub), _decisions(sub)
        bo, bc = agent_summary(s, BO), agent_summary(s, BC)
        mechanism = (float("nan"), float("nan"))
        if sweep is not None and sub.name in sweep.index:
            mechanism = tuple(sweep.loc[sub.name, ["n_compositions", "missing_graspable"]])
        rows.append(
            (
                label,
                law,
                str(int(bo["episodes"])),
                num(bo["mean"]),
                num(bc["mean"]),
                effect(s, BO, BC),
                pct(bo["finished_early"] / bo["episodes"]),
                pct(bc["finished_early"] / bc["episodes"]),
                num(existence_columns(decisions)["existence_ece"], 3),
                num(mechanism[0], 1),
                num(mechanism[1]),
                pct(_converged_share(decisions), 1),
                num(1000 * decisions["t_sampler"].median(), 0),
                num(1000 * decisions["t_sampler"].quantile(0.95), 0),
            )
        )
    header = (
        "condition", "law", "scenes", "best object", "best composition", "BO − BC [95% CI]",
        "BO finished early", "BC finished early", "existence ECE (chosen objects)",
        "distinct compositions per belief", "graspable objects outside h*", "beliefs converged",
        "sampler ms per belief (median)", "sampler ms (95th percentile)",
    )  # fmt: skip
    return Table(header, tuple(rows), "llrrrlrrrrrrrr")


LAW_SEED = "sampler-law"
"""The bootstrap generators of :func:`sampler_law_effect` are seeded from this name, the
condition and the agent (one generator per interval)."""


def _law_pairs(laws: dict[str, Path], agent: str) -> pd.DataFrame:
    """One row per scene both laws played with ``agent``: ``successes_<law>`` and
    ``early_<law>`` (finished early) of each law."""
    frames = []
    for law in LAWS:
        e = pd.read_csv(laws[law] / "episodes.csv")
        mine = e[e["agent"] == agent][["scene", "successes", "finished_early"]]
        frames.append(mine.rename(columns={"successes": f"successes_{law}",
                                           "finished_early": f"early_{law}"}))  # fmt: skip
    return frames[0].merge(frames[1], on="scene")


def _law_runs(folder: Path) -> dict[str, dict[str, Path]]:
    """Per condition of ``folder`` played under both laws: law -> its run folder."""
    runs: dict[str, dict[str, Path]] = {}
    for name, _, law, sub in _played_laws(folder):
        runs.setdefault(name, {})[law] = sub
    return {n: laws for n, laws in runs.items() if set(laws) == set(LAWS)}


def _law_arrays(pairs: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Bricks moved per paired scene under the partition law and under the paper's."""
    return tuple(pairs[f"successes_{law}"].to_numpy(dtype=np.float64) for law in LAWS[::-1])


def _law_effect(pairs: pd.DataFrame, key: str, agent: str) -> dict[str, float]:
    """The paired difference partition − paper of ``pairs`` with its bootstrap interval, the
    generator seeded from :data:`LAW_SEED`, ``key`` (a condition, or "pooled") and ``agent``."""
    from experiments.protocol import name_seed

    x, y = _law_arrays(pairs)
    return paired_effect(x, y, np.random.default_rng(name_seed(LAW_SEED, key, agent)))


POOLED = "all six, pooled"
"""The label of the rows pooling every condition's paired scenes."""


@register("sampler-law-effect", "sampler_law")
def sampler_law_effect(folder: Path) -> Table:
    """results/README: does the law change what an agent moves? Per condition and agent, and
    pooled over the conditions, the paired (same scene) difference partition − paper in
    bricks moved, its Wilcoxon p, and how often the agent finished early under each law."""
    both_laws = _law_runs(folder)
    pooled: dict[str, list[pd.DataFrame]] = {agent: [] for agent in LAW_AGENTS}

    def row(label: str, key: str, agent: str, pairs: pd.DataFrame) -> tuple[str, ...]:
        x, y = _law_arrays(pairs)
        eff = _law_effect(pairs, key, agent)
        return (
            label,
            agent,
            str(len(pairs)),
            num(y.mean()),
            num(x.mean()),
            interval(eff["value"], eff["ci_low"], eff["ci_high"], sign=True),
            pval(wilcoxon_paired(x, y)["p"]),
            str(int(np.count_nonzero(x != y))),
            f"{pct(pairs['early_paper'].astype(bool).mean())} / "
            f"{pct(pairs['early_partition'].astype(bool).mean())}",
        )

    rows = []
    for name, laws in both_laws.items():
        for agent in LAW_AGENTS:
            pairs = _law_pairs(laws, agent)
            pooled[agent].append(pairs)
            rows.append(row(SAMPLER_LAW[name], name, agent, pairs))
    if len(both_laws) > 1:
        for agent in LAW_AGENTS:
            rows.append(row(POOLED, "pooled", agent, pd.concat(pooled[agent])))
    header = (
        "condition", "agent", "paired scenes", "paper's law", "partition law",
        "partition − paper [95% CI]", "Wilcoxon p", "scenes that differ",
        "finished early: paper / partition",
    )  # fmt: skip
    return Table(header, tuple(rows), "llrrrlrrr")


CONVERGED_TARGET = 0.99
"""Issue 35's bar: a belief converged (ESS target met) in at least this share of decisions."""

register("sampler-law-confirm", "sampler_law_confirm")(sampler_law)
register("sampler-law-effect-confirm", "sampler_law_confirm")(sampler_law_effect)

LAW_SETS = {"sampler_law": "0 (read after looking)", "sampler_law_confirm": "6151 (confirmation)"}
"""The two scene sets of the sampler-law comparison: results/ folder -> its seed, as the
targets table names it."""


def _law_checks(folder: Path) -> list[tuple[str, str, bool]]:
    """The four targets of the sampler-law confirmation against one set of ``folder``."""
    runs = _law_runs(folder)
    pairs = {(n, a): _law_pairs(laws, a) for n, laws in runs.items() for a in LAW_AGENTS}
    pooled = {a: pd.concat([pairs[n, a] for n in runs]) for a in LAW_AGENTS}
    eff = _law_effect(pooled[BC], "pooled", BC)  # the effect table's pooled row
    bo = pooled[BO]
    early = {law: bo[f"early_{law}"].astype(bool).mean() for law in LAWS}
    ps = {key: wilcoxon_paired(*_law_arrays(p))["p"] for key, p in pairs.items()}
    low = [n for n, v in ps.items() if v < 0.01]
    shares = {n: _converged_share(_decisions(laws["partition"])) for n, laws in runs.items()}
    worst = min(shares.values())
    return [
        ("pooled best composition, partition − paper: 95% CI above 0",
         interval(eff["value"], eff["ci_low"], eff["ci_high"], sign=True), eff["ci_low"] > 0),
        ("pooled best object finishes early less under the partition law",
         f"{pct(early['paper'])} / {pct(early['partition'])}", early["partition"] < early["paper"]),
        ("no condition's partition − paper reaches Wilcoxon p < 0.01",
         f"{len(low)} of {len(ps)}", not low),
        ("partition law converged in ≥ 99% of decisions in every condition",
         f"lowest {pct(worst, 1)}", worst >= CONVERGED_TARGET),
    ]  # fmt: skip


@register("sampler-law-targets", ".")
def sampler_law_targets(results: Path) -> Table:
    """results/README: the sampler-law confirmation's targets (the seed-0 readings, written
    before seed 6151 was played) on both scene sets."""
    rows = []
    for name, seed in LAW_SETS.items():
        if len(_law_runs(Path(results) / name)) < len(SAMPLER_LAW):
            continue
        for target, value, ok in _law_checks(Path(results) / name):
            rows.append((seed, target, value, _yes(ok)))
    return Table(("seed", "target", "measured", "met"), tuple(rows), "llll")


@register("converged", ".")
def converged_table(results: Path) -> Table:
    """results/README: per shipped run folder whose decisions record ``converged``, the sampler
    settings and the share of beliefs that met the ESS target (a sweep's conditions one row
    each)."""
    rows = []
    for folder in _run_folders(results):
        path = folder / "decisions.csv"
        if not path.exists():
            continue
        decisions = pd.read_csv(path, usecols=lambda c: c == "converged")
        if "converged" not in decisions:
            continue
        share = _converged_share(decisions)
        config = store.load_config(folder)
        spelled = sampler_string(config.sampler) or "the paper's"
        rows.append(
            (
                f"`{folder.relative_to(results).as_posix()}/`",
                f"`{spelled}`" if config.sampler is not None else spelled,
                str(int(decisions["converged"].notna().sum())),
                pct(share, 1),
                _yes(share >= CONVERGED_TARGET),
            )
        )
    header = ("run", "sampler", "beliefs", "converged", f"≥ {pct(CONVERGED_TARGET)}")
    return Table(header, tuple(rows), "llrrl")


EXISTENCE_RUNS = {
    "osd-bin-1colour": "bin (the paper's)",
    "osd-pile-1colour": "pile",
}
"""results/sampler_law/existence: the first frames of 30 held-out scenes per layout, every
hypothesis of the belief scored against the true bricks under each law
(``experiments.evaluate.existence --sampler``)."""


@register("sampler-law-existence", "sampler_law")
def sampler_law_existence(folder: Path) -> Table:
    """results/README: the calibration of every hypothesis' existence under each law."""
    from experiments.evaluate.existence import calibration

    rows = []
    for name, label in EXISTENCE_RUNS.items():
        for law in LAWS:
            path = Path(folder) / "existence" / f"{name}-{law}.csv"
            if not path.exists():
                continue
            hypotheses = pd.read_csv(path)
            for t, group in hypotheses.groupby("temperature"):
                c = calibration(group)
                rows.append(
                    (
                        label,
                        f"{float(t):g}",
                        law,
                        str(group["scene"].nunique()),
                        str(c["hypotheses"]),
                        pct(c["true_share"], 1),
                        num(c["mean_existence"], 3),
                        num(c["ece"], 3),
                    )
                )
    header = (
        "layout", "temperature", "law", "scenes", "hypotheses", "true bricks",
        "mean existence", "ECE",
    )  # fmt: skip
    return Table(header, tuple(rows), "lrlrrrrr")


# --- writing and checking ---------------------------------------------------------------------


@dataclass(frozen=True)
class Block:
    """A generated block found in a document: its KEY and the lines between its markers."""

    key: str
    start: int  # index of the begin marker line
    end: int  # index of the end marker line


def find_blocks(lines: Sequence[str], document: str = "document") -> list[Block]:
    """The generated blocks of a document's lines.

    Raises:
        ValueError: For an unmatched, nested or repeated marker, naming the line.
    """
    blocks: list[Block] = []
    open_key, open_at, seen = None, -1, set()
    for i, line in enumerate(lines):
        m = _MARKER.match(line.strip())
        if not m:
            continue
        kind, key = m.groups()
        if kind == "begin":
            if open_key is not None:
                raise ValueError(f"{document}:{i + 1}: block {key!r} begins inside {open_key!r}")
            if key in seen:
                raise ValueError(f"{document}:{i + 1}: block {key!r} appears twice")
            open_key, open_at = key, i
        else:
            if key != open_key:
                raise ValueError(f"{document}:{i + 1}: end of {key!r} without its begin")
            blocks.append(Block(key, open_at, i))
            seen.add(key)
            open_key = None
    if open_key is not None:
        raise ValueError(f"{document}:{open_at + 1}: block {open_key!r} has no end marker")
    return blocks


def render(key: str, root: Path = ROOT) -> Table:
    """The table of block ``key`` from the folders under ``root/results``.

    Raises:
        ValueError: If no table of that KEY is registered.
    """
    if key not in REGISTRY:
        raise ValueError(f"no generated table {key!r} (registered: {', '.join(sorted(REGISTRY))})")
    entry = REGISTRY[key]
    return entry.make(Path(root) / RESULTS / entry.folder)


def generate(text: str, root: Path = ROOT, document: str = "document") -> str:
    """``text`` with every generated block rewritten from the tables."""
    lines = text.split("\n")
    out: list[str] = []
    last = 0
    for block in find_blocks(lines, document):
        out += lines[last : block.start + 1]
        out += render(block.key, root).markdown().split("\n")
        last = block.end
    out += lines[last:]
    return "\n".join(out)


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _table_lines(lines: Sequence[str]) -> list[str]:
    return [line for line in lines if line.strip().startswith("|")]


def differences(text: str, root: Path = ROOT, document: str = "document") -> list[str]:
    """Each cell of a generated block that differs from what the tables give, in words."""
    lines = text.split("\n")
    found: list[str] = []
    for block in find_blocks(lines, document):
        want = render(block.key, root)
        written = _table_lines(lines[block.start + 1 : block.end])
        where = f"{document}, block {block.key}"
        if not written:
            found.append(f"{where}: no table written (run python -m experiments.claims)")
            continue
        header = _cells(written[0])
        if tuple(header) != want.header:
            found.append(f"{where}: header {header} differs from {list(want.header)}")
            continue
        body = [_cells(line) for line in written[2:]]
        if len(body) != len(want.rows):
            found.append(f"{where}: {len(body)} rows written, the tables give {len(want.rows)}")
        for got, row in zip(body, want.rows, strict=False):
            label = row[0] or "(first)"
            for column, (cell, value) in enumerate(zip(got, row, strict=False)):
                if cell != value:
                    found.append(
                        f"{where}, row {label!r}, column {want.header[column]!r}: "
                        f"written {cell!r}, the tables give {value!r}"
                    )
            if len(got) != len(row):
                found.append(f"{where}, row {label!r}: {len(got)} cells, not {len(row)}")
    return found


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m experiments.claims``."""
    p = argparse.ArgumentParser(
        prog="python -m experiments.claims",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--check",
        action="store_true",
        help="write nothing; exit 1 naming each generated cell that differs from the tables",
    )
    p.add_argument(
        "--root", type=Path, default=ROOT, help="the repository (default: this checkout)"
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Write or check every generated block of :data:`DOCUMENTS`."""
    args = build_parser().parse_args(argv)
    root: Path = args.root
    stale: list[str] = []
    for name in DOCUMENTS:
        path = root / name
        try:
            text = path.read_text(encoding="utf-8")
            if args.check:
                stale += differences(text, root, name)
            else:
                new = generate(text, root, name)
                if new != text:
                    store.atomic_write_text(path, new)
                    print(f"{name}: generated blocks rewritten")
        except (OSError, ValueError, KeyError) as exc:
            print(f"error: {name}: {exc}", file=sys.stderr)
            return 2
    if args.check:
        for line in stale:
            print(line)
        if stale:
            print(f"{len(stale)} generated cell(s) differ; run python -m experiments.claims")
            return 1
        print("every generated table matches the results")
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = [
    "BEGIN",
    "END",
    "REGISTRY",
    "Table",
    "differences",
    "generate",
    "main",
    "register",
    "render",
]
