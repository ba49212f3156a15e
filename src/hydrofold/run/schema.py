"""The building blocks of the run-file schema: the one-line :class:`RunFileError`, numbers
in ranges, strict sections with a did-you-mean for unknown keys, values that may be quantity
strings (:func:`InUnits`, converted by the file's :class:`~hydrofold.units.UnitSystem` before the
range is checked) and the ``[units]`` table. :mod:`hydrofold.run.config` builds the run file's
sections from them.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, get_args

from pydantic import BaseModel, BeforeValidator, ConfigDict, PlainValidator, ValidationInfo
from pydantic import model_validator
from pydantic_core import PydanticCustomError

from ..errors import ConfigError, did_you_mean, listing
from ..units import (KINDS, QuantityError, UnitSystem, check_unit, is_quantity_text, parse_quantity,
                     unit_text)

__all__ = ["Conversion", "InUnits", "Integer", "NonNegative", "Number", "Numbers", "Positive",
           "Real", "RunFileError", "UnitsSection", "did_you_mean", "field_kinds", "listing",
           "unit_system"]


class RunFileError(ConfigError):
    """A :class:`ConfigError` located in a run file: ``str()`` is ``"FILE: field: message"``.

    Attributes ``source`` (the file, or ``<dict>``), ``field`` (dotted path) and ``message``;
    ``override`` is the overridden key the error concerns (None: the file's own value) and
    ``origin`` where the override came from (``"overrides"``: ``hydrofold run --set``;
    ``"sweep.parameters"``: a case of a sweep).
    """

    def __init__(self, source: str, field: str, message: str, override: str | None = None,
                 origin: str = "overrides", kind: str = ""):
        super().__init__(field, message)
        self.source = str(source)
        self.override = override
        self.origin = origin
        self.kind = kind  # "unknown_key" for an unknown key or builder parameter
        tail = f" (from {origin}: {override})" if override else ""
        self.args = (f"{self.source}: {field}: {message}{tail}",)


# --------------------------------------------------------------------------- scalar types
def _range_text(low, high, low_incl, high_incl) -> str:
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    return (("[" if low is not None and low_incl else "(") + f"{lo}, {hi}"
            + ("]" if high is not None and high_incl else ")"))


def _kind(value: Any) -> str:
    return {bool: "a boolean", str: "a string", list: "an array", dict: "a table"}.get(
        type(value), type(value).__name__)


def _number_check(low=None, high=None, low_incl=False, high_incl=False, integer=False,
                  array=False, scalar_ok=False, length=None):
    """A pydantic validator of a number (or an array of numbers) in a range."""
    allowed = _range_text(low, high, low_incl, high_incl)
    what = "an integer" if integer else "a number"

    def one(value):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                integer and not isinstance(value, int)):
            raise PydanticCustomError("type", "expected {what} in {allowed}, got {got}",
                                      {"what": what, "allowed": allowed,
                                       "got": f"{value!r} ({_kind(value)})"})
        v = int(value) if integer else float(value)
        ok = math.isfinite(v) and (low is None or (v >= low if low_incl else v > low)) and \
            (high is None or (v <= high if high_incl else v < high))
        if not ok:
            raise PydanticCustomError("range", "{value} is outside the allowed range {allowed}",
                                      {"value": f"{v:g}", "allowed": allowed})
        return v

    def many(value):
        if scalar_ok and not isinstance(value, list):
            return one(value)
        if not isinstance(value, list) or not value or len(value) != (length or len(value)):
            n = f"an array of {length or ''} numbers".replace("  ", " ")
            raise PydanticCustomError("type", "expected {n}{alt}, got {got}",
                                      {"n": n, "alt": " or a number" if scalar_ok else "",
                                       "got": f"{value!r} ({_kind(value)})"})
        out = []
        for i, v in enumerate(value):
            try:
                out.append(one(v))
            except PydanticCustomError as exc:
                raise PydanticCustomError("item", "entry {i}: {msg}",
                                          {"i": i, "msg": exc.message()}) from None
        return out
    return many if array else one


def Number(low=None, high=None, low_incl=False, high_incl=False):  # noqa: N802 (a type)
    """A finite float (TOML int or float, not bool) in the given range."""
    return Annotated[float, PlainValidator(_number_check(low, high, low_incl, high_incl))]


def Integer(low=None, high=None):  # noqa: N802
    return Annotated[int, PlainValidator(_number_check(low, high, True, True, integer=True))]


def Numbers(low=None, high=None, length=None, scalar_ok=False):  # noqa: N802
    """A non-empty array of finite floats in (low, high) (or one float if ``scalar_ok``)."""
    return Annotated[Any, PlainValidator(_number_check(low, high, array=True, length=length,
                                                       scalar_ok=scalar_ok))]


def Checked(check):  # noqa: N802 (a type)
    """A pydantic validator of a string that ``check(value)`` accepts (a ConfigError's
    message becomes the run file's one-line error)."""
    def validate(value):
        if not isinstance(value, str):
            raise PydanticCustomError("type", "expected a string, got {got}",
                                      {"got": f"{value!r} ({_kind(value)})"})
        try:
            check(value)
        except ConfigError as exc:
            raise PydanticCustomError("choice", "{msg}", {"msg": exc.message}) from None
        return value
    return Annotated[str, PlainValidator(validate)]


Positive = Number(0.0)
NonNegative = Number(0.0, low_incl=True)
Real = Number()


class Conversion:
    """The unit system of one run file while it is validated, and the units it was written
    in (``used``: kind -> units as written, for the summary's report)."""

    def __init__(self, system: UnitSystem):
        self.system = system
        self.used: dict[str, list[str]] = {}

    def value(self, value: Any, kind: str, field: str = "value") -> Any:
        if isinstance(value, list):
            out = []
            for i, v in enumerate(value):
                try:
                    out.append(self.value(v, kind, field))
                except QuantityError as exc:
                    raise QuantityError(field, f"entry {i}: {exc.message}") from None
            return out
        if is_quantity_text(value) and kind != "dimensionless":
            parse_quantity(value, kind, field)
            unit = unit_text(value)
            if unit not in self.used.setdefault(kind, []):
                self.used[kind].append(unit)
        return self.system.value(value, kind, field)


def _schedule_kind(kind: str, info: ValidationInfo) -> str:
    """start, stop, outputs are temperatures, the step sizes temperature differences, unless
    the schedule is a load schedule (then they are load factors) or a time schedule (times:
    in the model's time unit, l^2/D unless ``[units] time`` sets it)."""
    if kind.startswith("schedule_"):
        parameter = (info.data or {}).get("parameter")
        if parameter == "time":
            return "time"
        if kind == "schedule_value":
            return "dimensionless" if parameter == "load" else "temperature"
        return "dimensionless" if parameter == "load" else "temperature_difference"
    return kind


def InUnits(kind: str):  # noqa: N802 (a type annotation)
    """A value of ``kind`` (:data:`hydrofold.units.KINDS`) that may be a quantity string,
    converted to the model's unit before the field's own check runs."""
    def convert(value, info: ValidationInfo):
        conversion = (info.context or {}).get("units") or Conversion(UnitSystem())
        actual = _schedule_kind(kind, info)
        if isinstance(value, str) and not is_quantity_text(value) and actual != "dimensionless":
            # a word where a value was expected: say that a unit is welcome, not only numbers
            name, example = KINDS[actual][1], KINDS[actual][2]
            raise PydanticCustomError("quantity", "expected {name}: a number (in the model's "
                                      "unit) or a string like {example}, got {got}",
                                      {"name": name, "example": example, "got": repr(value)})
        try:
            return conversion.value(value, actual)
        except QuantityError as exc:
            raise PydanticCustomError("quantity", "{msg}", {"msg": exc.message}) from None
    convert.kind = kind  # what field_kinds reads
    return BeforeValidator(convert)


def field_kinds(section: type[BaseModel]) -> dict[str, str]:
    """Field name -> the kind of :func:`InUnits` its annotation carries (the fields that take a
    quantity string), e.g. ``{"E": "stress", "density": "density"}``."""
    def kind_in(annotation) -> str | None:
        for arg in (*getattr(annotation, "__metadata__", ()), *get_args(annotation)):
            found = getattr(getattr(arg, "func", None), "kind", None) or (
                kind_in(arg) if get_args(arg) or hasattr(arg, "__metadata__") else None)
            if found:
                return found
        return None
    out = {}
    for name, info in section.model_fields.items():
        kind = kind_in(info.annotation) or next(
            (getattr(m.func, "kind") for m in info.metadata
             if hasattr(getattr(m, "func", None), "kind")), None)
        if kind:
            out[name] = kind
    return out


def PairsInUnits(first: str, second: str):  # noqa: N802 (a type annotation)
    """A list of ``[a, b]`` pairs (a history: ``[time, temperature]``) whose entries are of
    ``first`` and ``second`` kind and may be quantity strings."""
    def convert(value, info: ValidationInfo):
        if not isinstance(value, list):
            return value
        conversion = (info.context or {}).get("units") or Conversion(UnitSystem())
        out = []
        for i, pair in enumerate(value):
            if not (isinstance(pair, list) and len(pair) == 2):
                out.append(pair)  # the schema's own check reports it
                continue
            try:
                out.append([conversion.value(pair[0], first),
                            conversion.value(pair[1], second)])
            except QuantityError as exc:
                raise PydanticCustomError("quantity", "entry {i}: {msg}",
                                          {"i": i, "msg": exc.message}) from None
        return out
    return BeforeValidator(convert)


# --------------------------------------------------------------------------- sections
class _Section(BaseModel):
    """Strict, frozen, no unknown keys (with a did-you-mean)."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data):
        if isinstance(data, dict) and cls.model_config.get("extra") == "forbid":
            allowed = list(cls.model_fields)
            for key in data:
                if key not in allowed:
                    raise PydanticCustomError(
                        "unknown_key", "unknown key{hint}; allowed: {allowed}",
                        {"key": key, "hint": did_you_mean(key, allowed),
                         "allowed": listing(allowed)})
        elif not isinstance(data, dict):
            raise PydanticCustomError("type", "expected a table, got {got}",
                                      {"got": f"{data!r} ({_kind(data)})"})
        return data


class UnitsReportSection(_Section):
    """Units the summary reports in (default: as the file was written)."""

    temperature: str | None = None
    stress: str | None = None
    length: str | None = None


class UnitsSection(_Section):
    """``[units]``: the model's length unit and the reference of kT/v (quantity strings)."""

    length: str | None = None
    molecular_volume: str | None = None
    kT_temperature: str | None = None
    time: str | None = None
    report: UnitsReportSection | None = None


def unit_system(section: UnitsSection | None) -> UnitSystem:
    """The :class:`~hydrofold.units.UnitSystem` of a ``[units]`` table (errors name
    ``units.KEY``). ``length`` is a unit (``"mm"``) or a quantity (``"50 um"``: the model's
    length 1 is 50 um)."""
    if section is None:
        return UnitSystem()
    out: dict[str, Any] = {}

    def positive(key: str, text: str, kind: str, unit: str) -> float:
        v = float(parse_quantity(text, kind, f"units.{key}").to(unit).magnitude)
        if not (math.isfinite(v) and v > 0):
            raise QuantityError(f"units.{key}", f"{text!r} is outside the allowed range "
                                "(0, inf)")
        return v

    if section.length is not None:
        text = section.length.strip()
        text = text if is_quantity_text(text) else f"1 {text}"
        out["length_m"] = positive("length", text, "length", "m")
        out["length_text"] = text
    if section.molecular_volume is not None:
        out["molecular_volume_m3"] = positive("molecular_volume", section.molecular_volume,
                                              "volume", "m^3")
    if section.time is not None:
        text = section.time.strip()
        text = text if is_quantity_text(text) else f"1 {text}"
        out["time_s"] = positive("time", text, "time", "s")
        out["time_text"] = text
    if section.kT_temperature is not None:
        out["kT_temperature_K"] = positive("kT_temperature", section.kT_temperature,
                                           "temperature", "K")
    report = {}
    if section.report is not None:
        for kind in ("temperature", "stress", "length"):
            value = getattr(section.report, kind)
            if value is not None:
                report[kind] = check_unit(value, kind, f"units.report.{kind}")
    out["report"] = report
    return UnitSystem(**out)
