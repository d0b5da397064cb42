"""The paper's comparison as one command, at any scale, with any agents.

    python -m experiments.compare --agents best-object,best-composition --scenes 10 --seed 0 \\
        --out runs/paper [--jobs 2] [--sampler n_ess=200,n_start=100] [--env palette=1 ...] \\
        [--perception osd] [--temperature 2]

Agents are registered names, import paths (``my_module:TallestFirst``) or names offered by an
installed package's ``brickpile.agents`` entry points. ``--env KEY=VALUE`` passes any keyword
argument to ``BrickPile-v0`` (values are read as Python/JSON literals where they parse, else as
strings); they are recorded in ``config.json`` with the other settings. ``--perception``
names the segmenter (a preset, ``module:Attribute`` or an entry point); its resolved settings and
model digest are recorded in ``perception.json``, and a resumed run whose perception resolves
differently is refused.

Every agent plays the same seeded scenes (a paired design) for up to ``--max-moves`` moves; at
every decision every agent decides on the same belief, and only the acting agent's grasp is
executed. Each finished episode is stored atomically in ``--out``, so rerunning the same command
skips what is done (an interrupted run, even by ``kill -9``, loses only the episodes in flight).
Then ``episodes.csv``, ``decisions.csv`` (always covering every episode stored in ``--out``),
``summary.json``, ``summary.md`` and the figures are written, and the summary table is printed.
Ctrl-C stops within seconds, keeping every finished episode. Damaged episode files are named;
``--repair`` moves them aside and plays those episodes again.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import json
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import gymnasium

import envs  # noqa: F401  (registers BrickPile-v0)
from agents import available_agents, make_agent
from experiments import store
from experiments.protocol import (
    ENV_ID,
    ENV_IDS,
    LEGACY_PROTOCOL,
    PROTOCOL,
    PROTOCOLS,
    EpisodeSpec,
    RunConfig,
    episode_specs,
)
from experiments.runner import BACKENDS, EpisodeFailed, check_ray_address, run_episodes
from experiments.stats import analyse, summary_markdown
from sampler import SamplerConfig

DEFAULT_AGENTS = "best-object,best-composition"


def add_run_options(p: argparse.ArgumentParser) -> None:
    """The options :func:`run_config` reads (shared with ``experiments.video``)."""
    p.add_argument("--seed", type=int, default=0, help="root of every seed (default: 0)")
    p.add_argument(
        "--sampler",
        default="",
        help="sampler settings, e.g. n_ess=200,n_start=100 (default: the paper's)",
    )
    p.add_argument(
        "--env",
        action="extend",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="environment keyword arguments, e.g. --env palette=1 layout=bin sensor=ideal",
    )
    p.add_argument(
        "--env-id",
        choices=ENV_IDS,
        default=ENV_ID,
        help=f"the environment (default: {ENV_ID}; BrickPile-v1 adds pushes, and the agents' "
        "grasps are sent in its action layout)",
    )
    p.add_argument("--n-bricks", type=int, default=12, help="bricks per scene (default: 12)")
    p.add_argument("--max-moves", type=int, default=6, help="moves per episode (default: 6)")
    p.add_argument("--no-depth-noise", action="store_true", help="noise-free depth images")
    p.add_argument(
        "--temperature",
        type=float,
        default=1.0,
        help="temperature on the pair probabilities P(c_ij) before sampling: > 1 "
        "softens an over-confident segmenter (default: 1, unchanged)",
    )
    p.add_argument(
        "--protocol",
        type=int,
        choices=PROTOCOLS,
        default=None,
        help=f"how belief seeds are keyed: {PROTOCOL} (by scene and step: every agent of a "
        f"scene decides first on the same belief) or {LEGACY_PROTOCOL} (also by the acting "
        "agent, the shipped runs' keying); default: the stored run's when resuming, else "
        f"{PROTOCOL}",
    )
    p.add_argument(
        "--perception",
        default="sim",
        help="the segmenter: a preset (sim: trained on simulated objects, the default; osd: "
        "pair model trained on real household scenes, the paper's condition; real), an import "
        "path module:Attribute, or a brickpile.segmenters entry point",
    )


def out_dir(text: str) -> Path:
    """An ``--out`` value: a path, not an empty string (which would be the current
    directory, filled with a run's files unasked; say ``--out .`` for that)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(
            "--out is empty: name a run directory (--out . for the current one)"
        )
    return Path(text)


