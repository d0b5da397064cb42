"""The objects that are dropped on the table: the Duplo-like brick set and the training set.

An :class:`ObjectSpec` describes one rigid object (shape, full extents, mass, colour). The scene
has a fixed number of object *slots*, each with a fixed MuJoCo geom type (box or cylinder); the
specs of a scene are written into those slots in place (see ``envs.scene.apply_objects``), so a
new set of objects does not need a new model or a new renderer.

* ``"bricks"``: the paper's box of toy bricks (Fig. 3b). Like the paper's physical box, the set is
  fixed for a given number of bricks (:func:`brick_set`); only the pile changes between episodes.
  Four saturated colours with repeats, so that bricks of one colour touch.
* ``"training"``: piles of *other* objects for training the perception classifier (boxes of other
  sizes and aspect ratios, flat tiles, cylinders, other colours), drawn afresh from the reset's
  generator at every reset (:func:`training_set`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

ObjectShape = Literal["box", "cylinder"]
ObjectSet = Literal["bricks", "training"]

# One Duplo stud pitch is 15.9 mm; a Duplo brick is 19.2 mm tall (without studs). The issue
# lists 2x2 = 31.8 x 31.8 x 19.2 mm and 2x4 = 63.6 x 31.8 x 19.2 mm.
_DUPLO_PITCH = 0.0159
_DUPLO_HEIGHT = 0.0192
# Studs x rows for the set's brick types, cycled through in this order.
_BRICK_TYPES: tuple[tuple[int, int], ...] = ((4, 2), (2, 2), (3, 2), (2, 1))
# A hollow ABS brick weighs about 0.3 g per cm^3 of its bounding box (a Duplo 2x4 ~ 12 g).
_BRICK_DENSITY = 300.0
# Saturated toy colours (linear RGB in [0, 1]): red, blue, yellow, green.
BRICK_COLOURS: tuple[tuple[float, float, float], ...] = (
    (0.80, 0.05, 0.05),
    (0.05, 0.20, 0.80),
    (0.95, 0.80, 0.05),
    (0.05, 0.60, 0.15),
)
# Colour of brick i is BRICK_COLOURS[colour_index(i, 4)]: every colour repeats and, for 12
# bricks, each colour comes in three different shapes.

# Training objects: uniform ranges of full extents in metres, and a density (kg/m^3).
_TRAIN_BOX_SIDE = (0.020, 0.080)
_TRAIN_BOX_HEIGHT = (0.012, 0.045)
_TRAIN_TILE_HEIGHT = (0.006, 0.010)
_TRAIN_CYL_RADIUS = (0.010, 0.028)
_TRAIN_CYL_HEIGHT = (0.015, 0.060)
_TRAIN_DENSITY = (200.0, 600.0)
# Probability that a box slot holds a flat tile instead of a box.
_TRAIN_TILE_PROB = 0.3
# Every _TRAIN_CYLINDER_EVERY-th slot (counting from 2) is a cylinder in training scenes.
_TRAIN_CYLINDER_EVERY = 3


@dataclass(frozen=True)
class ObjectSpec:
    """One rigid object.

    Attributes:
        shape: ``"box"`` or ``"cylinder"`` (a cylinder stands along its local z axis).
        size: Full extents (x, y, z) in metres; for a cylinder (2r, 2r, h).
        mass: Mass in kg.
        color: Linear RGB in [0, 1].
        name: Human-readable type, e.g. ``"duplo_2x4"``.
    """

    shape: ObjectShape
    size: tuple[float, float, float]
    mass: float
    color: tuple[float, float, float]
    name: str

    def __post_init__(self) -> None:
        if self.shape not in ("box", "cylinder"):
            raise ValueError(f"shape={self.shape!r} is not 'box' or 'cylinder'")
        if len(self.size) != 3 or min(self.size) <= 0:
            raise ValueError(f"size={self.size} must be three positive extents")
        if self.shape == "cylinder" and self.size[0] != self.size[1]:
            raise ValueError(f"cylinder size={self.size} needs equal x and y extents")
        if not self.mass > 0:
            raise ValueError(f"mass={self.mass} must be positive")
        if len(self.color) != 3 or not all(0.0 <= c <= 1.0 for c in self.color):
            raise ValueError(f"color={self.color} must be three values in [0, 1]")

    @property
    def half_extents(self) -> np.ndarray:
        """Half extents (x, y, z) in metres."""
        return 0.5 * np.asarray(self.size, dtype=np.float64)

    @property
    def bounding_radius(self) -> float:
        """Radius of the sphere around the centre that contains the object."""
        return float(np.linalg.norm(self.half_extents))

    def inertia(self) -> np.ndarray:
        """Principal moments of inertia (kg m^2) about the centre, in the object's axes."""
        sx, sy, sz = self.size
        m = self.mass
        if self.shape == "box":
            return m / 12.0 * np.array([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
        r = 0.5 * sx
        side = m * (3.0 * r**2 + sz**2) / 12.0
        return np.array([side, side, 0.5 * m * r**2])


def slot_shapes(n_objects: int, objects: ObjectSet) -> tuple[ObjectShape, ...]:
    """The fixed geom shape of each object slot for a scene of ``objects``.

    Args:
        n_objects: Number of slots (at least 1).
        objects: ``"bricks"`` (all boxes) or ``"training"`` (every third slot a cylinder).

    Returns:
        One shape per slot.
    """
    _check_set(n_objects, objects)
    if objects == "bricks":
        return ("box",) * n_objects
    return tuple(
        "cylinder" if i % _TRAIN_CYLINDER_EVERY == _TRAIN_CYLINDER_EVERY - 1 else "box"
        for i in range(n_objects)
    )


def brick_set(n_bricks: int) -> tuple[ObjectSpec, ...]:
    """The fixed Duplo-like brick set of ``n_bricks`` bricks (the paper's box of toys).

    Brick ``i`` has type ``_BRICK_TYPES[i % 4]`` (2x4, 2x2, 2x3, 1x2 studs) and colour
    ``BRICK_COLOURS[colour_index(i, 4)]``.
    """
    _check_set(n_bricks, "bricks")
    specs = []
    for i in range(n_bricks):
        studs, rows = _BRICK_TYPES[i % len(_BRICK_TYPES)]
        size = (studs * _DUPLO_PITCH * 1.0, rows * _DUPLO_PITCH * 1.0, _DUPLO_HEIGHT)
        size = (round(size[0], 6), round(size[1], 6), size[2])
        mass = _BRICK_DENSITY * size[0] * size[1] * size[2]
        color = BRICK_COLOURS[colour_index(i, len(BRICK_COLOURS))]
        specs.append(ObjectSpec("box", size, mass, color, f"duplo_{studs}x{rows}"))
    return tuple(specs)


def training_set(n_objects: int, rng: np.random.Generator) -> tuple[ObjectSpec, ...]:
    """A random set of non-brick objects for training perception.

    Slot shapes follow :func:`slot_shapes` (``"training"``). Boxes get random side lengths and
    heights (or, with probability 0.3, a flat tile's height), cylinders a random radius and
    height, all a random density and a random colour (any hue, varied saturation and value, so
    they differ from the four saturated brick colours).

    Args:
        n_objects: Number of objects.
        rng: Source of all randomness.
    """
    shapes = slot_shapes(n_objects, "training")
    specs = []
    for shape in shapes:
        density = rng.uniform(*_TRAIN_DENSITY)
        if shape == "cylinder":
            r = rng.uniform(*_TRAIN_CYL_RADIUS)
            size = (2.0 * r, 2.0 * r, rng.uniform(*_TRAIN_CYL_HEIGHT))
            volume = np.pi * r**2 * size[2]
            name = "cylinder"
        else:
            tile = rng.uniform() < _TRAIN_TILE_PROB
            height = rng.uniform(*(_TRAIN_TILE_HEIGHT if tile else _TRAIN_BOX_HEIGHT))
            size = (rng.uniform(*_TRAIN_BOX_SIDE), rng.uniform(*_TRAIN_BOX_SIDE), height)
            volume = size[0] * size[1] * size[2]
            name = "tile" if tile else "box"
        color = _hsv_to_rgb(rng.uniform(), rng.uniform(0.15, 0.9), rng.uniform(0.25, 0.95))
        size = tuple(float(s) for s in size)
        specs.append(ObjectSpec(shape, size, float(density * volume), color, name))
    return tuple(specs)


def colour_index(i: int, k: int) -> int:
    """Which of ``k`` colours object ``i`` gets: ``(i + i // 4) % k``.

    With the four brick types cycling, every colour repeats and comes in different shapes.
    """
    return (i + i // len(_BRICK_TYPES)) % k


def make_object_set(
    objects: ObjectSet, n_objects: int, rng: np.random.Generator
) -> tuple[ObjectSpec, ...]:
    """The object specs for one episode: the fixed brick set, or a fresh training set."""
    if objects == "bricks":
        return brick_set(n_objects)
    return training_set(n_objects, rng)


def _hsv_to_rgb(h: float, s: float, v: float) -> tuple[float, float, float]:
    i = int(h * 6.0) % 6
    f = h * 6.0 - int(h * 6.0)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    rgb = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i]
    return tuple(float(min(1.0, max(0.0, c))) for c in rgb)


def _check_set(n_objects: int, objects: str) -> None:
    if objects not in ("bricks", "training"):
        raise ValueError(f"objects={objects!r} is not 'bricks' or 'training'")
    if int(n_objects) != n_objects or n_objects < 1:
        raise ValueError(f"n_objects={n_objects} must be a positive integer")
