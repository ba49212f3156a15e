"""Derived fields per cell for output: volume ratio, Cauchy stress, von Mises, swelling.

Everything is computed from a :class:`~hydrofold.model.Model` and a full displacement vector at
the quadrature points and then averaged over each cell:

- ``volume_ratio`` J = det F: the current volume over the reference volume. Averaged with the
  reference volume weights, so the cell value is exactly (deformed cell volume) / (reference
  cell volume). Plane strain: F33 = 1.
- ``cauchy_stress`` sigma = P F^T / J (units kT/v), ``(n_cells, 9)`` row-major (sigma_11,
  sigma_12, sigma_13, sigma_21, ...), ParaView's "Tensor". P is the first Piola-Kirchhoff
  stress of the *3x3* energy, ``jax.grad`` of the material's ``W(F, T, params)`` with respect
  to the full 3x3 F, so that the out-of-plane stress sigma_33 of plane strain is right (the
  assembly differentiates the in-plane block only). Averaged over the *deformed* cell
  (weights J dV): the cell value is the mean Cauchy stress over the cell's current volume.
- ``von_mises`` sqrt(3/2 s:s), s the deviator of sigma, evaluated per quadrature point and
  then averaged (reference weights): averaging the tensor first would cancel the tension and
  compression across a cell in bending.
- ``swelling_ratio`` lambda0^3 * volume_ratio: the current volume over the dry polymer volume,
  for cells of the PNIPAM gel (:class:`~hydrofold.materials.gel.PNIPAMGel`, whose reference
  is swollen by ``lambda0`` from dry); ``NaN`` for other cells.
- ``polymer_fraction`` phi = 1 / swelling_ratio: the polymer volume fraction averaged over
  the current cell volume (the mean of 1/(lambda0^3 J) with weights J dV is exactly that);
  ``NaN`` for passive cells.

Inadmissible states (J <= 0 somewhere in a cell) give ``NaN`` in that cell's stresses.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable

import numpy as np

from .._jax import jax, jnp
from ..fem.kinematics import CellGeometry, cell_geometry, deformation_gradient
from ..materials.base import broadcast_parameters
from ..materials.gel import PNIPAMGel
from ..model import Model
from .field_names import FIELD_NAMES, FIELD_UNITS, KINETIC_FIELDS, SCALAR_FIELDS

__all__ = ["FIELD_NAMES", "FIELD_UNITS", "KINETIC_FIELDS", "SCALAR_FIELDS", "cauchy_stress_fn",
           "cell_fields", "von_mises"]


def von_mises(sigma: np.ndarray) -> np.ndarray:
    """Von Mises equivalent stress of Cauchy stresses ``(..., 3, 3)`` -> ``(...)``:
    sqrt(3/2 s:s) with s = sigma - tr(sigma)/3 I (sqrt(3) tau for pure shear tau)."""
    sigma = np.asarray(sigma, dtype=float)
    sym = 0.5 * (sigma + np.swapaxes(sigma, -1, -2))
    dev = sym - np.trace(sym, axis1=-2, axis2=-1)[..., None, None] / 3.0 * np.eye(3)
    return np.sqrt(1.5 * np.sum(dev * dev, axis=(-2, -1)))


def _embed3(F: np.ndarray) -> np.ndarray:
    """``(..., dim, dim)`` in-plane gradients -> ``(..., 3, 3)`` with F33 = 1 (plane strain)."""
    dim = F.shape[-1]
    if dim == 3:
        return F
    out = np.zeros(F.shape[:-2] + (3, 3))
    out[..., :dim, :dim] = F
    out[..., 2, 2] = 1.0
    return out


@lru_cache(maxsize=None)
def cauchy_stress_fn(energy: Callable) -> Callable:
    """Jitted ``(F (n_cells, n_qp, 3, 3), T, params {name: (n_cells,)}) -> (J, sigma)`` with
    ``J`` ``(n_cells, n_qp)`` and Cauchy ``sigma`` ``(n_cells, n_qp, 3, 3)`` of the energy
    density ``energy(F 3x3, T, params) -> scalar``; ``sigma`` is NaN where J <= 0."""
    first_piola = jax.grad(energy)

    def at_point(F, T, p):
        J = jnp.linalg.det(F)
        P = first_piola(F, T, p)
        sigma = jnp.where(J > 0.0, P @ F.T / jnp.where(J > 0.0, J, 1.0), jnp.nan)
        return J, sigma

    per_qp = jax.vmap(at_point, in_axes=(0, None, None))
    return jax.jit(jax.vmap(per_qp, in_axes=(0, None, 0)))


def cell_fields(model: Model, u_full: np.ndarray, T: float,
                geometry: CellGeometry | None = None) -> dict[str, np.ndarray]:
    """Derived fields per cell (see the module docstring).

    Parameters
    ----------
    model : the model.
    u_full : displacement, ``(n_nodes * dim,)`` node-major or ``(n_nodes, dim)``.
    T : temperature (K).
    geometry : the model's cell geometry at its default quadrature (computed if not given;
        :attr:`hydrofold.assembly.ElasticEnergy.geometry` has it).

    Returns
    -------
    dict with ``volume_ratio`` ``(n_cells,)``, ``cauchy_stress`` ``(n_cells, 9)`` (kT/v,
    row-major 3x3), ``von_mises`` ``(n_cells,)`` (kT/v), ``swelling_ratio`` and
    ``polymer_fraction`` ``(n_cells,)`` (NaN outside gel cells).
    """
    mesh = model.mesh
    dim = mesh.dim
    u = np.asarray(u_full, dtype=float).reshape(mesh.n_nodes, dim)
    geo = geometry or cell_geometry(mesh.points, mesh.cells, mesh.element)
    n_cells = mesh.n_cells
    out = {"volume_ratio": np.full(n_cells, np.nan),
           "cauchy_stress": np.full((n_cells, 9), np.nan),
           "von_mises": np.full(n_cells, np.nan),
           "swelling_ratio": np.full(n_cells, np.nan),
           "polymer_fraction": np.full(n_cells, np.nan)}
    owner = model.material_of_cell()
    for i, material in enumerate(model.materials.values()):
        cells = np.flatnonzero(owner == i)
        if cells.size == 0:
            continue
        params = {k: jnp.asarray(v) for k, v in
                  broadcast_parameters(material, cells.size).items()}
        F = _embed3(deformation_gradient(u[mesh.cells[cells]], geo.dNdX[cells]))
        J, sigma = cauchy_stress_fn(material.energy_fn())(jnp.asarray(F), float(T), params)
        J = np.asarray(J)
        sigma = np.asarray(sigma)
        dV = geo.dV[cells]  # (n, n_qp)
        volume = dV.sum(axis=1)
        ratio = np.sum(J * dV, axis=1) / volume
        out["volume_ratio"][cells] = ratio
        current = J * dV
        out["cauchy_stress"][cells] = (np.einsum("cq,cqij->cij", current, sigma)
                                       / current.sum(axis=1)[:, None, None]).reshape(-1, 9)
        out["von_mises"][cells] = np.sum(von_mises(sigma) * dV, axis=1) / volume
        if isinstance(material, PNIPAMGel):
            swelling = float(material.lambda0) ** 3 * ratio
            out["swelling_ratio"][cells] = swelling
            out["polymer_fraction"][cells] = 1.0 / swelling
    return out
