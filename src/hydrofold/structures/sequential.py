"""Structures for swelling kinetics: a hinged beam whose hinges fold one after another.

:func:`sequential_folding` is a passive polymer beam with gel hinges of two thicknesses. Every
hinge is a gel/polymer bilayer of the same proportions (gel three quarters, polymer skin one
quarter), so at equilibrium both kinds fold by about the same angle when the thin ones are half
as wide (curvature scales as 1/thickness); but the solvent reaches a gel of depth d in a time of
order d^2/D*, so the thin hinges finish folding about four times sooner. The thin hinges are
notched from the top face down to their skin. Lengths in units of the beam thickness.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import ConfigError
from ..model import Clamp, ContactOptions, Model
from ..solvers import ContinuationOptions, History, TimeSchedule
from ._common import (check_cell_type, contact_options, divisions_by_length, label_of,
                      make_material, positive, positive_int)
from .beams import BEAM_CELL_TYPES, piece_mesh
from .structure import HingedBeamGeometry, Structure

__all__ = ["sequential_folding"]

#: The gel's share of every hinge's thickness (the rest is the polymer skin above it).
GEL_SHARE = 0.75


def _per_hinge(name: str, values: Sequence[float], n: int) -> list[float]:
    """One positive length per hinge."""
    values = list(values)
    if len(values) != n:
        raise ConfigError(name, f"needs one value per hinge ({n}, as order), got {len(values)}")
    return [positive(f"{name}[{k}]", v) for k, v in enumerate(values)]


def _kinetic_schedule(stop: float) -> TimeSchedule:
    """A quench: 300 -> 284 K within half a time unit (fast against the hinges' diffusion
    times, about 2 and 8 units), held to ``stop``; outputs evenly spaced in log time."""
    outputs = tuple(float(v) for v in np.round(np.geomspace(0.1, stop, 16), 4))
    return TimeSchedule(stop=float(stop), outputs=outputs,
                        temperature=History(((0.0, 300.0), (0.5, 284.0)),
                                            "schedule.temperature_history"),
                        steps=ContinuationOptions(initial_step=1e-3, grow=1.3,
                                                  max_step=0.05 * stop))


def sequential_folding(side: float = 10.0, thickness: float = 1.0,
                       thin_thickness: float = 0.5, thick_width: float = 2.9,
                       thin_width: float = 1.47, order: Sequence[str] = ("thin", "thick", "thin"),
                       E_polymer: float = 1.0, clamp_length: float = 4.0,
                       free_end: float | None = None,
                       thicknesses: Sequence[float] | None = None,
                       widths: Sequence[float] | None = None, cells_per_unit: int = 4,
                       cells_through: int = 4, cell_type: str = "quad9",
                       contact: bool | ContactOptions | Mapping | None = True,
                       stop: float = 40.0, smoke: bool = False) -> Structure:
    """A clamped polymer beam (``E_polymer``) with gel hinges ``side`` apart that folds
    shut into a square, the thin hinges first.

    Hinges, in ``order`` along the beam: ``"thick"`` ones are bilayers through the whole
    ``thickness`` (gel from the bottom face, :data:`GEL_SHARE` of it, under a polymer skin),
    ``thick_width`` wide; ``"thin"`` ones are bilayers ``thin_thickness`` thick of the same
    proportions (the beam is notched above them), ``thin_width`` wide. The gel's bottom face is
    its only free surface (immersed); its sides and top are bonded to polymer (no flux). The
    first hinge is ``side`` from the middle of the clamped portion (``0..clamp_length``), the
    free end ``free_end`` (default ``side + 0.3``) beyond the last hinge's centre lands on the
    clamped portion when every hinge has folded by 90 deg (contact holds it there).

    ``thicknesses`` and ``widths`` (one per hinge, in ``order``; each optional) give every
    hinge a bilayer thickness and a width of its own in place of its kind's: a hinge as
    thick as the beam is not notched, a thinner one is notched from the top. Hinges of
    different thicknesses have their own layers through the mesh (one row of cells each
    where thin): a design that moves them (``design-sequence``) keeps the layers in the same
    order.

    Default schedule (a :class:`~hydrofold.solvers.TimeSchedule`): 300 -> 284 K within half a
    time unit, held to ``stop``. Regions: ``gel``, ``hinge0``, ``hinge1``, ... (each gel
    insert), ``polymer``, ``panel0``, ... (full-thickness polymer between hinges),
    ``clamped``. ``smoke``: 2 cells per unit length and 2 through the thickness.
    """
    s, t = positive("side", side), positive("thickness", thickness)
    t_thin = positive("thin_thickness", thin_thickness)
    if not t_thin < t:
        raise ConfigError("thin_thickness", f"{t_thin:g} is outside the allowed range (0, "
                          f"{t:g}) (below the beam thickness)")
    kind_widths = {"thin": positive("thin_width", thin_width),
                   "thick": positive("thick_width", thick_width)}
    kinds = [str(k) for k in order]
    for i, k in enumerate(kinds):
        if k not in kind_widths:
            raise ConfigError(f"order[{i}]", f"{k!r} is not one of 'thin', 'thick'")
    if not kinds:
        raise ConfigError("order", "needs at least one hinge")
    c = positive("clamp_length", clamp_length)
    free = positive("free_end", free_end) if free_end is not None else s + 0.3
    check_cell_type(cell_type, BEAM_CELL_TYPES)
    if smoke:
        cells_per_unit, cells_through = 2, 2
    first = 0.5 * c + s
    tops = [t if kind == "thick" else t_thin for kind in kinds]
    each = [kind_widths[kind] for kind in kinds]
    if thicknesses is not None:
        tops = _per_hinge("thicknesses", thicknesses, len(kinds))
        for k, v in enumerate(tops):
            if not v <= t:
                raise ConfigError(f"thicknesses[{k}]", f"{v:g} is outside the allowed range "
                                  f"(0, {t:g}] (at most the beam thickness)")
    if widths is not None:
        each = _per_hinge("widths", widths, len(kinds))
    hinges = [(first + k * s, each[k], GEL_SHARE * tops[k]) for k in range(len(kinds))]
    length = first + (len(kinds) - 1) * s + free
    for k, (pos, width, _) in enumerate(hinges):
        if pos - width / 2 <= c or (k and pos - width / 2 <= hinges[k - 1][0] + hinges[k - 1][1]
                                    / 2) or pos + width / 2 >= length:
            raise ConfigError("side", f"hinge {k} (width {width:g}) does not fit between its "
                              "neighbours; make side larger or the hinges narrower")
    x_breaks = sorted({0.0, c, length} | {p + sgn * w / 2 for p, w, _ in hinges
                                         for sgn in (-1, 1)})
    y_breaks = sorted({0.0, t} | {d for _, _, d in hinges} | set(tops))
    x_mid = 0.5 * (np.array(x_breaks[:-1]) + np.array(x_breaks[1:]))
    y_mid = 0.5 * (np.array(y_breaks[:-1]) + np.array(y_breaks[1:]))

    def region_of(j, i):
        x, y = x_mid[j], y_mid[i]
        for k, (pos, width, depth) in enumerate(hinges):
            if abs(x - pos) < width / 2:
                if y < depth:
                    return ["gel", f"hinge{k}"]
                return ["polymer", f"skin{k}"] if y < tops[k] else None
        panel = sum(1 for pos, _, _ in hinges if x > pos)
        names = ["polymer", f"panel{panel}"]
        if x < c:
            names.append("clamped")
        return names

    along = [max(1, round(positive_int("cells_per_unit", cells_per_unit) * w))
             for w in np.diff(x_breaks)]
    through = divisions_by_length(np.diff(y_breaks), positive_int("cells_through",
                                                                   cells_through))
    mesh = piece_mesh(x_breaks, y_breaks, along, through, cell_type, region_of)
    materials = {"polymer": make_material(E_polymer, "polymer", "E_polymer"),
                 "gel": make_material("gel", "gel", "gel")}
    geometry = HingedBeamGeometry(length, t, tuple((float(p), float(w), float(d))
                                                   for p, w, d in hinges), "bottom",
                                  (0.0, float(c)))
    model = Model(mesh, materials, [Clamp("clamped")],
                  contact=contact_options(contact, None))
    described = ", ".join(kinds)
    return Structure("sequential_folding", model, _kinetic_schedule(positive("stop", stop)),
                     geometry, {r: label_of(m) for r, m in materials.items()},
                     f"sequential folding: hinges {described} fold one after another")
