"""Meshes: the Mesh type, structured generators, file import, boundary extraction."""

from .generators import box, grid, rectangle, with_box_boundary_regions
from .io import read_mesh
from .mesh import Mesh, boundary_facets

__all__ = ["Mesh", "boundary_facets", "box", "grid", "rectangle", "read_mesh",
           "with_box_boundary_regions"]
