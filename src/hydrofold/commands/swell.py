"""``hydrofold swell``: free-swelling equilibria of the PNIPAM gel against temperature.

Prints every equilibrium stretch (from dry and from the as-prepared reference) with its
stability, the bistable range and the Maxwell temperature at the given mu; ``--json`` prints
one JSON object instead; ``--plot FILE.png`` draws lambda(T) with every branch.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, check_range
from ..materials import swelling_equilibria
from ..materials.chi_laws import CAI_SUO, LAWS
from ..materials.flory_huggins import CAI_SUO_2011, Coefficients, make_coefficients
from ..run.gel_file import gel_from_run_file
from ..units import UnitSystem
from ._common import plot_path
from ._values import value_word
from . import COMMANDS

DEFAULT_RANGE = (270.0, 320.0)
N_TABLE_POINTS = 11  # temperatures tabulated over --range when no --temperature is given


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``swell`` subcommand to an argparse subparsers object (``func=run``)."""
    p = subparsers.add_parser(
        "swell", help=COMMANDS["swell"],
        description="Free-swelling equilibria of the PNIPAM gel (Cai & Suo 2011) at fixed "
                    "chemical potential: every equilibrium stretch, its stability, the "
                    "bistable range and the Maxwell temperature.")
    p.add_argument("--temperature", "-T", nargs="+", metavar="T", type=value_word,
                   help="temperatures: K without a unit (liquid water: 253.15-373.15), or "
                        "with one: 25degC, '25 degC', 25 degC 30 degC (required unless "
                        "--plot or --range is given)")
    p.add_argument("--mu", default=None,
                   help="chemical potential in kT, or an energy per molecule ('-1.4e-22 J') "
                        "(default: stress-free at lambda0, T_ref)")
    p.add_argument("--nv", default=str(CAI_SUO_2011.nv),
                   help=f"network modulus Nv in kT/v (300 K, v = 1e-28 m^3) or a pressure "
                        f"('0.4 MPa') (default {CAI_SUO_2011.nv:g}; chi is Cai & Suo's)")
    p.add_argument("--chi", default="cai-suo", choices=sorted(LAWS),
                   help="the mixing law (default cai-suo; docs/gel.md, 'Chi laws')")
    p.add_argument("--chi-parameter", nargs="+", default=[], metavar="NAME=VALUE",
                   help="parameters of the --chi law (others at its defaults), e.g. "
                        "chi_high=0.8 transition_temperature=33degC")
    p.add_argument("--gel", metavar="RUN.toml[:REGION]", default=None,
                   help="take the gel (law, Nv, lambda0, T_ref, mu) from a run file's "
                        "[materials.REGION] (default: its first gel table), e.g. the table "
                        "that hydrofold calibrate writes")
    p.add_argument("--lambda0", type=float, default=swelling_equilibria.LAMBDA0_DEFAULT,
                   help="swelling stretch of the reference from dry "
                        f"(default {swelling_equilibria.LAMBDA0_DEFAULT:g})")
    p.add_argument("--reference-temperature", nargs="+", type=value_word,
                   default=[str(swelling_equilibria.T_REF_DEFAULT)],
                   metavar="TR", help=f"T_ref in K or with a unit "
                                      f"(default {swelling_equilibria.T_REF_DEFAULT:g} K)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png", default=None,
                   help="draw lambda(T) over --range with every branch")
    p.add_argument("--range", nargs="+", metavar="T", default=None, type=value_word,
                   help="temperature range of the plot, TMIN TMAX in K or with units "
                        "(default %g %g)" % DEFAULT_RANGE)
    p.set_defaults(func=run)
    return p


def _finite(field: str, value: float, low: float | None = None) -> float:
    v = check_range(field, value, low, None)
    if not math.isfinite(v):
        lo = "-inf" if low is None else f"{low:g}"
        raise ConfigError(field, f"{v} is outside the allowed range ({lo}, inf)")
    return v


