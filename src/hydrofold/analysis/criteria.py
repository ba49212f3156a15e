"""Success criteria on final shape measures: small Python expressions, checked and interpreted
here, never handed to ``eval``.

A criterion is one expression such as ``"end_gap_relative < 0.02"``, ``"stable"`` or
``"all(abs(a - 90) < 5 for a in hinge_angles_deg)"``. What it may contain:

- names: the measures it is given (``hinge_angles_deg``, ``end_gap_relative``, ``stable``,
  ...) and the variables of its own generator expressions;
- numbers, ``True``, ``False``; indexing with an integer (``hinge_angles_deg[0]``);
- ``+ - * / **``, unary ``-``, comparisons (``< <= > >= == !=``, chained), ``and or not``;
- the functions ``abs all any max min mean len sum``, called with positional arguments, and
  generator expressions or list comprehensions over a measure
  (``max(abs(a - 90) for a in hinge_angles_deg)``).

Anything else (attributes, keyword arguments, lambdas, strings, other functions) is refused
when the criterion is parsed, with a one-line :class:`~hydrofold.errors.ConfigError` naming
the field. Since the interpreter below walks only those node types, a criterion can read the
measures and compute with them, nothing more.

Each criterion also has a **margin**: a number that is > 0 where it holds and <= 0 where it
fails, in the units of what it compares, so that how far a sample is from failing can be
ranked against the sampled parameters. ``a < b`` has margin ``b - a`` (``a > b``: ``a - b``),
``a == b`` ``-|a - b|``, ``and`` and ``all`` the smallest margin of their parts, ``or`` and
``any`` the largest, ``not`` the negated margin, a bare boolean +1 or -1.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError, did_you_mean, listing

__all__ = ["FUNCTIONS", "Criterion", "parse_criterion"]


def _mean(*args):
    values = list(args[0]) if len(args) == 1 else list(args)
    if not values:
        raise ValueError("mean() of an empty list")
    return sum(values) / len(values)


FUNCTIONS = {"abs": abs, "all": all, "any": any, "max": max, "min": min, "mean": _mean,
             "len": len, "sum": sum}
# powers in floating point: an integer power such as 9 ** 9 ** 9 would compute for hours,
# a float one overflows at once
_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: lambda a, b: float(a) ** float(b)}
_COMPARE = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt,
            ast.GtE: operator.ge, ast.Eq: operator.eq, ast.NotEq: operator.ne}
_SYMBOL = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==",
           ast.NotEq: "!="}
_ALLOWED = "measures, numbers, + - * / **, comparisons, and/or/not, indexing, " \
    f"{'/'.join(FUNCTIONS)} and generator expressions"


class CriterionError(ValueError):
    """A criterion that cannot be evaluated on these measures (a missing measure, a list
    compared with a number, ...)."""


@dataclass(frozen=True)
class Criterion:
    """A parsed success criterion: ``text`` as written, ``field`` (``scatter.success[0]``),
    ``names`` (the measures it reads)."""

    text: str
    field: str
    tree: ast.Expression
    names: frozenset[str]

    def evaluate(self, measures: Mapping[str, Any]) -> tuple[bool, float]:
        """(holds, margin) on ``measures``; raises :class:`CriterionError`."""
        missing = sorted(n for n in self.names if n not in measures)
        if missing:
            raise CriterionError(f"{self.field}: {self.text!r} reads {listing(missing)}, "
                                 f"which the run does not measure; it measures "
                                 f"{listing(sorted(measures))}")
        try:
            value = _value(self.tree.body, dict(measures))
            margin = _margin(self.tree.body, dict(measures))
        except (TypeError, ValueError, IndexError, ZeroDivisionError, OverflowError) as exc:
            raise CriterionError(f"{self.field}: {self.text!r} cannot be evaluated: "
                                 f"{exc}") from None
        if not isinstance(value, (bool, int, float)):
            raise CriterionError(f"{self.field}: {self.text!r} gives {value!r}, not true or "
                                 "false")
        return bool(value), float(margin)

    def quantity(self, measures: Mapping[str, Any]) -> tuple[list[float], float | None, str]:
        """What a histogram of this criterion draws: the compared values (every element of an
        ``all``/``any``), the threshold they are compared with and a label; a criterion that
        is not ``EXPR op NUMBER`` draws its margin against 0."""
        body = self.tree.body
        env = dict(measures)
        if isinstance(body, ast.Call) and isinstance(body.func, ast.Name) and \
                body.func.id in ("all", "any") and len(body.args) == 1 and \
                isinstance(body.args[0], (ast.GeneratorExp, ast.ListComp)):
            gen = body.args[0]
            simple = _simple(gen.elt)
            if simple is not None:
                values = [float(_value(simple[0], e)) for e in _bindings(gen.generators, env)]
                return values, simple[1], ast.unparse(simple[0])
        simple = _simple(body)
        if simple is not None:
            value = _value(simple[0], env)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                return [float(value)], simple[1], ast.unparse(simple[0])
        return [self.evaluate(measures)[1]], 0.0, f"margin of {self.text}"


def _simple(node: ast.AST) -> tuple[ast.AST, float] | None:
    """(expression, number) of ``expression op number`` (or ``number op expression``)."""
    if not isinstance(node, ast.Compare) or len(node.ops) != 1:
        return None
    left, right = node.left, node.comparators[0]
    for expr, other in ((left, right), (right, left)):
        number = _constant(other)
        if number is not None and _constant(expr) is None:
            return expr, number
    return None


def _constant(node: ast.AST) -> float | None:
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = _constant(node.operand)
        return None if inner is None else (-inner if isinstance(node.op, ast.USub) else inner)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and \
            not isinstance(node.value, bool):
        return float(node.value)
    return None


def parse_criterion(text: Any, field: str, names: Collection[str]) -> Criterion:
    """Parse and check one criterion; ``names``: the measures it may read. Raises
    :class:`ConfigError` naming ``field``."""
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(field, f"expected an expression such as 'end_gap_relative < 0.02', "
                          f"got {text!r}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ConfigError(field, f"{text!r} is not an expression: {exc.msg}") from None
    used: set[str] = set()
    _check(tree.body, field, text, set(names), set(), used)
    return Criterion(text.strip(), field, tree, frozenset(used))


def _check(node: ast.AST, field: str, text: str, names: set[str], local: set[str],
           used: set[str]) -> None:
    """Refuse every node the interpreter does not know; collect the measures read."""
    def refuse(what: str) -> ConfigError:
        return ConfigError(field, f"{text!r}: {what} is not allowed in a criterion; allowed: "
                           f"{_ALLOWED}")

    def sub(n: ast.AST, scope: set[str] = local) -> None:
        _check(n, field, text, names, scope, used)

    if isinstance(node, ast.Constant):
        if not isinstance(node.value, (bool, int, float)):
            raise refuse(f"the constant {node.value!r}")
    elif isinstance(node, ast.Name):
        if node.id in local:
            return
        if node.id in FUNCTIONS:
            raise refuse(f"{node.id!r} without a call")
        if node.id not in names:
            raise ConfigError(field, f"{text!r}: unknown measure {node.id!r}"
                              f"{did_you_mean(node.id, sorted(names))}; measures: "
                              f"{listing(sorted(names))}")
        used.add(node.id)
    elif isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        sub(node.left)
        sub(node.right)
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd, ast.Not)):
        sub(node.operand)
    elif isinstance(node, ast.BoolOp):
        for v in node.values:
            sub(v)
    elif isinstance(node, ast.Compare) and all(type(op) in _COMPARE for op in node.ops):
        sub(node.left)
        for c in node.comparators:
            sub(c)
    elif isinstance(node, ast.Subscript):
        if _constant(node.slice) is None or not float(_constant(node.slice)).is_integer():
            raise refuse("an index that is not an integer")
        sub(node.value)
    elif isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            raise refuse(f"the function {name!r}")
        if node.keywords:
            raise refuse("a keyword argument")
        for a in node.args:
            sub(a)
    elif isinstance(node, (ast.GeneratorExp, ast.ListComp)):
        scope = set(local)
        for gen in node.generators:
            if gen.is_async or not isinstance(gen.target, ast.Name):
                raise refuse("a loop variable that is not one name")
            sub(gen.iter, scope)
            scope.add(gen.target.id)
            for cond in gen.ifs:
                sub(cond, scope)
        sub(node.elt, scope)
    else:
        raise refuse(f"{type(node).__name__} ({ast.unparse(node)!r})")


def _bindings(generators: list[ast.comprehension], env: dict) -> list[dict]:
    """Every environment of a comprehension's loops (nested loops, their conditions)."""
    envs = [env]
    for gen in generators:
        nxt = []
        for e in envs:
            iterable = _value(gen.iter, e)
            if not isinstance(iterable, (list, tuple)):
                raise TypeError(f"{ast.unparse(gen.iter)} is {iterable!r}, not a list")
            for item in iterable:
                inner = {**e, gen.target.id: item}
                if all(_value(c, inner) for c in gen.ifs):
                    nxt.append(inner)
        envs = nxt
    return envs


