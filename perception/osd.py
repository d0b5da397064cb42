"""Moved to :mod:`experiments.evaluate.osd_scenes`; this path warns and goes in the next release."""

from brickpile.deprecation import moved

__getattr__ = moved("perception.osd", "experiments.evaluate.osd_scenes")
