"""A run's directory: one file per finished episode, written atomically, and the tables.

Layout of ``--out``::

    config.json            the RunConfig (a rerun must match it)
    env.json               the environment's resolved arguments, defaults included, the code's
                           git commit and the versions of Python and the packages that decide
                           the results (a rerun must match the arguments; other versions warn)
    episodes/<key>.json    one finished episode: its row and its decision rows
    episodes/<key>.npz     arrays saved with it (initial RGB crop, one decision's pipeline)
    episodes.csv           all episode rows, sorted by (agent, scene)
    decisions.csv          all decision rows, sorted by (agent, scene, step)
    damaged/               damaged episode files moved aside by ``--repair``
    failed/<key>.txt       the traceback of an episode that failed (until it is played)

An episode counts as finished when its ``.json`` exists. Both files are written to a temporary
name and moved into place with ``os.replace`` (the ``.npz`` first), so a killed run leaves
either a whole episode or none of it, and a rerun skips exactly the finished ones. Files get the
permissions the umask allows (as ``open`` would give them), not ``mkstemp``'s 0600.

The tables always cover every episode of the run: the stored ``episodes/`` files, and rows of
an existing ``episodes.csv`` / ``decisions.csv`` whose episode has no file (shipped results that
keep only the tables). An episode file, when present, is the authority over its table rows.
"""

from __future__ import annotations

import io
import json
import os
import platform
import tempfile
import warnings
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, fields
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments.protocol import LEGACY_PROTOCOL, PROTOCOL, RunConfig, episode_key

EPISODES_DIR = "episodes"
DAMAGED_DIR = "damaged"
FAILED_DIR = "failed"
"""Where a failed episode's traceback is kept: ``failed/<key>.txt``."""
CONFIG_FILE = "config.json"
PERCEPTION_FILE = "perception.json"
"""The resolved segmenter of a run (``agents.BeliefPipeline.describe``)."""

AGENTS_FILE = "agents.json"
"""What a run's agents and utility are (``experiments.episode.agents_record``): every agent's
kind, a learned agent's model file and SHA-256, a custom agent's source digest, the utility
file's digest."""

IGNORED_ON_RESUME = frozenset({"path"})
"""Keys of ``agents.json`` records that a resume may change: where a model file is (its
SHA-256 says which model it is)."""

RENAMED_KINDS = {"agents.poses:PushWidest": "agents.push_widest:PushWidest"}
"""Agent kinds stored before a pose rule's record named its class's own module (best-grasp's
record named every subclass as if in ``agents.poses``): a stored record's old kind is read as
the kind it names now, the same class, so those runs still resume."""

ENV_FILE = "env.json"
EPISODES_CSV = "episodes.csv"
DECISIONS_CSV = "decisions.csv"

RECORDED_PACKAGES = ("gymnasium", "mujoco", "numba", "numpy", "scikit-learn", "torch")
"""Packages whose versions ``env.json`` records: the physics (a newer MuJoCo builds other piles
from the same seed), the numerical kernels, the pair classifier and the learned agents."""

EPISODE_ORDER = ("agent", "scene")
DECISION_ORDER = ("agent", "scene", "step")


class VersionWarning(UserWarning):
    """A run directory was played with other package versions than the running ones."""


class DamagedRunError(ValueError):
    """Stored files of a run cannot be read (truncated or corrupt); ``files`` names them."""

    def __init__(self, message: str, files: tuple[Path, ...] = ()) -> None:
        super().__init__(message)
        self.files = files


def _to_native(value: Any) -> Any:
    """JSON fallback for NumPy scalars and arrays."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in an episode record")


def _file_mode() -> int:
    """The mode ``open`` would give a new file: 0o666 minus the process's umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fchmod(f.fileno(), _file_mode())
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"))


def _config_differences(old: RunConfig, new: RunConfig) -> str:
    diffs = [
        f"{f.name}: stored {getattr(old, f.name)!r}, requested {getattr(new, f.name)!r}"
        for f in fields(RunConfig)
        if getattr(old, f.name) != getattr(new, f.name)
    ]
    return "; ".join(diffs)


