"""Physical units: quantity strings (``"25 degC"``, ``"200 kPa"``, ``"50 um"``) in the model's
units, and back.

The model computes in three units (``docs/units.md``):

- temperatures in K;
- stresses, moduli and energy densities in kT/v, with v the molecular volume of the solvent and
  T a fixed reference temperature (v = 1e-28 m^3 at 300 K: kT/v = 4.14e7 Pa);
- lengths in the length unit L of the geometry (the paper gives none; shapes are scale free
  without gravity, so L matters only through gravity and kinetics).

Derived from those: chemical potentials in kT (per molecule), densities in
:data:`DENSITY_UNIT_KG_M3` (water: a bare density 1 is water), accelerations in
(kT/v) / (L x that density) (so that rho g is a body force in kT/v per L), diffusivities in
L^2/s and times in s. A bare number is always in the model's unit; a quantity string is
converted by its own unit (pint parses it), after its dimension is checked against the
field's. :class:`UnitSystem` holds the choices of a run file's ``[units]`` table (L, v, T).

A bare temperature outside :data:`LIQUID_WATER_K` (liquid water at normal pressure, allowing
supercooled water down to -20 degC) is taken for a Celsius reading by mistake: it is an error
that suggests the Celsius value (``25 is not a temperature of liquid water in K; did you mean
"25 degC" (298.15 K)?``). A temperature with an explicit unit is taken as written.
"""

from __future__ import annotations

import difflib
import functools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pint

from .errors import ConfigError

__all__ = ["BOLTZMANN_J_K", "COMMON_UNITS", "DENSITY_UNIT_KG_M3", "KINDS", "LIQUID_WATER_K",
           "QuantityError", "UnitSystem", "is_quantity_text", "is_value_word", "kelvin",
           "parse_quantity", "unit_hint", "unit_text"]

#: Boltzmann's constant in J/K (exact since the 2019 SI).
BOLTZMANN_J_K = 1.380649e-23
#: The model's density unit in kg/m^3: water's, so that a bare density 1 is a water-like gel.
DENSITY_UNIT_KG_M3 = 1000.0
#: Bare temperatures (K) accepted without a unit: liquid water at normal pressure, from
#: supercooled water at -20 degC (the paper's box is cooled to 273.0 K, below freezing) to
#: boiling at 100 degC. Every Celsius reading of liquid water (-20 ... 100) lies outside it.
LIQUID_WATER_K = (253.15, 373.15)

#: kind -> (pint dimensionality, a name for errors, an example)
KINDS: dict[str, tuple[str, str, str]] = {
    "temperature": ("[temperature]", "a temperature", '"25 degC" or "298.15 K"'),
    "temperature_difference": ("[temperature]", "a temperature difference", '"0.5 K"'),
    "inverse_temperature": ("1/[temperature]", "an inverse temperature", '"0.045 1/K"'),
    "stress": ("[mass]/[length]/[time]**2", "a pressure (modulus, stress)", '"200 kPa"'),
    "length": ("[length]", "a length", '"50 um"'),
    "density": ("[mass]/[length]**3", "a density", '"1000 kg/m^3"'),
    "acceleration": ("[length]/[time]**2", "an acceleration", '"9.81 m/s^2"'),
    "diffusivity": ("[length]**2/[time]", "a diffusivity", '"1e-9 m^2/s"'),
    "time": ("[time]", "a time", '"10 min"'),
    "temperature_rate": ("[temperature]/[time]", "a rate of temperature change",
                         '"2 K/min"'),
    "volume": ("[length]**3", "a volume", '"1e-28 m^3"'),
    "energy": ("[mass]*[length]**2/[time]**2", "an energy per molecule", '"-1.4e-22 J"'),
    "dimensionless": ("", "a pure number", "0.3"),
}

