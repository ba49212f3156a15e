"""Design variables and the regularisation and constraints on them.

A design variable is a frozen dataclass that says which number of a structure it sets, within
which bounds, and whether the optimiser sees it on a log scale:

- :class:`MaterialVariable`: a design field of a region's material (``materials.R.E``,
  ``materials.gel.lambda0``, ``materials.gel.nv``; :mod:`hydrofold.materials.design_fields`), one
  value for the region;
- :class:`CellField`: a density ``rho`` in [0, 1] per cell of a region, interpolating the
  region's Young's modulus between ``e_min`` and ``e_max`` (SIMP ``rho^p``, penalised, or RAMP
  ``rho / (1 + q (1 - rho))``, smooth), optionally through a density filter of radius
  ``filter_radius`` (a cone of cell centroids: the physical density is a weighted mean of
  the design densities);
- :class:`StructureVariable`: a number among the builder's arguments that moves the mesh (a
  layer thickness, a hinge's width, depth or position, a segment length), by its key path in
  ``[structure]`` (``hinge_width``, ``hinges[1][1]``, ``layers[0][1]``).

The optimiser works on the scaled vector ``z`` in [0, 1]: ``z = (t - t_lo) / (t_hi - t_lo)``
with ``t = log v`` on a log scale, else ``t = v`` (a cell field's ``z`` is ``rho`` itself).
:func:`scale_to_values` and its JAX twin map ``z`` to the variables' values.

:class:`TotalVariation` (a penalty) and :class:`VolumeFraction` (a constraint, ``<= 0``) act
on cell fields.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Union

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .._jax import jnp
from ..errors import ConfigError
from ..mesh.mesh import Mesh

__all__ = ["CellField", "DesignVariable", "MaterialVariable", "StructureVariable",
           "TotalVariation", "VolumeFraction", "cone_filter", "density_filter", "get_path",
           "neighbour_pairs", "set_path"]


@dataclass(frozen=True)
class MaterialVariable:
    """The design ``field`` of the material of ``region`` (one value), within
    ``[lower, upper]``; ``initial`` None: the structure's own value."""

    name: str
    region: str
    field: str
    lower: float
    upper: float
    log: bool = False
    initial: float | None = None


@dataclass(frozen=True)
class StructureVariable:
    """The number at ``key`` (a path into the builder's arguments) within
    ``[lower, upper]``; it must move the mesh only (same cells, same materials)."""

    name: str
    key: str
    lower: float
    upper: float
    log: bool = False
    initial: float | None = None


@dataclass(frozen=True)
class CellField:
    """A density per cell of ``region`` interpolating Young's modulus (a neo-Hookean region)
    from ``e_min`` (rho = 0) to ``e_max`` (rho = 1).

    interpolation : ``"simp"`` (``E_min + rho^p (E_max - E_min)``, ``p = penalty``) or
        ``"ramp"`` (``rho / (1 + q (1 - rho))`` in place of ``rho^p``, ``q = penalty``:
        smooth, a finite slope at 0).
    filter_radius : radius (length) of the cone density filter on cell centroids (0: none).
    initial : the starting density (a number or one per cell).
    """

    name: str
    region: str
    e_min: float
    e_max: float
    interpolation: str = "simp"
    penalty: float = 3.0
    filter_radius: float = 0.0
    initial: Any = 0.5

    def __post_init__(self):
        if self.interpolation not in ("simp", "ramp"):
            raise ConfigError(f"design.variables.{self.name}.interpolation",
                              f"{self.interpolation!r} is not one of 'simp', 'ramp'")
        if not 0.0 < self.e_min < self.e_max:
            raise ConfigError(f"design.variables.{self.name}.between", "needs 0 < E_min < "
                              f"E_max, got {self.e_min:g}, {self.e_max:g}")

    def interpolate(self, rho):
        """Young's modulus of each cell from its (physical) density (JAX or numpy)."""
        if self.interpolation == "simp":
            s = rho ** self.penalty
        else:
            s = rho / (1.0 + self.penalty * (1.0 - rho))
        return self.e_min + s * (self.e_max - self.e_min)


DesignVariable = Union[MaterialVariable, StructureVariable, CellField]


@dataclass(frozen=True)
class TotalVariation:
    """Penalty ``weight * mean over neighbouring cells of sqrt((rho_i - rho_j)^2 + eps^2)``
    on the cell field ``variable`` (its design densities)."""

    variable: str
    weight: float = 1e-3
    epsilon: float = 1e-3


@dataclass(frozen=True)
class VolumeFraction:
    """Constraint ``sum rho_c V_c / sum V_c - maximum <= 0`` on the physical densities of the
    cell field ``variable`` (the volume fraction of the stiff material)."""

    variable: str
    maximum: float


# --------------------------------------------------------------------------- cell topology
def neighbour_pairs(mesh: Mesh, cells: np.ndarray) -> np.ndarray:
    """``(n_pairs, 2)`` positions in ``cells`` of the cells that share a facet."""
    el = mesh.element
    local = np.array(el.facets)
    n_fc = 2 if el.dim == 2 else (3 if el.shape == "simplex" else 4)
    corners = mesh.cells[cells][:, local[:, :n_fc]]  # (n, n_facets, n_fc)
    keys = np.sort(corners.reshape(-1, n_fc), axis=1)
    owner = np.repeat(np.arange(cells.size), local.shape[0])
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(inverse, kind="stable")
    inv_sorted = inverse[order]
    same = np.flatnonzero(inv_sorted[1:] == inv_sorted[:-1])
    return np.stack([owner[order][same], owner[order][same + 1]], axis=1)


