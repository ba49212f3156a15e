"""The contact surface of a mesh: its boundary split into linear segments or triangles.

IPC (and ipctk) works with linear primitives only. A quadratic facet is split into linear
pieces through all of its nodes (:func:`hydrofold.fem.elements.facet_linear_pieces`): a
``line3`` edge into two segments through its mid node, a ``quad9`` face into eight triangles.
The pieces are an approximation of the curved quadratic boundary: they lie within the sagitta
of a curved edge (about ``h^2 kappa / 8`` for an edge of length ``h`` bent to curvature
``kappa``), which should stay well below the barrier distance ``dhat``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fem.elements import facet_linear_pieces
from ..mesh.mesh import Mesh, boundary_facets


@dataclass(frozen=True)
class ContactSurface:
    """Linear contact primitives on the boundary of a mesh, in full-mesh node numbers.

    Attributes
    ----------
    edges : ``(n_edges, 2)`` int32 node pairs (2D: the boundary segments; 3D: the edges of
        the triangles).
    faces : ``(n_faces, 3)`` int32 node triples (3D boundary triangles; ``(0, 3)`` in 2D).
    nodes : sorted node indices on the surface ``(n_surface_nodes,)``.
    dim : 2 or 3.
    """

    edges: np.ndarray
    faces: np.ndarray
    nodes: np.ndarray
    dim: int

    def mean_edge_length(self, points: np.ndarray) -> float:
        """Mean length of the surface edges at ``points`` ``(n_nodes, dim)`` (length units)."""
        x = np.asarray(points)
        return float(np.mean(np.linalg.norm(x[self.edges[:, 1]] - x[self.edges[:, 0]],
                                             axis=1)))


def _unique_rows(a: np.ndarray) -> np.ndarray:
    """Rows of ``a`` ``(n, k)`` with duplicates (up to order) removed, first occurrence kept."""
    if a.size == 0:
        return a
    _, first = np.unique(np.sort(a, axis=1), axis=0, return_index=True)
    return a[np.sort(first)]


def contact_surface(mesh: Mesh) -> ContactSurface:
    """The boundary of ``mesh`` as linear segments (2D) or triangles and their edges (3D).

    Every facet that belongs to exactly one cell is split with
    :func:`~hydrofold.fem.elements.facet_linear_pieces`; the pieces keep the facet's outward
    orientation. Disconnected bodies in one mesh give disconnected surfaces; contact between
    them and self-contact of one body are the same thing to the barrier.
    """
    facets = boundary_facets(mesh)
    el = mesh.element
    pieces = np.asarray(facet_linear_pieces(el.facet_type), dtype=np.int64)
    facet_nodes = mesh.facet_nodes(facets)  # (n_facets, n_facet_nodes)
    prims = facet_nodes[:, pieces].reshape(-1, pieces.shape[1])
    if mesh.dim == 2:
        edges = _unique_rows(prims)
        faces = np.zeros((0, 3), dtype=np.int64)
    else:
        faces = _unique_rows(prims)
        all_edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        edges = _unique_rows(all_edges)
    nodes = np.unique(np.concatenate([edges.ravel(), faces.ravel()]))
    return ContactSurface(np.ascontiguousarray(edges, dtype=np.int32),
                          np.ascontiguousarray(faces, dtype=np.int32), nodes, mesh.dim)
