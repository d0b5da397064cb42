"""The main job behind ``make demo``."""

from __future__ import annotations


def main() -> None:
    raise SystemExit("the comparison experiment is not built yet")


if __name__ == "__main__":
    main()