#: kind -> the units a run file usually writes it in: the candidates of a did-you-mean for a
#: unit pint does not know (``"degc"`` -> ``degC``, ``"Mpa"`` -> ``MPa``, ``"UM"`` -> ``um``)
COMMON_UNITS: dict[str, tuple[str, ...]] = {
    "temperature": ("K", "degC", "degF", "kelvin", "celsius"),
    "temperature_difference": ("K", "mK", "degC", "delta_degC"),
    "inverse_temperature": ("1/K", "1/degC"),
    "stress": ("Pa", "kPa", "MPa", "GPa", "bar", "psi"),
    "length": ("m", "cm", "mm", "um", "\u00b5m", "nm", "micron"),
    "density": ("kg/m^3", "g/cm^3", "g/mL"),
    "acceleration": ("m/s^2", "mm/s^2"),
    "diffusivity": ("m^2/s", "cm^2/s", "mm^2/s", "um^2/s"),
    "time": ("s", "ms", "min", "h", "hour", "day"),
    "temperature_rate": ("K/s", "K/min", "K/h", "degC/min"),
    "volume": ("m^3", "nm^3", "L"),
    "energy": ("J", "eV", "zJ"),
}

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_QUANTITY = re.compile(rf"^\s*({_NUMBER})\s*(.*?)\s*$")


class QuantityError(ConfigError):
    """A quantity that cannot be read or has the wrong dimension (``field``: where)."""


@functools.cache
def registry() -> pint.UnitRegistry:
    """The one unit registry, built on first use from pint's definitions as cached on disk by
    pint itself (``cache_folder=":auto:"``, the user's cache folder: 0.05-0.1 s instead of
    0.2-1.5 s to parse them again); without the cache where it cannot be written."""
    pint = _pint()
    try:
        return pint.UnitRegistry(cache_folder=":auto:")
    except OSError:
        return pint.UnitRegistry()


@functools.cache
def _pint():
    # pint takes 0.3-0.8 s to import (it imports dask and numpy when they are installed): a
    # run file without quantity strings, or a command line error, never needs it
    import pint  # noqa: PLC0415 (a heavy dependency, imported when a quantity is read)

    return pint


def _unit_errors() -> tuple[type[BaseException], ...]:
    """What pint raises for a unit it cannot read."""
    return (_pint().errors.PintError, AttributeError, TypeError, ValueError, SyntaxError)


@functools.cache
def _dimensionality(kind: str):
    text = KINDS[kind][0]
    return registry().get_dimensionality(text) if text else \
        registry().Quantity(1.0).dimensionality


def unit_hint(unit: str, kind: str | None = None) -> str:
    """`` (did you mean 'MPa'?)`` for a unit that is a common unit of ``kind`` (None: of any
    kind) but for its case or spaces (``Mpa``, ``degc``, ``deg C``), else the closest common
    unit by difflib's ratio; an empty string when nothing is close."""
    own = COMMON_UNITS.get(kind, ()) if kind else ()
    every = tuple(dict.fromkeys(u for units in COMMON_UNITS.values() for u in units))
    squeezed = str(unit).replace(" ", "").replace("\u03bc", "\u00b5").lower()
    for pool in (own, every):
        for candidate in pool:
            if candidate.lower() == squeezed:
                return f" (did you mean {candidate!r}?)"
    for pool in (own, every):  # then by difflib's ratio, ignoring case
        lower = {candidate.lower(): candidate for candidate in reversed(pool)}
        close = difflib.get_close_matches(squeezed, list(lower), n=1, cutoff=0.6)
        if close:
            return f" (did you mean {lower[close[0]]!r}?)"
    return ""


def is_quantity_text(value: Any) -> bool:
    """True for a string that reads as a number and a unit (``"25 degC"``, ``"50um"``)."""
    if not isinstance(value, str):
        return False
    m = _QUANTITY.match(value)
    return bool(m and m.group(2))


def unit_text(text: str) -> str:
    """The unit of a quantity string as written (``"25 degC"`` -> ``"degC"``)."""
    m = _QUANTITY.match(text) if isinstance(text, str) else None
    return m.group(2) if m else ""