def _probe_writable(folder: Path) -> None:
    """Create and remove a temporary file in ``folder`` (an existing directory)."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise ValueError(
            f"cannot write in {folder} ({exc.strerror or exc}); use another --out"
        ) from None


def check_out(out: Path) -> None:
    """Check, before any episode is played, that ``out`` can hold a run: it and its
    ``episodes/`` are folders or can be made, and files can be written in it. Leaves nothing
    behind.

    Raises:
        ValueError: Naming the path that is a file, or the folder that cannot be written.
    """
    out = Path(out)
    for path in (out, out / EPISODES_DIR):
        if path.exists() and not path.is_dir():
            raise ValueError(f"{path} is a file, not a folder: --out needs a run folder")
    if out.is_dir():
        _probe_writable(out)
        if (out / EPISODES_DIR).is_dir():
            _probe_writable(out / EPISODES_DIR)
        return
    parent = out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{parent} is a file, not a folder: --out {out} cannot be made")
    _probe_writable(parent)


class RunRefused(ValueError):
    """``out`` holds episodes played with other settings, perception, agents or environment:
    resuming would mix two runs in one (the commands exit with status 2)."""


def prepare_out(out: Path, config: RunConfig, agents: Mapping[str, Any] | None = None) -> None:
    """Create ``out`` and its records, or check that the run stored there is this one.

    The records are ``config.json``, ``env.json``, ``perception.json`` and, when ``agents`` is
    given, ``agents.json`` (:func:`experiments.episode.agents_record`). Every record is made
    (and every check done) before any is written. A directory holding no finished episode
    (files or table rows) is a new run: its records are written again, whatever they said.

    Raises:
        RunRefused: If ``out`` holds episodes of a run made with other settings, perception,
            agents (a model file or custom agent's source that changed) or environment
            arguments (mixing them would corrupt the comparison), listing every difference.
            Also ``ValueError`` if ``out`` cannot hold a run (:func:`check_out`).
        DamagedRunError: If a record of a run with episodes cannot be read.
    """
    out = Path(out)
    check_out(out)
    env = env_record(config)
    perception = _perception_record(config)
    resuming = (out / CONFIG_FILE).exists() and bool(done_keys(out))
    if resuming:
        old = load_config(out)
        if old != config:
            raise RunRefused(
                f"{out} holds a run made with other settings "
                f"({_config_differences(old, config)}); use another --out, or the stored "
                "settings to resume it"
            )
        _check_env_record(out, env)
        _check_perception_record(out, perception)
        if agents is not None:
            agents = _check_agents_record(out, agents)
    (out / EPISODES_DIR).mkdir(parents=True, exist_ok=True)
    written = {
        CONFIG_FILE: config.to_json(),
        ENV_FILE: _json(env),
        PERCEPTION_FILE: _json(perception),
    }
    if agents is not None:
        written[AGENTS_FILE] = _json(agents)
    for name, text in written.items():
        path = out / name
        if resuming and path.exists() and name != AGENTS_FILE:
            continue  # checked above; agents.json gains the agents new to the run
        atomic_write_text(path, text + "\n")


def _json(record: Any) -> str:
    return json.dumps(record, sort_keys=True, indent=2, default=_to_native)


def _read_record(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DamagedRunError(
            f"{path} is damaged ({exc}); delete it to have it written again", (path,)
        ) from None


def _differences(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Where two JSON values differ, as ``key.sub: stored X, now Y`` items."""
    if isinstance(old, dict) and isinstance(new, dict):
        return [
            d
            for k in sorted(set(old) | set(new))
            for d in _differences(old.get(k), new.get(k), f"{prefix}{k}.")
        ]
    return [] if old == new else [f"{prefix.rstrip('.')}: stored {old!r}, now {new!r}"]


def _perception_record(config: RunConfig) -> dict[str, Any]:
    """What ``perception.json`` holds: the resolved segmenter (name, settings, model digest)."""
    return json.loads(json.dumps(config.pipeline().describe()["perception"], default=_to_native))


def _check_perception_record(out: Path, record: Mapping[str, Any]) -> None:
    """Check that a stored ``perception.json`` (if any) describes the same perception.

    Raises:
        RunRefused: If the run's segmenter resolves to other settings or another model than
            when the run started, naming each difference.
    """
    path = Path(out) / PERCEPTION_FILE
    if not path.exists():
        return
    diffs = _differences(_read_record(path), record)
    if diffs:
        raise RunRefused(
            f"{out} was played with other perception ({'; '.join(diffs)}); use another --out"
        )


def _check_agents_record(out: Path, record: Mapping[str, Any]) -> dict[str, Any]:
    """Check the agents and utility of a resumed run against its ``agents.json`` (if any).

    Agents new to the run are no difference (a run may be extended with more agents); an
    agent of both must be the same (kind, model digest, source digest, settings: anything
    but :data:`IGNORED_ON_RESUME`), and so must the utility.

    Returns:
        The record to store: the stored agents and the new ones.

    Raises:
        RunRefused: Naming each difference, e.g. ``agents.ppo.model_sha256: stored '3f..',
            now '9c..'``.
    """
    path = Path(out) / AGENTS_FILE
    new = json.loads(json.dumps(record, default=_to_native))
    if not path.exists():
        return new
    old = _read_record(path)
    old_agents = old.get("agents", {}) if isinstance(old, dict) else {}

    def kept(rec: Any) -> Any:
        rec = {k: v for k, v in rec.items() if k not in IGNORED_ON_RESUME}
        if rec.get("kind") in RENAMED_KINDS:
            rec["kind"] = RENAMED_KINDS[rec["kind"]]
        return rec

    diffs = [
        d
        for name, rec in new.get("agents", {}).items()
        if name in old_agents
        for d in _differences(kept(old_agents[name]), kept(rec), f"agents.{name}.")
    ]
    diffs += _differences(old.get("utility"), new.get("utility"), "utility.")
    if diffs:
        raise RunRefused(
            f"{out} was played with other agents or utility ({'; '.join(diffs)}); use "
            "another --out, or restore what the run was played with"
        )
    return {**old, **new, "agents": {**old_agents, **new.get("agents", {})}}


def package_versions() -> dict[str, str | None]:
    """The running Python's version, those of :data:`RECORDED_PACKAGES` (``None``: not
    installed) and the BLAS kernels (:func:`blas_kernels`), e.g. ``{"python": "3.11.7",
    "mujoco": "4.0.1", "torch": "2.13.0+cpu", ..., "blas": "openblas 0.3.31 Haswell"}``."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in RECORDED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    versions["blas"] = blas_kernels()
    return versions


def blas_kernels() -> str | None:
    """The BLAS libraries loaded and the CPU kernels they chose, e.g. ``"openblas 0.3.31
    Haswell"``: OpenBLAS picks its kernels from the CPU, and other kernels change the last
    bits of P(c_ij) (and so, through the piles, the episodes) with the same versions.
    ``None`` when numpy's BLAS is not seen."""
    from threadpoolctl import threadpool_info  # numpy, imported above, has loaded its BLAS

    found = sorted(  # numpy's own (scipy's, loaded or not, picks its kernels alike)
        {
            f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"
            for i in threadpool_info()
            if i.get("user_api") == "blas" and "numpy" in str(i.get("filepath", ""))
        }
    )
    return "; ".join(found) or None


def env_record(config: RunConfig) -> dict[str, Any]:
    """What ``env.json`` holds for ``config``: the environment's id, its resolved constructor
    arguments (``BrickPileEnv.resolve_config``: every default spelled out), the git commit
    of the code (``{}`` outside a git checkout) and :func:`package_versions`."""
    from envs import ENV_CLASSES
    from experiments.train.pair_model import source_version

    resolved = ENV_CLASSES[config.env_id].resolve_config(**config.env_options())
    return {
        "id": config.env_id,
        "kwargs": json.loads(json.dumps(resolved, default=_to_native)),
        "source": source_version(),
        "versions": package_versions(),
    }


def version_differences(stored: Mapping[str, Any] | None, now: Mapping[str, Any]) -> list[str]:
    """``"<package> <stored> (stored), <now> (now)"`` for every recorded version that differs
    (empty when ``stored`` is ``None``: a run made before versions were recorded)."""
    if stored is None:
        return []
    return [
        f"{name} {stored.get(name)} (stored), {now.get(name)} (now)"
        for name in sorted(set(stored) | set(now))
        if stored.get(name) != now.get(name)
    ]


def check_versions(out: Path) -> list[str]:
    """Warn (:class:`VersionWarning`) when ``out/env.json`` records other package versions
    than the running ones; results may then differ from the stored episodes bit for bit.

    Returns:
        The differences (empty: same versions, or none recorded, or no ``env.json``).
    """
    path = Path(out) / ENV_FILE
    try:
        stored = json.loads(path.read_text(encoding="utf-8")).get("versions")
    except (OSError, json.JSONDecodeError, UnicodeDecodeError, AttributeError):
        return []
    diffs = version_differences(stored if isinstance(stored, dict) else None, package_versions())
    if diffs:
        warnings.warn(
            f"{out} was played with other package versions: {'; '.join(diffs)}. Episodes played "
            "now may differ from the stored ones (install with the lock file, "
            "requirements.lock, to reproduce them)",
            VersionWarning,
            stacklevel=2,
        )
    return diffs


def _env_defaults() -> dict[str, Any]:
    """``BrickPileEnv``'s constructor defaults, as ``env.json`` records them."""
    import inspect

    from envs import BrickPileEnv

    params = inspect.signature(BrickPileEnv.__init__).parameters.values()
    return {p.name: p.default for p in params if p.default is not inspect.Parameter.empty}


def _check_env_record(out: Path, record: Mapping[str, Any]) -> None:
    """Check that a stored ``env.json`` (if any) has the same resolved arguments as
    ``record`` (:func:`env_record`); warn when its package versions differ.

    Raises:
        RunRefused: If the environment's defaults changed since the run started (resuming
            would mix two environments in one run), naming each differing argument.
    """
    path = Path(out) / ENV_FILE
    if not path.exists():
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8"))["kwargs"]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise DamagedRunError(
            f"{path} is damaged ({exc}); delete it to have it written again", (path,)
        ) from None
    new = record["kwargs"]
    # An argument the env gained after the run started is no difference at its default,
    # which is what the run was played with (the argument's convention: the default keeps the
    # env's behaviour; a change of behaviour registers a new env version).
    defaults = _env_defaults()
    diffs = [
        f"{k}: stored {old.get(k)!r}, now {new.get(k)!r}"
        for k in sorted(set(old) | set(new))
        if old.get(k, defaults.get(k)) != new.get(k)
    ]
    check_versions(out)
    if diffs:
        raise RunRefused(
            f"{out} was played with other environment arguments ({'; '.join(diffs)}): the "
            "defaults changed since the run started; use another --out"
        )


