"""brickpile: what crosses the packages, without the simulator.

:mod:`brickpile.interface` holds the types and constants that ``envs`` produces and ``agents``,
``perception`` and ``sampler`` consume (the grasp action's layout and bounds, the finger range,
the camera dict, the reset and step ``info`` dicts). It imports numpy only, so a decision rule
or a perception stage can be used without MuJoCo, Gymnasium or OpenGL. :mod:`brickpile.plugins`
resolves what a command line names by import path or entry point (agents, segmenters).
"""
