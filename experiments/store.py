"""A run's directory: one file per finished episode, written atomically, and the tables.

Layout of ``--out``::

    config.json            the RunConfig (a rerun must match it)
    episodes/<key>.json    one finished episode: its row and its decision rows
    episodes/<key>.npz     arrays saved with it (initial RGB crop, one decision's pipeline)
    episodes.csv           all episode rows, sorted by (agent, scene)
    decisions.csv          all decision rows, sorted by (agent, scene, step)

An episode counts as finished when its ``.json`` exists. Both files are written to a temporary
name and moved into place with ``os.replace`` (the ``.npz`` first), so a killed run leaves
either a whole episode or none of it, and a rerun skips exactly the finished ones.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments.protocol import RunConfig

EPISODES_DIR = "episodes"
CONFIG_FILE = "config.json"
EPISODES_CSV = "episodes.csv"
DECISIONS_CSV = "decisions.csv"

EPISODE_ORDER = ("agent", "scene")
DECISION_ORDER = ("agent", "scene", "step")


def _to_native(value: Any) -> Any:
    """JSON fallback for NumPy scalars and arrays."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in an episode record")


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"))


def prepare_out(out: Path, config: RunConfig) -> None:
    """Create ``out`` and its ``config.json``, or check that an existing run used ``config``.

    Raises:
        ValueError: If ``out`` holds a run made with different settings (mixing them would
            corrupt the comparison).
    """
    out = Path(out)
    (out / EPISODES_DIR).mkdir(parents=True, exist_ok=True)
    path = out / CONFIG_FILE
    if path.exists():
        old = RunConfig.from_json(path.read_text(encoding="utf-8"))
        if old != config:
            raise ValueError(
                f"{out} holds a run with different settings ({old}); "
                f"use another --out or the same settings ({config})"
            )
        return
    atomic_write_text(path, config.to_json() + "\n")


def load_config(out: Path) -> RunConfig:
    """The ``RunConfig`` stored in a run directory."""
    return RunConfig.from_json((Path(out) / CONFIG_FILE).read_text(encoding="utf-8"))


def save_episode(
    out: Path, key: str, record: Mapping[str, Any], arrays: Mapping[str, np.ndarray] | None = None
) -> None:
    """Store one finished episode atomically (arrays first, then the record that marks it done).

    Args:
        out: The run directory.
        key: The episode's ``EpisodeSpec.key``.
        record: ``{"episode": {...}, "decisions": [{...}, ...]}`` of JSON-able values.
        arrays: Arrays to keep with the episode (``None``: none).
    """
    folder = Path(out) / EPISODES_DIR
    if arrays:
        import io

        buf = io.BytesIO()
        np.savez_compressed(buf, **dict(arrays))
        atomic_write_bytes(folder / f"{key}.npz", buf.getvalue())
    text = json.dumps(record, sort_keys=False, default=_to_native, allow_nan=True)
    atomic_write_text(folder / f"{key}.json", text + "\n")


def finished_keys(out: Path) -> set[str]:
    """Keys of the episodes stored in ``out``."""
    folder = Path(out) / EPISODES_DIR
    if not folder.is_dir():
        return set()
    return {p.stem for p in folder.glob("*.json") if not p.name.startswith(".")}


def load_records(out: Path, keys: set[str] | None = None) -> list[dict[str, Any]]:
    """The stored episode records (only ``keys`` if given), sorted by (agent, scene)."""
    folder = Path(out) / EPISODES_DIR
    stored = finished_keys(out)
    records = [
        json.loads((folder / f"{k}.json").read_text(encoding="utf-8"))
        for k in (stored if keys is None else stored & set(keys))
    ]
    return sorted(records, key=lambda r: tuple(r["episode"][c] for c in EPISODE_ORDER))


def load_arrays(out: Path, key: str) -> dict[str, np.ndarray] | None:
    """The arrays saved with an episode, or ``None`` if it saved none."""
    path = Path(out) / EPISODES_DIR / f"{key}.npz"
    if not path.exists():
        return None
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def tables_from_records(records: list[Mapping[str, Any]]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Episode and decision tables, sorted deterministically.

    Columns come in order of first appearance over the sorted records, so the same set of
    episodes gives the same tables however and in whatever order they were produced.
    """
    episodes = pd.DataFrame([dict(r["episode"]) for r in records])
    decisions = pd.DataFrame([dict(d) for r in records for d in r["decisions"]])
    if len(episodes):
        episodes = episodes.sort_values(list(EPISODE_ORDER), kind="mergesort")
        episodes = episodes.reset_index(drop=True)
    if len(decisions):
        decisions = decisions.sort_values(list(DECISION_ORDER), kind="mergesort")
        decisions = decisions.reset_index(drop=True)
    return episodes, decisions


def assemble_tables(out: Path, keys: set[str] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Write ``episodes.csv`` and ``decisions.csv`` from the stored episodes and return them.

    Args:
        out: The run directory.
        keys: Only these episodes (``None``: every stored one).
    """
    out = Path(out)
    records = load_records(out, keys)
    episodes, decisions = tables_from_records(records)
    atomic_write_text(out / EPISODES_CSV, episodes.to_csv(index=False))
    atomic_write_text(out / DECISIONS_CSV, decisions.to_csv(index=False))
    return episodes, decisions


def read_tables(out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Read ``episodes.csv`` and ``decisions.csv`` of a finished run.

    Raises:
        FileNotFoundError: If the run has no assembled tables.
    """
    out = Path(out)
    for name in (EPISODES_CSV, DECISIONS_CSV):
        if not (out / name).exists():
            raise FileNotFoundError(f"{out / name} does not exist; run experiments.compare first")
    episodes = pd.read_csv(out / EPISODES_CSV)
    try:
        decisions = pd.read_csv(out / DECISIONS_CSV, keep_default_na=False, na_values=[""])
    except pd.errors.EmptyDataError:
        decisions = pd.DataFrame()
    return episodes, decisions