def load_config(out: Path) -> RunConfig:
    """The ``RunConfig`` stored in a run directory.

    Raises:
        DamagedRunError: If ``config.json`` is truncated or not a run's settings.
    """
    path = Path(out) / CONFIG_FILE
    try:
        return RunConfig.from_json(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError, TypeError, ValueError) as exc:
        raise DamagedRunError(
            f"{path} is damaged ({exc}); it holds the settings the stored episodes were played "
            "with: restore it from a copy, or delete it and rerun with exactly the run's "
            "original command (a different one would mix settings in one run)",
            (path,),
        ) from None


def stored_protocol(out: Path) -> int:
    """The protocol version a run in ``out`` was made with, the one a resume must keep:
    ``config.json``'s ``protocol`` (:data:`~experiments.protocol.LEGACY_PROTOCOL` when it has
    none), or :data:`~experiments.protocol.PROTOCOL` for a new run (no readable
    ``config.json``, or no finished episode: :func:`prepare_out` writes its records anew; a
    damaged one is named by :func:`prepare_out`)."""
    path = Path(out) / CONFIG_FILE
    if not done_keys(out):
        return PROTOCOL
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return PROTOCOL
    if not isinstance(data, dict):
        return PROTOCOL
    return data.get("protocol", LEGACY_PROTOCOL)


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
        buf = io.BytesIO()
        np.savez_compressed(buf, **dict(arrays))
        atomic_write_bytes(folder / f"{key}.npz", buf.getvalue())
    text = json.dumps(record, sort_keys=False, default=_to_native, allow_nan=True)
    atomic_write_text(folder / f"{key}.json", text + "\n")


