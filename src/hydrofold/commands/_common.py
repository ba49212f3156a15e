"""Helpers shared by the subcommands (no ``register``: not a subcommand itself)."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError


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
