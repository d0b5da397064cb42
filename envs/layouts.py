"""Scene layouts of BrickPile-v0 as plug-ins: how the objects are placed and which fixtures stand
on the table.

A layout is any object with the :class:`Layout` methods: ``setup`` puts its fixtures on the
table (and takes the others away) before the objects are placed, ``place`` places the objects
and lets them settle, ``fixtures`` reports its fixtures for ``info["fixtures"]``.
``BrickPileEnv(layout=...)`` and ``reset(options={"layout": ...})`` take a registered name or an
instance; adding a layout is one class and one :func:`register_layout` call::

    @dataclass(frozen=True)
    class ScatteredInBin(BinLayout):
        def place(self, scene, data, objects, rng):
            return scatter_objects(scene, data, objects, rng)

    register_layout("scattered-bin", ScatteredInBin)
    env = BrickPileEnv(layout="scattered-bin")

The fixtures a layout can use are those compiled into every scene: the bin's four walls
(``envs.scene.set_bin``; hidden and without collisions unless a layout puts them up).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import mujoco
import numpy as np

from brickpile.interface import FixturesInfo
from brickpile.plugins import PluginRegistry
from envs.objects import ObjectSpec
from envs.pile import SettleReport, drop_pile, scatter_objects
from envs.scene import Scene, fixtures, set_bin

LayoutName = Literal["pile", "bin", "scattered"]
"""The registered layouts' names (others can be registered: :func:`register_layout`)."""


@runtime_checkable
class Layout(Protocol):
    """How a scene is laid out at ``reset``: fixtures and the placement of the objects.

    A layout should be a frozen dataclass (or define ``==``): the env's ``config`` then
    records a registered layout with default parameters by its name.
    """

    def setup(self, scene: Scene) -> None:
        """Put this layout's fixtures on the table and take every other one away."""
        ...

    def place(
        self,
        scene: Scene,
        data: mujoco.MjData,
        objects: tuple[ObjectSpec, ...],
        rng: np.random.Generator,
    ) -> SettleReport:
        """Place ``objects`` (already written into the scene's slots; the arm parked) and let
        them settle, drawing every random number from ``rng``."""
        ...

    def fixtures(self, scene: Scene) -> FixturesInfo:
        """``info["fixtures"]``: this layout's static obstacles as boxes."""
        ...


@dataclass(frozen=True)
class PileLayout:
    """``"pile"``: poured from a bottomless box that is then lifted away (no fixtures)."""

    def setup(self, scene: Scene) -> None:
        """Take the bin away."""
        set_bin(scene, False)

    def place(
        self,
        scene: Scene,
        data: mujoco.MjData,
        objects: tuple[ObjectSpec, ...],
        rng: np.random.Generator,
    ) -> SettleReport:
        """Pour into the box, settle, lift the box, settle (``envs.pile.drop_pile``)."""
        return drop_pile(scene, data, objects, rng)

    def fixtures(self, scene: Scene) -> FixturesInfo:
        """None."""
        return FixturesInfo(**fixtures(scene, False))


@dataclass(frozen=True)
class BinLayout(PileLayout):
    """``"bin"``: the same pour inside a 20 x 20 cm bin whose 4 cm walls stay on the table."""

    def setup(self, scene: Scene) -> None:
        """Put the bin on the table."""
        set_bin(scene, True)

    def fixtures(self, scene: Scene) -> FixturesInfo:
        """The bin's four walls."""
        return FixturesInfo(**fixtures(scene, True))


@dataclass(frozen=True)
class ScatteredLayout(PileLayout):
    """``"scattered"``: apart, upright at random yaw (``envs.pile.scatter_objects``)."""

    def place(
        self,
        scene: Scene,
        data: mujoco.MjData,
        objects: tuple[ObjectSpec, ...],
        rng: np.random.Generator,
    ) -> SettleReport:
        """Lay the objects apart and let them settle."""
        return scatter_objects(scene, data, objects, rng)


LAYOUTS: PluginRegistry[Layout] = PluginRegistry(
    "layout", Layout, "setup(scene), place(scene, data, objects, rng) and fixtures(scene)"
)
"""Registered layouts: name -> factory of the default instance (:func:`register_layout`)."""


def register_layout(name: str, factory: Callable[[], Layout]) -> None:
    """Make ``BrickPileEnv(layout=name)`` use ``factory()`` (this process only).

    Raises:
        ValueError: If the name is empty or taken.
    """
    LAYOUTS.register(name, factory)


def make_layout(layout: str | Layout, name: str = "layout") -> Layout:
    """The layout called ``layout``, or ``layout`` itself if it is one.

    Raises:
        ValueError: For an unknown name or an object that is not a layout, naming ``name``.
    """
    return LAYOUTS.make(layout, name)


def layout_name(layout: Layout) -> str | None:
    """The name under which a layout equal to ``layout`` is registered, if any."""
    return LAYOUTS.name_of(layout)


register_layout("pile", PileLayout)
register_layout("bin", BinLayout)
register_layout("scattered", ScatteredLayout)