def failure_path(out: Path, key: str) -> Path:
    """Where the traceback of episode ``key``'s last failure is kept."""
    return Path(out) / FAILED_DIR / f"{key}.txt"


def save_failure(out: Path, key: str, text: str) -> Path:
    """Keep the traceback of a failed episode (atomically); returns its path."""
    path = failure_path(out, key)
    atomic_write_text(path, text)
    return path


def finished_keys(out: Path) -> set[str]:
    """Keys of the episodes stored as files in ``out/episodes``."""
    folder = Path(out) / EPISODES_DIR
    if not folder.is_dir():
        return set()
    return {p.stem for p in folder.glob("*.json") if not p.name.startswith(".")}


def table_only_keys(out: Path) -> set[str]:
    """Keys of episodes that exist only as rows of ``episodes.csv`` (no episode file)."""
    path = Path(out) / EPISODES_CSV
    if not path.exists():
        return set()
    rows = _read_csv(path)
    if not len(rows):
        return set()
    return set(_row_keys(rows)) - finished_keys(out)


def done_keys(out: Path) -> set[str]:
    """Every episode of the run: stored as files or kept only in the tables."""
    return finished_keys(out) | table_only_keys(out)


def _check_json(path: Path) -> str | None:
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        return str(exc)
    if not isinstance(record, dict) or "episode" not in record or "decisions" not in record:
        return "not an episode record"
    return None


