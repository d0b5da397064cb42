"""The main job behind ``make demo``: the comparison at a small default, with its summary.

Runs ``experiments.compare`` with four agents (best-object, best-composition, random, oracle) on
four seeded scenes into ``runs/demo`` (resumed if present) and prints the summary table. Extra
command-line arguments are passed on, e.g. ``python -m experiments.demo --scenes 10``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from experiments import compare

DEMO_ARGS = (
    "--agents",
    "best-object,best-composition,random,oracle",
    "--scenes",
    "4",
    "--seed",
    "0",
    "--out",
    "runs/demo",
    "--jobs",
    "2",
)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo comparison; later arguments override the defaults."""
    extra = list(sys.argv[1:] if argv is None else argv)
    return compare.main([*DEMO_ARGS, *extra])


if __name__ == "__main__":
    sys.exit(main())