def _number(value: Any, node: ast.AST) -> Any:
    if isinstance(value, (list, tuple, dict)):
        raise TypeError(f"{ast.unparse(node)} is a list ({value!r}): index it or loop over it")
    return value


def _value(node: ast.AST, env: dict) -> Any:
    """The interpreter: the value of a checked node."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        return env[node.id]
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](_number(_value(node.left, env), node.left),
                                      _number(_value(node.right, env), node.right))
    if isinstance(node, ast.UnaryOp):
        v = _value(node.operand, env)
        if isinstance(node.op, ast.Not):
            return not v
        v = _number(v, node.operand)
        return -v if isinstance(node.op, ast.USub) else +v
    if isinstance(node, ast.BoolOp):
        values = (_value(v, env) for v in node.values)
        return all(values) if isinstance(node.op, ast.And) else any(values)
    if isinstance(node, ast.Compare):
        left = _number(_value(node.left, env), node.left)
        for op, c in zip(node.ops, node.comparators):
            right = _number(_value(c, env), c)
            if not _COMPARE[type(op)](left, right):
                return False
            left = right
        return True
    if isinstance(node, ast.Subscript):
        seq = _value(node.value, env)
        if not isinstance(seq, (list, tuple)):
            raise TypeError(f"{ast.unparse(node.value)} is {seq!r}, not a list")
        return seq[int(_constant(node.slice))]
    if isinstance(node, ast.Call):
        args = [_value(a, env) for a in node.args]
        return FUNCTIONS[node.func.id](*args)
    if isinstance(node, (ast.GeneratorExp, ast.ListComp)):
        return [_value(node.elt, e) for e in _bindings(node.generators, env)]
    raise TypeError(f"cannot evaluate {ast.unparse(node)}")  # refused by _check already


def _margin(node: ast.AST, env: dict) -> float:
    """How far a boolean node is from flipping (> 0: holds), see the module docstring."""
    if isinstance(node, ast.BoolOp):
        margins = [_margin(v, env) for v in node.values]
        return min(margins) if isinstance(node.op, ast.And) else max(margins)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
        return -_margin(node.operand, env)
    if isinstance(node, ast.Compare):
        margins = []
        left = float(_number(_value(node.left, env), node.left))
        for op, c in zip(node.ops, node.comparators):
            right = float(_number(_value(c, env), c))
            if isinstance(op, (ast.Lt, ast.LtE)):
                m = right - left
            elif isinstance(op, (ast.Gt, ast.GtE)):
                m = left - right
            elif isinstance(op, ast.Eq):
                m = -abs(left - right)
            else:
                m = abs(left - right)
            # a tie: <=, >= and == hold, <, > and != do not
            if m == 0 and isinstance(op, (ast.LtE, ast.GtE, ast.Eq)):
                m = math.ulp(0.0)
            margins.append(m)
            left = right
        return min(margins)
    if isinstance(node, ast.Call) and node.func.id in ("all", "any") and len(node.args) == 1 \
            and isinstance(node.args[0], (ast.GeneratorExp, ast.ListComp)):
        gen = node.args[0]
        margins = [_margin(gen.elt, e) for e in _bindings(gen.generators, env)]
        if node.func.id == "all":
            return min(margins, default=math.inf)
        return max(margins, default=-math.inf)
    return 1.0 if _value(node, env) else -1.0