def _check_npz(path: Path) -> str | None:
    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        return str(exc)
    return f"member {bad} is corrupt" if bad is not None else None


def damaged_files(out: Path) -> dict[Path, str]:
    """Episode files of ``out`` that cannot be read, with the reason (empty: all sound).

    Every ``.json`` is parsed and every ``.npz`` is read through (zip CRC check), so this is
    what a resume and :func:`experiments.analysis.report.analyse` check before trusting them.
    """
    folder = Path(out) / EPISODES_DIR
    if not folder.is_dir():
        return {}
    bad: dict[Path, str] = {}
    for path in sorted(folder.iterdir()):
        if path.name.startswith("."):
            continue
        check = {".json": _check_json, ".npz": _check_npz}.get(path.suffix)
        reason = check(path) if check is not None else None
        if reason is not None:
            bad[path] = reason
    return bad


def check_episodes(out: Path, command: str = "the same command") -> None:
    """Raise :class:`DamagedRunError` naming every damaged episode file of ``out``."""
    bad = damaged_files(out)
    if bad:
        listing = "; ".join(f"{p} ({why})" for p, why in bad.items())
        raise DamagedRunError(
            f"{len(bad)} damaged episode file(s) in {out}: {listing}. Rerun {command} with "
            f"--repair to move them to {Path(out) / DAMAGED_DIR} and play those episodes again",
            tuple(bad),
        )


def repair(out: Path) -> list[str]:
    """Move damaged episode files (and their partner file) to ``out/damaged``.

    Their rows are dropped from ``episodes.csv`` and ``decisions.csv`` too.

    Returns:
        The keys of the episodes moved aside; they are no longer finished, so the next run
        plays them again.
    """
    out = Path(out)
    bad = damaged_files(out)
    keys = sorted({p.stem for p in bad})
    target = out / DAMAGED_DIR
    for key in keys:
        for suffix in (".json", ".npz"):
            src = out / EPISODES_DIR / f"{key}{suffix}"
            if src.exists():
                target.mkdir(exist_ok=True)
                os.replace(src, target / src.name)
    if keys:
        for name in (EPISODES_CSV, DECISIONS_CSV):
            if (out / name).exists():
                rows = _read_csv(out / name)
                if len(rows):
                    rows = rows[[k not in keys for k in _row_keys(rows)]]
                atomic_write_text(out / name, rows.to_csv(index=False))
    return keys


def _row_keys(rows: pd.DataFrame) -> list[str]:
    return [episode_key(a, int(s)) for a, s in zip(rows["agent"], rows["scene"], strict=True)]


def load_records(out: Path, keys: set[str] | None = None) -> list[dict[str, Any]]:
    """The stored episode records (only ``keys`` if given), sorted by (agent, scene).

    Raises:
        DamagedRunError: Naming the first record that cannot be read.
    """
    folder = Path(out) / EPISODES_DIR
    stored = finished_keys(out)
    records = []
    for key in sorted(stored if keys is None else stored & set(keys)):
        path = folder / f"{key}.json"
        reason = _check_json(path)
        if reason is not None:
            raise DamagedRunError(
                f"{path} is damaged ({reason}); rerun with --repair to move it aside and play "
                "the episode again",
                (path,),
            )
        records.append(json.loads(path.read_text(encoding="utf-8")))
    return sorted(records, key=lambda r: tuple(r["episode"][c] for c in EPISODE_ORDER))


def load_arrays(out: Path, key: str) -> dict[str, np.ndarray] | None:
    """The arrays saved with an episode, or ``None`` if it saved none.

    Raises:
        DamagedRunError: If the ``.npz`` cannot be read.
    """
    path = Path(out) / EPISODES_DIR / f"{key}.npz"
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise DamagedRunError(
            f"{path} is damaged ({exc}); rerun with --repair to move it aside and play the "
            "episode again",
            (path,),
        ) from None


