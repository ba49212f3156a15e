"""The structure builders by name (:data:`BUILDERS`), and their signatures read without
importing them.

A run file names its builder (``[structure] builder = "heart"``) and gives its keyword
arguments; :mod:`hydrofold.run.config` checks the names and kinds of those arguments before
anything is built. The builders' modules import the materials and JAX (a second or more), so
:func:`builder_signature` reads a builder's signature from its module's source (the ``def``
statement: names, kinds, defaults, annotations) instead of importing it; an input error in a
run file is then reported at once. ``tests/test_startup.py`` checks that every signature read
this way equals :func:`inspect.signature` of the imported builder.
"""

from __future__ import annotations

import ast
import functools
import importlib
import importlib.util
import inspect
from collections.abc import Callable, Iterator, MutableMapping
from typing import Any

__all__ = ["BUILDERS", "BUILDER_MODULES", "builder_signature"]

#: builder name -> the submodule of :mod:`hydrofold.structures` that defines it (as a function
#: of the same name).
BUILDER_MODULES: dict[str, str] = {
    "layered_beam": "beams", "parallel_beams": "beams", "hinged_beam": "beams",
    "starfish": "plates", "box_net": "plates", "bilayer": "presets",
    "heart": "presets", "heart_gravity": "presets", "figure_eight": "presets",
    "hinged_square": "presets", "box": "presets", "hinge": "presets",
    "sequential_folding": "sequential", "swiss_roll": "roll",
}


class _Builders(MutableMapping):
    """Builder name -> function ``(**params, smoke=False) -> Structure``; a builder's module
    is imported when the builder is first looked up. Entries may be added (a test's builder,
    a user's own)."""

    def __init__(self, modules: dict[str, str]):
        self._modules = dict(modules)
        self._loaded: dict[str, Callable[..., Any]] = {}

    def __getitem__(self, name: str) -> Callable[..., Any]:
        if name not in self._loaded:
            if name not in self._modules:
                raise KeyError(name)
            module = importlib.import_module(f"{__package__}.{self._modules[name]}")
            self._loaded[name] = getattr(module, name)
        return self._loaded[name]

    def __setitem__(self, name: str, builder: Callable[..., Any]) -> None:
        self._loaded[name] = builder

    def __delitem__(self, name: str) -> None:
        if name not in self._loaded and name not in self._modules:
            raise KeyError(name)
        self._loaded.pop(name, None)
        self._modules.pop(name, None)

    def __iter__(self) -> Iterator[str]:
        return iter(dict.fromkeys([*self._modules, *self._loaded]))

    def __len__(self) -> int:
        return len(set(self._modules) | set(self._loaded))

    def __contains__(self, name: object) -> bool:
        return name in self._modules or name in self._loaded

    def loaded(self, name: str) -> Callable[..., Any] | None:
        """The builder if it is imported (or was added), else None."""
        return self._loaded.get(name)

    def module(self, name: str) -> str | None:
        return self._modules.get(name)


#: Builder name -> function ``(**params, smoke=False) -> Structure``.
BUILDERS = _Builders(BUILDER_MODULES)


class _Default:
    """A default value the source gives as an expression, not a literal (``DEFAULT_LAYERS``):
    known to exist, of no simple type."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Default) and other.text == self.text

    def __hash__(self) -> int:
        return hash(self.text)


def builder_signature(name: str) -> inspect.Signature:
    """The signature of builder ``name`` (KeyError if unknown): of the function itself once
    it is imported, else read from its module's source."""
    builder = BUILDERS.loaded(name)
    if builder is not None:
        return inspect.signature(builder)
    module = BUILDERS.module(name)
    if module is None:
        raise KeyError(name)
    return _source_signatures(module)[name]


@functools.cache
def _source_signatures(module: str) -> dict[str, inspect.Signature]:
    spec = importlib.util.find_spec(f"{__package__}.{module}")
    with open(spec.origin, encoding="utf-8") as f:
        tree = ast.parse(f.read(), spec.origin)
    return {node.name: _signature(node) for node in tree.body
            if isinstance(node, ast.FunctionDef)}


def _default(node: ast.expr | None) -> Any:
    if node is None:
        return inspect.Parameter.empty
    try:
        return ast.literal_eval(node)
    except ValueError:
        return _Default(ast.unparse(node))


def _signature(fn: ast.FunctionDef) -> inspect.Signature:
    P = inspect.Parameter
    a = fn.args
    positional = [*a.posonlyargs, *a.args]
    defaults = [None] * (len(positional) - len(a.defaults)) + list(a.defaults)
    params = []

    def add(arg: ast.arg, kind, default=None) -> None:
        ann = ast.unparse(arg.annotation) if arg.annotation is not None else P.empty
        params.append(P(arg.arg, kind, default=_default(default), annotation=ann))
    for i, (arg, default) in enumerate(zip(positional, defaults)):
        add(arg, P.POSITIONAL_ONLY if i < len(a.posonlyargs) else P.POSITIONAL_OR_KEYWORD,
            default)
    if a.vararg is not None:
        add(a.vararg, P.VAR_POSITIONAL)
    for arg, default in zip(a.kwonlyargs, a.kw_defaults):
        add(arg, P.KEYWORD_ONLY, default)
    if a.kwarg is not None:
        add(a.kwarg, P.VAR_KEYWORD)
    return inspect.Signature(params)
