"""Moved to :mod:`experiments.evaluate.quality`; this path warns and goes in the next release."""

from brickpile.deprecation import moved

__getattr__ = moved("perception.quality", "experiments.evaluate.quality")
