"""Lazy package namespaces (PEP 562): a package's public names are imported from its submodules
when first used, not when the package is imported.

hydrofold's packages re-export the names of their submodules (``from hydrofold.solvers import
simulate``). Importing them all eagerly would make ``import hydrofold.run.config`` import JAX,
numba and the solvers through the package ``__init__`` files, and every command line answer
(``hydrofold --help``, an input error) would wait seconds for them. With :func:`attach` a
package ``__init__`` names which submodule holds each public name; ``from hydrofold.solvers
import History`` then imports ``hydrofold.solvers.schedules`` (and what it imports) only.
The import-linter layer contract still sees every import statement between packages; the
submodule tables are checked against the submodules by ``tests/test_startup.py``.
"""

from __future__ import annotations

import importlib
import sys
import types
from collections.abc import Callable, Mapping, Sequence

__all__ = ["attach"]


def attach(package: str, submodules: Mapping[str, Sequence[str]]
           ) -> tuple[Callable[[str], object], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` of ``package`` whose public names live in
    ``submodules`` (submodule name -> the names it defines). Any submodule of the package is
    an attribute too (``hydrofold.materials.swelling_equilibria``), imported on first use."""
    owner = {name: sub for sub, names in submodules.items() for name in names}
    names = sorted(owner)
    # a function named like its module (``hydrofold.solvers.continuation``) stays the
    # package's attribute when the import system binds the submodule there
    sys.modules[package].__class__ = _package_class(package, {n for n, s in owner.items()
                                                               if n == s})

    def __getattr__(name: str) -> object:  # noqa: N807 (the module hook of PEP 562)
        if name in owner:
            value = getattr(importlib.import_module(f"{package}.{owner[name]}"), name)
        elif name.startswith("__"):
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        else:
            try:
                value = importlib.import_module(f"{package}.{name}")
            except ModuleNotFoundError as exc:
                if exc.name != f"{package}.{name}":
                    raise
                raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        setattr(sys.modules[package], name, value)  # later look-ups are plain attributes
        return value

    def __dir__() -> list[str]:  # noqa: N807
        return sorted(set(names) | set(vars(sys.modules[package])))

    return __getattr__, __dir__, names


def _package_class(package: str, shadowed: set[str]) -> type:
    class Package(types.ModuleType):
        def __setattr__(self, name: str, value: object) -> None:
            if name in shadowed and isinstance(value, types.ModuleType) and \
                    value.__name__ == f"{package}.{name}":
                value = getattr(value, name)
            super().__setattr__(name, value)
    return Package
