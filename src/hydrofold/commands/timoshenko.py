"""``hydrofold timoshenko``: Timoshenko's bilayer curvature, and the gel bilayer design chart.

Formula mode: ``hydrofold timoshenko --m M --n N --strain E --thickness H [--json]`` prints the
curvature 1/rho and the radius rho of a bilayer with thickness ratio m = a1/a2, modulus ratio
n = E1/E2, strain mismatch e2 - e1 and total thickness h (``--json``: one JSON object
``{"curvature": .., "radius": ..}``; the radius of a straight strip is ``null``).

Gel mode: ``hydrofold timoshenko --gel [--passive-modulus E ...] [--temperature T ...]
[--plot FILE.png] [--json]`` runs plane-strain FE strips of the PNIPAM gel under passive layers
of the given moduli, cooled from 300 K, and compares their curvature with the linearized
formula (:func:`hydrofold.analysis.gel_bilayer_chart`).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.timoshenko import gel_bilayer_chart, timoshenko_curvature
from ..errors import ConfigError, check_range
from ..units import UnitSystem
from ._common import plot_path
from ._values import value_word
from . import COMMANDS

DEFAULT_PASSIVE_MODULI = (0.02, 0.05, 0.2, 1.0, 3.0)
DEFAULT_TEMPERATURES = (299.5, 299.0, 298.0, 297.0, 296.0, 295.0, 294.0, 293.0, 292.0, 291.0,
                        290.0)


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``timoshenko`` subcommand to an argparse subparsers object (``func=run``)."""
    p = subparsers.add_parser(
        "timoshenko", help=COMMANDS["timoshenko"],
        description="Timoshenko's (1925) bilayer curvature 1/rho = 6 (e2 - e1) (1 + m)^2 / "
                    "(h [3 (1 + m)^2 + (1 + m n) (m^2 + 1/(m n))]), m = a1/a2, n = E1/E2; "
                    "with --gel, plane-strain FE gel/passive strips against the formula.")
    p.add_argument("--m", type=float, help="thickness ratio a1/a2 (> 0)")
    p.add_argument("--n", type=float, help="modulus ratio E1/E2 (> 0)")
    p.add_argument("--strain", type=float, help="strain mismatch e2 - e1")
    p.add_argument("--thickness", type=float, help="total thickness h = a1 + a2 (> 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    g = p.add_argument_group("gel bilayer chart (--gel)")
    g.add_argument("--gel", action="store_true",
                   help="FE gel/passive strips (plane strain) against the formula")
    g.add_argument("--passive-modulus", type=float, nargs="+", metavar="E",
                   default=list(DEFAULT_PASSIVE_MODULI),
                   help="Young's moduli of the passive layer in kT/v (default "
                        f"{' '.join(f'{v:g}' for v in DEFAULT_PASSIVE_MODULI)})")
    g.add_argument("--temperature", "-T", type=value_word, nargs="+", metavar="T",
                   default=[str(t) for t in DEFAULT_TEMPERATURES],
                   help="temperatures below the reference 300 K: K without a unit, or with "
                        "one (25degC, '25 degC'; default 299.5, 299, ..., 290)")
    g.add_argument("--length", type=float, default=10.0, help="strip length (default 10)")
    g.add_argument("--gel-thickness", type=float, default=0.5, help="default 0.5")
    g.add_argument("--passive-thickness", type=float, default=0.5, help="default 0.5")
    g.add_argument("--passive-nu", type=float, default=0.3,
                   help="Poisson's ratio of the passive layer (default 0.3)")
    g.add_argument("--cells", type=int, default=40,
                   help="quad9 cells along the length (default 40; 2 through each layer)")
    g.add_argument("--plot", metavar="FILE.png", default=None, help="draw the chart")
    p.set_defaults(func=run)
    return p


def _finite(field: str, value: float, low: float | None = None,
            high: float | None = None) -> float:
    v = check_range(field, value, low, high)
    if not math.isfinite(v):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise ConfigError(field, f"{v} is outside the allowed range ({lo}, {hi})")
    return v




def formula_report(m: float, n: float, strain: float, thickness: float) -> dict[str, Any]:
    """``{"curvature": 1/rho, "radius": rho or None}`` (None for a straight strip)."""
    k = timoshenko_curvature(m, n, strain, thickness)
    return {"curvature": k, "radius": None if k == 0.0 else 1.0 / abs(k)}


def chart_report(chart) -> dict[str, Any]:
    """The JSON-ready summary of a :class:`~hydrofold.analysis.GelBilayerChart`."""
    lin = chart.linearizations[0]
    return {"temperatures": chart.temperatures.tolist(),
            "passive_moduli": chart.passive_moduli.tolist(),
            "swelling_strain": chart.swelling_strain.tolist(),
            "plane_strain_swelling_strain": [x.plane_strain_swelling_strain
                                             for x in chart.linearizations],
            "gel_modulus": lin.modulus, "gel_poisson": lin.poisson,
            "fe_curvature": chart.fe_curvature.tolist(),
            "formula_curvature": chart.formula_curvature.tolist(),
            "relative_difference": chart.relative_difference.tolist(),
            "length": chart.length, "gel_thickness": chart.gel_thickness,
            "passive_thickness": chart.passive_thickness, "passive_nu": chart.passive_nu}


def _chart_table(chart) -> str:
    lin = chart.linearizations[0]
    lines = [f"gel bilayer (plane strain): gel {chart.gel_thickness:g} under passive "
             f"{chart.passive_thickness:g}, length {chart.length:g}; gel E = {lin.modulus:.4g}, "
             f"nu = {lin.poisson:.3f} (small strain at 300 K); curvature > 0 curls towards "
             "the passive layer",
             "columns: the passive layer's Young's modulus, the temperature, the gel's "
             "free-swelling strain relative to 300 K, the curvature 1/rho of the FE strip and "
             "of Timoshenko's formula, their relative difference",
             f"{'E_passive':>10}  {'T':>7}  {'e_free':>7}  {'1/rho FE':>10}  "
             f"{'1/rho formula':>13}  {'FE/formula-1':>12}",
             f"{'(kT/v)':>10}  {'(K)':>7}  {'(-)':>7}  {'(1/length)':>10}  {'(1/length)':>13}  "
             f"{'(-)':>12}"]
    for i, E in enumerate(chart.passive_moduli):
        for j, T in enumerate(chart.temperatures):
            lines.append(f"{E:10.3g}  {T:7.2f}  {chart.linearizations[j].swelling_strain:7.4f}"
                         f"  {chart.fe_curvature[i, j]:10.4f}  "
                         f"{chart.formula_curvature[i, j]:13.4f}"
                         f"  {chart.relative_difference[i, j]:+12.3f}")
    return "\n".join(lines)


def plot_chart(path: Path, chart) -> None:
    """Draw the chart: curvature x thickness against temperature (FE markers, formula lines)
    and the ratio FE/formula; writes ``path``."""
    # matplotlib is loaded only when a picture is asked for (it costs a second to import)
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(10.0, 4.4), dpi=150)
    FigureCanvasAgg(fig)
    ax, ax2 = fig.subplots(1, 2)
    h = chart.gel_thickness + chart.passive_thickness
    t_ref = float(chart.reference_temperature)
    temps = np.concatenate([[t_ref], chart.temperatures])  # both curves start flat at T_ref
    for i, E in enumerate(chart.passive_moduli):
        color = f"C{i % 10}"
        ax.plot(temps, np.concatenate([[0.0], chart.fe_curvature[i]]) * h, "o-", color=color,
                ms=4, label=f"E = {E:g}  FE")
        ax.plot(temps, np.concatenate([[0.0], chart.formula_curvature[i]]) * h, "--",
                color=color, lw=1.2)
        ax2.plot(chart.temperatures, chart.fe_curvature[i] / chart.formula_curvature[i], "o-",
                 color=color, ms=4, label=f"E = {E:g}")
    ax.plot([], [], "k--", lw=1.2, label="Timoshenko (linearized gel)")
    ax.set_xlabel("temperature T [K]")
    ax.set_ylabel(r"curvature $\times$ thickness  $\kappa h$")
    ax.set_title(f"gel {chart.gel_thickness:g} under passive {chart.passive_thickness:g}, "
                 f"length {chart.length:g}, plane strain", fontsize=10)
    ax.invert_xaxis()
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    # free-swelling strain on top, labelled at some of the chart's temperatures
    sec = ax.secondary_xaxis("top")
    picks = np.unique(np.linspace(0, chart.temperatures.size - 1, 6).round().astype(int))
    sec.set_xticks(chart.temperatures[picks],
                   labels=[f"{chart.swelling_strain[k]:.3f}" for k in picks], fontsize=7)
    sec.set_xlabel(r"free swelling strain $\lambda(T)/\lambda_0 - 1$", fontsize=8)
    ax2.axhline(1.0, color="k", lw=0.8)
    ax2.set_xlabel("temperature T [K]")
    ax2.set_ylabel("FE / Timoshenko")
    ax2.set_title("where formula and FE diverge", fontsize=10)
    ax2.set_xlim(ax.get_xlim())
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, title="passive E [kT/v]", title_fontsize=7)
    fig.tight_layout()
    fig.savefig(path)