def is_value_word(text: str) -> bool:
    """True for a command-line word that is a number, a quantity or a unit (``"25"``,
    ``"25degC"``, ``"degC"``): what a value argument may be made of."""
    if is_quantity_text(text):
        return True
    try:
        float(text)
        return True
    except ValueError:
        pass
    try:
        registry().parse_units(str(text))
        return True
    except _unit_errors():
        return False


def parse_quantity(text: str, kind: str | None, field: str = "value") -> pint.Quantity:
    """The pint quantity of ``text`` (``"<number> <unit>"``), checked to be of ``kind``
    (:data:`KINDS`; None: any). A temperature difference or an inverse temperature in degC /
    degF is read as a difference (``"0.5 degC"`` is 0.5 K). Raises :class:`QuantityError`."""
    name, example = (KINDS[kind][1], KINDS[kind][2]) if kind else ("a quantity", '"25 degC"')
    m = _QUANTITY.match(text) if isinstance(text, str) else None
    if not m:
        raise QuantityError(field, f"{text!r} is not a quantity; expected {name} as a number "
                            f"(in the model's unit) or a string like {example}")
    magnitude, unit_text = float(m.group(1)), m.group(2)
    ureg = registry()
    delta = kind in ("temperature_difference", "inverse_temperature", "temperature_rate")
    try:
        unit = ureg.parse_units(unit_text or "dimensionless", as_delta=delta)
    except _unit_errors() as exc:
        hint = unit_hint(unit_text, kind)
        raise QuantityError(field, f"{text!r}: unknown unit {unit_text!r}" + (
            f"{hint}; expected {name} (e.g. {example})" if hint else f" ({exc})")) from None
    quantity = ureg.Quantity(magnitude, unit)
    if delta and not quantity._is_multiplicative:  # "0.5 degC" as a step: a difference
        quantity = ureg.Quantity(magnitude, ureg.parse_units(f"delta_{unit}"))
    if kind is not None and quantity.dimensionality != _dimensionality(kind):
        got = _kind_of(quantity.dimensionality)
        # "300 k" (Boltzmann's constant) or "25 deg C" (degree coulomb) for a temperature
        own = unit_hint(unit_text, kind)
        hint = own if own and own.split("'")[1] in COMMON_UNITS.get(kind, ()) else ""
        raise QuantityError(field, f"{text!r} is {got}{hint}; expected {name} (e.g. "
                            f"{example})")
    return quantity


def _kind_of(dimensionality) -> str:
    for kind, (text, name, _) in KINDS.items():
        if kind != "temperature_difference" and dimensionality == _dimensionality(kind):
            return name
    return f"of dimension {dimensionality}"


def liquid_water_error(value: float) -> str:
    """The message for a bare temperature outside :data:`LIQUID_WATER_K`."""
    lo, hi = LIQUID_WATER_K
    kelvin = value + 273.15
    return (f"{value:g} is not a temperature of liquid water in K; did you mean "
            f'"{value:g} degC" ({kelvin:.2f} K)? (a temperature without a unit is in K: in '
            f"(0, inf) and, as liquid water supercooled down to -20 degC, in [{lo:g}, {hi:g}]; "
            f'write "{value:g} K" for kelvin outside it)')


def check_bare_temperature(value: float, field: str) -> float:
    """``value`` (K, a bare number) if it lies in :data:`LIQUID_WATER_K`; else raise."""
    lo, hi = LIQUID_WATER_K
    if not math.isfinite(value):
        raise QuantityError(field, f"{value} is outside the allowed range [{lo:g}, {hi:g}] K")
    if not lo <= value <= hi:
        raise QuantityError(field, liquid_water_error(value))
    return float(value)


def kelvin(value: Any, field: str = "temperature") -> float:
    """A temperature in K from a bare number (checked against :data:`LIQUID_WATER_K`) or a
    quantity string (``"25 degC"``, ``"298.15 K"``, ``"25degC"``)."""
    if isinstance(value, str) and not is_quantity_text(value):
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return check_bare_temperature(float(value), field)
    return float(parse_quantity(value, "temperature", field).to("K").magnitude)


