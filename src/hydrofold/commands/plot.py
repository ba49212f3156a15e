"""``hydrofold plot DIR [--field NAME] [--step K] [--out FILE]``: redraw a finished run.

Draws a written step of the run in DIR (default the last) coloured by material or by a cell
field, on the view box and colour scale of the whole run, from DIR/summary.json and
DIR/result.xdmf: nothing is recomputed. FILE ending in ``.gif`` draws the written steps in
turn as an animation (3 s) instead.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..viz import COLOUR_FIELDS, animate_result, plot_result, read_run_folder
from ._common import plot_path
from . import COMMANDS


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``plot`` subcommand (``func=run``)."""
    p = subparsers.add_parser(
        "plot", help=COMMANDS["plot"],
        description="Draw a written step of the run in DIR coloured by material or by a cell "
                    "field, on the view box and colour scale of the whole run (the same as "
                    "its frames). Nothing is recomputed. Fields: " + ", ".join(COLOUR_FIELDS))
    p.add_argument("folder", metavar="DIR", help="the output folder of hydrofold run")
    p.add_argument("--field", default=None, metavar="NAME",
                   help="what to colour by (default: the field of the run's frames)")
    p.add_argument("--step", type=int, default=-1, metavar="K",
                   help="the written step (0 = first, -1 = last; default -1)")
    p.add_argument("--out", "-o", default=None, metavar="FILE",
                   help="picture to write (.png, .pdf, .svg, ...; .gif: the animation); "
                        "default DIR/plot_FIELD_step_K.png")
    p.add_argument("--colormap", default=None, metavar="NAME",
                   help="a matplotlib colour map (default: the run's)")
    p.add_argument("--dpi", type=float, default=None, metavar="N",
                   help="pixels per inch of a PNG (default: the run's frames', 100)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    frames = read_run_folder(args.folder)
    style = frames.style_for(args.field, args.colormap, args.dpi)
    if args.out is not None and Path(args.out).suffix.lower() == ".gif":
        if not Path(args.out).parent.is_dir():
            plot_path(args.out, "--out")  # the one-line error for a missing folder
        # the written steps themselves: interpolating between outputs several kelvin apart
        # would shorten a rolling strip (the run's own GIF interpolates between its steps)
        path = animate_result(frames, args.out, style.field, cmap=style.cmap, fps=0)
    else:
        k = frames.step_index(args.step)
        path = plot_path(args.out, "--out") if args.out is not None else \
            Path(args.folder) / f"plot_{style.field}_step_{k}.png"
        plot_result(frames, style.field, k, path, cmap=style.cmap, dpi=args.dpi)
    print(path)
    return 0
