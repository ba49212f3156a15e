"""Helpers shared by the subcommands (no ``register``: not a subcommand itself)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import ConfigError
from ..units import is_value_word


def value_word(text: str) -> str:
    """argparse type of a value word: a number, a quantity (``25degC``) or a unit (values
    may come as ``25 degC``, two words, joined by :meth:`hydrofold.units.UnitSystem.values`)."""
    if not is_value_word(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a number, a quantity (25degC) or "
                                         "a unit")
    return text


def plot_path(value: str | None, option: str = "--plot") -> Path | None:
    """The picture path of ``option``: its folder must exist and matplotlib must know its
    format; None stays None."""
    if value is None:
        return None
    path = Path(value)
    if not path.parent.is_dir():
        raise ConfigError(option, f"directory {str(path.parent)!r} does not exist")
    from matplotlib.backend_bases import FigureCanvasBase  # noqa: PLC0415 (only when asked)

    kinds = FigureCanvasBase.get_supported_filetypes()
    if path.suffix.lower().lstrip(".") not in kinds:
        raise ConfigError(option, f"unsupported picture format {path.suffix!r}; allowed: "
                          + ", ".join("." + k for k in sorted(kinds)))
    return path
