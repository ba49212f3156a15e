"""Pictures of ``hydrofold calibrate`` (``docs/calibrate.md``): the measurements against the
fitted model, and the residuals.

- :func:`plot_swelling_fit`: every data set (markers) and the fitted gel's free-swelling curve
  with every branch at its chemical potential (stable solid, unstable dashed), in the first
  data set's ratio; below, the residuals in per cent;
- :func:`plot_transient_fit`: the measured transient and the model with the fitted D (and,
  dotted, with D at the ends of its 95 % interval); below, the residuals;
- :func:`plot_shape_fit`: each outline over the fitted strip's shape (and the starting
  shape, thin), with the distances of the outline's points to the model line.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ..materials import swelling_equilibria
from ..units import registry
from .plot2d import new_figure, save_figure

__all__ = ["plot_shape_fit", "plot_swelling_fit", "plot_transient_fit"]

_MARKERS = "osD^v<>p"


def _ratio(stretch, lambda0, quantity: str, reference: str):
    s = stretch if reference == "dry" else stretch / lambda0
    return s ** (3 if quantity == "volume" else 1)


def _label(quantity: str, reference: str) -> str:
    ref = "dry" if reference == "dry" else "as prepared"
    name = {"volume": "volume", "length": "length", "diameter": "diameter"}[quantity]
    return f"{name} ratio to the {ref} state"


def plot_swelling_fit(path: str | os.PathLike, fit, title: str = "",
                      others: Sequence = (), dpi: float = 150) -> Path:
    """The picture of a :class:`~hydrofold.analysis.swelling_fit.SwellingFit`; ``others``:
    more fits of the same data drawn as further model curves (``(label, fit)`` pairs)."""
    data = fit.data
    first = data[0]
    quantity, reference = first.quantity, first.reference
    T_all = np.concatenate([d.temperature for d in data])
    span = float(np.ptp(T_all)) or 10.0
    t_range = (float(T_all.min()) - 0.05 * span, float(T_all.max()) + 0.05 * span)
    fig = new_figure((6.6, 6.2), dpi)
    grid = fig.add_gridspec(2, 1, height_ratios=(3, 1.2), hspace=0.08)
    ax = fig.add_subplot(grid[0])
    res = fig.add_subplot(grid[1], sharex=ax)
    curves = [("fit", fit)] + list(others)
    for k, (label, f) in enumerate(curves):
        gel = f.gel
        l0 = float(gel.lambda0)
        colour = "C0" if k == 0 else f"C{k + 2}"
        labelled = set()
        for br in swelling_equilibria.free_swelling_branches(f.mu, *t_range, gel.coefficients,
                                                  n_points=600):
            kind = "stable" if br.stable else "unstable"
            text = f"{label}: {kind}" if kind not in labelled else None
            labelled.add(kind)
            ax.plot(br.temperature, _ratio(br.stretch_from_dry, l0, quantity, reference),
                    "-" if br.stable else "--", color=colour, lw=1.6, label=text)
    l0 = float(fit.gel.lambda0)
    for i, (d, r) in enumerate(zip(data, fit.residuals)):
        # every data set in the first one's ratio (exact: free swelling is isotropic)
        shown = _convert(d.ratio, d, quantity, reference, l0)
        marker = _MARKERS[i % len(_MARKERS)]
        ax.plot(d.temperature, shown, marker, color="k", mfc="none", ms=5,
                label=f"{d.label} ({d.protocol})")
        res.plot(d.temperature, 100.0 * r, marker, color="k", mfc="none", ms=4)
    res.axhline(0.0, color="C0", lw=1.0)
    s_pct = 100.0 * fit.statistics.residual_std
    res.axhspan(-s_pct, s_pct, color="C0", alpha=0.12, label=f"s = {s_pct:.2g} %")
    res.set_ylabel("ln model - ln data [%]", fontsize=8)
    res.set_xlabel("temperature T [K]")
    res.legend(fontsize=7, loc="best")
    res.grid(alpha=0.3)
    ax.set_ylabel(_label(quantity, reference))
    ax.set_xlim(*t_range)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.tick_params(labelbottom=False)
    ax.set_title(title or f"free swelling: {fit.gel.chi.name} law, rms misfit "
                 f"{100 * fit.rms:.2g} %", fontsize=10)
    return save_figure(fig, path)


def _convert(values, d, quantity: str, reference: str, l0: float):
    """A data set's measured ratios (``values``) in another ratio: via the stretch from dry."""
    s = np.asarray(values, dtype=float) ** (1.0 / d.exponent)
    if d.reference == "as-prepared":
        s = s * l0
    return _ratio(s, l0, quantity, reference)


