"""A sweep of the paired comparison over scene and sensor conditions, locally or on Ray.

    python -m experiments.sweep CONFIG.toml --out DIR [--backend local|ray] [--address A] \\
        [--jobs N] [--repair] [--quiet] [--no-figures] [--seed N]

The config (TOML)::

    agents = ["best-object", "best-composition"]   # or "best-object,best-composition"
    scenes = 50                                     # paired scenes per condition
    seed = 0                                        # root of every seed (same in every condition)
    # optional run settings for every condition: max_moves, sampler, env = { ... },
    # perception = "osd", temperature = 2.0, env_id = "BrickPile-v1"

    [[condition]]
    name = "one-colour-bin"                         # its run directory: DIR/one-colour-bin
    env = { palette = 1, layout = "bin", n_bricks = 12 }
    scenes = 100                                    # optional: this condition's own N
    perception = "osd"                              # optional: this condition's segmenter
    temperature = 2.0                               # optional: and temperature
    env_id = "BrickPile-v1"                         # optional: its environment (default v0)
    sampler = "law=partition,t_max=auto"            # optional: its sampler settings

Each condition is an ``experiments.compare`` run in ``DIR/<name>/`` (the same paired seeds,
tables, summary and figures; resumable: rerunning skips stored episodes). A condition's
``env`` is merged over the top-level ``env``; ``n_bricks``, ``max_moves`` and ``depth_noise``
inside it are the run settings of that name. Then ``DIR/regime.csv``, ``DIR/regime.md`` and
``DIR/regime_map.png`` are written (:mod:`experiments.analysis.regime`).

``--only NAME[,NAME...]`` plays a subset of the conditions (e.g. the longest first); the
regime table covers every condition with stored episodes.

``--backend local`` plays the episodes on ``--jobs`` spawned processes (default 1);
``--backend ray`` as Ray tasks, on a local Ray (``ray.init()``, ``--jobs`` CPUs, default all)
or on the cluster at ``--address``. Both give the same tables (timings aside). A config with an
unknown key, a duplicate or unsafe condition name (:func:`check_name`), ``agents`` without both
rules of the paper's comparison, or bad env kwargs exits with status 2 and a message, before any
episode is played. ``CONFIG`` may name a config shipped with the package (``regime``, or the
README's ``experiments/configs/regime.toml`` from any directory; :func:`find_config`).
"""

from __future__ import annotations

import argparse
import os
import sys
import tomllib
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from experiments import store
from experiments.analysis.regime import PAIR, REGIME_CSV, REGIME_MD, REGIME_PNG, write_regime
from experiments.compare import (
    add_execution_options,
    check_agents,
    check_command,
    check_env,
    check_perception,
    command_parser,
    image_size,
    interrupted_message,
    show_version_warnings,
)
from experiments.episode import agents_record
from experiments.protocol import RUN_FIELDS, EpisodeSpec, RunConfig, episode_specs
from experiments.runner import EpisodeFailed, pending_tasks, play_tasks
from experiments.stats import analyse

RUN_KEYS = frozenset({"perception", "temperature", "env_id", "sampler"})
"""Run settings a condition may set for itself, over the top-level value."""
TOP_KEYS = frozenset({"agents", "scenes", "seed", "condition", "max_moves", "sampler", "env"})
TOP_KEYS |= RUN_KEYS
CONDITION_KEYS = frozenset({"name", "env", "scenes"}) | RUN_KEYS
_SAFE_NAME = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.")
RESERVED_NAMES = frozenset(
    {REGIME_CSV, REGIME_MD, REGIME_PNG}
    | {"con", "prn", "aux", "nul"}
    | {f"{d}{i}" for d in ("com", "lpt") for i in range(1, 10)}
)
"""Condition names that cannot name a condition's folder: the sweep's own output files, and
the device names Windows reserves (``nul``, ``com1``, ... with any extension), all compared
case-insensitively (case-insensitive file systems)."""

CONFIG_DIR = "configs"
"""The folder of ``experiments`` holding the shipped sweep configs (package data)."""


def check_name(name: Any) -> str:
    """A condition name that can safely name a folder inside ``--out``.

    Raises:
        ValueError: For a name that is not a non-empty string of letters, digits, ``-``, ``_``
            and ``.``, starts with ``.`` (``.``, ``..``, hidden folders), or is in
            :data:`RESERVED_NAMES`.
    """
    if not isinstance(name, str) or not name or not set(name) <= _SAFE_NAME:
        raise ValueError(
            f"name = {name!r} must be a non-empty string of letters, digits, '-', '_' or '.' "
            "(it names the condition's folder)"
        )
    if name.startswith("."):
        raise ValueError(
            f"name = {name!r} must not start with '.' (it names the condition's folder inside "
            "--out: '.' and '..' are not inside it)"
        )
    lowered = name.lower()
    if lowered in RESERVED_NAMES or lowered.split(".", 1)[0] in RESERVED_NAMES:
        raise ValueError(
            f"name = {name!r} is reserved (the sweep's own files: {REGIME_CSV}, {REGIME_MD}, "
            f"{REGIME_PNG}; device names such as nul or com1): choose another"
        )
    return name


