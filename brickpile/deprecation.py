"""Old import paths of moved modules: a module ``__getattr__`` that warns and forwards.

A module that moved leaves a small module at its old path::

    from brickpile.deprecation import moved

    __getattr__ = moved("perception.evaluate", "experiments.evaluate.perception")

so that ``from perception.evaluate import Evaluation`` still works for one release, with a
``DeprecationWarning`` naming the new path. The new module is imported only when a name is
asked for, so the old path costs nothing (and imports nothing) until it is used.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any


def moved(old: str, new: str) -> Callable[[str], Any]:
    """The ``__getattr__`` of module ``old``, whose contents moved to module ``new``.

    Asking ``old`` for a name imports ``new``, warns (``DeprecationWarning``, pointing at the
    caller) and returns ``new``'s object of that name.

    Raises:
        AttributeError: (from the returned function) if ``new`` has no such name.
    """

    def __getattr__(name: str) -> Any:
        if name.startswith("__"):  # __path__, __wrapped__, ...: what a plain module lacks
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        module = importlib.import_module(new)
        if not hasattr(module, name):
            raise AttributeError(f"module {old!r} (moved to {new!r}) has no attribute {name!r}")
        warnings.warn(
            f"{old} moved to {new}: import {name} from {new} ({old} goes in the next release)",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(module, name)

    return __getattr__


def moved_names(old: str, new: dict[str, str]) -> Callable[[str], Any]:
    """The ``__getattr__`` of module ``old``, some of whose names moved: ``new`` maps each
    moved name to the module that holds it now. Asking ``old`` for one imports that module,
    warns (``DeprecationWarning``) and returns its object; other names are an AttributeError.
    """

    def __getattr__(name: str) -> Any:
        if name not in new:
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        return moved(old, new[name])(name)

    return __getattr__
