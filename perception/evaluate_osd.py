"""Moved to :mod:`experiments.evaluate.osd`; this path warns and goes in the next release."""

from brickpile.deprecation import moved

__getattr__ = moved("perception.evaluate_osd", "experiments.evaluate.osd")