def _validated(args) -> dict[str, Any]:
    # bare values in the model's units (K, kT/v at 300 K with v = 1e-28 m^3, kT); a bare
    # temperature must be one of liquid water (a Celsius reading gets a hint)
    units = UnitSystem()
    gel_mu = None
    if args.gel is not None:
        gel = gel_from_run_file(args.gel, "--gel")
        coefficients, lambda0 = gel.coefficients, float(gel.lambda0)
        t_ref, gel_mu = float(gel.reference_temperature), gel.mu
    else:
        nv = _finite("--nv", units.text(str(args.nv), "stress", "--nv"), 0.0)
        law = LAWS[args.chi]
        if law is CAI_SUO and args.chi_parameter:
            raise ConfigError("--chi-parameter", "the 'cai-suo' law takes its coefficients "
                              "from a run file (--gel); give --chi tanh for the smooth step")
        coefficients = make_coefficients(law, nv, _chi_parameters(law, args.chi_parameter),
                                         "--chi-parameter")
        lambda0 = _finite("--lambda0", args.lambda0, 1.0)
        t_ref = _one(units.values(args.reference_temperature, "temperature",
                                  "--reference-temperature"), "--reference-temperature")
        t_ref = _finite("--reference-temperature", t_ref, 0.0)
    temps = [_finite("--temperature", T, 0.0)
             for T in units.values(args.temperature or [], "temperature", "--temperature")]
    t_range = DEFAULT_RANGE if args.range is None else \
        tuple(units.values(args.range, "temperature", "--range"))
    if len(t_range) != 2:
        raise ConfigError("--range", f"expected two temperatures TMIN TMAX, got "
                          f"{len(t_range)}")
    t_min = _finite("--range", t_range[0], 0.0)
    t_max = _finite("--range", t_range[1], 0.0)
    if not t_min < t_max:
        raise ConfigError("--range", f"TMIN = {t_min:g} must be < TMAX = {t_max:g}")
    if not temps and args.plot is None and args.range is None:
        raise ConfigError("--temperature", "give one or more temperatures (K), or --plot or "
                          "--range")
    plot = plot_path(args.plot)
    if args.mu is not None:
        mu = _finite("--mu", units.text(str(args.mu), "energy", "--mu"))
    elif gel_mu is not None:
        mu = float(gel_mu)
    else:
        mu = swelling_equilibria.stress_free_mu(lambda0, t_ref, coefficients)
    requested = list(temps)
    if not temps:
        temps = list(np.linspace(t_min, t_max, N_TABLE_POINTS))
    return {"coefficients": coefficients, "lambda0": lambda0, "t_ref": t_ref, "mu": mu,
            "temperatures": temps, "requested": requested or None,
            "range": (t_min, t_max), "plot": plot}


def _chi_parameters(law, words: list[str]) -> dict[str, float]:
    """``NAME=VALUE`` words: the law's parameters in the model's units (a temperature with a
    unit is converted, a bare one must be of liquid water)."""
    units = UnitSystem()
    out: dict[str, float] = {}
    for word in words:
        name, sep, value = word.partition("=")
        if not sep or name not in law.parameters:
            raise ConfigError("--chi-parameter", f"{word!r}: expected NAME=VALUE with NAME one "
                              f"of {', '.join(law.parameters)}")
        out[name] = units.text(value, law.kind(name), f"--chi-parameter {name}")
    return out


def _one(values: list[float], field: str) -> float:
    if len(values) != 1:
        raise ConfigError(field, f"expected one temperature, got {len(values)}")
    return values[0]


def swelling_report(mu: float, coefficients: Coefficients, lambda0: float, t_ref: float,
                    temperatures: list[float]) -> dict[str, Any]:
    """The JSON-ready summary printed by ``hydrofold swell --json``: ``mu`` in kT, ``lambda0``
    the reference's stretch from dry, ``t_ref`` and ``temperatures`` in K."""
    points = []
    for T in temperatures:
        eq = swelling_equilibria.free_swelling_stretches(T, mu, coefficients)
        points.append({"temperature": float(T),
                       "stretch_from_dry": list(eq.stretch_from_dry),
                       "stretch_from_reference": list(eq.stretch_from_reference(lambda0)),
                       "polymer_fraction": list(eq.polymer_fraction),
                       "stable": list(eq.stable)})
    bistable = swelling_equilibria.bistable_range(mu, coefficients)
    return {"mu": float(mu), "nv": coefficients.nv, "lambda0": float(lambda0),
            "chi": coefficients.law.name,
            "chi_parameters": {k: float(v) for k, v in coefficients.chi_parameters.items()},
            "reference_temperature": float(t_ref),
            "bistable_range": None if bistable is None else [float(t) for t in bistable],
            "maxwell_temperature": swelling_equilibria.maxwell_temperature(mu, coefficients),
            "points": points}


def _table(report: dict[str, Any]) -> str:
    lines = [f"PNIPAM gel, free swelling: mu = {report['mu']:.5f} kT, Nv = {report['nv']:g}, "
             f"lambda0 = {report['lambda0']:g} (T_ref = {report['reference_temperature']:g} K)"]
    if report["chi"] != "cai-suo":
        lines.append(f"chi law {report['chi']}: " + ", ".join(
            f"{k} = {v:g}" for k, v in report["chi_parameters"].items()))
    if report["bistable_range"] is None:
        lines.append("bistable range: none (continuous swelling curve)")
    else:
        lo, hi = report["bistable_range"]
        lines.append(f"bistable range: {lo:.3f} - {hi:.3f} K; Maxwell temperature "
                     f"{report['maxwell_temperature']:.3f} K")
    lines.append(f"{'T [K]':>9}  {'stretch from dry':>16}  {'from reference':>14}  "
                 f"{'phi':>8}  stable")
    for pt in report["points"]:
        rows = zip(pt["stretch_from_dry"], pt["stretch_from_reference"],
                   pt["polymer_fraction"], pt["stable"])
        any_row = False
        for s, r, phi, ok in rows:
            lines.append(f"{pt['temperature']:9.3f}  {s:16.5f}  {r:14.5f}  {phi:8.5f}  "
                         f"{'yes' if ok else 'no'}")
            any_row = True
        if not any_row:
            lines.append(f"{pt['temperature']:9.3f}  {'(none)':>16}")
    return "\n".join(lines)


