"""The Mesh type: points, cells of one element type, and named regions."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from ..errors import ConfigError
from ..fem.elements import get_element


def _did_you_mean(name: str, known) -> str:
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _frozen(a, dtype) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=dtype)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Mesh:
    """A finite-element mesh with a single cell type.

    Attributes
    ----------
    points : ``(n_nodes, dim)`` reference coordinates (dim 2 or 3).
    cells : ``(n_cells, n_nodes_per_cell)`` node indices in meshio/VTK order.
    cell_type : meshio cell type name (``"quad9"``, ``"hexahedron"``, ...).
    cell_regions : name -> sorted cell indices.
    facet_regions : name -> ``(n_facets, 2)`` array of (cell index, local facet index).
    node_regions : name -> sorted node indices (explicit node sets; the nodes of every facet
        region are available through :meth:`nodes_of` as well).
    """

    points: np.ndarray
    cells: np.ndarray
    cell_type: str
    cell_regions: Mapping[str, np.ndarray] = field(default_factory=dict)
    facet_regions: Mapping[str, np.ndarray] = field(default_factory=dict)
    node_regions: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "points", _frozen(self.points, float))
        object.__setattr__(self, "cells", _frozen(self.cells, np.int64))
        el = get_element(self.cell_type)
        if self.points.ndim != 2 or self.points.shape[1] not in (2, 3):
            raise ValueError(f"points must be (n_nodes, 2 or 3), got {self.points.shape}")
        if el.dim != self.points.shape[1]:
            raise ValueError(f"cell type {self.cell_type} needs {el.dim}D points")
        if self.cells.ndim != 2 or self.cells.shape[1] != el.n_nodes:
            raise ValueError(f"{self.cell_type} cells need {el.n_nodes} nodes, "
                             f"got shape {self.cells.shape}")
        object.__setattr__(self, "cell_regions",
                           {k: _frozen(np.unique(v), np.int64) for k, v in
                            self.cell_regions.items()})
        object.__setattr__(self, "facet_regions",
                           {k: _frozen(np.asarray(v).reshape(-1, 2), np.int64) for k, v in
                            self.facet_regions.items()})
        object.__setattr__(self, "node_regions",
                           {k: _frozen(np.unique(v), np.int64) for k, v in
                            self.node_regions.items()})

    # ------------------------------------------------------------------ sizes
    @property
    def dim(self) -> int:
        return int(self.points.shape[1])

    @property
    def n_nodes(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_cells(self) -> int:
        return int(self.cells.shape[0])

    @property
    def element(self):
        return get_element(self.cell_type)

    # ---------------------------------------------------------------- regions
    def cells_of(self, name: str) -> np.ndarray:
        """Cell indices of cell region ``name`` (``"all"`` for every cell)."""
        if name == "all":
            return np.arange(self.n_cells)
        if name not in self.cell_regions:
            raise ConfigError("region", f"unknown cell region {name!r}"
                              f"{_did_you_mean(name, self.cell_regions)}; known: "
                              f"{', '.join(sorted(self.cell_regions)) or '(none)'}")
        return np.asarray(self.cell_regions[name])

    def facet_nodes(self, facets: np.ndarray) -> np.ndarray:
        """Node indices ``(n_facets, n_facet_nodes)`` of (cell, local facet) pairs."""
        local = np.array(self.element.facets)
        facets = np.asarray(facets).reshape(-1, 2)
        return self.cells[facets[:, 0][:, None], local[facets[:, 1]]]

    def nodes_of(self, name: str) -> np.ndarray:
        """Node indices of a node region, a facet region or a cell region, by name."""
        if name in self.node_regions:
            return np.asarray(self.node_regions[name])
        if name in self.facet_regions:
            return np.unique(self.facet_nodes(self.facet_regions[name]))
        if name in self.cell_regions or name == "all":
            return np.unique(self.cells[self.cells_of(name)])
        known = sorted(set(self.node_regions) | set(self.facet_regions) | set(self.cell_regions))
        raise ConfigError("region", f"unknown region {name!r}{_did_you_mean(name, known)}; "
                          f"known: {', '.join(known) or '(none)'}")

    def region_names(self) -> list[str]:
        return sorted(set(self.node_regions) | set(self.facet_regions) | set(self.cell_regions))

    # ------------------------------------------------------------ derivation
    def with_regions(self, cell_regions=None, facet_regions=None, node_regions=None) -> "Mesh":
        """A copy with regions added (or replaced)."""
        return Mesh(self.points, self.cells, self.cell_type,
                    {**self.cell_regions, **(cell_regions or {})},
                    {**self.facet_regions, **(facet_regions or {})},
                    {**self.node_regions, **(node_regions or {})})

    def cell_centroids(self) -> np.ndarray:
        """Centroids ``(n_cells, dim)`` (mean of the corner nodes)."""
        nc = self.element.n_corners
        return self.points[self.cells[:, :nc]].mean(axis=1)

    def with_cell_region(self, name: str, predicate: Callable[[np.ndarray], np.ndarray],
                         within: str | None = None) -> "Mesh":
        """Add region ``name``: the cells whose centroid ``x`` (``(n_cells, dim)``) satisfies
        ``predicate(x)``, optionally restricted to an existing region ``within``."""
        mask = np.asarray(predicate(self.cell_centroids()), dtype=bool)
        cells = np.flatnonzero(mask)
        if within is not None:
            cells = np.intersect1d(cells, self.cells_of(within))
        return self.with_regions(cell_regions={name: cells})

    def with_node_region(self, name: str, predicate: Callable[[np.ndarray], np.ndarray]
                         ) -> "Mesh":
        """Add node region ``name``: the nodes whose coordinates satisfy ``predicate``."""
        return self.with_regions(node_regions={
            name: np.flatnonzero(np.asarray(predicate(self.points), dtype=bool))})

    def submesh(self, cell_mask: np.ndarray) -> "Mesh":
        """The mesh of the cells where ``cell_mask`` is true, nodes renumbered, regions kept.

        Facet regions keep only facets of kept cells; boundary regions are recomputed by the
        generators, not here."""
        cell_mask = np.asarray(cell_mask, dtype=bool)
        keep = np.flatnonzero(cell_mask)
        new_cell = -np.ones(self.n_cells, dtype=np.int64)
        new_cell[keep] = np.arange(keep.size)
        used = np.unique(self.cells[keep])
        new_node = -np.ones(self.n_nodes, dtype=np.int64)
        new_node[used] = np.arange(used.size)
        cell_regions = {k: new_cell[v][new_cell[v] >= 0] for k, v in self.cell_regions.items()}
        facet_regions = {}
        for k, v in self.facet_regions.items():
            ok = new_cell[v[:, 0]] >= 0
            facet_regions[k] = np.stack([new_cell[v[ok, 0]], v[ok, 1]], axis=1)
        node_regions = {k: new_node[v][new_node[v] >= 0] for k, v in self.node_regions.items()}
        return Mesh(self.points[used], new_node[self.cells[keep]], self.cell_type,
                    cell_regions, facet_regions, node_regions)

    def region_id_per_cell(self, names: list[str]) -> np.ndarray:
        """Integer id per cell: index in ``names`` of the last listed region containing it
        (-1 where none)."""
        ids = -np.ones(self.n_cells, dtype=np.int64)
        for i, name in enumerate(names):
            ids[self.cells_of(name)] = i
        return ids


def boundary_facets(mesh: Mesh) -> np.ndarray:
    """All boundary facets as ``(n_facets, 2)`` (cell, local facet): facets that belong to
    exactly one cell (matched by their sorted corner nodes)."""
    el = mesh.element
    local = np.array(el.facets)
    n_fc = 2 if el.dim == 2 else (3 if el.shape == "simplex" else 4)
    corners = mesh.cells[:, local[:, :n_fc]]  # (n_cells, n_facets, n_fc)
    n_cells, n_facets = corners.shape[:2]
    keys = np.sort(corners.reshape(-1, n_fc), axis=1)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    single = counts[inverse.ravel()] == 1
    idx = np.flatnonzero(single)
    return np.stack([idx // n_facets, idx % n_facets], axis=1)