def density_filter(mesh: Mesh, cells: np.ndarray, radius: float) -> sp.csr_matrix:
    """The cone filter of ``cells``, sparse ``(n, n)`` (rows sum to 1): weights
    ``max(0, r - |c_i - c_j|)`` over the cell centroids ``c``, normalised by their row sum;
    the identity for ``r <= 0``. (:func:`cone_filter` on the centroids.)"""
    n = cells.size
    if radius <= 0.0:
        return sp.identity(n, format="csr")
    return cone_filter(mesh.cell_centroids()[cells], radius)


def cone_filter(centres: np.ndarray, radius: float) -> sp.csr_matrix:
    """The row-normalised cone filter of the points ``centres`` ``(n, dim)``, as a CSR matrix
    with one entry per pair closer than ``radius``.

    The pairs come from a KD-tree, so building it costs O(n k log n) and holding it O(n k)
    for ``k`` neighbours within the radius: a dense ``n x n`` filter cannot hold a 3D field of
    10^5 cells (80 GB). The distances are recomputed from the coordinates as the dense
    definition does (``|c_i - c_j|``), not taken from the tree, so the weights agree with it
    to rounding (component by component: five times faster than ``np.linalg.norm`` over
    the pairs); the tree is asked for pairs a hair beyond ``radius`` so that no pair the dense
    formula weighs is lost to the tree's own rounding (the extra ones weigh 0)."""
    centres = np.ascontiguousarray(centres, dtype=float)
    n = centres.shape[0]
    pairs = cKDTree(centres).query_pairs(radius * (1.0 + 1e-12), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]  # i < j: each pair once
    d2 = np.zeros(i.size)
    for x in np.ascontiguousarray(centres.T):
        d2 += (x[i] - x[j]) ** 2
    w = np.maximum(0.0, radius - np.sqrt(d2))
    keep = w > 0.0
    upper = sp.csr_matrix((w[keep], (i[keep], j[keep])), shape=(n, n))
    # the two triangles and the diagonal do not overlap, so nothing is summed in assembly
    W = (upper + upper.T + sp.diags(np.full(n, float(radius)))).tocsr()
    W.sort_indices()
    # every row holds its own cell (weight r > 0), so no row sum is zero
    W.data /= np.repeat(np.asarray(W.sum(axis=1)).ravel(), np.diff(W.indptr))
    return W


# --------------------------------------------------------------------------- key paths
_PATH = re.compile(r"(\w+)|\[(\d+)\]|\.(\w+)")


def _path_parts(key: str) -> list[str | int]:
    parts: list[str | int] = []
    pos = 0
    for m in _PATH.finditer(key):
        if m.start() != pos:
            break
        parts.append(int(m.group(2)) if m.group(2) is not None else (m.group(1) or m.group(3)))
        pos = m.end()
    if pos != len(key) or not parts or not isinstance(parts[0], str):
        raise ConfigError("design.variables.parameter", f"{key!r} is not a key path like "
                          "'hinge_width', 'hinges[1][1]' or 'layers[0].thickness'")
    return parts


def get_path(data: Any, key: str) -> Any:
    """The value at ``key`` (``a``, ``a[1][2]``, ``a[0].b``) in nested dicts and lists."""
    cur = data
    for part in _path_parts(key):
        try:
            cur = cur[part]
        except (KeyError, IndexError, TypeError):
            raise ConfigError("design.variables.parameter",
                              f"{key!r}: no {part!r} in the structure's arguments") from None
    return cur


def set_path(data: Any, key: str, value: Any) -> Any:
    """A copy of ``data`` (nested dicts, lists, tuples) with ``value`` at ``key``."""
    parts = _path_parts(key)

    def put(cur, rest):
        if not rest:
            return value
        head = rest[0]
        if isinstance(cur, dict):
            return {**cur, head: put(cur.get(head), rest[1:])}
        if isinstance(cur, (list, tuple)) and isinstance(head, int) and head < len(cur):
            items = list(cur)
            items[head] = put(items[head], rest[1:])
            return items
        raise ConfigError("design.variables.parameter",
                          f"{key!r}: no {head!r} in the structure's arguments")
    return put(data, parts)


# --------------------------------------------------------------------------- scaling
def bounds_in_t(variable) -> tuple[float, float]:
    """(t_lo, t_hi): the bounds on the optimiser's unscaled axis (log on a log scale)."""
    lo, hi = float(variable.lower), float(variable.upper)
    return (np.log(lo), np.log(hi)) if variable.log else (lo, hi)


def to_scaled(variable, value: float) -> float:
    t_lo, t_hi = bounds_in_t(variable)
    t = np.log(value) if variable.log else value
    return float((t - t_lo) / (t_hi - t_lo))


def from_scaled(variable, z, xp=np):
    """The value of a scalar variable at scaled ``z`` (``xp``: numpy or jax.numpy)."""
    t_lo, t_hi = bounds_in_t(variable)
    t = t_lo + z * (t_hi - t_lo)
    return xp.exp(t) if variable.log else t


def scaled_jnp(variable, z):
    return from_scaled(variable, z, jnp)
