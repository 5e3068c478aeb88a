"""Lazy public names for package ``__init__`` modules (PEP 562).

A package lists its public names and the module each comes from; a name's module is imported on
first access, so ``import roughsense`` (and ``roughsense --help``) import no numerics, plotting or
Open3D. Foundation module: it imports nothing from roughsense.

A Ctrl-C that lands while a C extension initialises (Open3D's pybind modules) comes out of the
import as ``ImportError: initialization failed``: :func:`import_module` gives the
``KeyboardInterrupt`` back instead (the command line also holds signals during imports:
:mod:`roughsense.app.signals`).

    __getattr__, __dir__, __all__ = attach(__name__, {"CostMap": "roughsense.core.costmap"})
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping


def import_module(name: str):
    """``importlib.import_module(name)``; an import failed because it was interrupted raises the
    ``KeyboardInterrupt`` (not the extension's ``ImportError``)."""
    try:
        return importlib.import_module(name)
    except ImportError as e:
        cause = e.__cause__ or e.__context__
        if isinstance(cause, KeyboardInterrupt):
            raise cause from None
        raise


def attach(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for ``package`` exporting ``name -> module`` lazily."""
    names = list(exports)

    def __getattr__(name: str) -> object:
        try:
            module = exports[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(import_module(module), name)
        importlib.import_module(package).__dict__[name] = value  # later look-ups skip __getattr__
        return value

    def __dir__() -> list[str]:
        return sorted(set(names) | set(importlib.import_module(package).__dict__))

    return __getattr__, __dir__, names
