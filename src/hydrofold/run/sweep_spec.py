"""The ``[sweep]`` table of a run file: which run-file keys vary, over which values, how they
are combined into cases, and what is tabulated and drawn.

.. code-block:: toml

    [sweep]
    method = "grid"                  # every combination; or "latin_hypercube" (samples, seed)
    measures = ["fold_angle_deg"]    # final shape measures to tabulate (default: all)
    map = "fold_angle_deg"           # the measure drawn over the swept parameters in map.png

    [sweep.parameters]
    "structure.hinge_width" = { start = 1.0, stop = 4.0, step = 0.5 }
    "schedule.stop" = { start = "10 degC", stop = "25 degC", num = 4 }
    # or a list of values: "materials.gel.lambda0" = [1.4, 1.5]

A parameter is any run-file key (the syntax of ``hydrofold run --set``); its values are given to
each case as overrides, so they are checked exactly as the file's own values (quantity strings
included). Ranges are ``{start, stop, num}`` (evenly spaced, both ends included) or ``{start,
stop, step}`` (start, start + step, ... up to stop); quantity strings are spaced in the unit of
``start``. A Latin hypercube (``scipy.stats.qmc.LatinHypercube``, seeded) draws ``samples``
points: a range is sampled in [start, stop], a list by its entries. Errors are one line naming
``sweep.KEY``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy  # scipy.stats (0.5 s to import) is loaded by a Latin hypercube only

from ..analysis.measure_units import MEASURE_UNITS
from ..errors import ConfigError
from ..units import is_quantity_text, parse_quantity, registry, unit_text
from .config import RunFileError
from .overrides import split_key
from .schema import did_you_mean, listing

__all__ = ["Case", "Parameter", "SweepSpec", "flatten_measures", "make_cases", "parse_sweep"]

_KEYS = ("parameters", "method", "samples", "seed", "measures", "map", "map_axes", "map_label")
_METHODS = ("grid", "latin_hypercube")


@dataclass(frozen=True)
class Parameter:
    """One swept run-file key.

    key : the run-file key (``structure.hinge_width``).
    unit : the unit of its table column as written (``"degC"``; ``""``: the model's unit).
    values : for a grid, the values in that unit (numbers); for a Latin hypercube, the list
        entries to choose from, or None for a range.
    low, high : a range's ends in ``unit`` (Latin hypercube).
    integer : the values are integers (a range of integers, e.g. a cell count).
    """

    key: str
    unit: str
    values: tuple[Any, ...] | None
    low: float | None = None
    high: float | None = None
    integer: bool = False

    @property
    def column(self) -> str:
        """The table column: ``key [unit]`` (just the key for model units)."""
        return f"{self.key} [{self.unit}]" if self.unit else self.key

    def override(self, magnitude: Any) -> Any:
        """The run-file value of a magnitude in the column's unit."""
        if self.unit and isinstance(magnitude, (int, float)) and not isinstance(magnitude,
                                                                                 bool):
            return f"{magnitude:.12g} {self.unit}"
        return magnitude


@dataclass(frozen=True)
class SweepSpec:
    """A validated ``[sweep]`` table (see the module docstring)."""

    parameters: tuple[Parameter, ...]
    method: str = "grid"
    samples: int | None = None
    seed: int = 0
    measures: tuple[str, ...] = ()
    map_measure: str | None = None
    map_axes: tuple[str, ...] = ()
    map_label: str | None = None


@dataclass(frozen=True)
class Case:
    """One case of a sweep: ``index`` (0, 1, ...), ``name`` (its folder, ``003-hinge_width=2
    -stop=15degC``), ``overrides`` (run-file key -> value) and ``inputs`` (column -> value
    in the column's unit)."""

    index: int
    name: str
    overrides: Mapping[str, Any]
    inputs: Mapping[str, Any]


def _error(source: str, field: str, message: str) -> RunFileError:
    return RunFileError(source, field, message)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(value)


def _magnitude(value: Any, unit: str, source: str, field: str) -> float:
    """A bare number or a quantity string as a number in ``unit`` ('' : bare)."""
    if _number(value) and not unit:
        return value
    if is_quantity_text(value) and unit:
        try:
            return float(parse_quantity(value, None, field).to(
                registry().parse_units(unit)).magnitude)
        except ConfigError as exc:
            raise _error(source, field, exc.message) from None
        except Exception as exc:  # noqa: BLE001 (pint's dimension errors: an input error)
            raise _error(source, field, f"{value!r} cannot be written in {unit!r}: "
                         f"{exc}") from None
    expected = f"a quantity in {unit!r}" if unit else "a number"
    raise _error(source, field, f"expected {expected} like the first value, got {value!r}; "
                 "give every value of a parameter the same kind (numbers, or quantities of "
                 "one dimension)")


def _parameter(key: str, spec: Any, method: str, source: str) -> Parameter:
    field = f"sweep.parameters.{key}"
    try:
        split_key(key, field)
    except ConfigError as exc:
        raise _error(source, field, exc.message) from None
    if key.split(".")[0].split("[")[0] in ("sweep", "units"):
        raise _error(source, field, "the sweep and the units cannot be swept; sweep run-file "
                     "keys such as structure.hinge_width or schedule.stop")
    if isinstance(spec, list):
        if not spec:
            raise _error(source, field, "expected a non-empty array of values")
        first = spec[0]
        unit = unit_text(first) if is_quantity_text(first) else ""
        if not (_number(first) or unit or isinstance(first, (str, bool))):
            raise _error(source, field, f"expected numbers or quantity strings, got {first!r}")
        if _number(first) or unit:
            values = tuple(_magnitude(v, unit, source, f"{field}[{i}]")
                           for i, v in enumerate(spec))
        else:
            values = tuple(spec)  # strings or booleans (e.g. a cell type), taken as they are
        return Parameter(key, unit, values)
    if not isinstance(spec, dict):
        raise _error(source, field, "expected an array of values or a range {start, stop, num} "
                     f"/ {{start, stop, step}}, got {spec!r}")
    for k in spec:
        if k not in ("start", "stop", "num", "step"):
            hint = did_you_mean(k, ["start", "stop", "num", "step"])
            raise _error(source, f"{field}.{k}", f"unknown key{hint}; allowed: num, start, "
                         "step, stop")
    for k in ("start", "stop"):
        if k not in spec:
            raise _error(source, f"{field}.{k}", "required key is missing")
    unit = unit_text(spec["start"]) if is_quantity_text(spec["start"]) else ""
    start = _magnitude(spec["start"], unit, source, f"{field}.start")
    stop = _magnitude(spec["stop"], unit, source, f"{field}.stop")
    integer = all(isinstance(spec[k], int) and not isinstance(spec[k], bool)
                  for k in ("start", "stop", "step") if k in spec)
    if method == "latin_hypercube":
        if "num" in spec or "step" in spec:
            raise _error(source, field, "a Latin hypercube samples [start, stop] itself: give "
                         "start and stop only (num and step belong to a grid)")
        if not start < stop:
            raise _error(source, f"{field}.stop", f"{stop:g} must be > start {start:g}")
        return Parameter(key, unit, None, start, stop, integer)
    if ("num" in spec) == ("step" in spec):
        raise _error(source, field, "give exactly one of num (evenly spaced values, ends "
                     "included) and step")
    if "num" in spec:
        num = spec["num"]
        if not isinstance(num, int) or isinstance(num, bool) or num < 1:
            raise _error(source, f"{field}.num", f"{num!r} is outside the allowed range: "
                         "integers >= 1")
        values = np.linspace(start, stop, num) if num > 1 else np.array([start])
        integer = integer and bool(np.all(values == np.round(values)))
    else:
        step = spec["step"]
        if is_quantity_text(step):  # a step is a difference: in the unit of start only
            if unit_text(step) != unit:
                raise _error(source, f"{field}.step", f"{step!r}: write the step in the unit "
                             f"of start ({unit or 'a bare number'})")
            step = float(parse_quantity(step, None, f"{field}.step").magnitude)
        if not _number(step) or step == 0 or (stop - start) * step < 0:
            raise _error(source, f"{field}.step", f"{spec['step']!r} must be a non-zero "
                         "number with the sign of stop - start")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        if n > 10000:
            raise _error(source, f"{field}.step", f"gives {n} values; at most 10000")
        values = start + step * np.arange(n)
    values = [int(round(v)) if integer else float(v) for v in values]
    return Parameter(key, unit, tuple(values), integer=integer)


def parse_sweep(table: Any, source: str = "<dict>") -> SweepSpec:
    """The :class:`SweepSpec` of a ``[sweep]`` table; raises :class:`RunFileError`."""
    if table is None:
        raise _error(source, "sweep", "the run file has no [sweep] table (docs/runfiles.md, "
                     "Sweeps)")
    if not isinstance(table, dict):
        raise _error(source, "sweep", f"expected a table, got {table!r}")
    for key in table:
        if key not in _KEYS:
            raise _error(source, f"sweep.{key}", f"unknown key{did_you_mean(key, _KEYS)}; "
                         f"allowed: {listing(_KEYS)}")
    method = table.get("method", "grid")
    if method not in _METHODS:
        raise _error(source, "sweep.method", f"{method!r} is not one of 'grid', "
                     "'latin_hypercube'")
    samples = table.get("samples")
    if method == "latin_hypercube":
        if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
            raise _error(source, "sweep.samples", f"{samples!r} is outside the allowed range: "
                         "integers >= 1 (the number of Latin hypercube samples)")
    elif samples is not None:
        raise _error(source, "sweep.samples", "only a Latin hypercube takes samples (a grid "
                     "runs every combination)")
    seed = table.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise _error(source, "sweep.seed", f"{seed!r} is outside the allowed range: integers "
                     ">= 0")
    params = _flat_parameters(table.get("parameters"), source)
    parameters = tuple(_parameter(k, v, method, source) for k, v in params.items())
    measures = table.get("measures", [])
    if not isinstance(measures, list) or not all(isinstance(m, str) for m in measures):
        raise _error(source, "sweep.measures", f"expected an array of measure names, got "
                     f"{measures!r}")
    for i, name in enumerate(measures):
        base = re.split(r"[\[.]", name, maxsplit=1)[0]
        if base not in MEASURE_UNITS:
            raise _error(source, f"sweep.measures[{i}]", f"unknown measure {name!r}"
                         f"{did_you_mean(base, MEASURE_UNITS)}; measures: "
                         f"{listing(MEASURE_UNITS)}")
    map_measure = table.get("map", measures[0] if measures else None)
    if map_measure is not None:
        base = re.split(r"[\[.]", str(map_measure), maxsplit=1)[0]
        if not isinstance(map_measure, str) or base not in MEASURE_UNITS:
            raise _error(source, "sweep.map", f"unknown measure {map_measure!r}"
                         f"{did_you_mean(base, MEASURE_UNITS)}; measures: "
                         f"{listing(MEASURE_UNITS)}")
    keys = [p.key for p in parameters]
    axes = table.get("map_axes", keys[:2])
    if not isinstance(axes, list) or not 1 <= len(axes) <= 2:
        raise _error(source, "sweep.map_axes", f"expected one or two swept keys, got {axes!r}")
    for i, axis in enumerate(axes):
        if axis not in keys:
            raise _error(source, f"sweep.map_axes[{i}]", f"{axis!r} is not swept"
                         f"{did_you_mean(axis, keys)}; swept: {listing(keys)}")
    label = table.get("map_label")
    if label is not None and not isinstance(label, str):
        raise _error(source, "sweep.map_label", f"expected a string, got {label!r}")
    return SweepSpec(parameters, method, samples, seed, tuple(measures), map_measure,
                     tuple(axes), label)


def _is_range(value: Any) -> bool:
    return isinstance(value, dict) and {"start", "stop"} <= set(value) and \
        not any(isinstance(v, (dict, list)) for v in value.values())


def _flat_parameters(table: Any, source: str) -> dict[str, Any]:
    """``[sweep.parameters]`` with nested tables (``structure.hinge_width = [...]`` written
    unquoted) flattened to dotted keys."""
    if not isinstance(table, dict) or not table:
        raise _error(source, "sweep.parameters", "required: a table of run-file keys and their "
                     'values, e.g. "structure.hinge_width" = [1.0, 2.0]')
    out: dict[str, Any] = {}

    def walk(prefix: str, node: dict) -> None:
        for key, value in node.items():
            dotted = f"{prefix}.{key}" if prefix else str(key)
            if isinstance(value, dict) and not _is_range(value):
                walk(dotted, value)
            else:
                out[dotted] = value
    walk("", table)
    return out


def _slug(value: Any, unit: str) -> str:
    text = f"{value:.6g}{unit}" if _number(value) else str(value)
    return re.sub(r"[^A-Za-z0-9._+-]", "", text.replace("/", "_per_")) or "x"


def make_cases(spec: SweepSpec, smoke: bool = False) -> list[Case]:
    """The cases of a sweep, in a fixed order. ``smoke``: a grid keeps each parameter's
    first and last value, a Latin hypercube two samples."""
    params = spec.parameters
    if spec.method == "grid":
        grids = [p.values if not smoke or len(p.values) <= 2 else (p.values[0], p.values[-1])
                 for p in params]
        mesh = np.meshgrid(*[np.arange(len(g)) for g in grids], indexing="ij")
        combos = [[grids[j][int(mesh[j].flat[i])] for j in range(len(params))]
                  for i in range(mesh[0].size)]
    else:
        n = min(spec.samples, 2) if smoke else spec.samples
        u = scipy.stats.qmc.LatinHypercube(d=len(params), seed=spec.seed).random(n)
        combos = []
        for row in u:
            combo = []
            for p, x in zip(params, row):
                if p.values is not None:
                    combo.append(p.values[min(int(x * len(p.values)), len(p.values) - 1)])
                else:
                    v = p.low + x * (p.high - p.low)
                    combo.append(int(round(v)) if p.integer else float(v))
            combos.append(combo)
    cases = []
    for i, combo in enumerate(combos):
        name = "-".join([f"{i:03d}"] + [f"{p.key.split('.')[-1]}={_slug(v, p.unit)}"
                                        for p, v in zip(params, combo)])
        cases.append(Case(i, name, {p.key: p.override(v) for p, v in zip(params, combo)},
                          {p.column: v for p, v in zip(params, combo)}))
    return cases


def flatten_measures(measures: Mapping[str, Any] | None, names: tuple[str, ...] = ()
                     ) -> dict[str, Any]:
    """Final measures as table columns: a list ``a`` becomes ``a[0]``, ``a[1]``, ...; a table
    ``b`` becomes ``b.key``; only ``names`` (flattened or not) when given; ``structure``
    left out."""
    out: dict[str, Any] = {}

    def put(name: str, value: Any) -> None:
        if isinstance(value, list):
            for i, v in enumerate(value):
                put(f"{name}[{i}]", v)
        elif isinstance(value, Mapping):
            for k, v in value.items():
                put(f"{name}.{k}", v)
        else:
            out[name] = value
    for name, value in (measures or {}).items():
        if name != "structure":
            put(name, value)
    if names:
        out = {k: v for k, v in out.items()
               if k in names or re.split(r"[\[.]", k, maxsplit=1)[0] in names}
    return out
