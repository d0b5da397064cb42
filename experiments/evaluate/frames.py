"""Labelled simulated frames: ``BrickPile-v0`` resets as (rgb, depth, segmentation, camera).

Used to evaluate perception (:mod:`experiments.evaluate.perception`) and to train the pair model
(``experiments.train.pair_model``); the simulator is imported only when a frame is asked for.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import numpy as np


def simulated_frames(
    seeds: Iterable[int],
    objects: str,
    n_bricks: int,
    depth_noise: bool,
    env_kwargs: Mapping[str, Any] | None = None,
) -> Iterator[tuple[np.ndarray, ...]]:
    """Yields (rgb, depth, segmentation, camera) of ``BrickPile-v0`` resets, one per seed.

    ``depth_noise=False`` renders with the ``"ideal"`` sensor; ``env_kwargs`` go to the
    environment too (e.g. ``palette=1, sensor="kinect"``) and win over both.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium

    import envs  # noqa: F401  (registers BrickPile-v0)

    kwargs = {"objects": objects, "n_bricks": n_bricks}
    if not depth_noise:
        kwargs["sensor"] = "ideal"
    env = gymnasium.make("BrickPile-v0", **{**kwargs, **dict(env_kwargs or {})})
    try:
        for s in seeds:
            obs, info = env.reset(seed=int(s))
            yield obs["rgb"], obs["depth"], info["segmentation"], info["camera"]
    finally:
        env.close()