def plot_swelling_curve(path: Path, mu: float, coefficients: Coefficients, lambda0: float,
                        t_ref: float, t_range: tuple[float, float],
                        temperatures: list[float] | None = None) -> None:
    """Draw lambda(T)/lambda0 at fixed mu over ``t_range``: stable branches solid, unstable
    dashed, the bistable range shaded and the Maxwell jump marked; writes ``path``."""
    # matplotlib is loaded only when a picture is asked for (it costs a second to import)
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(6.4, 4.4), dpi=150)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    branches = swelling_equilibria.free_swelling_branches(mu, *t_range, coefficients)
    bistable = swelling_equilibria.bistable_range(mu, coefficients)
    t_maxwell = swelling_equilibria.maxwell_temperature(mu, coefficients)
    jump = None
    if t_maxwell is not None:
        eq = swelling_equilibria.free_swelling_stretches(t_maxwell, mu,
                                                         coefficients).stable_stretches
        jump = [min(eq) / lambda0, max(eq) / lambda0]

    def draw(axes, branches, legend):
        labelled = set()
        for br in branches:
            style = "-" if br.stable else "--"
            label = "stable" if br.stable else "unstable"
            axes.plot(br.temperature, br.stretch_from_dry / lambda0, style, color="C0", lw=1.8,
                      label=None if (label in labelled or not legend) else label)
            labelled.add(label)
        if bistable is not None:
            axes.axvspan(*bistable, color="C1", alpha=0.15, label=None if not legend else
                         f"bistable {bistable[0]:.2f}-{bistable[1]:.2f} K")
        if jump is not None:
            axes.plot([t_maxwell, t_maxwell], jump, ":", color="C3", lw=1.5,
                      label=None if not legend else f"Maxwell {t_maxwell:.2f} K")

    draw(ax, branches, True)
    if bistable is not None:
        # The transition is a fraction of a kelvin wide: zoom on it.
        width = bistable[1] - bistable[0]
        zoom = (max(t_range[0], bistable[0] - 0.6 * width),
                min(t_range[1], bistable[1] + 0.6 * width))
        if zoom[0] < zoom[1]:
            inset = ax.inset_axes([0.09, 0.08, 0.36, 0.42])
            draw(inset, swelling_equilibria.free_swelling_branches(mu, *zoom, coefficients), False)
            inset.set_xlim(*zoom)
            inset.tick_params(labelsize=6)
            inset.set_title("transition (zoom)", fontsize=7)
            inset.grid(alpha=0.3)
    if t_range[0] <= t_ref <= t_range[1]:
        ref = swelling_equilibria.free_swelling_stretches(t_ref, mu, coefficients).stretch_from_dry
        ax.plot([t_ref] * len(ref), np.asarray(ref) / lambda0, "o", mfc="none", color="k",
                ms=5, label=f"T_ref = {t_ref:g} K")
    for i, T in enumerate(temperatures or []):
        eq = swelling_equilibria.free_swelling_stretches(T, mu, coefficients).stable_stretches
        ax.plot([T] * len(eq), np.asarray(eq) / lambda0, "s", color="C2", ms=4,
                label="requested T" if i == 0 else None)
    ax.set_xlim(*t_range)
    ax.set_xlabel("temperature T [K]")
    ax.set_ylabel(r"stretch from reference $\lambda/\lambda_0$")
    sec = ax.secondary_yaxis("right", functions=(lambda y: y * lambda0,
                                                  lambda y: y / lambda0))
    sec.set_ylabel(r"stretch from dry $\lambda$")
    law = "" if coefficients.law.name == "cai-suo" else f", chi {coefficients.law.name}"
    ax.set_title(f"PNIPAM free swelling: $\\mu$ = {mu:.4f} kT, Nv = {coefficients.nv:g}, "
                 f"$\\lambda_0$ = {lambda0:g}{law}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)


def run(args) -> int:
    """Run ``hydrofold swell``; raises :class:`~hydrofold.errors.ConfigError` on bad input."""
    opts = _validated(args)
    report = swelling_report(opts["mu"], opts["coefficients"], opts["lambda0"], opts["t_ref"],
                             opts["temperatures"])
    if opts["plot"] is not None:
        plot_swelling_curve(opts["plot"], opts["mu"], opts["coefficients"], opts["lambda0"],
                            opts["t_ref"], opts["range"], opts["requested"])
    if args.json:
        print(json.dumps(report))
    else:
        print(_table(report))
        if opts["plot"] is not None:
            print(f"wrote {opts['plot']}")
    return 0
