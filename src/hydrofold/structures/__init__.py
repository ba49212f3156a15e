"""Structure builders: the paper's self-folding structures and the pieces to design your own.

Each builder returns a :class:`~hydrofold.structures.structure.Structure`: the model (mesh with
named regions, default materials, supports, contact options), its default temperature
schedule, material labels and a geometry value of its kind (:class:`BeamGeometry`,
:class:`HingedBeamGeometry`, :class:`ParallelBeamsGeometry`, :class:`StarGeometry`,
:class:`BoxNetGeometry`), on whose type the shape measures of
:func:`hydrofold.analysis.shapes.measure` dispatch. :data:`BUILDERS` names the builders for run
files (``[structure] builder = "heart"``); every one of them takes ``smoke=True`` for a coarse,
fast version. See ``docs/structures.md``. A builder's module is imported when the builder is
first used (:mod:`hydrofold.structures.catalogue`).
"""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "catalogue": ["BUILDERS", "builder_signature"],
    "_common": ["label_of", "make_material"],
    "beams": ["hinged_beam", "layered_beam", "parallel_beams", "piece_mesh"],
    "plates": ["block_mesh_2d", "box_net", "extrude", "starfish"],
    "presets": ["bilayer", "box", "figure_eight", "heart", "heart_gravity", "hinge",
                "hinged_square"],
    "roll": ["swiss_roll"],
    "sequential": ["sequential_folding"],
    "structure": ["BeamGeometry", "BoxNetGeometry", "Geometry", "HingedBeamGeometry",
                  "MeshGeometry", "ParallelBeamsGeometry", "RollGeometry", "StarGeometry",
                  "Structure", "default_schedule"],
})
