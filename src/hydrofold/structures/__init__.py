"""Structure builders: the paper's self-folding structures and the pieces to design your own.

Each builder returns a :class:`~hydrofold.structures.structure.Structure`: the model (mesh with
named regions, default materials, supports, contact options), its default temperature
schedule, material labels and a geometry value of its kind (:class:`BeamGeometry`,
:class:`HingedBeamGeometry`, :class:`ParallelBeamsGeometry`, :class:`StarGeometry`,
:class:`BoxNetGeometry`), on whose type the shape measures of
:func:`hydrofold.analysis.shapes.measure` dispatch. :data:`BUILDERS` names the builders for run
files (``[structure] builder = "heart"``); every one of them takes ``smoke=True`` for a coarse,
fast version. See ``docs/structures.md``.
"""

from __future__ import annotations

from typing import Callable

from ._common import label_of, make_material
from .beams import hinged_beam, layered_beam, parallel_beams, piece_mesh
from .plates import block_mesh_2d, box_net, extrude, starfish
from .presets import bilayer, box, figure_eight, heart, heart_gravity, hinge, hinged_square
from .roll import swiss_roll
from .sequential import sequential_folding
from .structure import (BeamGeometry, BoxNetGeometry, Geometry, HingedBeamGeometry,
                        MeshGeometry, ParallelBeamsGeometry, RollGeometry, StarGeometry,
                        Structure, default_schedule)

#: Builder name -> function ``(**params, smoke=False) -> Structure``.
BUILDERS: dict[str, Callable[..., Structure]] = {
    "layered_beam": layered_beam, "parallel_beams": parallel_beams, "hinged_beam": hinged_beam,
    "starfish": starfish, "box_net": box_net, "bilayer": bilayer,
    "heart": heart, "heart_gravity": heart_gravity, "figure_eight": figure_eight,
    "hinged_square": hinged_square, "box": box, "hinge": hinge,
    "sequential_folding": sequential_folding, "swiss_roll": swiss_roll,
}

__all__ = ["BUILDERS", "BeamGeometry", "BoxNetGeometry", "Geometry", "HingedBeamGeometry",
           "MeshGeometry", "ParallelBeamsGeometry", "RollGeometry", "StarGeometry",
           "Structure", "bilayer",
           "block_mesh_2d", "box", "box_net", "default_schedule", "extrude", "figure_eight",
           "heart", "heart_gravity", "hinge", "hinged_beam", "hinged_square", "label_of",
           "layered_beam", "make_material", "parallel_beams", "piece_mesh", "sequential_folding",
           "starfish", "swiss_roll"]
