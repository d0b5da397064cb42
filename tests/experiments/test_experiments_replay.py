"""Scene 0 of ``results/n100`` played again: the rows it gives here, and the shipped rows.

A version drift (a newer MuJoCo builds another pile from the same seed; other numerical kernels
change the beliefs) fails here, naming the first differing cell and the running versions,
instead of silently changing results. One agent, one scene: ``random`` is the cheapest (it plans
one grasp per decision); the belief, the pile and the arm are the machinery every agent uses.

Two references. ``tests/data/replay_n100_random_s0.json`` holds the rows this replay gives with
the locked versions on OpenBLAS's Haswell kernels (any AVX2 x86-64 CPU without AVX-512): the
drift check. The shipped ``results/n100`` rows are checked too: they were made again on such a
CPU with the lock (an earlier run, made on a CPU whose OpenBLAS kernels differ, gave P(c_ij)
that differed in its last bits from the first decision, and random moved 1 brick instead of
the 4 it moves here).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from experiments import store
from experiments.episode import run_episode
from experiments.protocol import EpisodeSpec

ROOT = Path(__file__).resolve().parents[2]
RUN = ROOT / "results" / "n100"
REFERENCE = json.loads((ROOT / "tests" / "data" / "replay_n100_random_s0.json").read_text())
AGENT, SCENE = REFERENCE["agent"], REFERENCE["scene"]


@pytest.fixture(scope="module")
def replayed() -> dict:
    """The episode played again with the stored run's settings (one episode for both tests)."""
    record, _ = run_episode(store.load_config(RUN), EpisodeSpec(AGENT, SCENE, (AGENT,)))
    return record


def _first_difference(expected: list[dict], got: list[dict]) -> str | None:
    if len(expected) != len(got):
        return f"{len(expected)} rows expected, {len(got)} replayed"
    for i, (want, row) in enumerate(zip(expected, got, strict=True)):
        for col, value in want.items():
            if not (row.get(col) == value or (pd.isna(value) and pd.isna(row.get(col)))):
                return f"row {i}, {col}: expected {value!r}, replayed {row.get(col)!r}"
    return None


def _versions() -> str:
    return ", ".join(f"{k} {v}" for k, v in store.package_versions().items())


@pytest.mark.slow
def test_scene_0_of_results_n100_replays_as_recorded_with_the_lock(replayed):
    for part in ("episode", "decisions"):
        want = REFERENCE[part] if part == "decisions" else [REFERENCE[part]]
        got = replayed[part] if part == "decisions" else [replayed[part]]
        difference = _first_difference(want, got)
        assert difference is None, (
            f"{part} of {AGENT} scene {SCENE} ({RUN.name}'s settings): {difference}. Running "
            f"{_versions()}; the reference was made with {REFERENCE['made_with']}"
        )


def _read(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, keep_default_na=False, na_values=[""])


@pytest.mark.slow
def test_scene_0_of_results_n100_replays_its_shipped_rows(replayed):
    for part, name in (("episode", "episodes.csv"), ("decisions", "decisions.csv")):
        stored = _read(RUN / name)
        stored = stored[(stored["agent"] == AGENT) & (stored["scene"] == SCENE)]
        columns = list(REFERENCE[part] if part == "episode" else REFERENCE[part][0])
        want = stored[columns].to_dict("records")
        got = replayed[part] if part == "decisions" else [replayed[part]]
        got = [{c: row[c] for c in columns} for row in got]
        difference = _first_difference(want, got)
        assert difference is None, f"{name} of {RUN.name}: {difference}. Running {_versions()}"
