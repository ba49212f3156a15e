"""The CSV files of ``hydrofold calibrate`` (``docs/calibrate.md``, "Data files").

Every file is comma separated: lines starting with ``#`` are comments, and a comment of the
form ``# key = value`` is a setting of the file; then one header row naming the columns (with
the unit in brackets) and the rows of numbers.

Free swelling (``hydrofold calibrate swelling``)::

    # protocol = heating                  heating | cooling | equilibrium (default)
    temperature [degC], volume ratio [dry]
    20, 14.8

the second column a ``volume``, ``length`` or ``diameter`` ratio, to the ``dry`` network or to
the ``as-prepared`` state (the gel's reference).

A transient after a temperature step (``hydrofold calibrate transient``)::

    # sample = cube                       cube | disk | layer (on a rigid substrate)
    # size = 1 mm                         edge | diameter | thickness at t = 0
    # thickness = 0.2 mm                  a disk's thickness
    # temperature_before = 25 degC
    # temperature_after = 32 degC
    time [s], edge [mm]

the second column the sample's ``edge`` / ``diameter`` / ``thickness`` (a length, or a ratio to
its value at t = 0 with the header ``edge ratio``), or a ``volume ratio`` to t = 0.

An outline of a folded strip (``hydrofold calibrate shape``), in the run file's lengths::

    # temperature = 11 degC
    x [mm], y [mm]

Errors name the file and the row or key, on one line (:class:`~hydrofold.errors.ConfigError`).
"""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import numpy as np

from ..analysis.swelling_fit import PROTOCOLS, SwellingData
from ..analysis.transient_fit import MEASURES, SAMPLES, TransientData
from ..errors import ConfigError
from ..units import QuantityError, UnitSystem, kelvin, parse_quantity

__all__ = ["bundled_data", "read_outline", "read_swelling", "read_table", "read_transient",
           "resolve_data_file"]


def bundled_data() -> dict[str, Path]:
    """The bundled calibration files (package data ``hydrofold/examples/calibration``: the
    made-up batch of ``docs/calibrate.md``) by name."""
    folder = resources.files("hydrofold") / "examples" / "calibration"
    if not folder.is_dir():
        return {}
    return {item.name: Path(str(item)) for item in folder.iterdir()
            if item.name.endswith((".csv", ".toml"))}


def resolve_data_file(name: str | Path) -> Path:
    """``name`` if it is a file, else the bundled calibration file of that name."""
    path = Path(name)
    if path.is_file():
        return path
    bundled = bundled_data()
    if path.name in bundled and path.parent == Path("."):
        return bundled[path.name]
    return path  # the readers report it on one line

_COLUMN = re.compile(r"^\s*(.*?)\s*(?:[\[(]\s*(.*?)\s*[\])])?\s*$")


def read_table(path: str | Path) -> tuple[dict[str, str], list[tuple[str, str]], np.ndarray]:
    """(settings, columns as (name, bracket), rows ``(n, k)``) of a calibration CSV."""
    path = resolve_data_file(path)
    where = str(path)
    if not path.is_file():
        raise ConfigError(where, "no such file (nor a bundled calibration file; bundled: "
                          + (", ".join(sorted(bundled_data())) or "-") + ")")
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(where, f"cannot read: {exc}") from None
    settings: dict[str, str] = {}
    header = None
    rows = []
    for number, line in enumerate(lines, 1):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#"):
            key, sep, value = text[1:].partition("=")
            if sep and header is None and re.fullmatch(r"\s*[A-Za-z_][\w ]*", key):
                settings[key.strip().lower().replace(" ", "_")] = value.split("#")[0].strip()
            continue
        cells = [c.strip() for c in text.split(",")]
        if header is None:
            header = [_COLUMN.match(c).groups() for c in cells]
            header = [(name.lower(), (bracket or "").strip()) for name, bracket in header]
            continue
        if len(cells) != len(header):
            raise ConfigError(f"{where}: row {number}", f"{len(cells)} values for "
                              f"{len(header)} columns")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise ConfigError(f"{where}: row {number}", f"not a number in {text!r}") from None
    if header is None or not rows:
        raise ConfigError(where, "no header row and data rows")
    return settings, header, np.asarray(rows, dtype=float)


def _in(where: str, value: float, unit: str, kind: str, to: str) -> float:
    try:
        q = parse_quantity(f"{float(value)!r} {unit}", kind, where)
    except QuantityError as exc:
        raise ConfigError(where, exc.message) from None
    return float(q.to(to).magnitude)


def _temperatures(where: str, values: np.ndarray, unit: str) -> np.ndarray:
    if not unit:
        return np.array([kelvin(float(v), where) for v in values])
    return np.array([_in(where, v, unit, "temperature", "K") for v in values])


