"""Moved to :mod:`experiments.train.sensor_stats`; this path warns and goes in the next release."""

from brickpile.deprecation import moved

__getattr__ = moved("envs.sensor_stats", "experiments.train.sensor_stats")

if __name__ == "__main__":
    __getattr__("main")()
