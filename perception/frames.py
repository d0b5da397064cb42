"""Moved to :mod:`experiments.evaluate.frames`; this path warns and goes in the next release."""

from brickpile.deprecation import moved

__getattr__ = moved("perception.frames", "experiments.evaluate.frames")
