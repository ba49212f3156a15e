"""Sensitivities of the residual to a model's parameters and reference coordinates, for the
adjoint (:mod:`hydrofold.solvers.adjoint`).

For a fixed state ``u`` and a fixed vector ``lambda`` (the adjoint, zero at the prescribed
dofs), the work of the residual ``lambda . R(u)`` is a sum over cells and quadrature points::

    lambda . R_elastic = sum_cells sum_q  P(F, theta_c) : Grad(lambda)  w_q det(dX/dxi)
    lambda . R_gravity = -s sum_cells sum_q  rho_c (N lambda) . g  w_q det(dX/dxi)

with ``F = I + Grad u``, ``Grad = d/dX`` through the reference coordinates ``X`` of the cell's
nodes, ``theta_c`` the material parameters of cell ``c`` and ``s`` the load factor.
:class:`ResidualSensitivity` differentiates these cell sums by JAX: with respect to the
parameters (``d2W/dF dtheta`` contracted with ``Grad lambda``: what a material design needs)
and with respect to ``X`` (through ``dN/dX`` and the Jacobian: what a design that moves the
mesh needs). Nothing is differentiated by hand; the element residual is written once more here,
in JAX, only for these derivatives (the forward residual comes from the numba kernels of
:mod:`hydrofold.assembly.cpu`, and ``tests/test_adjoint.py`` checks that the two agree).

Selective reduced integration is followed as the elastic energy does it: a material with a
volumetric split contributes its shear part at the full rule and its volumetric part at the
reduced one.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np

from .._jax import jax, jnp
from ..materials.base import Material, broadcast_parameters
from ..model import Model
from .elastic import padded_size, reduced_rule
from .qp import embed


def det_inverse(A):
    """(det A, A^-1) of a stack of 2x2 or 3x3 matrices ``(..., d, d)`` in closed form (the
    adjugate): a much smaller graph to compile than LU, and exact for these sizes."""
    if A.shape[-1] == 2:
        a, b, c, d = A[..., 0, 0], A[..., 0, 1], A[..., 1, 0], A[..., 1, 1]
        det = a * d - b * c
        adj = jnp.stack([jnp.stack([d, -b], -1), jnp.stack([-c, a], -1)], -2)
        return det, adj / det[..., None, None]
    cof = jnp.stack([jnp.cross(A[..., 1, :], A[..., 2, :]),
                     jnp.cross(A[..., 2, :], A[..., 0, :]),
                     jnp.cross(A[..., 0, :], A[..., 1, :])], -2)  # rows: cofactors
    det = jnp.sum(A[..., 0, :] * cof[..., 0, :], -1)
    return det, jnp.swapaxes(cof, -1, -2) / det[..., None, None]


@lru_cache(maxsize=None)
def _cell_work(energy: Callable, dim: int) -> Callable:
    """``work(Xe, ue, le, T, p, dN, w)``: ``lambda . r_e`` of one cell, i.e.
    ``sum_q P(F, p) : Grad(lambda) w_q det(dX/dxi)``, from its reference coordinates ``Xe``,
    displacements ``ue`` and adjoint ``le`` ``(n_nodes_per_cell, dim)``, its parameters ``p``
    (a dict of scalars) and the rule's reference gradients ``dN`` and weights ``w``."""

    def density(Fd, T, p):
        return energy(embed(Fd, dim), T, p)

    stress_at_points = jax.vmap(jax.grad(density), in_axes=(0, None, None))

    def work(Xe, ue, le, T, p, dN, w):
        jac = jnp.einsum("ai,qaj->qij", Xe, dN)
        det, inv = det_inverse(jac)
        dNdX = jnp.einsum("qaj,qji->qai", dN, inv)
        F = jnp.eye(dim) + jnp.einsum("ai,qaj->qij", ue, dNdX)
        grad_lambda = jnp.einsum("ai,qaj->qij", le, dNdX)
        P = stress_at_points(F, T, p)
        return jnp.sum(w * det * jnp.sum(P * grad_lambda, axis=(1, 2)))

    return work


_OVER_CELLS = (0, 0, 0, None, 0, None, None)


