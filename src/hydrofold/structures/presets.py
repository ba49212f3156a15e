"""The paper's structures (Guo, Li & Zhou 2013) as named presets with chosen dimensions.

The paper gives no dimensions; those below were chosen so that the shapes come out like its
figures at the paper's temperatures (see ``docs/structures.md`` for the reasoning and the
measured results). Lengths are in units of the bilayer thickness (h = 1: gel 0.5 under
polymer 0.5); moduli in kT/v (the swollen gel's small-strain Young's modulus is about 0.02).
Every preset takes ``smoke=True`` for a coarse, fast version (the CI check); the full size is
the mesh the documented results were computed on.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ..errors import ConfigError
from ..materials.neohookean import NeoHookean
from ..model import Clamp, ContactOptions, Gravity
from . import beams, plates
from ._common import keyword_fields, positive
from .structure import Structure, default_schedule


def _bilayer_ends_centre(length, end_length, gel_thickness, polymer_thickness, E_centre,
                         E_ends):
    length = positive("length", length)
    end = positive("end_length", end_length)
    if not 2 * end < length:
        raise ConfigError("end_length", f"{end:g} is outside the allowed range (0, "
                          f"{length / 2:g}) (half the length)")
    layers = [("gel", gel_thickness, "gel"),
              ("polymer", polymer_thickness,
               [("ends", E_ends), ("centre", E_centre), ("ends", E_ends)])]
    return length, [end, length - end], layers


@keyword_fields({"layers[0].thickness": "gel_thickness",
                 "layers[1].thickness": "polymer_thickness", "layers.centre": "E_centre",
                 "layers.ends": "E_ends"})
def heart(length: float = 25.0, end_length: float = 7.5, gel_thickness: float = 0.5,
          polymer_thickness: float = 0.5, E_centre: float = 3.0, E_ends: float = 0.05,
          cells_along: int = 50, cells_per_layer: int = 1, cell_type: str = "quad9",
          contact: bool | ContactOptions | Mapping | None = None, smoke: bool = False
          ) -> Structure:
    """Fig. 1b: a straight bilayer (gel under a patterned polymer: ``E_centre`` over the
    middle, ``E_ends`` over ``end_length`` at both ends) cooled from 300 to 284 K folds into a
    heart: the soft ends roll up by about 270 deg while the stiff centre bends gently. Free
    beam, supported minimally at mid-span (mirror symmetric). Regions ``gel``, ``centre``,
    ``ends``, ``polymer``. ``smoke``: about one cell per unit length (26 cells)."""
    length, segments, layers = _bilayer_ends_centre(length, end_length, gel_thickness,
                                                    polymer_thickness, E_centre, E_ends)
    if smoke:
        cells_along = max(6, round(length) + 1)
    return beams.layered_beam(
        length, layers, segments, cells_along, cells_per_layer, cell_type, clamp=None,
        contact=contact, name="heart",
        schedule=default_schedule(),
        description="heart (Guo et al. 2013, Fig. 1b): stiff centre, soft ends")


@keyword_fields({"layers[0].thickness": "gel_thickness",
                 "layers[1].thickness": "polymer_thickness", "layers.centre": "E_centre",
                 "layers.ends": "E_ends"})
def heart_gravity(length: float = 25.0, end_length: float = 7.5, gel_thickness: float = 0.5,
                  polymer_thickness: float = 0.5, E_centre: float = 3.0, E_ends: float = 0.05,
                  gravity: float = 5e-5, density: float = 1.0, support: str = "floor",
                  floor_gap: float = 0.05, cells_along: int = 50, cells_per_layer: int = 1,
                  cell_type: str = "quad9",
                  contact: bool | ContactOptions | Mapping | None = None,
                  smoke: bool = False) -> Structure:
    """Fig. 1c: the heart beam of :func:`heart` under its own weight (acceleration
    ``gravity`` along -y, every material of mass ``density`` per reference volume).

    ``support="mid"`` hangs the beam from its mid-span section (the same minimal supports as
    the heart); ``"floor"`` lets it rest on a rigid floor ``floor_gap`` below it (contact
    with the floor plane; only the horizontal rigid modes are removed at mid-span)."""
    length, segments, layers = _bilayer_ends_centre(length, end_length, gel_thickness,
                                                    polymer_thickness, E_centre, E_ends)
    g = positive("gravity", gravity)
    rho = positive("density", density)
    if support not in ("mid", "floor"):
        raise ConfigError("support", f"{support!r} is not one of 'mid', 'floor'")
    if smoke:
        cells_along = max(6, round(length) + 1)
    built = beams.layered_beam(
        length, layers, segments, cells_along, cells_per_layer, cell_type, clamp=None,
        gravity=Gravity((0.0, -g), {"gel": rho, "ends": rho, "centre": rho}),
        contact=contact, name="heart_gravity",
        schedule=default_schedule(),
        description=f"heart under gravity (Fig. 1c), support {support}")
    if support == "mid":
        return built
    gap = positive("floor_gap", floor_gap)
    floor = ((0.0, -gap), (0.0, 1.0))
    model = built.model
    options = model.contact or ContactOptions()
    return built.with_model(replace(model, constraints=(Clamp("support_pin", (0,)),
                                                        Clamp("support_roller", (0,))),
                                    contact=replace(options, enabled=True, floor=floor)))


@keyword_fields({"materials.upper_polymer": "E_upper", "materials.lower_polymer": "E_lower",
                 "joint": "E_joint"})
def figure_eight(length: float = 10.5, layer_thickness: float = 0.5, gap: float = 0.5,
                 joint_length: float = 1.0, E_upper: float = 0.02, E_lower: float = 0.05,
                 E_joint: float = 1.0, cells_along: int = 21, cells_per_layer: int = 1,
                 cell_type: str = "quad9",
                 contact: bool | ContactOptions | Mapping | None = None,
                 smoke: bool = False) -> Structure:
    """Fig. 1d-e: two parallel bilayer beams joined by a block at the clamped left end. The
    gels face the gap (upper beam: gel under polymer ``E_upper``; lower: gel over polymer
    ``E_lower``), so on cooling to 284 K the upper beam curls up and the lower one down into
    the two loops of an 8 (about 330 deg each; their tips stay clear of the joint).
    ``smoke``: one cell per unit length."""
    t = positive("layer_thickness", layer_thickness)
    lower = [("lower_polymer", t, E_lower), ("lower_gel", t, "gel")]
    upper = [("upper_gel", t, "gel"), ("upper_polymer", t, E_upper)]
    if smoke:
        cells_along = max(4, round(length))
    return beams.parallel_beams(
        length, lower, upper, gap, joint_length, E_joint, cells_along, cells_per_layer,
        cell_type, contact=contact, name="figure_eight",
        schedule=default_schedule(),
        description="figure eight (Fig. 1d-e): parallel bilayers curling in opposite senses")


@keyword_fields({**{f"hinges[{k}].width": "hinge_width" for k in range(3)},
                 **{f"hinges[{k}].depth": "hinge_depth" for k in range(3)},
                 "polymer": "E_polymer"})
def hinged_square(side: float = 10.0, thickness: float = 1.0, hinge_width: float = 2.9,
                  hinge_depth: float = 0.75, E_polymer: float = 1.0,
                  clamp_length: float = 4.0, free_end: float | None = None,
                  cells_per_unit: int = 4, cells_through: int = 4, cell_type: str = "quad9",
                  contact: bool | ContactOptions | Mapping | None = True,
                  smoke: bool = False) -> Structure:
    """Fig. 3: a polymer beam (``E_polymer``) with three gel hinges (width ``hinge_width``,
    gel depth ``hinge_depth`` from the bottom face) ``side`` apart; the first ``clamp_length``
    is clamped. At 284 K each hinge has folded by 90 deg and the free end lands on the
    clamped portion, closing a square of side ``side``.

    The first hinge is ``side`` from the middle of the clamped portion (where the free end
    lands); ``free_end`` (default ``side + 0.3``) is the length after the last hinge's
    centre, tuned so that the end just meets the clamped portion (contact keeps it there).
    ``smoke``: 2 cells per unit length and 2 through the thickness."""
    s, t = positive("side", side), positive("thickness", thickness)
    c = positive("clamp_length", clamp_length)
    free = positive("free_end", free_end) if free_end is not None else s + 0.3
    if smoke:
        cells_per_unit, cells_through = 2, 2
    first = 0.5 * c + s
    hinges = [(first + k * s, hinge_width, hinge_depth) for k in range(3)]
    length = first + 2 * s + free
    return beams.hinged_beam(
        length, t, hinges, E_polymer, "gel", "bottom", c,
        cells_along=round(cells_per_unit * length), cells_through=cells_through,
        cell_type=cell_type, contact=contact, name="hinged_square",
        schedule=default_schedule(),
        description="hinged square (Fig. 3): three gel hinges fold a clamped beam shut")


@keyword_fields({"hinges[0].depth": "hinge_depth", "polymer": "E_polymer"})
def hinge(hinge_width: float = 2.0, hinge_depth: float = 0.75, thickness: float = 1.0,
          panel_length: float = 4.0, E_polymer: float = 1.0, cells_per_unit: int = 3,
          cells_through: int = 3, cell_type: str = "quad9",
          contact: bool | ContactOptions | Mapping | None = None,
          smoke: bool = False) -> Structure:
    """One gel hinge of :func:`hinged_square`'s section (a gel insert ``hinge_depth`` deep
    from the bottom face of a polymer beam ``thickness`` thick, ``hinge_width`` wide) between
    two polymer panels ``panel_length`` long; the first half of the first panel is clamped.
    Its measure ``fold_angle_deg`` (the free panel's rotation) is the design number of a
    hinge: in the hinged square, 2.9 wide folds 90 deg at 284 K. ``smoke``: 1 cell per unit
    length and 2 through the thickness."""
    w = positive("hinge_width", hinge_width)
    panel = positive("panel_length", panel_length)
    if smoke:
        cells_per_unit, cells_through = 1, 2
    length = 2 * panel + w
    return beams.hinged_beam(
        length, positive("thickness", thickness), [(panel + 0.5 * w, w, hinge_depth)],
        E_polymer, "gel", "bottom", 0.5 * panel,
        cells_along=max(4, round(cells_per_unit * length)), cells_through=cells_through,
        cell_type=cell_type, contact=contact, name="hinge", schedule=default_schedule(),
        description="one gel hinge between two polymer panels")


@keyword_fields({"polymer": "E_polymer"})
def box(side: float = 10.0, thickness: float = 1.0, hinge_width: float = 2.3,
        hinge_depth: float = 0.75, lid_hinge_width: float = 2.3, lid_hinge_depth: float = 0.75,
        wall_overhang: float = 1.3, lid_offset: float = 1.0, lid_length: float | None = None,
        E_polymer: float = 1.0,
        cell_size: float = 2.0, cells_per_hinge: int = 4, cells_through: int = 2,
        cell_type: str = "hexahedron27",
        contact: bool | ContactOptions | Mapping | None = True, smoke: bool = False) -> Structure:
    """Fig. 4: the box net of :func:`~hydrofold.structures.plates.box_net` cooled from 300 to
    273 K (frames at 290 and 280 K) folds into a closed box. ``smoke``: cells of size 5 and two
    across each fold line."""
    cell_size = positive("cell_size", cell_size)
    if smoke:
        cell_size, cells_per_hinge = 5.0, 2
    return plates.box_net(
        side, thickness, hinge_width, hinge_depth, lid_hinge_width, lid_hinge_depth,
        wall_overhang, lid_offset, lid_length, E_polymer, "gel", cell_size, cells_per_hinge,
        cells_through, cell_type, contact, name="box",
        schedule=default_schedule(273.0, (290.0, 280.0)))


@keyword_fields({"layers[1].thickness": "gel_thickness",
                 "layers[0].thickness": "passive_thickness", "passive.nu": "nu",
                 "passive": "passive_E"})
def bilayer(length: float = 20.0, gel_thickness: float = 0.5, passive_thickness: float = 0.5,
            passive_E: float = 0.05, nu: float = 0.3, n_length: int = 40, n_layer: int = 1,
            cell_type: str = "quad9", stop: float = 295.0, contact: bool = False,
            smoke: bool = False) -> Structure:
    """A clamped plane-strain gel/polymer bilayer: the passive layer ``passive`` (neo-Hookean,
    ``passive_E`` kT/v) under the PNIPAM gel ``gel``; clamped on ``left``; cooled from 300 K
    to ``stop`` (it rolls up; without contact keep ``stop`` above ~293 K, where it meets
    itself). ``smoke``: 10 cells along, cooled by 1 K."""
    if smoke:
        n_length, stop = 10, 299.0
    span = 300.0 - positive("stop", stop)
    if not span > 0:
        raise ConfigError("stop", f"{stop:g} is outside the allowed range (0, 300) K (the "
                          "bilayer is cooled from 300 K)")
    schedule = default_schedule(stop, [300.0 - span * k / 4 for k in (1, 2, 3)],
                                min(0.5, span / 4))
    layers = [("passive", passive_thickness, NeoHookean(passive_E, nu, name="passive")),
              ("gel", gel_thickness, "gel")]
    return beams.layered_beam(length, layers, None, n_length, n_layer, cell_type,
                              clamp="left", contact=bool(contact), name="bilayer",
                              schedule=schedule,
                              description="a clamped gel/polymer bilayer")


PRESETS: dict[str, Any] = {"heart": heart, "heart_gravity": heart_gravity,
                           "figure_eight": figure_eight, "starfish": plates.starfish,
                           "hinged_square": hinged_square, "box": box}
