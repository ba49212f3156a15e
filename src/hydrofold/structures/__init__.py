"""Structure builders: the paper's self-folding structures and the pieces to design your own.

Each builder returns a complete :class:`~hydrofold.model.Model` (mesh with named regions,
default materials, supports, contact options and ``metadata`` with the structure name, the
default temperature schedule and material labels). :data:`BUILDERS` names them for run files
(``[structure] builder = "heart"``); :data:`EXAMPLES` lists the bundled run files of the six
examples (``hydrofold examples``, ``hydrofold run heart --out DIR``). The shape measures of
each structure are :func:`hydrofold.analysis.shapes.measure`. See ``docs/structures.md``.
"""

from __future__ import annotations

from pathlib import Path

from .beams import hinged_beam, layered_beam, parallel_beams, piece_mesh
from .plates import block_mesh_2d, box_net, extrude, starfish
from .presets import box, figure_eight, heart, heart_gravity, hinged_square

#: Builder name -> function ``(**params) -> Model``.
BUILDERS = {
    "layered_beam": layered_beam, "parallel_beams": parallel_beams, "hinged_beam": hinged_beam,
    "starfish": starfish, "box_net": box_net,
    "heart": heart, "heart_gravity": heart_gravity, "figure_eight": figure_eight,
    "hinged_square": hinged_square, "box": box,
}

_EXAMPLE_DIR = Path(__file__).resolve().parent.parent / "examples"

#: Example name -> bundled run file (``src/hydrofold/examples/NAME.toml``).
EXAMPLES = {name: _EXAMPLE_DIR / f"{name}.toml"
            for name in ("heart", "heart-gravity", "figure-eight", "starfish", "hinged-square",
                         "box")}

__all__ = ["BUILDERS", "EXAMPLES", "block_mesh_2d", "box", "box_net", "extrude", "figure_eight",
           "heart", "heart_gravity", "hinged_beam", "hinged_square", "layered_beam",
           "parallel_beams", "piece_mesh", "starfish"]
