"""Reference finite elements: shape functions, node layouts, facets and quadrature.

Node orderings follow meshio/VTK (and hence XDMF and ParaView). Shape functions are built
from a monomial basis by inverting the Vandermonde matrix at the nodes, so the Kronecker-delta
property holds to round-off for every element.

Element        reference cell      nodes  default rule
quad4          [-1, 1]^2           4      2x2 Gauss
quad8          [-1, 1]^2           8      3x3 Gauss   (serendipity)
quad9          [-1, 1]^2           9      3x3 Gauss   (Lagrange)
triangle       unit triangle       3      1 point
triangle6      unit triangle       6      3 points (degree 2)
hexahedron     [-1, 1]^3           8      2x2x2 Gauss
hexahedron20   [-1, 1]^3           20     3x3x3 Gauss (serendipity)
hexahedron27   [-1, 1]^3           27     3x3x3 Gauss (Lagrange)
tetra          unit tetrahedron    4      1 point
tetra10        unit tetrahedron    10     4 points (degree 2)
line, line3    [-1, 1]             2, 3   (facets of 2D cells)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from itertools import product

import numpy as np

from .quadrature import QuadratureRule, simplex_rule, tensor_rule


@dataclass(frozen=True)
class ReferenceElement:
    """A reference element.

    Attributes
    ----------
    name : meshio cell type name.
    dim : reference dimension.
    nodes : ``(n_nodes, dim)`` reference coordinates.
    exponents : ``(n_nodes, dim)`` monomial exponents spanning the shape-function space.
    degree : polynomial degree (1 linear, 2 quadratic).
    shape : "simplex" or "cube".
    facets : local node indices of each facet, outward oriented, corners first.
    facet_type : element name of the facets ("" for 1D elements).
    n_corners : number of vertex nodes.
    default_quadrature : rule used for stiffness integration.
    """

    name: str
    dim: int
    nodes: np.ndarray
    exponents: np.ndarray
    degree: int
    shape: str
    facets: tuple[tuple[int, ...], ...]
    facet_type: str
    n_corners: int
    default_quadrature: QuadratureRule
    _coeffs: np.ndarray = field(repr=False, default=None)  # type: ignore[assignment]

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    def _monomials(self, xi: np.ndarray) -> np.ndarray:
        xi = np.atleast_2d(xi)
        return np.prod(xi[:, None, :] ** self.exponents[None, :, :], axis=2)

    def shape_functions(self, xi: np.ndarray) -> np.ndarray:
        """Values ``(n_points, n_nodes)`` at reference points ``xi`` ``(n_points, dim)``."""
        return self._monomials(xi) @ self._coeffs

    def shape_gradients(self, xi: np.ndarray) -> np.ndarray:
        """Reference gradients ``(n_points, n_nodes, dim)`` at ``xi`` ``(n_points, dim)``."""
        xi = np.atleast_2d(xi)
        out = np.empty((xi.shape[0], self.n_nodes, self.dim))
        for d in range(self.dim):
            e = self.exponents.copy()
            coef = e[:, d].astype(float)
            e[:, d] = np.maximum(e[:, d] - 1, 0)
            mono = coef[None, :] * np.prod(xi[:, None, :] ** e[None, :, :], axis=2)
            out[:, :, d] = mono @ self._coeffs
        return out


def _make(name, dim, nodes, exponents, degree, shape, facets, facet_type, n_corners, rule):
    nodes = np.asarray(nodes, dtype=float).reshape(-1, dim)
    exponents = np.asarray(exponents, dtype=int).reshape(-1, dim)
    el = ReferenceElement(name, dim, nodes, exponents, degree, shape, tuple(map(tuple, facets)),
                          facet_type, n_corners, rule)
    vander = el._monomials(nodes)  # (n_nodes, n_monomials)
    object.__setattr__(el, "_coeffs", np.linalg.inv(vander))
    return el


def _tensor_exponents(dim: int, p: int) -> list[tuple[int, ...]]:
    return [tuple(reversed(t)) for t in product(range(p + 1), repeat=dim)]


def _serendipity_exponents(dim: int) -> list[tuple[int, ...]]:
    # degree-2 serendipity: tensor-quadratic monomials with at most one exponent equal to 2,
    # and with at most one further variable present in 2D (no x^2 y^2) and 3D
    return [e for e in _tensor_exponents(dim, 2) if sum(1 for a in e if a == 2) <= 1]


def _simplex_exponents(dim: int, p: int) -> list[tuple[int, ...]]:
    return [e for e in _tensor_exponents(dim, p) if sum(e) <= p]


_Q4 = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
_Q8_MID = [(0, -1), (1, 0), (0, 1), (-1, 0)]
_H8 = [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1),
       (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]
_H_EDGES = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4),
            (0, 4), (1, 5), (2, 6), (3, 7)]
_H_FACE_CENTRES = [(-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)]
# outward faces as corner loops; mid-edge and centre nodes follow
_H_FACES = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (0, 4, 7, 3), (1, 2, 6, 5)]
_H_FACE_CENTRE_NODE = {(0, 3, 2, 1): 24, (4, 5, 6, 7): 25, (0, 1, 5, 4): 22,
                       (2, 3, 7, 6): 23, (0, 4, 7, 3): 20, (1, 2, 6, 5): 21}
_T4 = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
_T_EDGES = [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]
_T_FACES = [(0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)]


def _edge_node(edges, a, b, offset):
    for k, (i, j) in enumerate(edges):
        if (i, j) == (a, b) or (j, i) == (a, b):
            return offset + k
    raise KeyError((a, b))


def _quadratic_faces(faces, edges, with_centre):
    out = []
    for f in faces:
        n = len(f)
        mids = [_edge_node(edges, f[i], f[(i + 1) % n], len(_H8) if n == 4 else 4)
                for i in range(n)]
        nodes = list(f) + mids
        if with_centre:
            nodes.append(_H_FACE_CENTRE_NODE[f])
        out.append(tuple(nodes))
    return out


@lru_cache(maxsize=None)
def get_element(name: str) -> ReferenceElement:
    """The reference element of meshio cell type ``name``."""
    if name == "line":
        return _make(name, 1, [-1, 1], [0, 1], 1, "cube", [(0,), (1,)], "", 2, tensor_rule(2, 1))
    if name == "line3":
        return _make(name, 1, [-1, 1, 0], [0, 1, 2], 2, "cube", [(0,), (1,)], "", 2,
                     tensor_rule(3, 1))
    if name == "quad":
        return _make(name, 2, _Q4, _tensor_exponents(2, 1), 1, "cube",
                     [(0, 1), (1, 2), (2, 3), (3, 0)], "line", 4, tensor_rule(2, 2))
    if name in ("quad8", "quad9"):
        nodes = _Q4 + _Q8_MID + ([(0, 0)] if name == "quad9" else [])
        exps = _tensor_exponents(2, 2) if name == "quad9" else _serendipity_exponents(2)
        facets = [(0, 1, 4), (1, 2, 5), (2, 3, 6), (3, 0, 7)]
        return _make(name, 2, nodes, exps, 2, "cube", facets, "line3", 4, tensor_rule(3, 2))
    if name == "triangle":
        return _make(name, 2, [(0, 0), (1, 0), (0, 1)], _simplex_exponents(2, 1), 1, "simplex",
                     [(0, 1), (1, 2), (2, 0)], "line", 3, simplex_rule(1, 2))
    if name == "triangle6":
        nodes = [(0, 0), (1, 0), (0, 1), (0.5, 0), (0.5, 0.5), (0, 0.5)]
        return _make(name, 2, nodes, _simplex_exponents(2, 2), 2, "simplex",
                     [(0, 1, 3), (1, 2, 4), (2, 0, 5)], "line3", 3, simplex_rule(2, 2))
    if name == "hexahedron":
        return _make(name, 3, _H8, _tensor_exponents(3, 1), 1, "cube", _H_FACES, "quad", 8,
                     tensor_rule(2, 3))
    if name in ("hexahedron20", "hexahedron27"):
        mids = [tuple((np.array(_H8[a]) + np.array(_H8[b])) / 2) for a, b in _H_EDGES]
        nodes = _H8 + mids
        if name == "hexahedron27":
            nodes = nodes + _H_FACE_CENTRES + [(0, 0, 0)]
            exps, ftype = _tensor_exponents(3, 2), "quad9"
        else:
            exps, ftype = _serendipity_exponents(3), "quad8"
        faces = _quadratic_faces(_H_FACES, _H_EDGES, name == "hexahedron27")
        return _make(name, 3, nodes, exps, 2, "cube", faces, ftype, 8, tensor_rule(3, 3))
    if name == "tetra":
        return _make(name, 3, _T4, _simplex_exponents(3, 1), 1, "simplex", _T_FACES,
                     "triangle", 4, simplex_rule(1, 3))
    if name == "tetra10":
        mids = [tuple((np.array(_T4[a]) + np.array(_T4[b])) / 2) for a, b in _T_EDGES]
        faces = []
        for f in _T_FACES:
            faces.append(tuple(list(f) + [_edge_node(_T_EDGES, f[i], f[(i + 1) % 3], 4)
                                          for i in range(3)]))
        return _make(name, 3, _T4 + mids, _simplex_exponents(3, 2), 2, "simplex", faces,
                     "triangle6", 4, simplex_rule(2, 3))
    raise KeyError(f"unknown element type {name!r}; known: {', '.join(ELEMENT_TYPES)}")


ELEMENT_TYPES = ("quad", "quad8", "quad9", "triangle", "triangle6", "hexahedron",
                 "hexahedron20", "hexahedron27", "tetra", "tetra10")

#: linear element of the same shape (for plotting and contact surfaces)
LINEAR_OF = {"quad": "quad", "quad8": "quad", "quad9": "quad", "triangle": "triangle",
             "triangle6": "triangle", "hexahedron": "hexahedron", "hexahedron20": "hexahedron",
             "hexahedron27": "hexahedron", "tetra": "tetra", "tetra10": "tetra",
             "line": "line", "line3": "line"}

#: the quadratic element that a linear one is refined into by the structured generators
QUADRATIC_OF = {"quad": "quad9", "triangle": "triangle6", "hexahedron": "hexahedron27",
                "tetra": "tetra10"}


def facet_linear_pieces(facet_type: str) -> list[tuple[int, ...]]:
    """Split a (possibly quadratic) facet into linear segments or triangles through its nodes.

    Used for contact surfaces and for drawing. Indices are local to the facet node list.
    """
    if facet_type == "line":
        return [(0, 1)]
    if facet_type == "line3":
        return [(0, 2), (2, 1)]
    if facet_type == "triangle":
        return [(0, 1, 2)]
    if facet_type == "triangle6":
        return [(0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5)]
    if facet_type == "quad":
        return [(0, 1, 2), (0, 2, 3)]
    if facet_type == "quad8":
        return [(0, 4, 7), (4, 1, 5), (5, 2, 6), (6, 3, 7), (4, 5, 7), (5, 6, 7)]
    if facet_type == "quad9":
        return [(0, 4, 8), (0, 8, 7), (4, 1, 5), (4, 5, 8), (8, 5, 2), (8, 2, 6),
                (7, 8, 6), (7, 6, 3)]
    raise KeyError(facet_type)
