"""Lazy package exports: a package's public names imported from its submodules on first use.

A system package (``cgvr.gesture``, …) lists which submodule holds each public name; the
submodule (and what it imports: SciPy, Numba…) loads only when a name from it is first used, so
a command that needs one function does not pay for the whole system (PEP 562).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(
    package: str, where: dict[str, str], namespace: dict[str, Any]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package`` (its ``globals()`` as ``namespace``):
    ``where`` maps each lazily exported name to the module that defines it."""

    def get_attribute(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def names() -> list[str]:
        return sorted(set(namespace) | set(where))

    return get_attribute, names


__all__ = ["lazy_exports"]
