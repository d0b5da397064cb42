"""Registries of the env's plug-ins (sensors, layouts): names to factories of default instances."""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class PluginRegistry(dict[str, Callable[[], T]], Generic[T]):
    """Plug-ins of one kind by name: ``name -> factory`` of the default instance.

    Args:
        kind: What the plug-ins are, for messages (``"sensor"``).
        protocol: The runtime-checkable protocol an instance must satisfy.
        shape: The protocol's methods, for the message when an object lacks them.
    """

    def __init__(self, kind: str, protocol: type, shape: str) -> None:
        super().__init__()
        self.kind, self.protocol, self.shape = kind, protocol, shape

    def register(self, name: str, factory: Callable[[], T]) -> None:
        """Make the name stand for ``factory()`` (this process only).

        Raises:
            ValueError: If the name is empty or taken.
        """
        if not isinstance(name, str) or not name:
            raise ValueError(f"{self.kind} name must be a non-empty string, got {name!r}")
        if name in self:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self[name] = factory

    def make(self, value: str | T, argument: str) -> T:
        """The plug-in called ``value``, or ``value`` itself if it is one.

        Raises:
            ValueError: For an unknown name or an object that is not a plug-in, naming the
                ``argument``.
        """
        if isinstance(value, str):
            if value not in self:
                raise ValueError(f"{argument}={value!r} is not one of {tuple(self)}")
            return self[value]()
        if not isinstance(value, self.protocol):
            raise ValueError(
                f"{argument}={value!r} is not one of {tuple(self)} nor a {self.kind} "
                f"(an object with {self.shape})"
            )
        return value

    def name_of(self, plugin: T) -> str | None:
        """The name under which a plug-in equal to ``plugin`` (same class) is registered."""
        for name, factory in self.items():
            default = factory()
            if type(default) is type(plugin) and default == plugin:
                return name
        return None