def tables_from_records(records: list[Mapping[str, Any]]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Episode and decision tables, sorted deterministically.

    Columns come in order of first appearance over the sorted records, so the same set of
    episodes gives the same tables however and in whatever order they were produced.
    """
    episodes = pd.DataFrame([dict(r["episode"]) for r in records])
    decisions = pd.DataFrame([dict(d) for r in records for d in r["decisions"]])
    return _sorted(episodes, EPISODE_ORDER), _sorted(decisions, DECISION_ORDER)


def _sorted(df: pd.DataFrame, order: tuple[str, ...]) -> pd.DataFrame:
    if not len(df):
        return df
    return df.sort_values(list(order), kind="mergesort").reset_index(drop=True)


def _read_csv(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(path, keep_default_na=False, na_values=[""])
    except pd.errors.EmptyDataError:
        return pd.DataFrame()
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise DamagedRunError(
            f"{path} is damaged ({exc}); rerun experiments.compare (or experiments.stats) to "
            "write it again from the episode files, if the run has them",
            (path,),
        ) from None


def _table_rows_without_files(out: Path, name: str, stored: set[str]) -> pd.DataFrame:
    """Rows of an existing table whose episode has no stored file."""
    path = Path(out) / name
    if not path.exists():
        return pd.DataFrame()
    rows = _read_csv(path)
    if not len(rows):
        return rows
    return rows[[k not in stored for k in _row_keys(rows)]]


def assemble_tables(out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Write ``episodes.csv`` and ``decisions.csv`` covering every episode of the run.

    The stored episode files, plus the rows of the existing tables whose episode has no file
    (kept, never dropped: a run rerun with a subset of agents or scenes keeps the rest).

    Returns:
        The two tables as written.
    """
    out = Path(out)
    stored = finished_keys(out)
    episodes, decisions = tables_from_records(load_records(out))
    kept_episodes = _table_rows_without_files(out, EPISODES_CSV, stored)
    kept_decisions = _table_rows_without_files(out, DECISIONS_CSV, stored)
    if len(kept_episodes):
        episodes = _sorted(pd.concat([episodes, kept_episodes], ignore_index=True), EPISODE_ORDER)
    if len(kept_decisions):
        decisions = _sorted(
            pd.concat([decisions, kept_decisions], ignore_index=True), DECISION_ORDER
        )
    atomic_write_text(out / EPISODES_CSV, episodes.to_csv(index=False))
    if stored or (out / DECISIONS_CSV).exists():
        atomic_write_text(out / DECISIONS_CSV, decisions.to_csv(index=False))
    return episodes, decisions


@dataclass(frozen=True)
class RunTables:
    """The tables of a run directory and what it lacks.

    Attributes:
        episodes: One row per episode.
        decisions: One row per decision (empty when the run kept no ``decisions.csv``).
        missing: What could not be found, in words (empty: nothing).
    """

    episodes: pd.DataFrame
    decisions: pd.DataFrame
    missing: tuple[str, ...] = ()


def load_tables(out: Path) -> RunTables:
    """The run's tables as stored, saying what is missing instead of failing on it.

    Raises:
        FileNotFoundError: If there is no ``episodes.csv`` (nothing to analyse).
        DamagedRunError: If a table cannot be parsed.
    """
    out = Path(out)
    if not (out / EPISODES_CSV).exists():
        raise FileNotFoundError(
            f"{out / EPISODES_CSV} does not exist; run experiments.compare with --out {out} first"
        )
    episodes = _read_csv(out / EPISODES_CSV)
    missing = []
    if (out / DECISIONS_CSV).exists():
        decisions = _read_csv(out / DECISIONS_CSV)
    else:
        decisions = pd.DataFrame()
        missing.append(
            f"{DECISIONS_CSV} (stage timings, rule disagreement and the pipeline figure need it)"
        )
    if len(decisions) and len(episodes):
        have = set(zip(decisions["agent"], decisions["scene"], strict=True))
        lacking = sum(
            (a, s) not in have for a, s in zip(episodes["agent"], episodes["scene"], strict=True)
        )
        if lacking:
            missing.append(f"the decision rows of {lacking} episode(s) in {DECISIONS_CSV}")
    if not finished_keys(out):
        missing.append(
            f"{EPISODES_DIR}/ (the stored arrays behind scenes.png and pipeline.png, and the "
            "per-episode records the tables are rebuilt from)"
        )
    return RunTables(episodes, decisions, tuple(missing))


def read_tables(out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``episodes.csv`` and ``decisions.csv`` of a run (decisions empty if not stored).

    Raises:
        FileNotFoundError: If the run has no ``episodes.csv``.
    """
    tables = load_tables(out)
    return tables.episodes, tables.decisions
