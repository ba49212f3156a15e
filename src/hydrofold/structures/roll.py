"""A strip that rolls into a tube of several turns: the ``swiss_roll`` builder.

A clamped plane-strain bilayer (PNIPAM gel under a neo-Hookean polymer) rolls up on cooling;
once its tip has turned by a full turn it meets its own root and, with contact, slides inside
it and goes on winding: a tube of several turns held apart by the contact barrier. The
thinner the bilayer, the tighter the roll (its curvature scales as 1/h, Timoshenko 1925), so
the defaults take a bilayer half as thick as the paper's (gel 0.25 under polymer 0.25).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ..model import ContactOptions
from ..solvers import Schedule
from ._common import positive
from .beams import layered_beam
from .structure import RollGeometry, Structure, default_schedule

#: Bottom to top: the gel under the polymer, half as thick as the paper's bilayer.
ROLL_LAYERS = (("gel", 0.25, "gel"), ("polymer", 0.25, 0.05))


def swiss_roll(length: float = 24.0, layers: Sequence = ROLL_LAYERS, cells_along: int = 48,
               cells_per_layer: int = 1, cell_type: str = "quad9", clamp: str = "left",
               contact: bool | ContactOptions | Mapping | None = True,
               schedule: Schedule | None = None, smoke: bool = False) -> Structure:
    """A layered strip (:func:`~hydrofold.structures.beams.layered_beam`, clamped on
    ``clamp``, contact on) whose geometry is a :class:`RollGeometry`: its measures add the
    roll's turns, inner radius and the gap between successive turns
    (:func:`hydrofold.analysis.shapes.roll_measures`) to the beam's. Cooled from 300 to
    284 K by default (2.88 turns at 284 K, docs/structures.md). ``smoke``: a strip 10 long
    on 20 cells (1.5 turns)."""
    length = positive("length", length)
    if smoke:
        length, cells_along = min(length, 10.0), 20
    built = layered_beam(length, layers, None, cells_along, cells_per_layer, cell_type,
                         clamp=clamp, contact=contact, name="swiss_roll",
                         schedule=schedule or default_schedule(),
                         description="a bilayer strip that rolls into a tube of several "
                                     "turns")
    g = built.geometry
    geometry = RollGeometry(g.length, g.thickness, g.layers, g.segments, g.clamp)
    return built.with_model(built.model, geometry=geometry)