def command_parser(
    prog: str, description: str | None, what: str, jobs: int | None, jobs_help: str
) -> argparse.ArgumentParser:
    """The parser ``experiments.compare`` and ``experiments.sweep`` share: ``--out`` (the
    ``what`` directory, resumed if present) and ``--jobs``; each adds its own options, then
    :func:`add_execution_options`, and checks them with :func:`check_command`."""
    p = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--out", type=out_dir, required=True, help=f"{what} directory (resumed if present)"
    )
    p.add_argument("--jobs", type=int, default=jobs, help=jobs_help)
    return p


def check_command(args: argparse.Namespace) -> None:
    """What :func:`command_parser` and :func:`add_execution_options` parsed: ``--jobs`` at
    least 1 and :func:`check_execution`.

    Raises:
        ValueError: Naming the problem.
    """
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs} must be at least 1")
    check_execution(args)


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m experiments.compare``."""
    p = command_parser(
        "python -m experiments.compare", __doc__, "run", 1, "worker processes (default: 1)"
    )
    p.add_argument(
        "--agents",
        default=DEFAULT_AGENTS,
        help=f"comma-separated agent names (default: {DEFAULT_AGENTS})",
    )
    p.add_argument("--scenes", type=int, default=10, help="scenes per agent (default: 10)")
    add_run_options(p)
    p.add_argument(
        "--agent-path",
        action="append",
        default=[],
        metavar="AGENT=PATH",
        help="model file of a learned agent, e.g. ppo=models/ppo.zip (repeatable)",
    )
    add_execution_options(p)
    return p


def add_execution_options(p: argparse.ArgumentParser) -> None:
    """``--backend --address --repair --no-figures --quiet`` (shared with ``experiments.sweep``)."""
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local processes, or Ray tasks (default: local)",
    )
    p.add_argument("--address", default=None, help="Ray cluster address (default: a local Ray)")
    p.add_argument(
        "--repair",
        action="store_true",
        help="move damaged episode files to <run>/damaged and play those episodes again",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--traceback",
        action="store_true",
        help="print a failed episode's traceback (always kept in <run>/failed/<episode>.txt)",
    )


def _agent_kwargs(items: Sequence[str], agents: Sequence[str]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--agent-path {item!r} is not of the form AGENT=PATH")
        if name not in agents:
            raise ValueError(f"--agent-path names {name!r}, which is not in --agents")
        out[name] = {"path": path}
    return out


def parse_literal(text: str) -> Any:
    """A command-line value: a Python or JSON literal where it parses, else the string."""
    for parse_one in (ast.literal_eval, json.loads):
        try:
            return parse_one(text)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            continue
    return text


def parse_env(items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` items as env kwargs (later items win).

    Raises:
        ValueError: For an item without ``=`` or with an empty key.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--env {item!r} is not of the form KEY=VALUE")
        out[key.strip()] = parse_literal(value)
    return out


def run_config(args: argparse.Namespace, resume: Path | None = None) -> RunConfig:
    """The run's settings from parsed ``--seed --n-bricks --max-moves --no-depth-noise
    --sampler --env --env-id --temperature --perception --protocol`` (also used by
    ``experiments.video``). Without ``--protocol``, the version of the run stored in
    ``resume`` (``store.stored_protocol``: a resumed run keeps its belief-seed keying), else
    the current one.

    Raises:
        ValueError: For an invalid value.
    """
    protocol = args.protocol
    if protocol is None:
        protocol = store.stored_protocol(resume) if resume is not None else PROTOCOL
    return RunConfig(
        seed=args.seed,
        n_bricks=args.n_bricks,
        max_moves=args.max_moves,
        depth_noise=not args.no_depth_noise,
        sampler=args.sampler.strip(),
        env_kwargs=parse_env(args.env),
        temperature=args.temperature,
        perception=args.perception.strip(),
        protocol=protocol,
        env_id=args.env_id,
    )


@contextlib.contextmanager
def blaming(who: str) -> Iterator[None]:
    """Let a ``ValueError`` raised inside through; turn any other exception (a user's plug-in
    may fail in any way) into a ``ValueError`` starting with ``who``."""
    try:
        yield
    except ValueError:
        raise
    except Exception as exc:
        raise ValueError(f"{who}: {type(exc).__name__}: {exc}") from None


def image_size(config: RunConfig) -> tuple[int, int]:
    """The (height, width) of the run's frames, as the env resolves its arguments."""
    from envs import BrickPileEnv

    return tuple(BrickPileEnv.resolve_config(**config.env_options())["image_size"])


