"""Scene and sensor conditions of BrickPile-v0: validation of the ``palette``, ``layout`` and
``sensor`` arguments, and the recolouring of an object set by a palette.

* ``palette``: how many colours the objects come in. ``None`` keeps the object set's own
  (bricks: four toy colours with repeats; training objects: random colours); an integer 1-4
  takes the first that many of the four brick colours (red, blue, yellow, green); a sequence of
  RGB triples in [0, 1] gives them explicitly. Object ``i`` gets colour
  ``palette[envs.objects.colour_index(i, k)]`` (the brick set's own rule), so ``palette=1`` is
  one colour for all: the paper's setting, where segmentation may not rely on colour.
* ``layout``: a plug-in of ``envs.layouts`` by name or instance: ``"pile"`` (poured from a box
  that is then lifted away), ``"bin"`` (poured into a bin whose walls stay on the table) or
  ``"scattered"`` (apart, upright), or any registered one.
* ``sensor``: a plug-in of ``envs.sensor`` by name or instance: ``"kinect"`` (fitted to real
  Kinect frames), ``"nguyen"`` (Nguyen, Izadi and Lovell's axial noise model) or ``"ideal"``
  (exact depth, clean colour), or any registered one.
* ``physics``: ``"full"`` (every leg of the grasp cycle simulated), ``"fast"`` (free-space
  legs skipped where they cannot change the outcome) or ``"sleep"`` (every leg simulated, with
  MuJoCo's sleeping: objects at rest are not computed until something touches them);
  ``envs.grasp``.

The resolved ``config`` records a plug-in by its name when it is a registered one with its
default parameters, else the instance itself.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from envs.layouts import Layout, layout_name, make_layout
from envs.objects import BRICK_COLOURS, ObjectSpec, colour_index
from envs.sensor import IdealSensor, Sensor, make_sensor, sensor_name

Physics = Literal["full", "fast", "sleep"]
PHYSICS: tuple[str, ...] = ("full", "fast", "sleep")
Palette = int | Sequence[Sequence[float]] | None
Colour = tuple[float, float, float]


def resolve_layout(layout: object, name: str = "layout") -> tuple[Layout, str | Layout]:
    """The layout and what ``config`` records of it (its name if it has one), or
    ``ValueError`` naming ``name``."""
    plugin = make_layout(layout, name)  # type: ignore[arg-type]
    return plugin, layout if isinstance(layout, str) else (layout_name(plugin) or plugin)


def check_physics(physics: object, name: str = "physics") -> str:
    """``physics`` if it is one of :data:`PHYSICS`, else ``ValueError`` naming ``name``."""
    if not isinstance(physics, str) or physics not in PHYSICS:
        raise ValueError(f"{name}={physics!r} is not one of {PHYSICS}")
    return physics


def physics_modes(text: str, name: str = "--physics") -> list[str]:
    """Comma-separated ``physics`` modes (``"full,sleep"``) as a list, or ``ValueError`` naming
    ``name`` unless each is one of :data:`PHYSICS` and there is at least one."""
    modes = [m.strip() for m in str(text).split(",") if m.strip()]
    if not modes or any(m not in PHYSICS for m in modes):
        raise ValueError(f"{name} {text!r}: each mode must be one of {', '.join(PHYSICS)}")
    return modes


def resolve_sensor(sensor: object, depth_noise: object = None) -> tuple[Sensor, str | Sensor]:
    """The sensor and what ``config`` records of it (its name if it has one).

    ``depth_noise`` is not an option: it is recorded in ``config`` (whether the sensor adds
    noise, as runs recorded before the sensor argument hold it). ``depth_noise=False`` with a
    sensor that adds noise is a contradiction; ``True`` (its old default) with the ideal
    sensor is not (the sensor chooses, as it always did).

    Raises:
        ValueError: For an unknown sensor, or ``depth_noise=False`` with a noisy one.
    """
    plugin = make_sensor(sensor)  # type: ignore[arg-type]
    if depth_noise is not None and not depth_noise and adds_noise(plugin):
        raise ValueError(
            f"depth_noise={depth_noise!r} contradicts sensor={sensor!r}: the sensor chooses the "
            "depth model (depth_noise=False means sensor='ideal'; depth_noise is only recorded)"
        )
    return plugin, sensor if isinstance(sensor, str) else (sensor_name(plugin) or plugin)


def adds_noise(sensor: Sensor) -> bool:
    """What ``config["depth_noise"]`` records: whether ``sensor`` is not the ideal one."""
    return not isinstance(sensor, IdealSensor)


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
    image_size = check_image_size(image_size)
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(f"render_mode={render_mode!r} is not one of {list(render_modes)} or None")
    lo, hi = preclose_range
    if not lo <= preclose <= hi:
        raise ValueError(f"preclose={preclose} is outside [{lo}, {hi}] rad")
    colours = resolve_palette(palette)
    _, layout = resolve_layout(args["layout"])
    sensor, sensor_record = resolve_sensor(args["sensor"], args.get("depth_noise"))
    return {
        "n_bricks": int(n_bricks),
        "max_moves": int(max_moves),
        "depth_noise": adds_noise(sensor),
        "image_size": image_size,
        "render_mode": render_mode,
        "objects": args["objects"],
        "render_sensor": bool(args["render_sensor"]),
        "preclose": float(preclose),
        "palette": palette if colours is None or isinstance(palette, int) else colours,
        "layout": layout,
        "sensor": sensor_record,
        "render_fps": float(args["render_fps"]),
        "physics": check_physics(args["physics"]),
    }


def check_image_size(image_size: object) -> tuple[int, int]:
    """``image_size`` as ``(height, width)`` ints, or ``ValueError`` saying what it must be."""
    message = f"image_size={image_size!r} must be (height, width), two integers >= 2"
    if isinstance(image_size, (str, bytes)):
        raise ValueError(message)
    try:
        h, w = image_size  # type: ignore[misc]
        size = (int(h), int(w))
    except (TypeError, ValueError):
        raise ValueError(message) from None
    if size != (h, w) or isinstance(h, bool) or isinstance(w, bool) or min(size) < 2:
        raise ValueError(message)
    return size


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
