"""Moved to :mod:`brickpile.plugins`; this path warns and goes in the next release."""

from brickpile.deprecation import moved

__getattr__ = moved("envs.plugins", "brickpile.plugins")