def check_perception(config: RunConfig) -> None:
    """Resolve the run's segmenter and run it on the first scene's observation when it is not
    a built-in preset (a bad name or a malformed graph fails before the run), or when it is
    one and the frames are not the env's default size: a preset that finds no patch at all
    there is refused (its pixel settings are made for 480 x 640 frames, and every belief
    would be empty: every rule over patches would stop at once).

    Raises:
        ValueError: Naming the segmenter and the problem.
    """
    from envs import BrickPileEnv
    from perception import PRESETS

    pipeline = config.pipeline()
    size = image_size(config)
    default = tuple(BrickPileEnv.resolve_config()["image_size"])
    if config.perception in PRESETS and size == default:
        return
    env = gymnasium.make(config.env_id, **config.env_options())
    try:
        obs, info = env.reset(seed=config.scene_seed(0))
        with blaming(f"segmenter {config.perception!r} failed on scene 0"):
            graph, _ = pipeline.segment(obs, info)
    finally:
        env.close()
    if config.perception in PRESETS and graph.n_segments == 0:
        h, w = size
        raise ValueError(
            f"--env image_size=({h},{w}): perception {config.perception!r} finds no patch in "
            f"scene 0's {h} x {w} frame, so every belief would be empty; its settings are made "
            f"for {default[0]} x {default[1]} frames. Use a larger image_size, or --perception "
            "osd (settings in metres: patches at any size down to about 60 x 80)"
        )


UNUSED_RENDER_MODES = {
    "rgb_array_list": "it films every grasp cycle (each step about 20x slower) and the "
    "comparison never reads the frames; python -m experiments.video films episodes",
}
"""``render_mode`` values a comparison refuses, and why (it never calls ``env.render``)."""


def check_env(config: RunConfig) -> None:
    """Check the render mode and construct the env once (no reset), so bad kwargs fail
    before the run.

    Raises:
        ValueError: Naming the env's complaint, a ``render_mode`` of
            :data:`UNUSED_RENDER_MODES`, or one the env does not offer (Gymnasium would wrap
            ``"human"`` in a window that fails only at the first episode).
    """
    from envs import BrickPileEnv

    mode = config.env_kwargs.get("render_mode")
    if isinstance(mode, str) and mode in UNUSED_RENDER_MODES:
        raise ValueError(f"--env render_mode={mode} is refused: {UNUSED_RENDER_MODES[mode]}")
    offered = BrickPileEnv.metadata["render_modes"]
    if mode is not None and mode not in offered:
        raise ValueError(
            f"--env render_mode={mode} is not one of BrickPile-v0's render modes "
            f"({', '.join(offered)}); a comparison needs none"
        )
    try:
        env = gymnasium.make(config.env_id, **config.env_options())
    except TypeError as exc:
        raise ValueError(f"bad --env kwargs {config.env_kwargs}: {exc}") from None
    env.close()


