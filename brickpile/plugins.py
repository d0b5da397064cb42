"""Finding a plug-in named on a command line: an import path or an installed entry point.

Agents (``agents.make_agent``) and segmenters (``perception.make_segmenter``) are named the same
way: a registered name, an import path ``module:Attribute`` (a module on the Python path, so
that spawned workers find it too), or a name an installed package offers through an entry-point
group. This module resolves the last two; each kind keeps its own registry.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any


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
