"""Moved to :mod:`experiments.evaluate.perception`; this path warns and goes in the next release."""

from brickpile.deprecation import moved

__getattr__ = moved("perception.evaluate", "experiments.evaluate.perception")

if __name__ == "__main__":
    __getattr__("main")()
