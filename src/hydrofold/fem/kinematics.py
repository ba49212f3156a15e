"""Reference-configuration geometry at quadrature points (total Lagrangian).

Shape-function gradients with respect to the reference coordinates are computed once per mesh
and reused for every Newton iteration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .elements import ReferenceElement
from .quadrature import QuadratureRule


@dataclass(frozen=True)
class CellGeometry:
    """Geometry of all cells at the quadrature points.

    Attributes
    ----------
    N : ``(n_qp, n_nodes_per_cell)`` shape-function values.
    dNdX : ``(n_cells, n_qp, n_nodes_per_cell, dim)`` reference gradients.
    dV : ``(n_cells, n_qp)`` quadrature weight times Jacobian determinant (reference volume;
        per unit thickness in plane strain).
    X : ``(n_cells, n_qp, dim)`` reference coordinates of the quadrature points.
    """

    N: np.ndarray
    dNdX: np.ndarray
    dV: np.ndarray
    X: np.ndarray


def cell_geometry(points: np.ndarray, cells: np.ndarray, element: ReferenceElement,
                  rule: QuadratureRule | None = None) -> CellGeometry:
    """Compute :class:`CellGeometry`; raises ``ValueError`` for inverted or degenerate cells."""
    rule = rule or element.default_quadrature
    N = element.shape_functions(rule.points)
    dN = element.shape_gradients(rule.points)  # (n_qp, npe, dim)
    Xe = points[cells]  # (n_cells, npe, dim)
    Jac = np.einsum("cai,qaj->cqij", Xe, dN)  # dX/dxi
    detJ = np.linalg.det(Jac)
    if np.any(detJ <= 0):
        bad = np.unique(np.nonzero(detJ <= 0)[0])
        raise ValueError(f"{bad.size} cells have a non-positive Jacobian (first: cell "
                         f"{bad[0]}); check the node ordering")
    invJ = np.linalg.inv(Jac)
    dNdX = np.einsum("qaj,cqji->cqai", dN, invJ)
    dV = detJ * rule.weights[None, :]
    X = np.einsum("qa,cai->cqi", N, Xe)
    return CellGeometry(N, np.ascontiguousarray(dNdX), dV, X)


def deformation_gradient(u_cells: np.ndarray, dNdX: np.ndarray) -> np.ndarray:
    """F = I + grad u, ``(n_cells, n_qp, dim, dim)`` from nodal ``u_cells``
    ``(n_cells, npe, dim)``."""
    dim = dNdX.shape[-1]
    return np.eye(dim) + np.einsum("cai,cqaj->cqij", u_cells, dNdX)
