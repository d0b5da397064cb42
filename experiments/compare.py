"""The paper's comparison as one command, at any scale, with any agents.

    python -m experiments.compare --agents best-object,best-composition --scenes 10 --seed 0 \\
        --out runs/paper [--jobs 2] [--sampler n_ess=200,n_start=100]

Every agent plays the same seeded scenes (a paired design) for up to ``--max-moves`` moves; at
every decision every agent decides on the same belief, and only the acting agent's grasp is
executed. Each finished episode is stored atomically in ``--out``, so rerunning the same command
skips what is done (an interrupted run, even by ``kill -9``, loses only the episodes in flight).
Then ``episodes.csv``, ``decisions.csv``, ``summary.json``, ``summary.md`` and the figures are
written, and the summary table is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from experiments.protocol import EpisodeSpec, RunConfig, episode_specs

DEFAULT_AGENTS = "best-object,best-composition"


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``python -m experiments.compare``."""
    p = argparse.ArgumentParser(
        prog="python -m experiments.compare",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--agents",
        default=DEFAULT_AGENTS,
        help=f"comma-separated agent names (default: {DEFAULT_AGENTS})",
    )
    p.add_argument("--scenes", type=int, default=10, help="scenes per agent (default: 10)")
    p.add_argument("--seed", type=int, default=0, help="root of every seed (default: 0)")
    p.add_argument("--out", type=Path, required=True, help="run directory (resumed if present)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default: 1)")
    p.add_argument(
        "--sampler",
        default="",
        help="sampler settings, e.g. n_ess=200,n_start=100 (default: the paper's)",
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
        "--agent-path",
        action="append",
        default=[],
        metavar="AGENT=PATH",
        help="model file of a learned agent, e.g. ppo=models/ppo.zip (repeatable)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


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


def parse(
    argv: Sequence[str] | None = None,
) -> tuple[argparse.Namespace, RunConfig, list[EpisodeSpec]]:
    """Parse and validate the command line; invalid input exits with a message (status 2)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    agents = tuple(a.strip() for a in args.agents.split(",") if a.strip())
    try:
        if args.jobs < 1:
            raise ValueError(f"--jobs {args.jobs} must be at least 1")
        config = RunConfig(
            seed=args.seed,
            n_bricks=args.n_bricks,
            max_moves=args.max_moves,
            depth_noise=not args.no_depth_noise,
            sampler=args.sampler.strip(),
            temperature=args.temperature,
        )
        kwargs = _agent_kwargs(args.agent_path, agents)
        specs = episode_specs(agents, args.scenes, kwargs)
        sampler_config = parse_sampler(config.sampler)
        check_agents(agents, sampler_config, kwargs)
    except ValueError as exc:
        parser.error(str(exc))
    return args, config, specs


def parse_sampler(text: str) -> Any:
    """The ``SamplerConfig`` of a ``--sampler`` string (``None`` for the paper's defaults).

    Raises:
        ValueError: For an unknown key or a bad value.
    """
    if not text:
        return None
    from sampler import SamplerConfig

    return SamplerConfig.from_string(text)


def check_agents(
    agents: Sequence[str], sampler_config: Any, kwargs: dict[str, dict[str, Any]]
) -> None:
    """Build every agent once, so bad names or model paths fail before the run.

    Raises:
        ValueError: With the problem (unknown agent, missing model).
    """
    from agents import available_agents, make_agent

    known = available_agents()
    unknown = [a for a in agents if a not in known]
    if unknown:
        raise ValueError(f"unknown agent(s) {', '.join(unknown)}; available: {', '.join(known)}")
    for name in agents:
        try:
            make_agent(name, seed=0, sampler_config=sampler_config, **kwargs.get(name, {}))
        except (OSError, TypeError) as exc:
            raise ValueError(f"agent {name!r} cannot be created: {exc}") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the comparison, write the tables, summary and figures, print the summary."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    args, config, specs = parse(argv)
    from experiments.runner import run_episodes
    from experiments.stats import analyse, summary_markdown

    try:
        report = run_episodes(config, specs, args.out, jobs=args.jobs, progress=not args.quiet)
    except (RuntimeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    summary = analyse(args.out, figures=not args.no_figures, seed=config.seed)
    print(
        f"{len(report.ran)} episodes played, {len(report.skipped)} already stored, "
        f"{report.seconds:.1f} s; results in {args.out}"
    )
    print(summary_markdown(summary), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
