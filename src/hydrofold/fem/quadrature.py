"""Quadrature rules on the reference cells.

Reference cells: interval [-1, 1]; quadrilateral [-1, 1]^2; hexahedron [-1, 1]^3; triangle and
tetrahedron are the unit simplices with a vertex at the origin. Tensor-product Gauss-Legendre
rules with ``n`` points per direction integrate polynomials of degree ``2n - 1`` in each
variable exactly. Simplex rules: the classical symmetric rules for degree 1 and 2, and collapsed
(Duffy) Gauss products for higher degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class QuadratureRule:
    """Points ``(n_qp, dim)`` and weights ``(n_qp,)`` on a reference cell; ``degree`` is the
    highest total polynomial degree integrated exactly."""

    points: np.ndarray
    weights: np.ndarray
    degree: int

    @property
    def n_qp(self) -> int:
        return int(self.weights.shape[0])


def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n``-point Gauss-Legendre rule on [-1, 1]."""
    if n < 1:
        raise ValueError(f"number of Gauss points must be >= 1, got {n}")
    x, w = np.polynomial.legendre.leggauss(n)
    return x, w


def tensor_rule(n: int, dim: int) -> QuadratureRule:
    """Tensor-product Gauss rule with ``n`` points per direction on [-1, 1]^dim."""
    x, w = gauss_legendre(n)
    grids = np.meshgrid(*([x] * dim), indexing="ij")
    wgrids = np.meshgrid(*([w] * dim), indexing="ij")
    points = np.stack([g.ravel() for g in grids], axis=1)
    weights = np.prod(np.stack([g.ravel() for g in wgrids], axis=1), axis=1)
    return QuadratureRule(points, weights, 2 * n - 1)


def _collapsed_simplex_rule(degree: int, dim: int) -> QuadratureRule:
    # Duffy map of [0, 1]^dim onto the unit simplex; the Jacobian adds (dim - 1) to the degree
    n = (degree + dim - 1) // 2 + 1
    x, w = gauss_legendre(n)
    x = 0.5 * (x + 1.0)
    w = 0.5 * w
    if dim == 2:
        u, v = np.meshgrid(x, x, indexing="ij")
        wu, wv = np.meshgrid(w, w, indexing="ij")
        pts = np.stack([u.ravel(), (v * (1 - u)).ravel()], axis=1)
        wts = (wu * wv * (1 - u)).ravel()
    else:
        u, v, s = np.meshgrid(x, x, x, indexing="ij")
        wu, wv, ws = np.meshgrid(w, w, w, indexing="ij")
        pts = np.stack(
            [u.ravel(), (v * (1 - u)).ravel(), (s * (1 - u) * (1 - v)).ravel()], axis=1
        )
        wts = (wu * wv * ws * (1 - u) ** 2 * (1 - v)).ravel()
    return QuadratureRule(pts, wts, degree)


def simplex_rule(degree: int, dim: int) -> QuadratureRule:
    """A rule on the unit triangle (dim 2) or tetrahedron (dim 3) exact to ``degree``."""
    if dim == 2:
        if degree <= 1:
            return QuadratureRule(np.array([[1 / 3, 1 / 3]]), np.array([0.5]), 1)
        if degree == 2:
            pts = np.array([[1 / 6, 1 / 6], [2 / 3, 1 / 6], [1 / 6, 2 / 3]])
            return QuadratureRule(pts, np.full(3, 1 / 6), 2)
    elif dim == 3:
        if degree <= 1:
            return QuadratureRule(np.array([[0.25, 0.25, 0.25]]), np.array([1 / 6]), 1)
        if degree == 2:
            a, b = 0.5854101966249685, 0.1381966011250105
            pts = np.array([[b, b, b], [a, b, b], [b, a, b], [b, b, a]])
            return QuadratureRule(pts, np.full(4, 1 / 24), 2)
    else:
        raise ValueError(f"simplex rules exist for dim 2 and 3, got {dim}")
    return _collapsed_simplex_rule(degree, dim)
