"""Structured mesh generators: rectangles and boxes split into named pieces.

A grid is described by the break points along each axis; the interval between two breaks is a
piece that gets its own cell region, so that layers (through the thickness) and segments (along
the length) can take their own materials. Cell regions are named by axis and interval index:
``x0``, ``x1``, ... (segments along x), ``y0``, ... and in 3D ``z0``, ...; and each piece by the
concatenation (``x1y0``, ``x1y0z2``). Boundary facet regions: ``xmin``, ``xmax``, ``ymin``,
``ymax`` (``zmin``, ``zmax``), with the aliases ``left``/``right``/``bottom``/``top`` in 2D and
``left``/``right``/``front``/``back``/``bottom``/``top`` in 3D.
"""

from __future__ import annotations

from itertools import permutations, product
from typing import Sequence

import numpy as np

from ..errors import ConfigError
from ..fem.elements import get_element
from .mesh import Mesh, boundary_facets

_2D_TYPES = ("quad", "quad8", "quad9", "triangle", "triangle6")
_3D_TYPES = ("hexahedron", "hexahedron20", "hexahedron27", "tetra", "tetra10")


def _axis_nodes(breaks: Sequence[float], divisions: Sequence[int], p: int, axis: str):
    breaks = np.asarray(breaks, dtype=float)
    if breaks.ndim != 1 or breaks.size < 2 or np.any(np.diff(breaks) <= 0):
        raise ConfigError(f"{axis}_breaks", "need at least two strictly increasing values")
    divisions = np.broadcast_to(np.asarray(divisions, dtype=int), (breaks.size - 1,))
    if np.any(divisions < 1):
        raise ConfigError(f"n_{axis}", "cells per interval must be >= 1")
    coords = [breaks[:1]]
    piece = []
    for k in range(breaks.size - 1):
        t = np.linspace(breaks[k], breaks[k + 1], p * divisions[k] + 1)[1:]
        coords.append(t)
        piece.extend([k] * divisions[k])
    return np.concatenate(coords), np.array(piece, dtype=np.int64)


def _local_grid_index(cell_type: str, p: int) -> np.ndarray:
    """Reference node -> local grid index in {0..p}^dim for tensor-product elements."""
    el = get_element(cell_type)
    return np.rint((el.nodes + 1.0) * 0.5 * p).astype(np.int64)


def grid(breaks: Sequence[Sequence[float]], divisions: Sequence[int | Sequence[int]],
         cell_type: str = "quad9") -> Mesh:
    """A structured mesh of a rectangle (two axes) or box (three axes).

    Parameters
    ----------
    breaks : per axis, the increasing coordinates that bound the pieces, e.g.
        ``[[0, 5, 15, 20], [0, 0.5, 1.0]]`` for three segments and two layers.
    divisions : per axis, the number of cells in each interval (an int for all intervals).
    cell_type : any 2D type for two axes, any 3D type for three.
    """
    dim = len(breaks)
    allowed = _2D_TYPES if dim == 2 else _3D_TYPES
    if dim not in (2, 3):
        raise ConfigError("breaks", f"need 2 or 3 axes, got {dim}")
    if cell_type not in allowed:
        raise ConfigError("cell_type", f"{cell_type!r} is not a {dim}D type; allowed: "
                          f"{', '.join(allowed)}")
    if len(divisions) != dim:
        raise ConfigError("divisions", f"need one entry per axis ({dim})")
    el = get_element(cell_type)
    p = el.degree
    axes = "xyz"[:dim]
    coords, pieces = zip(*[_axis_nodes(b, d, p, a) for b, d, a in zip(breaks, divisions, axes)])
    shape = tuple(c.size for c in coords)
    mesh_axes = np.meshgrid(*coords, indexing="ij")
    points = np.stack([m.ravel() for m in mesh_axes], axis=1)
    n_cells_axis = tuple(pc.size for pc in pieces)

    def gid(idx):  # multi-index (..., dim) -> flat node id
        return np.ravel_multi_index(tuple(idx[..., k] for k in range(dim)), shape)

    base = np.stack(np.meshgrid(*[np.arange(n) for n in n_cells_axis], indexing="ij"),
                    axis=-1).reshape(-1, dim) * p  # (n_quads, dim) lower grid index
    cell_piece = np.stack(np.meshgrid(*pieces, indexing="ij"), axis=-1).reshape(-1, dim)

    if el.shape == "cube":
        tensor_type = {1: {2: "quad", 3: "hexahedron"}, 2: {2: "quad9", 3: "hexahedron27"}}
        local = _local_grid_index(tensor_type[p][dim], p)
        if cell_type in ("quad8", "hexahedron20"):
            local = local[: el.n_nodes]  # serendipity nodes are the first of the Lagrange ones
        cells = gid(base[:, None, :] + local[None, :, :])
        n_sub = 1
    else:
        cells, n_sub = _simplices(base, p, dim, gid)
        cell_piece = np.repeat(cell_piece, n_sub, axis=0)

    cell_regions: dict[str, np.ndarray] = {}
    for k, a in enumerate(axes):
        for i in range(len(breaks[k]) - 1):
            cell_regions[f"{a}{i}"] = np.flatnonzero(cell_piece[:, k] == i)
    for combo in product(*[range(len(b) - 1) for b in breaks]):
        name = "".join(f"{a}{i}" for a, i in zip(axes, combo))
        cell_regions[name] = np.flatnonzero(np.all(cell_piece == np.array(combo), axis=1))

    mesh = Mesh(points, cells, cell_type, cell_regions)
    mesh = mesh.submesh(np.ones(mesh.n_cells, bool))  # drops unused grid nodes (serendipity)
    return with_box_boundary_regions(mesh)


