"""Scene and sensor conditions of BrickPile-v0: validation of the ``palette``, ``layout`` and
``sensor`` arguments, and the recolouring of an object set by a palette.

* ``palette``: how many colours the objects come in. ``None`` keeps the object set's own
  (bricks: four toy colours with repeats; training objects: random colours); an integer 1-4
  takes the first that many of the four brick colours (red, blue, yellow, green); a sequence of
  RGB triples in [0, 1] gives them explicitly. Object ``i`` gets colour
  ``palette[envs.objects.colour_index(i, k)]`` (the brick set's own rule), so ``palette=1`` is
  one colour for all: the paper's setting, where segmentation may not rely on colour.
* ``layout``: ``"pile"`` (poured from a box that is then lifted away), ``"bin"`` (poured into a
  bin whose walls stay on the table) or ``"scattered"`` (apart, upright).
* ``sensor``: ``"kinect"`` (fitted to real Kinect frames), ``"nguyen"`` (the previous model) or
  ``"ideal"`` (exact depth, clean colour); ``envs.sensor``.
* ``physics``: ``"full"`` (every leg of the grasp cycle simulated) or ``"fast"`` (free-space
  legs skipped where they cannot change the outcome); ``envs.grasp``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from envs.objects import BRICK_COLOURS, ObjectSpec, colour_index
from envs.sensor import SENSORS

Layout = Literal["pile", "bin", "scattered"]
LAYOUTS: tuple[str, ...] = ("pile", "bin", "scattered")
Physics = Literal["full", "fast"]
PHYSICS: tuple[str, ...] = ("full", "fast")
Palette = int | Sequence[Sequence[float]] | None
Colour = tuple[float, float, float]


def check_layout(layout: object, name: str = "layout") -> str:
    """``layout`` if it is one of :data:`LAYOUTS`, else ``ValueError`` naming ``name``."""
    if not isinstance(layout, str) or layout not in LAYOUTS:
        raise ValueError(f"{name}={layout!r} is not one of {LAYOUTS}")
    return layout


def check_physics(physics: object, name: str = "physics") -> str:
    """``physics`` if it is one of :data:`PHYSICS`, else ``ValueError`` naming ``name``."""
    if not isinstance(physics, str) or physics not in PHYSICS:
        raise ValueError(f"{name}={physics!r} is not one of {PHYSICS}")
    return physics


def resolve_sensor(sensor: object, depth_noise: bool) -> str:
    """The sensor model's name: ``sensor``, or from ``depth_noise`` when ``sensor`` is None.

    ``depth_noise=False`` means ``"ideal"``; with another explicit sensor it is a contradiction.
    """
    if sensor is None:
        return "kinect" if depth_noise else "ideal"
    if not isinstance(sensor, str) or sensor not in SENSORS:
        raise ValueError(f"sensor={sensor!r} is not one of {SENSORS}")
    if not depth_noise and sensor != "ideal":
        raise ValueError(f"depth_noise=False means sensor='ideal', not sensor={sensor!r}")
    return sensor


def resolve_env_args(
    args: Mapping[str, Any],
    *,
    render_modes: tuple[str, ...],
    preclose_range: tuple[float, float],
) -> dict[str, Any]:
    """``BrickPileEnv``'s constructor arguments checked and resolved: its ``config``.

    Raises:
        ValueError: Naming the first bad argument.
    """
    n_bricks, max_moves, image_size = args["n_bricks"], args["max_moves"], args["image_size"]
    render_mode, preclose, palette = args["render_mode"], args["preclose"], args["palette"]
    if int(n_bricks) != n_bricks or n_bricks < 1:
        raise ValueError(f"n_bricks={n_bricks} must be a positive integer")
    if int(max_moves) != max_moves or max_moves < 1:
        raise ValueError(f"max_moves={max_moves} must be a positive integer")
    if len(image_size) != 2 or min(image_size) < 2:
        raise ValueError(f"image_size={image_size} must be (height, width), each >= 2")
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(f"render_mode={render_mode!r} is not one of {list(render_modes)} or None")
    lo, hi = preclose_range
    if not lo <= preclose <= hi:
        raise ValueError(f"preclose={preclose} is outside [{lo}, {hi}] rad")
    colours = resolve_palette(palette)
    sensor_name = resolve_sensor(args["sensor"], bool(args["depth_noise"]))
    return {
        "n_bricks": int(n_bricks),
        "max_moves": int(max_moves),
        "depth_noise": sensor_name != "ideal",
        "image_size": (int(image_size[0]), int(image_size[1])),
        "render_mode": render_mode,
        "objects": args["objects"],
        "render_sensor": bool(args["render_sensor"]),
        "preclose": float(preclose),
        "palette": palette if colours is None or isinstance(palette, int) else colours,
        "layout": check_layout(args["layout"]),
        "sensor": sensor_name,
        "render_fps": float(args["render_fps"]),
        "physics": check_physics(args["physics"]),
    }


def resolve_palette(palette: object) -> tuple[Colour, ...] | None:
    """The palette's colours (None: the object set's own), or ``ValueError`` naming the fault."""
    if palette is None:
        return None
    if isinstance(palette, (bool, np.bool_)):
        raise ValueError(f"palette={palette!r} must be a number of colours 1-4 or RGB triples")
    if isinstance(palette, (int, np.integer)):
        if not 1 <= palette <= len(BRICK_COLOURS):
            raise ValueError(
                f"palette={palette} is not a number of colours in 1-{len(BRICK_COLOURS)}"
            )
        return BRICK_COLOURS[: int(palette)]
    try:
        rgb = np.asarray(palette, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"palette={palette!r} must be a number of colours 1-4 or RGB triples"
        ) from None
    if rgb.ndim != 2 or rgb.shape[1] != 3 or rgb.shape[0] < 1:
        raise ValueError(f"palette={palette!r} must be a non-empty list of RGB triples")
    if not np.all(np.isfinite(rgb)) or rgb.min() < 0 or rgb.max() > 1:
        hint = " (0-255 values? divide by 255)" if rgb.max() > 1 else ""
        raise ValueError(f"palette={palette!r} has values outside [0, 1]{hint}")
    return tuple((float(r), float(g), float(b)) for r, g, b in rgb)


def recolour(
    objects: tuple[ObjectSpec, ...], colours: tuple[Colour, ...] | None
) -> tuple[ObjectSpec, ...]:
    """``objects`` with object ``i`` coloured ``colours[colour_index(i, k)]`` (None: unchanged)."""
    if colours is None:
        return objects
    k = len(colours)
    return tuple(
        dataclasses.replace(obj, color=colours[colour_index(i, k)]) for i, obj in enumerate(objects)
    )