@lru_cache(maxsize=None)
def _elastic_kernel(energy: Callable, dim: int, argnum: int):
    """Per cell, the gradient of ``lambda . r_e`` with respect to argument ``argnum`` of the
    cell work: 0 the cell's reference coordinates ``(n_nodes_per_cell, dim)``, 4 its
    parameters (a dict of scalars); vmapped over cells and jitted (compiled once per energy,
    dimension and shapes)."""
    grad = jax.grad(_cell_work(energy, dim), argnums=argnum)
    return jax.jit(jax.vmap(grad, in_axes=_OVER_CELLS))


@lru_cache(maxsize=None)
def _work_value(energy: Callable, dim: int):
    """The sum of ``lambda . r_e`` over the cells given (jitted)."""
    per_cell = jax.vmap(_cell_work(energy, dim), in_axes=_OVER_CELLS)
    return jax.jit(lambda *args: jnp.sum(per_cell(*args)))


def _gravity_work(Xe, le, rho, acceleration, N, dN, w):
    """-rho sum_q w_q det(dX/dxi) (N lambda) . g of one cell (times the load factor outside)."""
    det, _ = det_inverse(jnp.einsum("ai,qaj->qij", Xe, dN))
    return -rho * jnp.sum(w * det * (N @ (le @ acceleration)))


_gravity_kernel = jax.jit(jax.vmap(jax.grad(_gravity_work),
                                   in_axes=(0, 0, 0, None, None, None, None)))


@dataclass(frozen=True)
class _Part:
    """One energy of one region at one quadrature rule."""

    energy: Callable
    dN: np.ndarray  # (n_qp, n_nodes_per_cell, dim) reference-element gradients
    weights: np.ndarray  # (n_qp,)


@dataclass(frozen=True)
class _Region:
    name: str
    material: Material
    cells: np.ndarray  # (n_cells_region,) global cell indices, ascending
    parts: tuple[_Part, ...]


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    """``a`` padded along its first axis to ``n`` rows by repeating its first row."""
    if a.shape[0] == n:
        return a
    return np.concatenate([a, np.repeat(a[:1], n - a.shape[0], axis=0)])


