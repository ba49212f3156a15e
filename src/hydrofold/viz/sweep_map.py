"""The picture of a design sweep: a measure over one swept parameter (a line) or two (a colour
map with labelled contours), written with matplotlib's Agg canvas."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from matplotlib.tri import Triangulation

from ..io.atomic import atomic_path

__all__ = ["plot_sweep_map"]


def _levels(values: np.ndarray) -> np.ndarray:
    """Round contour levels (10, 20, ... deg), about a dozen over the values."""
    return MaxNLocator(nbins=12).tick_values(float(values.min()), float(values.max()))


def plot_sweep_map(path: str | Path, x: Sequence[float], values: Sequence[float],
                   x_label: str, value_label: str, y: Sequence[float] | None = None,
                   y_label: str = "", title: str = "") -> Path:
    """Draw ``values`` (one per case; NaN: a failed case, drawn as a cross) over ``x`` (a
    line with markers) or over ``x`` and ``y`` (filled contours with labelled contour lines
    and the cases as dots; a full grid is drawn on its grid, scattered samples on their
    Delaunay triangulation). Writes ``path`` atomically and returns it."""
    x = np.asarray(x, dtype=float)
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v)
    fig = Figure(figsize=(6.4, 4.8), dpi=150)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if y is None:
        order = np.argsort(x)
        xs, vs = x[order], v[order]
        ax.plot(xs[np.isfinite(vs)], vs[np.isfinite(vs)], "o-", color="C0", lw=1.8)
        if not ok.all():
            ax.plot(x[~ok], np.full((~ok).sum(), np.nanmin(v) if ok.any() else 0.0), "x",
                    color="C3", ms=8, label="failed")
            ax.legend(fontsize=8)
        ax.set_ylabel(value_label)
        ax.grid(alpha=0.3)
    else:
        y = np.asarray(y, dtype=float)
        xu, yu = np.unique(x), np.unique(y)
        if ok.sum() >= 3:
            if xu.size * yu.size == x.size and xu.size > 1 and yu.size > 1:
                grid = np.full((yu.size, xu.size), np.nan)
                grid[np.searchsorted(yu, y), np.searchsorted(xu, x)] = v
                X, Y = np.meshgrid(xu, yu)
                filled = ax.contourf(X, Y, grid, levels=_levels(v[ok]), cmap="viridis")
                lines = ax.contour(X, Y, grid, levels=filled.levels[::2], colors="k",
                                   linewidths=0.7)
            else:
                tri = Triangulation(x[ok], y[ok])
                filled = ax.tricontourf(tri, v[ok], levels=_levels(v[ok]), cmap="viridis")
                lines = ax.tricontour(tri, v[ok], levels=filled.levels[::2], colors="k",
                                      linewidths=0.7)
            ax.clabel(lines, fontsize=7, fmt="%.3g")
            fig.colorbar(filled, ax=ax, label=value_label)
        else:
            points = ax.scatter(x[ok], y[ok], c=v[ok], cmap="viridis")
            fig.colorbar(points, ax=ax, label=value_label)
        ax.plot(x[ok], y[ok], "o", color="w", ms=3.5, mec="k", mew=0.5, clip_on=False,
                zorder=3, label="cases")
        if not ok.all():
            ax.plot(x[~ok], y[~ok], "x", color="C3", ms=8, label="failed")
            ax.legend(fontsize=8, loc="upper right")
        ax.set_ylabel(y_label)
    ax.set_xlabel(x_label)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png")
    return path