def plot_transient_fit(path: str | os.PathLike, fit, time_unit: str = "s",
                       dpi: float = 150) -> Path:
    """The picture of a :class:`~hydrofold.analysis.transient_fit.TransientFit`."""
    data = fit.data
    factor = float(registry().Quantity(1.0, "s").to(time_unit).magnitude)
    fig = new_figure((6.6, 5.6), dpi)
    grid = fig.add_gridspec(2, 1, height_ratios=(3, 1.2), hspace=0.08)
    ax = fig.add_subplot(grid[0])
    res = fig.add_subplot(grid[1], sharex=ax)
    t = np.geomspace(data.time.min() / 3.0, data.time.max() * 1.5, 400)
    ax.plot(t * factor, fit.model(t), "-", color="C0", lw=1.6,
            label=f"model, D = {fit.diffusivity:.3g} m$^2$/s")
    lo, hi = fit.statistics.interval("D")
    for D, style in ((lo, ":"), (hi, ":")):
        if D > 0:
            ax.plot(t * factor, fit.curve(D * t / data.size ** 2), style, color="C0", lw=1.0)
    ax.plot([], [], ":", color="C0", lw=1.0, label="D at the ends of its 95 % interval")
    ax.axhline(fit.curve.equilibrium, color="0.5", lw=0.8, ls="--",
               label="equilibrium at the new temperature")
    ax.plot(data.time * factor, data.ratio, "o", color="k", mfc="none", ms=5,
            label=data.label)
    res.plot(data.time * factor, 100.0 * fit.residuals, "o", color="k", mfc="none", ms=4)
    res.axhline(0.0, color="C0", lw=1.0)
    res.set_xscale("log")
    res.set_xlabel(f"time after the step [{time_unit}]")
    res.set_ylabel("ln model - ln data [%]", fontsize=8)
    res.grid(alpha=0.3)
    T0, T1 = data.temperatures
    ax.set_ylabel(f"{data.measure} / its value at t = 0")
    ax.set_title(f"{data.sample} {data.measure}: {T0:.2f} K -> {T1:.2f} K, "
                 f"D = {fit.diffusivity:.3g} +- {fit.statistics.standard_errors[0]:.2g} m$^2$/s",
                 fontsize=10)
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3, which="both")
    ax.tick_params(labelbottom=False)
    return save_figure(fig, path)


def plot_shape_fit(path: str | os.PathLike, outlines, fitted, start=None,
                   distances=None, length_unit: str = "", dpi: float = 150) -> Path:
    """Outlines ``[(temperature, points (m, 2)), ...]`` (aligned into the model's frame) over
    the fitted model's lines ``fitted`` ``[(n, 2) per outline]`` (and the starting ones,
    ``start``); ``distances``: per outline, the distance of each point to the fitted line."""
    n = len(outlines)
    fig = new_figure((5.2 * n, 5.6), dpi)
    unit = f" [{length_unit}]" if length_unit else ""
    for k, ((T, pts), line) in enumerate(zip(outlines, fitted)):
        ax = fig.add_subplot(1, n, k + 1)
        if start is not None:
            ax.plot(start[k][:, 0], start[k][:, 1], "-", color="0.6", lw=1.0,
                    label="start")
        ax.plot(line[:, 0], line[:, 1], "-", color="C0", lw=2.0, label="fitted model")
        if distances is not None:
            sc = ax.scatter(pts[:, 0], pts[:, 1], c=distances[k], s=12, cmap="magma_r",
                            zorder=3, label="outline")
            fig.colorbar(sc, ax=ax, shrink=0.6, label=f"distance to the model{unit}")
        else:
            ax.plot(pts[:, 0], pts[:, 1], "o", color="k", ms=3, label="outline")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_title(f"{T:.2f} K", fontsize=10)
        ax.set_xlabel(f"x{unit}")
        ax.set_ylabel(f"y{unit}")
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return save_figure(fig, path)
