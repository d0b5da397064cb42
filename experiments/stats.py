"""Re-analyse a run from its saved files: ``python -m experiments.stats OUT [--no-figures]``.

Reads ``OUT/episodes.csv`` and ``OUT/decisions.csv`` (re-assembled first from ``OUT/episodes/``
when the run has episode files) and writes ``summary.json``, ``summary.md`` and the figures
again, so a finished run can be re-analysed without re-running it. What the directory lacks
(e.g. shipped results without ``decisions.csv``) is skipped and said. The statistics live in
:mod:`experiments.analysis.statistics`, the report in :mod:`experiments.analysis.report`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from experiments import store
from experiments.analysis.report import analyse, summary_markdown

__all__ = ["analyse", "main"]


def sweep_conditions(out: Path) -> list[str]:
    """The condition folders of a sweep directory (sub-folders holding a run's
    ``config.json``), sorted; empty for a run directory, which has its own ``config.json``."""
    out = Path(out)
    if not out.is_dir() or (out / store.CONFIG_FILE).exists():
        return []
    return sorted(p.name for p in out.iterdir() if (p / store.CONFIG_FILE).is_file())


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
        conditions = sweep_conditions(args.out)
        if conditions:
            raise ValueError(
                f"{args.out} is a sweep directory, not a run: give one of its conditions "
                f"({', '.join(str(args.out / c) for c in conditions)}), or rerun "
                "python -m experiments.sweep CONFIG --out with it to write its regime table again"
            )
        if args.out.is_dir():
            store.check_out(args.out)  # it rewrites the tables and the summary
        summary = analyse(args.out, figures=not args.no_figures)
    except (OSError, ValueError) as exc:
        parser.exit(2, f"error: {exc}\n")
    print(summary_markdown(summary), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
