"""Plug-ins by name: one registry mechanism for agents, segmenters, sensors and layouts.

Each kind keeps a :class:`PluginRegistry` (``agents``: agents, ``perception.segmenters``:
segmenters, ``envs.sensor``: sensors, ``envs.layouts``: layouts). Agents and segmenters are
also found by an import path ``module:Attribute`` (a module on the Python path, so that spawned
workers find it too) or by a name an installed package offers through an entry-point group
(:meth:`PluginRegistry.target`). :func:`file_digest` is how a run records a plug-in's source
file or a model file.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
from collections.abc import Callable
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Generic, TypeVar

T = TypeVar("T")


def import_target(spec: str, kind: str) -> Any:
    """The object an import path ``module:Attribute`` (``Attribute`` may be dotted) names.

    Args:
        spec: The import path.
        kind: What is looked up (``"agent"``, ``"segmenter"``), for the messages.

    Raises:
        ValueError: If ``spec`` is not of that form, the module cannot be imported, or it has no
            such attribute.
    """
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"{kind} import path {spec!r} is not of the form module:Attribute")
    try:
        target: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"{kind} {spec!r}: cannot import {module_name!r} ({exc})") from None
    for part in attr.split("."):
        if not hasattr(target, part):
            raise ValueError(f"{kind} {spec!r}: {module_name!r} has no attribute {attr!r}")
        target = getattr(target, part)
    return target


def entry_point_names(group: str) -> set[str]:
    """The names installed packages offer in an entry-point group."""
    return {ep.name for ep in entry_points(group=group)}


def entry_point_target(group: str, name: str) -> Any | None:
    """The object an installed package offers as ``name`` in ``group``, or ``None``."""
    for ep in entry_points(group=group):
        if ep.name == name:
            return ep.load()
    return None


def file_digest(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes, read now (a file may change between two runs of
    one process: a model saved again, a source edited)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def describe_source(target: Any) -> dict[str, Any]:
    """What a run records of a plug-in's code: ``kind``, the qualified name
    ``module:QualName`` of ``target`` (a function or class, else the class of the instance),
    and ``source_sha256``, the digest of the file defining it (left out when there is none, as
    for a class made at run time), so that an edited plug-in is noticed on resume."""
    kind = target if inspect.isfunction(target) or inspect.isclass(target) else type(target)
    record: dict[str, Any] = {"kind": f"{kind.__module__}:{kind.__qualname__}"}
    try:
        source = inspect.getsourcefile(kind)
    except TypeError:
        source = None
    if source and Path(source).is_file():
        record["source_sha256"] = file_digest(source)
    return record


class PluginRegistry(dict[str, Callable[..., T]], Generic[T]):
    """Plug-ins of one kind by name: ``name -> factory``.

    Args:
        kind: What the plug-ins are, for messages (``"sensor"``).
        protocol: The runtime-checkable protocol an instance must satisfy (for :meth:`make`).
        shape: The protocol's methods, for the message when an object lacks them.
        entry_point_group: The entry-point group installed packages offer plug-ins through;
            with one, :meth:`target` also resolves import paths and entry points.
        label: The word for the kind in "unknown ..." messages (default: ``kind``).
    """

    def __init__(
        self,
        kind: str,
        protocol: type | None = None,
        shape: str = "",
        entry_point_group: str | None = None,
        label: str | None = None,
    ) -> None:
        super().__init__()
        self.kind, self.protocol, self.shape = kind, protocol, shape
        self.entry_point_group, self.label = entry_point_group, label or kind

    def register(self, name: str, factory: Callable[..., T]) -> None:
        """Make the name stand for ``factory`` (this process only).

        Raises:
            ValueError: If the name is empty or taken.
        """
        if not isinstance(name, str) or not name:
            raise ValueError(f"{self.kind} name must be a non-empty string, got {name!r}")
        if name in self:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self[name] = factory

    def names(self) -> list[str]:
        """Registered names and those of the entry-point group, sorted."""
        names = set(self)
        if self.entry_point_group:
            names |= entry_point_names(self.entry_point_group)
        return sorted(names)

    def target(self, name: str) -> Any:
        """The registered factory of ``name``, else the object an import path
        ``module:Attribute`` or an installed entry point of that name gives.

        Raises:
            ValueError: For an unknown name or an import path that does not resolve.
        """
        if name in self:
            return self[name]
        if self.entry_point_group:
            if ":" in name:
                return import_target(name, self.kind)
            found = entry_point_target(self.entry_point_group, name)
            if found is not None:
                return found
        raise ValueError(
            f"unknown {self.label} {name!r}; available: {', '.join(self.names())}, or an import "
            "path module:Attribute"
        )

    def make(self, value: str | T, argument: str) -> T:
        """The plug-in called ``value`` (its factory called with no arguments), or ``value``
        itself if it is one.

        Raises:
            ValueError: For an unknown name or an object that is not a plug-in, naming the
                ``argument``.
        """
        if isinstance(value, str):
            if value not in self:
                raise ValueError(f"{argument}={value!r} is not one of {tuple(self)}")
            return self[value]()
        if self.protocol is not None and not isinstance(value, self.protocol):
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
