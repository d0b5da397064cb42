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
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Literal

import numpy as np

from envs.objects import BRICK_COLOURS, ObjectSpec, colour_index
from envs.sensor import SENSORS

Layout = Literal["pile", "bin", "scattered"]
LAYOUTS: tuple[str, ...] = ("pile", "bin", "scattered")
Palette = int | Sequence[Sequence[float]] | None
Colour = tuple[float, float, float]


def check_layout(layout: object, name: str = "layout") -> str:
    """``layout`` if it is one of :data:`LAYOUTS`, else ``ValueError`` naming ``name``."""
    if not isinstance(layout, str) or layout not in LAYOUTS:
        raise ValueError(f"{name}={layout!r} is not one of {LAYOUTS}")
    return layout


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