def _run_gel(args) -> int:
    plot = plot_path(args.plot)
    moduli = [_finite("--passive-modulus", E, 0.0) for E in args.passive_modulus]
    temps = UnitSystem().values(args.temperature, "temperature", "--temperature")
    length = _finite("--length", args.length, 0.0)
    a_gel = _finite("--gel-thickness", args.gel_thickness, 0.0)
    a_passive = _finite("--passive-thickness", args.passive_thickness, 0.0)
    nu = _finite("--passive-nu", args.passive_nu, -1.0, 0.5)
    if args.cells < 2:
        raise ConfigError("--cells", f"{args.cells} is outside the allowed range [2, inf)")
    chart = gel_bilayer_chart(moduli, temps, length, a_gel, a_passive, nu,
                              divisions=(int(args.cells), 2, 2))
    if plot is not None:
        plot_chart(plot, chart)
    if args.json:
        print(json.dumps(chart_report(chart)))
    else:
        print(_chart_table(chart))
        if plot is not None:
            print(f"wrote {plot}")
    return 0


def run(args) -> int:
    """Run ``hydrofold timoshenko``; raises :class:`~hydrofold.errors.ConfigError` on bad
    input."""
    if args.gel:
        return _run_gel(args)
    missing = [f"--{k}" for k in ("m", "n", "strain", "thickness") if getattr(args, k) is None]
    if missing:
        raise ConfigError(missing[0], "required (give --m, --n, --strain and --thickness, or "
                          "--gel)")
    report = formula_report(_finite("--m", args.m, 0.0), _finite("--n", args.n, 0.0),
                            _finite("--strain", args.strain),
                            _finite("--thickness", args.thickness, 0.0))
    if args.json:
        print(json.dumps(report))
    else:
        radius = "inf" if report["radius"] is None else f"{report['radius']:.6g}"
        print(f"curvature 1/rho = {report['curvature']:.6g} (1/length), radius rho = "
              f"{radius} (m = {args.m:g}, n = {args.n:g}, e2 - e1 = {args.strain:g}, "
              f"h = {args.thickness:g})")
    return 0
