"""The argparse type of value words (numbers and quantities: ``swell``, ``timoshenko``), apart
from :mod:`._common` because it needs pint (a few tenths of a second to import)."""

from __future__ import annotations

import argparse

from ..units import is_value_word


def value_word(text: str) -> str:
    """argparse type of a value word: a number, a quantity (``25degC``) or a unit (values
    may come as ``25 degC``, two words, joined by :meth:`hydrofold.units.UnitSystem.values`)."""
    if not is_value_word(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a number, a quantity (25degC) or "
                                         "a unit")
    return text
