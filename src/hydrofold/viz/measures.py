"""Shape measures against time: the plot of a kinetic run (``DIR/measures.png``).

One panel per measure; a list-valued measure (``hinge_angles_deg``, ``end_rotations_deg``)
draws one line per entry. A reference path (the equilibrium at each time's temperature) is
drawn dashed in the same colours, so that where the kinetics lags it shows as the gap
between the two.
"""

from __future__ import annotations

import os
from numbers import Real
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .plot2d import new_figure, save_figure

__all__ = ["plottable_measures", "plot_measures"]

#: keys of a measures entry that are not measures
_NOT_MEASURES = {"index", "value", "time", "temperature", "structure", "intersecting",
                 "min_surface_distance", "opposite_senses"}


def _numbers(value) -> list[float] | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, Real):
        return [float(value)]
    if isinstance(value, (list, tuple)) and value and all(
            isinstance(v, Real) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    return None


def plottable_measures(entries: Sequence[Mapping[str, Any]]) -> list[str]:
    """The measures of ``entries`` that are numbers or lists of numbers, in their order."""
    names: list[str] = []
    for entry in entries:
        for key, value in entry.items():
            if key not in _NOT_MEASURES and key not in names and _numbers(value) is not None:
                names.append(key)
    return names


def plot_measures(entries: Sequence[Mapping[str, Any]], names: Sequence[str],
                  path: str | os.PathLike, title: str = "",
                  reference: Sequence[Mapping[str, Any]] | None = None,
                  x_key: str = "time", x_label: str = "time  t  (units l^2/D)",
                  reference_label: str = "equilibrium") -> Path:
    """Plot the measures ``names`` of ``entries`` (dicts with ``x_key`` and the measures)
    against ``x_key`` into the PNG ``path``; ``reference`` entries (same keys) are drawn
    dashed. A log axis is used when the times span more than two decades."""
    entries = [e for e in entries if x_key in e]
    names = list(names)
    fig = new_figure((7.5, 2.6 * max(1, len(names)) + 0.6), 110)
    axes = [fig.add_subplot(len(names) or 1, 1, k + 1) for k in range(max(1, len(names)))]
    x = np.array([float(e[x_key]) for e in entries])
    positive = x[x > 0]
    log_x = positive.size > 1 and positive.max() / positive.min() > 100.0
    for ax, name in zip(axes, names):
        series = [_numbers(e.get(name)) for e in entries]
        width = max((len(s) for s in series if s is not None), default=0)
        for k in range(width):
            ys = np.array([s[k] if s is not None and k < len(s) else np.nan for s in series])
            keep = (x > 0) if log_x else np.ones(x.size, bool)
            label = name if width == 1 else f"{name}[{k}]"
            line, = ax.plot(x[keep], ys[keep], marker="o", markersize=3, label=label)
            if reference:
                xr = np.array([float(e[x_key]) for e in reference])
                yr = np.array([(_numbers(e.get(name)) or [np.nan] * width)[k]
                               if k < len(_numbers(e.get(name)) or []) else np.nan
                               for e in reference])
                keep_r = ((xr > 0) if log_x else np.ones(xr.size, bool)) & np.isfinite(yr)
                if not keep_r.any():
                    continue
                ax.plot(xr[keep_r], yr[keep_r], linestyle="--", color=line.get_color(),
                        label=f"{label} ({reference_label})")
        if log_x:
            ax.set_xscale("log")
        ax.set_ylabel(name.replace("_deg", " (deg)"))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel(x_label)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)