def parse(
    argv: Sequence[str] | None = None,
) -> tuple[argparse.Namespace, RunConfig, list[EpisodeSpec]]:
    """Parse and validate the command line; invalid input exits with a message (status 2)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    agents = tuple(a.strip() for a in args.agents.split(",") if a.strip())
    try:
        check_command(args)
        store.check_out(args.out)
        config = run_config(args, resume=args.out)
        kwargs = _agent_kwargs(args.agent_path, agents)
        specs = episode_specs(agents, args.scenes, kwargs)
        if config.env_kwargs:
            check_env(config)
        check_agents(agents, config.sampler, kwargs, image_size(config), config.env_id)
        check_perception(config)
    except ValueError as exc:
        parser.error(str(exc))
    return args, config, specs


def check_execution(args: argparse.Namespace) -> None:
    """``--address`` only with ``--backend ray``, and something listening there
    (:func:`experiments.runner.check_ray_address`: a bounded wait, not Ray's minutes).

    Raises:
        ValueError: Naming the problem and the address.
    """
    if args.address and args.backend != "ray":
        raise ValueError("--address needs --backend ray")
    if args.address:
        check_ray_address(args.address)


def show_version_warnings() -> None:
    """Print :class:`experiments.store.VersionWarning` as ``warning: ...`` lines on stderr
    (other warnings as usual); for a command's ``main`` inside ``warnings.catch_warnings``."""
    default = warnings.showwarning

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: Any = None,
        line: str | None = None,
    ) -> None:
        if issubclass(category, store.VersionWarning):
            print(f"warning: {message}", file=sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    warnings.simplefilter("always", store.VersionWarning)  # once per run folder, not per line


def check_agents(
    agents: Sequence[str],
    sampler_config: SamplerConfig | None,
    kwargs: dict[str, dict[str, Any]],
    frame_size: tuple[int, int] | None = None,
    env_id: str | None = None,
) -> None:
    """Build every agent once, so bad names or model paths fail before the run, let an
    agent with ``check_frame_size`` (``learned-grasp``: its detector's training size) check
    the run's ``frame_size``, and refuse an agent that pushes (``pushes = True``:
    ``push-widest``) in ``BrickPile-v0``, which cannot push.

    Raises:
        ValueError: With the problem (unknown agent, missing model, a frame size the agent's
            model was not trained on), naming the agent.
    """
    known = set(available_agents())
    unknown = [a for a in agents if a not in known and ":" not in a]
    if unknown:
        raise ValueError(
            f"unknown agent(s) {', '.join(unknown)}; available: {', '.join(sorted(known))}, "
            "or an import path module:Attribute"
        )
    for name in agents:
        with blaming(f"agent {name!r} cannot be created"):
            agent = make_agent(name, seed=0, sampler_config=sampler_config, **kwargs.get(name, {}))
        if getattr(agent, "pushes", False) and env_id == ENV_ID:
            raise ValueError(f"agent {name!r} pushes: {ENV_ID} cannot; use --env-id BrickPile-v1")
        check = getattr(agent, "check_frame_size", None)
        if frame_size is not None and callable(check):
            try:
                check(frame_size)
            except ValueError as exc:
                raise ValueError(f"agent {name!r}: {exc}") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the comparison, write the tables, summary and figures, print the summary."""
    with warnings.catch_warnings():
        show_version_warnings()
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    args, config, specs = parse(argv)
    if config.protocol != PROTOCOL:
        print(
            f"note: {args.out} is played with protocol {config.protocol} (belief seeds keyed "
            f"by the acting agent too), the run's own; new runs use {PROTOCOL}",
            file=sys.stderr,
        )
    try:
        report = run_episodes(
            config,
            specs,
            args.out,
            jobs=args.jobs,
            progress=not args.quiet,
            backend=args.backend,
            address=args.address,
            repair=args.repair,
        )
        summary = analyse(args.out, figures=not args.no_figures, seed=config.seed)
    except KeyboardInterrupt:
        print(interrupted_message(args.out), file=sys.stderr)
        return 130
    except EpisodeFailed as exc:
        if args.traceback and exc.traceback_file is not None:
            print(exc.traceback_file.read_text(encoding="utf-8"), file=sys.stderr, end="")
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except (ValueError, OSError) as exc:  # a refusal (e.g. a resume with other settings, a
        print(f"error: {exc}", file=sys.stderr)  # damaged file), or --out unwritable meanwhile
        return 2
    if report.repaired:
        print(f"repaired: moved {len(report.repaired)} damaged episode(s) aside and played them")
    print(
        f"{len(report.ran)} episodes played, {len(report.skipped)} already stored, "
        f"{report.seconds:.1f} s; {len(report.episodes)} episodes in the tables of {args.out}"
    )
    print(summary_markdown(summary), end="")
    return 0


def interrupted_message(out: os.PathLike[str] | str, kept: int | None = None) -> str:
    """What an interrupted run says: what is kept (``kept`` episodes, default: those stored in
    ``out``) and how to go on."""
    if kept is None:
        kept = len(store.finished_keys(out))
    return (
        f"\ninterrupted: {kept} finished episode(s) are kept in {out}; run the same command "
        "again to resume (stored episodes are skipped)"
    )


if __name__ == "__main__":
    sys.exit(main())