class ResidualSensitivity:
    """The derivatives of ``lambda . R(u)`` (elastic energy and gravity of ``model``) with
    respect to the material parameters of every cell and to the reference coordinates.

    Methods take the full displacement ``u`` and adjoint ``lam`` ``(n_dofs,)`` (node-major),
    the temperature ``T`` (K) and, for gravity, the load factor.
    """

    def __init__(self, model: Model):
        self.model = model
        mesh = model.mesh
        self.mesh = mesh
        self.dim = mesh.dim
        element = mesh.element
        full = element.default_quadrature
        reduced = reduced_rule(element) if model.volumetric_integration == "reduced" else None
        owner = model.material_of_cell()
        regions = []
        for i, (name, material) in enumerate(model.materials.items()):
            split = material.volumetric_split() if reduced is not None else None
            rules = ([(split[0], full), (split[1], reduced)] if split is not None
                     else [(material.energy_fn(), full)])
            parts = tuple(_Part(energy, element.shape_gradients(rule.points),
                                np.asarray(rule.weights, float)) for energy, rule in rules)
            regions.append(_Region(name, material, np.flatnonzero(owner == i), parts))
        self.regions: tuple[_Region, ...] = tuple(regions)
        self._N_full = element.shape_functions(full.points)
        self._dN_full = element.shape_gradients(full.points)
        self._w_full = np.asarray(full.weights, float)
        self._density = None
        if model.gravity is not None:
            rho = np.zeros(mesh.n_cells)
            for region in self.regions:
                rho[region.cells] = (model.gravity.density or {}).get(region.name,
                                                                      region.material.density)
            self._density = rho

    def _cell_arrays(self, cells: np.ndarray, u: np.ndarray, lam: np.ndarray):
        """(X, u, lambda) per cell ``(n_padded, n_nodes_per_cell, dim)``, padded to the bucket
        size with copies of the first cell whose lambda is zero (they contribute nothing)."""
        dim = self.dim
        conn = self.mesh.cells[cells]
        n_pad = padded_size(cells.size)
        Xe = _pad(self.mesh.points[conn], n_pad)
        ue = _pad(u.reshape(-1, dim)[conn], n_pad)
        le = np.zeros_like(ue)
        le[:cells.size] = lam.reshape(-1, dim)[conn]
        return Xe, ue, le, n_pad

    def parameters(self, u: np.ndarray, T: float, lam: np.ndarray
                   ) -> dict[str, dict[str, np.ndarray]]:
        """``{region: {parameter: (n_cells_region,)}}``: ``d(lambda . R)/d theta_c`` for every
        parameter of every cell (in the order of the region's cells, the order of per-cell
        parameter values)."""
        out: dict[str, dict[str, np.ndarray]] = {}
        for region in self.regions:
            n = region.cells.size
            Xe, ue, le, n_pad = self._cell_arrays(region.cells, u, lam)
            params = {k: jnp.asarray(_pad(v, n_pad)) for k, v in
                      broadcast_parameters(region.material, n).items()}
            total = {k: np.zeros(n) for k in params}
            for part in region.parts:
                dp = _elastic_kernel(part.energy, self.dim, 4)(Xe, ue, le, float(T), params,
                                                               part.dN, part.weights)
                for k in total:
                    total[k] += np.asarray(dp[k])[:n]
            out[region.name] = total
        return out

    def zero_parameters(self) -> dict[str, dict[str, np.ndarray]]:
        """Zeros shaped like :meth:`parameters`."""
        return {region.name: {k: np.zeros(region.cells.size) for k in
                              region.material.parameters()} for region in self.regions}

    def elastic_coordinates(self, u: np.ndarray, T: float, lam: np.ndarray) -> np.ndarray:
        """``d(lambda . R_elastic)/dX`` ``(n_nodes, dim)``."""
        dim = self.dim
        out = np.zeros((self.mesh.n_nodes, dim))
        for region in self.regions:
            n = region.cells.size
            conn = self.mesh.cells[region.cells]
            Xe, ue, le, n_pad = self._cell_arrays(region.cells, u, lam)
            params = {k: jnp.asarray(_pad(v, n_pad)) for k, v in
                      broadcast_parameters(region.material, n).items()}
            for part in region.parts:
                dX = _elastic_kernel(part.energy, dim, 0)(Xe, ue, le, float(T), params,
                                                          part.dN, part.weights)
                np.add.at(out, conn, np.asarray(dX)[:n])
        return out

    def gravity_coordinates(self, lam: np.ndarray, load_factor: float = 1.0) -> np.ndarray:
        """``d(lambda . R_gravity)/dX`` ``(n_nodes, dim)`` (zero without gravity)."""
        out = np.zeros((self.mesh.n_nodes, self.dim))
        if self._density is None or load_factor == 0.0:
            return out
        acc = np.asarray(self.model.gravity.acceleration, float)
        zero = np.zeros(lam.shape)
        for region in self.regions:
            n = region.cells.size
            Xe, _, le, n_pad = self._cell_arrays(region.cells, zero, lam)
            rho = _pad(self._density[region.cells], n_pad)
            dX = _gravity_kernel(Xe, le, rho, acc, self._N_full, self._dN_full, self._w_full)
            np.add.at(out, self.mesh.cells[region.cells], load_factor * np.asarray(dX)[:n])
        return out

    def residual_work(self, u: np.ndarray, T: float, lam: np.ndarray) -> float:
        """``lambda . R_elastic(u)`` by the JAX cell sums above (a check of them against the
        numba residual)."""
        total = 0.0
        for region in self.regions:
            n = region.cells.size
            Xe, ue, le, n_pad = self._cell_arrays(region.cells, u, lam)
            params = {k: jnp.asarray(_pad(v, n_pad)) for k, v in
                      broadcast_parameters(region.material, n).items()}
            for part in region.parts:
                total += float(_work_value(part.energy, self.dim)(
                    Xe, ue, le, float(T), params, part.dN, part.weights))
        return total