def shipped_configs() -> list[str]:
    """Names of the sweep configs shipped with the package (``regime``, ...)."""
    folder = resources.files("experiments") / CONFIG_DIR
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def find_config(path: Path) -> Path:
    """The config file ``path`` names: the file itself when it exists, else the shipped config
    of that name -- given bare (``regime``, ``regime.toml``) or as its path in the source tree
    (``experiments/configs/regime.toml``, the README's, from any directory). A path that
    names neither is returned as given (reading it then fails, naming the shipped configs)."""
    path = Path(path)
    if path.exists() or (len(path.parts) > 1 and path.parent.name != CONFIG_DIR):
        return path
    shipped = resources.files("experiments") / CONFIG_DIR / f"{path.stem}.toml"
    if path.suffix in ("", ".toml") and shipped.is_file():
        return Path(str(shipped))
    return path


@dataclass(frozen=True)
class Condition:
    """One condition of a sweep: its name, run settings and episodes."""

    name: str
    config: RunConfig
    specs: tuple[EpisodeSpec, ...]


def _agents(value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        value = value.split(",")
    if not isinstance(value, list) or not all(isinstance(a, str) for a in value):
        raise ValueError(f"agents = {value!r} must be a list of names or a comma-separated string")
    return tuple(a.strip() for a in value if a.strip())


def _int(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{what} = {value!r} must be an integer")
    return value


def parse_config(data: dict[str, Any]) -> list[Condition]:
    """The conditions of a parsed TOML config.

    Raises:
        ValueError: For an unknown key, a missing or duplicate condition name, or a bad value.
    """
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise ValueError(
            f"unknown key(s) {', '.join(unknown)}; a sweep config has {', '.join(sorted(TOP_KEYS))}"
        )
    for key in ("agents", "scenes", "seed", "condition"):
        if key not in data:
            raise ValueError(f"the config has no {key!r}")
    agents = _agents(data["agents"])
    lacking = [a for a in PAIR if a not in agents]
    if lacking:
        raise ValueError(
            f"agents = {list(agents)} lacks {', '.join(lacking)}: every condition of a sweep "
            f"compares {' with '.join(PAIR)} (regime.csv's effect, the regime map); add "
            f"{'it' if len(lacking) == 1 else 'them'} (other agents may come along)"
        )
    scenes = _int(data["scenes"], "scenes")
    seed = _int(data["seed"], "seed")
    base_env = data.get("env", {})
    if not isinstance(base_env, dict):
        raise ValueError(f"env = {base_env!r} must be a table of env kwargs")
    conditions = data["condition"]
    if not isinstance(conditions, list) or not conditions:
        raise ValueError("the config needs at least one [[condition]] table")
    out, seen = [], set()
    for i, cond in enumerate(conditions):
        unknown = sorted(set(cond) - CONDITION_KEYS)
        if unknown:
            raise ValueError(
                f"condition {i + 1}: unknown key(s) {', '.join(unknown)}; a condition has "
                f"{', '.join(sorted(CONDITION_KEYS))}"
            )
        try:
            name = check_name(cond.get("name"))
        except ValueError as exc:
            raise ValueError(f"condition {i + 1}: {exc}") from None
        if name in seen:
            raise ValueError(f"duplicate condition name {name!r}")
        seen.add(name)
        env = cond.get("env", {})
        if not isinstance(env, dict):
            raise ValueError(f"condition {name!r}: env = {env!r} must be a table of env kwargs")
        env = {**base_env, **env}
        fields = {k: env.pop(k) for k in RUN_FIELDS if k in env}
        if "max_moves" in data and "max_moves" not in fields:
            fields["max_moves"] = _int(data["max_moves"], "max_moves")
        for key in sorted(RUN_KEYS):
            if key in cond or key in data:
                fields[key] = cond.get(key, data.get(key))
        try:
            config = RunConfig(seed=seed, env_kwargs=env, **fields)
            n = _int(cond.get("scenes", scenes), f"condition {name!r}: scenes")
            specs = tuple(episode_specs(agents, n))
        except ValueError as exc:
            raise ValueError(f"condition {name!r}: {exc}") from None
        out.append(Condition(name, config, specs))
    return out


def load_config(path: Path) -> list[Condition]:
    """Read and check a sweep config file.

    Raises:
        ValueError: For a file that is not valid TOML or not a valid sweep config.
    """
    try:
        data = tomllib.loads(find_config(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(
            f"cannot read {path}: no such file, and no shipped config of that name (shipped: "
            f"{', '.join(shipped_configs())})"
        ) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    return parse_config(data)


def check_conditions(conditions: Sequence[Condition]) -> None:
    """Build every agent and env once, so bad names or kwargs fail before any episode.

    Raises:
        ValueError: Naming the condition and the problem.
    """
    for cond in conditions:
        try:
            check_env(cond.config)
            check_agents(
                cond.specs[0].agents,
                cond.config.sampler,
                {},
                image_size(cond.config),
                cond.config.env_id,
            )
            check_perception(cond.config)
        except ValueError as exc:
            raise ValueError(f"condition {cond.name!r}: {exc}") from None


def select(conditions: Sequence[Condition], only: str) -> list[Condition]:
    """The conditions named in ``only`` (comma-separated; empty: all), in config order.

    Raises:
        ValueError: For a name that is not a condition of the config.
    """
    names = [n.strip() for n in only.split(",") if n.strip()]
    known = [c.name for c in conditions]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"--only names {', '.join(unknown)}; the conditions: {', '.join(known)}")
    return [c for c in conditions if not names or c.name in names]


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m experiments.sweep``."""
    p = command_parser(
        "python -m experiments.sweep",
        __doc__,
        "sweep",
        None,
        "local worker processes (default 1), or CPUs of a local Ray (default all)",
    )
    p.add_argument(
        "config",
        type=Path,
        help="the sweep's TOML file, or the name of a shipped one (e.g. regime)",
    )
    p.add_argument(
        "--only",
        default="",
        metavar="NAME[,NAME...]",
        help="play only these conditions (the regime table still covers every condition "
        "with stored episodes)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="root of every seed instead of the config's (the same conditions on other "
        "scenes: a confirmation set)",
    )
    add_execution_options(p)
    return p


def with_seed(conditions: Sequence[Condition], seed: int | None) -> list[Condition]:
    """``conditions`` with ``seed`` as the root of every seed (None: as the config says).

    Raises:
        ValueError: For a negative seed.
    """
    if seed is None:
        return list(conditions)
    if seed < 0:
        raise ValueError(f"--seed {seed} must be 0 or more")
    return [replace(c, config=replace(c.config, seed=seed)) for c in conditions]


def _interleaved(tasks_per_condition: Sequence[Sequence[Any]]) -> list[Any]:
    """Tasks scene-major across conditions, so early results cover every condition."""
    order = {}
    for c, tasks in enumerate(tasks_per_condition):
        for t in tasks:
            order[(t.spec.scene, c, t.spec.agent)] = t
    return [order[k] for k in sorted(order)]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the sweep, write every condition's tables and the regime table and map."""
    with warnings.catch_warnings():
        show_version_warnings()
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_command(args)
        conditions = with_seed(load_config(args.config), args.seed)
        selected = select(conditions, args.only)
        store.check_out(args.out)
        for cond in selected:
            store.check_out(args.out / cond.name)
        check_conditions(selected)
    except ValueError as exc:
        parser.error(str(exc))
    out: Path = args.out
    dirs = [(c.name, out / c.name) for c in conditions]
    try:
        pending = []
        for cond in selected:
            # A condition resumed keeps the belief-seed keying it was made with.
            config = replace(cond.config, protocol=store.stored_protocol(out / cond.name))
            todo, _, _ = pending_tasks(
                config,
                cond.specs,
                out / cond.name,
                repair=args.repair,
                agents=agents_record(config, cond.specs),
            )
            pending.append(todo)
        tasks = _interleaved(pending)
        total = sum(len(c.specs) for c in selected)
        jobs = args.jobs if args.jobs is not None else (1 if args.backend == "local" else None)
        ran = play_tasks(
            tasks,
            jobs=jobs,
            backend=args.backend,
            address=args.address,
            progress=not args.quiet,
            initial=total - len(tasks),
        )
        dirs = [(name, folder) for name, folder in dirs if store.done_keys(folder)]
        for _, folder in dirs:
            store.assemble_tables(folder)
            analyse(folder, figures=not args.no_figures, seed=conditions[0].config.seed)
        table = write_regime(dirs, out, seed=conditions[0].config.seed)
    except KeyboardInterrupt:
        kept = sum(len(store.finished_keys(folder)) for _, folder in dirs)
        print(interrupted_message(out, kept), file=sys.stderr)
        return 130
    except EpisodeFailed as exc:
        if args.traceback and exc.traceback_file is not None:
            print(exc.traceback_file.read_text(encoding="utf-8"), file=sys.stderr, end="")
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except (ValueError, OSError) as exc:  # a refusal (e.g. a resume with other settings, a
        print(f"error: {exc}", file=sys.stderr)  # damaged file), or --out unwritable meanwhile
        return 2
    print(
        f"{len(ran)} episodes played, {total - len(tasks)} already stored; "
        f"{len(dirs)} of {len(conditions)} conditions in {out} (regime.csv, regime.md, "
        "regime_map.png)"
    )
    cols = [c for c in ("condition", "effect", "effect_lo", "effect_hi", "mw_p") if c in table]
    print(table[cols].to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
