"""Submodules that load on first use, for the package ``__init__`` files (PEP 562).

``import wafer_lib.methods`` must not import (and compile) every method: a package's
``__init__`` states its public submodules in ``__all__`` and takes its module-level
``__getattr__`` / ``__dir__`` from :func:`submodules`, so ``wafer_lib.methods.ilc`` is imported
when it is first used.

>>> import types
>>> pkg = types.ModuleType("wafer_lib.models")
>>> getattr_, dir_ = submodules("wafer_lib.models", ["trajectory"])
>>> getattr_("trajectory").__name__, "trajectory" in dir_()
('wafer_lib.models.trajectory', True)
>>> getattr_("nothing")
Traceback (most recent call last):
...
AttributeError: module 'wafer_lib.models' has no attribute 'nothing'
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from types import ModuleType

__all__ = ["submodules"]


def submodules(
    package: str, names: Sequence[str], namespace: dict | None = None
) -> tuple[Callable[[str], ModuleType], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package`` whose public submodules are ``names``.

    ``namespace`` (the package's ``globals()``) adds its own names to ``dir()``.
    """
    public = tuple(names)
    own = namespace if namespace is not None else {}

    def __getattr__(name: str) -> ModuleType:
        if name in public:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(own) | set(public))

    return __getattr__, __dir__