def _setting(settings: dict, key: str, where: str, allowed=None, default=None) -> str:
    value = settings.get(key, default)
    if value is None:
        raise ConfigError(f"{where}: {key}", "required setting is missing (a line "
                          f"'# {key} = ...')")
    if allowed is not None and value not in allowed:
        raise ConfigError(f"{where}: {key}", f"{value!r} is not one of "
                          + ", ".join(repr(a) for a in allowed))
    return value


def _quantity(text: str, where: str, kind: str, to: str) -> float:
    try:
        return float(parse_quantity(text, kind, where).to(to).magnitude)
    except QuantityError as exc:
        raise ConfigError(where, exc.message) from None


def read_swelling(path: str | Path) -> SwellingData:
    """The free-swelling measurements of a CSV (module docstring)."""
    settings, header, rows = read_table(path)
    where = str(path)
    if len(header) != 2 or header[0][0] != "temperature":
        raise ConfigError(f"{where}: header", "expected two columns, 'temperature [unit]' "
                          "and '<volume|length|diameter> ratio [dry|as-prepared]'")
    m = re.fullmatch(r"(volume|length|diameter)\s+ratio(?:\s+to)?(?:\s+(dry|as-prepared))?",
                     header[1][0])
    reference = (header[1][1] or (m.group(2) if m else "") or "").lower()
    if m is None or reference not in ("dry", "as-prepared"):
        raise ConfigError(f"{where}: header", f"second column {header[1][0]!r}: expected "
                          "'volume ratio [dry]', 'length ratio [as-prepared]', 'diameter "
                          "ratio [dry]', ...")
    protocol = _setting(settings, "protocol", where, PROTOCOLS, "equilibrium")
    T = _temperatures(f"{where}: temperature", rows[:, 0], header[0][1])
    return SwellingData(T, rows[:, 1], m.group(1), reference, protocol, Path(path).name)


def read_transient(path: str | Path) -> TransientData:
    """The transient of a CSV (module docstring), times in s and lengths in m."""
    settings, header, rows = read_table(path)
    where = str(path)
    sample = _setting(settings, "sample", where, SAMPLES)
    size = _quantity(_setting(settings, "size", where), f"{where}: size", "length", "m")
    thickness = None
    if sample == "disk":
        thickness = _quantity(_setting(settings, "thickness", where), f"{where}: thickness",
                              "length", "m")
    before = kelvin(_setting(settings, "temperature_before", where),
                    f"{where}: temperature_before")
    after = kelvin(_setting(settings, "temperature_after", where),
                   f"{where}: temperature_after")
    if len(header) != 2 or header[0][0] != "time" or not header[0][1]:
        raise ConfigError(f"{where}: header", "expected two columns, 'time [unit]' and the "
                          "measured size ('edge [mm]', 'diameter ratio', 'volume ratio', ...)")
    name, unit = header[1]
    ratio = name.endswith(" ratio")
    measure = name[:-len(" ratio")] if ratio else name
    if measure not in MEASURES[sample]:
        raise ConfigError(f"{where}: header", f"a {sample} measures "
                          + ", ".join(repr(m) for m in MEASURES[sample])
                          + f"; got the column {name!r}")
    if measure == "volume" and not ratio:
        raise ConfigError(f"{where}: header", "a volume is given as 'volume ratio' (to t = 0)")
    t = np.array([_in(f"{where}: time", v, header[0][1], "time", "s") for v in rows[:, 0]])
    values = rows[:, 1]
    if not ratio:
        if not unit:
            raise ConfigError(f"{where}: header", f"{name!r} needs a length unit, "
                              f"'{name} [mm]', or is a ratio, '{name} ratio'")
        metres = np.array([_in(f"{where}: {name}", v, unit, "length", "m") for v in values])
        initial = thickness if (sample == "disk" and measure == "thickness") else size
        values = metres / initial
    return TransientData(t, values, sample, measure, size, (before, after), thickness,
                         Path(path).name)


def read_outline(path: str | Path, units: UnitSystem) -> tuple[float, np.ndarray]:
    """(temperature K, points ``(m, 2)`` in the model's lengths) of an outline CSV; a column
    without a unit is in the model's length unit, one with a unit needs the run file's
    ``[units] length``."""
    settings, header, rows = read_table(path)
    where = str(path)
    T = kelvin(_setting(settings, "temperature", where), f"{where}: temperature")
    if len(header) != 2 or [h[0] for h in header] != ["x", "y"]:
        raise ConfigError(f"{where}: header", "expected two columns, 'x [unit]' and "
                          "'y [unit]'")
    out = np.empty_like(rows)
    for k, (name, unit) in enumerate(header):
        if not unit:
            out[:, k] = rows[:, k]
            continue
        if units.length_m is None:
            raise ConfigError(f"{where}: {name}", f"a length in {unit!r} needs the run file's "
                              "length unit: set [units] length (or write bare numbers in it)")
        factor = _in(f"{where}: {name}", 1.0, unit, "length", "m") / units.length_m
        out[:, k] = rows[:, k] * factor
    if len(out) < 3:
        raise ConfigError(where, f"an outline needs three or more points, got {len(out)}")
    return T, out