@dataclass(frozen=True)
class UnitSystem:
    """The model's units (a run file's ``[units]`` table).

    length_m : metres per model length unit L (None: not set; then a length, acceleration
        or diffusivity with a unit is an error, because the geometry's unit is unknown).
    length_text : L as written (``"1 mm"``), for reports.
    molecular_volume_m3 : v in m^3 (default 1e-28, a water molecule).
    kT_temperature_K : the T of the stress unit kT/v in K (default 300).
    time_s : seconds per model time unit tau (None: not set; then a time, a diffusivity or a
        rate of temperature change with a unit is an error). Swelling kinetics measures time
        in l^2/D, so tau = L^2 / D makes the gel's diffusivity 1: ``[units] time`` fixes tau,
        and a diffusivity given in m^2/s is then D tau / L^2 in the model.
    time_text : tau as written (``"1 s"``), for reports.
    report : kind -> unit in which summaries report (``{"temperature": "degC"}``).
    """

    length_m: float | None = None
    length_text: str | None = None
    molecular_volume_m3: float = 1e-28
    kT_temperature_K: float = 300.0
    time_s: float | None = None
    time_text: str | None = None
    report: Mapping[str, str] = field(default_factory=dict)

    @property
    def stress_pa(self) -> float:
        """kT/v in Pa (4.14e7 at the defaults)."""
        return BOLTZMANN_J_K * self.kT_temperature_K / self.molecular_volume_m3

    @property
    def energy_joule(self) -> float:
        """kT in J (per molecule)."""
        return BOLTZMANN_J_K * self.kT_temperature_K

    def _length(self, field: str, text: str) -> float:
        if self.length_m is None:
            raise QuantityError(field, f"{text!r} needs the model's length unit: set it in "
                                '[units] (e.g. length = "1 mm"); bare numbers are in it')
        return self.length_m

    def _time(self, field: str, text: str) -> float:
        if self.time_s is None:
            raise QuantityError(field, f"{text!r} needs the model's time unit: set it in "
                                '[units] (e.g. time = "1 s"); bare times are in it (in l^2/D '
                                "when it is not set)")
        return self.time_s

    def si_factor(self, kind: str, field: str = "value", text: str = "") -> float:
        """SI value of one model unit of ``kind`` (K, Pa, m, kg/m^3, m/s^2, m^2/s, s, K/s,
        J)."""
        if kind in ("temperature", "temperature_difference", "dimensionless"):
            return 1.0
        if kind == "time":
            return self._time(field, text)
        if kind == "temperature_rate":
            return 1.0 / self._time(field, text)
        if kind == "inverse_temperature":
            return 1.0
        if kind == "stress":
            return self.stress_pa
        if kind == "energy":
            return self.energy_joule
        if kind == "density":
            return DENSITY_UNIT_KG_M3
        length = self._length(field, text)
        if kind == "length":
            return length
        if kind == "acceleration":
            return self.stress_pa / (DENSITY_UNIT_KG_M3 * length)
        if kind == "diffusivity":
            return length ** 2 / self._time(field, text)
        raise KeyError(kind)

    _SI = {"temperature": "K", "temperature_difference": "K", "inverse_temperature": "1/K",
           "stress": "Pa", "length": "m", "density": "kg/m^3", "acceleration": "m/s^2",
           "diffusivity": "m^2/s", "time": "s", "temperature_rate": "K/s", "energy": "J",
           "volume": "m^3",
           "dimensionless": ""}

    def to_model(self, quantity: pint.Quantity, kind: str, field: str = "value",
                 text: str = "") -> float:
        """A pint quantity of ``kind`` in the model's unit (``text``: as written, for
        errors)."""
        si = quantity.to(self._SI[kind] or "dimensionless").magnitude
        if kind in ("temperature", "temperature_difference", "inverse_temperature"):
            return float(si)
        return float(si / self.si_factor(kind, field, text or f"{quantity:~P}"))

    def value(self, value: Any, kind: str, field: str = "value") -> float:
        """A bare number (already in the model's unit; a bare temperature is checked against
        :data:`LIQUID_WATER_K`) or a quantity string, in the model's unit of ``kind``."""
        if isinstance(value, bool) or not isinstance(value, (int, float, str)) or (
                isinstance(value, str) and not is_quantity_text(value)):
            return value  # neither a number nor a quantity: the schema's check reports it
        if isinstance(value, str):
            return self.to_model(parse_quantity(value, kind, field), kind, field, value)
        if kind == "temperature" and math.isfinite(value):
            return check_bare_temperature(float(value), field)
        return value

    def values(self, tokens: list[str], kind: str, field: str) -> list[float]:
        """Command-line values: numbers or quantities, a unit after a number may be a
        separate word (``25 degC 30 degC``, ``25degC``, ``"25 degC"``)."""
        joined: list[str] = []
        for token in tokens:
            if joined and not re.match(rf"^\s*{_NUMBER}", token):
                joined[-1] = f"{joined[-1]} {token}"
            else:
                joined.append(token)
        return [self.text(t, kind, field) for t in joined]

    def text(self, token: str, kind: str, field: str) -> float:
        """One command-line value (a number or a quantity) in the model's unit."""
        if is_quantity_text(token):
            return float(self.value(token, kind, field))
        try:
            number = float(token)
        except ValueError:
            raise QuantityError(field, f"{token!r} is not a number or a quantity (e.g. "
                                f"{KINDS[kind][2]})") from None
        return float(self.value(number, kind, field))

    def from_model(self, value: float, kind: str, unit: str) -> float:
        """A model value of ``kind`` in ``unit`` (``"degC"``, ``"MPa"``, ``"um"``)."""
        ureg = registry()
        if kind in ("temperature", "temperature_difference", "inverse_temperature"):
            si = value
        else:
            si = value * self.si_factor(kind)
        delta = kind in ("temperature_difference", "inverse_temperature")
        q = ureg.Quantity(si, ureg.parse_units(self._SI[kind] or "dimensionless",
                                               as_delta=delta))
        return float(q.to(ureg.parse_units(unit, as_delta=delta)).magnitude)

    def model_unit(self, kind: str) -> str:
        """The model's unit of ``kind`` in words, with its SI value where it is not SI."""
        if kind == "stress":
            return f"kT/v ({self.stress_pa:.4g} Pa)"
        if kind == "energy":
            return f"kT ({self.energy_joule:.4g} J)"
        if kind == "density":
            return f"{DENSITY_UNIT_KG_M3:g} kg/m^3"
        if kind in ("time", "temperature_rate"):
            base = {"time": "tau", "temperature_rate": "K/tau"}[kind]
            if self.time_s is None:
                return f"{base} (tau: the model's time unit, l^2/D of the gel; not set)"
            return f"{base} ({self.si_factor(kind):.4g} {self._SI[kind]})"
        if kind in ("length", "acceleration", "diffusivity"):
            base = {"length": "L", "acceleration": "(kT/v)/(L rho_unit)",
                    "diffusivity": "L^2/tau"}[kind]
            if self.length_m is None or (kind == "diffusivity" and self.time_s is None):
                return f"{base} (L: the geometry's length unit, tau: the time unit; not set)"
            return f"{base} ({self.si_factor(kind):.4g} {self._SI[kind]})"
        return self._SI[kind] or "1"


def check_unit(text: str, kind: str, field: str) -> str:
    """``text`` if it is a unit of ``kind`` (``"degC"`` for a temperature); else raise."""
    try:
        unit = registry().parse_units(str(text), as_delta=kind != "temperature")
    except _unit_errors() as exc:
        hint = unit_hint(str(text), kind)
        raise QuantityError(field, f"unknown unit {text!r}" + (hint or f" ({exc})")) from None
    if registry().Quantity(1.0, unit).dimensionality != _dimensionality(kind):
        raise QuantityError(field, f"{text!r} is not a unit of {KINDS[kind][1]}")
    return str(text)
