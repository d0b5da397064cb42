"""Moved to :mod:`experiments.evaluate.plot`; this path warns and goes in the next release."""

from brickpile.deprecation import moved

__getattr__ = moved("perception.plot", "experiments.evaluate.plot")
