"""Meshes: the Mesh type, structured generators, file import, boundary extraction."""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "generators": ["box", "grid", "rectangle", "with_box_boundary_regions"],
    "io": ["read_mesh"],
    "mesh": ["Mesh", "boundary_facets"],
})