def _simplices(base, p, dim, gid):
    if dim == 2:
        # split each square (corners c0..c3 ccw) along the diagonal c0-c2
        corners = np.array([(0, 0), (1, 0), (1, 1), (0, 1)])
        tris = [(0, 1, 2), (0, 2, 3)]
        simp = [corners[list(t)] for t in tris]
    else:
        # Kuhn subdivision along the main diagonal: conforming across a structured grid
        simp = []
        for perm in permutations(range(3)):
            path = [np.zeros(3, int)]
            for ax in perm:
                nxt = path[-1].copy()
                nxt[ax] = 1
                path.append(nxt)
            simp.append(np.array(path))
    cells = []
    for s in simp:
        verts = s * p  # (dim+1, dim) in local grid index
        if dim == 2:
            a, b, c = verts
            if (b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0] < 0:
                verts = verts[[0, 2, 1]]
        else:
            a, b, c, d = verts
            if np.dot(np.cross(b - a, c - a), d - a) < 0:
                verts = verts[[0, 2, 1, 3]]
        if p == 1:
            local = verts
        else:
            edges = [(0, 1), (1, 2), (2, 0)] if dim == 2 else \
                [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]
            local = np.concatenate([verts, np.array([(verts[i] + verts[j]) // 2
                                                     for i, j in edges])])
        cells.append(gid(base[:, None, :] + local[None, :, :]))
    cells = np.stack(cells, axis=1).reshape(-1, cells[0].shape[1])
    return cells, len(simp)


def with_box_boundary_regions(mesh: Mesh, tol: float = 1e-9) -> Mesh:
    """Add facet regions ``xmin``, ``xmax``, ... (and the 2D/3D aliases) on the boundary
    facets that lie on the planes of the bounding box."""
    facets = boundary_facets(mesh)
    centres = mesh.points[mesh.facet_nodes(facets)].mean(axis=1)
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    scale = tol * max(1.0, float(np.max(hi - lo)))
    regions = {"boundary": facets}
    for k, a in enumerate("xyz"[: mesh.dim]):
        regions[f"{a}min"] = facets[np.abs(centres[:, k] - lo[k]) < scale]
        regions[f"{a}max"] = facets[np.abs(centres[:, k] - hi[k]) < scale]
    aliases = ({"left": "xmin", "right": "xmax", "bottom": "ymin", "top": "ymax"}
               if mesh.dim == 2 else
               {"left": "xmin", "right": "xmax", "front": "ymin", "back": "ymax",
                "bottom": "zmin", "top": "zmax"})
    for alias, name in aliases.items():
        regions[alias] = regions[name]
    return mesh.with_regions(facet_regions=regions)


def rectangle(length: float, height: float, nx: int, ny: int, cell_type: str = "quad9") -> Mesh:
    """A rectangle [0, length] x [0, height] with ``nx`` x ``ny`` cells."""
    return grid([[0.0, length], [0.0, height]], [nx, ny], cell_type)


def box(lx: float, ly: float, lz: float, nx: int, ny: int, nz: int,
        cell_type: str = "hexahedron") -> Mesh:
    """A box [0, lx] x [0, ly] x [0, lz] with ``nx`` x ``ny`` x ``nz`` cells."""
    return grid([[0.0, lx], [0.0, ly], [0.0, lz]], [nx, ny, nz], cell_type)
