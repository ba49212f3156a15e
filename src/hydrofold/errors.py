"""Typed errors of hydrofold.

Every error a user can trigger by input carries the name of the offending field and the allowed
range, so that the command line can print it on one line.
"""

from __future__ import annotations

import difflib


class HydrofoldError(Exception):
    """Base class of all hydrofold errors."""


class ConfigError(HydrofoldError, ValueError):
    """Invalid input: a parameter outside its allowed range, an unknown name, a bad file.

    Parameters
    ----------
    field : the name of the offending field (e.g. ``"materials.gel.lambda0"``).
    message : what is wrong and what is allowed.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class InadmissibleStateError(HydrofoldError):
    """A state outside the domain of an energy (J <= 0, or a gel at or below its dry state)."""


class ConvergenceError(HydrofoldError):
    """A nonlinear solve failed.

    Attributes
    ----------
    step : index of the continuation step that failed (None for a single Newton solve).
    value : value of the load parameter (e.g. temperature in K) at which it failed.
    reason : why it failed.
    """

    def __init__(self, reason: str, step: int | None = None, value: float | None = None):
        self.reason = reason
        self.step = step
        self.value = value
        where = []
        if step is not None:
            where.append(f"step {step}")
        if value is not None:
            where.append(f"load value {value:.6g}")
        prefix = ("at " + ", ".join(where) + ": ") if where else ""
        super().__init__(prefix + reason)


def check_range(field: str, value: float, low: float | None = None, high: float | None = None,
                low_inclusive: bool = False, high_inclusive: bool = False) -> float:
    """Return ``value`` as float or raise a :class:`ConfigError` naming ``field`` and the range."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, f"expected a number, got {value!r}") from None
    ok = v == v  # not NaN
    if low is not None:
        ok &= v >= low if low_inclusive else v > low
    if high is not None:
        ok &= v <= high if high_inclusive else v < high
    if not ok:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        lb = "[" if (low is not None and low_inclusive) else "("
        hb = "]" if (high is not None and high_inclusive) else ")"
        raise ConfigError(field, f"{v:g} is outside the allowed range {lb}{lo}, {hi}{hb}")
    return v


def did_you_mean(word: str, choices, cutoff: float = 0.6) -> str:
    """`` (did you mean 'x'?)`` for the choice equal to ``word`` but for its case, else the
    choice closest to it (difflib's ratio at least ``cutoff``), or an empty string."""
    choices = [str(c) for c in choices]
    same = [c for c in choices if c.lower() == str(word).lower()]
    close = same or difflib.get_close_matches(str(word), choices, n=1, cutoff=cutoff)
    return f" (did you mean {close[0]!r}?)" if close else ""


def listing(choices) -> str:
    """The choices, sorted, comma separated (``(none)`` if there are none)."""
    return ", ".join(sorted(str(c) for c in choices)) or "(none)"
