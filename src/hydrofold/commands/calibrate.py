"""``hydrofold calibrate``: fit the gel to a lab's measurements (``docs/calibrate.md``).

- ``calibrate swelling DATA.csv ... --fit NAMES --out DIR``: the chi law's parameters and the
  network (``nv``, ``lambda0``) to free-swelling ratios;
- ``calibrate transient DATA.csv --gel GEL.toml --out DIR``: the diffusivity D to a swelling or
  deswelling transient after a temperature step;
- ``calibrate shape RUN.toml --outline FILE.csv ... --fit materials.R.F ... --out DIR``: the gel
  and polymer numbers of a run file's structure to digitised outlines of the folded strip.

Each writes ``DIR/fit.png``, ``DIR/report.json``, ``DIR/report.txt`` (printed) and a run-file
table (``DIR/gel.toml``; for a shape, ``DIR/fitted.toml``: the run file with the fitted
numbers). Exit status: 0 fitted, 1 a solve failed, 2 bad input.
"""

from __future__ import annotations

import argparse

from ..errors import ConfigError
from ..materials.chi_laws import LAWS
from ..materials.gel import PNIPAMGel
from ..run import resolve_run_file
from ..run.calibrate import calibrate_swelling, calibrate_transient
from ..run.calibrate_shape import calibrate_shape
from ..run.gel_file import gel_from_run_file
from ..units import UnitSystem
from . import COMMANDS


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``calibrate`` subcommand with its three kinds of data."""
    p = subparsers.add_parser(
        "calibrate", help=COMMANDS["calibrate"],
        description="Fit the gel's swelling law, its diffusivity or a structure's numbers to "
                    "measurements (docs/calibrate.md); writes DIR/fit.png, DIR/report.json, "
                    "DIR/report.txt and a run-file table.")
    kinds = p.add_subparsers(dest="kind", metavar="KIND", parser_class=type(p))
    kinds.required = True

    s = kinds.add_parser("swelling", help="free-swelling ratios against temperature",
                         description="Fit the chi law's parameters and nv, lambda0 to "
                                     "free-swelling measurements by least squares.")
    s.add_argument("files", nargs="+", metavar="DATA.csv", help="free-swelling CSV files")
    s.add_argument("--fit", nargs="+", required=True, metavar="NAME",
                   help="the numbers to fit: nv, lambda0 and the law's (cai-suo: a0 b0 a1 b1; "
                        "tanh: chi_low chi_high transition_temperature transition_width)")
    _gel_options(s)
    s.add_argument("--bounds", nargs="+", default=[], metavar="NAME=LOW:HIGH",
                   help="bounds of fitted numbers (defaults: nv in (1e-6, 10), lambda0 in "
                        "(1, 20), the law's)")
    s.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    s.set_defaults(func=run_swelling)

    t = kinds.add_parser("transient", help="a sample's size against time after a "
                                           "temperature step: the diffusivity D",
                         description="Fit the diffusivity D to a transient through "
                                     "hydrofold's kinetics of the stated sample.")
    t.add_argument("file", metavar="DATA.csv", help="a transient CSV file")
    _gel_options(t)
    t.add_argument("--resolution", type=int, default=3, metavar="N",
                   help="cells along the cube's or disk's half side (the layer: 4N through "
                        "its thickness; default 3)")
    t.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    t.set_defaults(func=run_transient)

    h = kinds.add_parser("shape", help="outlines of the folded strip: the structure's numbers",
                         description="Fit gel and polymer numbers of a run file's structure "
                                     "to digitised outlines at stated temperatures, with the "
                                     "adjoint of the design machinery.")
    h.add_argument("run_file", metavar="RUN_OR_EXAMPLE", help="a run file or bundled example")
    h.add_argument("--outline", nargs="+", required=True, metavar="FILE.csv",
                   help="outline CSV files (one temperature each)")
    h.add_argument("--fit", nargs="+", required=True, metavar="materials.R.FIELD",
                   help="the numbers to fit, e.g. materials.centre.E materials.gel.nv")
    h.add_argument("--line", default=None, metavar="AXIS=VALUE",
                   help="the strip's line the outline traces, in reference coordinates "
                        "(default: a beam's mid-thickness, y = thickness/2)")
    h.add_argument("--open-ends", action="store_true",
                   help="the outline covers part of the strip: its first and last points are "
                        "not the strip's ends")
    h.add_argument("--align", action="store_true",
                   help="also fit a rigid motion of the outline (a photograph's own frame)")
    h.add_argument("--bounds", nargs="+", default=[], metavar="NAME=LOW:HIGH",
                   help="bounds (default: a factor 100 around a positive start; lambda0 in "
                        "(1, 5))")
    h.add_argument("--smoke", action="store_true", help="the builder's smoke size")
    h.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    h.set_defaults(func=run_shape)
    return p


def _gel_options(p) -> None:
    p.add_argument("--gel", metavar="RUN.toml[:REGION]", default=None,
                   help="the starting gel: a run file's gel table (e.g. DIR/gel.toml of an "
                        "earlier calibration); default the preset with --chi")
    p.add_argument("--chi", default=None, choices=sorted(LAWS),
                   help="the law of the preset gel (default cai-suo)")
    p.add_argument("--initial", nargs="+", default=[], metavar="NAME=VALUE",
                   help="starting values over the gel's (nv, lambda0, mu, the law's)")


def _pairs(words, option: str) -> dict[str, str]:
    out = {}
    for word in words:
        name, sep, value = word.partition("=")
        if not sep or not name or not value:
            raise ConfigError(option, f"{word!r}: expected NAME=VALUE")
        out[name] = value
    return out


def _gel(args) -> PNIPAMGel:
    if args.gel is not None:
        if args.chi is not None:
            raise ConfigError("--chi", "give the law in the --gel file, not both")
        gel = gel_from_run_file(args.gel, "--gel")
    else:
        gel = PNIPAMGel.pnipam(chi=args.chi or "cai-suo")
    units = UnitSystem()
    kinds = {"nv": "stress", "lambda0": "dimensionless", "mu": "energy"}
    values = {}
    for name, text in _pairs(args.initial, "--initial").items():
        if name not in kinds and name not in gel.chi.parameters:
            allowed = ", ".join([*kinds, *gel.chi.parameters])
            raise ConfigError("--initial", f"{name!r} is not a number of the gel; allowed: "
                              f"{allowed}")
        kind = kinds.get(name) or gel.chi.kind(name)
        values[name] = units.text(text, kind, f"--initial {name}")
    try:
        return gel.with_values(**values) if values else gel
    except ConfigError as exc:
        raise ConfigError("--initial", exc.message) from None


def bounds_of(words, option: str = "--bounds") -> dict[str, tuple[float, float]]:
    out = {}
    for name, text in _pairs(words, option).items():
        lo, sep, hi = text.partition(":")
        try:
            out[name] = (float(lo), float(hi))
        except ValueError:
            raise ConfigError(option, f"{name}={text!r}: expected NAME=LOW:HIGH "
                              "(numbers)") from None
        if not sep or not out[name][0] < out[name][1]:
            raise ConfigError(option, f"{name}={text!r}: expected LOW < HIGH")
    return out


def run_swelling(args) -> int:
    gel = _gel(args)
    bounds = bounds_of(args.bounds)
    unknown = [n for n in bounds if n not in args.fit]
    if unknown:
        raise ConfigError("--bounds", f"{unknown[0]!r} is not among the fitted numbers "
                          f"({', '.join(args.fit)})")
    _, text = calibrate_swelling(args.files, gel, args.fit, args.out, bounds)
    print(text, end="")
    print(f"wrote {args.out}/fit.png, report.json, report.txt, gel.toml")
    return 0


def run_transient(args) -> int:
    if args.resolution < 1:
        raise ConfigError("--resolution", f"{args.resolution} is outside the allowed range "
                          "[1, inf)")
    _, text = calibrate_transient(args.file, _gel(args), args.out, args.resolution)
    print(text, end="")
    print(f"wrote {args.out}/fit.png, report.json, report.txt, gel.toml")
    return 0


def run_shape(args) -> int:
    path = resolve_run_file(args.run_file)
    _, text = calibrate_shape(path, args.outline, args.fit, args.out, line=args.line,
                              align=args.align, bounds=bounds_of(args.bounds),
                              smoke=args.smoke, ends=not args.open_ends)
    print(text, end="")
    print(f"wrote {args.out}/fit.png, report.json, report.txt, fitted.toml")
    return 0
