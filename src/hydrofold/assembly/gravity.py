"""Dead loads as energy terms: the potential of fixed nodal forces, gravity among them.

    E(u) = -s f . u

with ``s`` the load factor (1 in temperature continuation) and ``f`` ``(n_dofs,)`` the nodal
forces; for gravity ``f_a = sum_cells sum_q N_a rho g dV``, with ``rho`` each material's
``density`` (or the model's per-region override) and ``g`` the model's acceleration. The
potential is linear in ``u``: its Hessian is zero.
"""

from __future__ import annotations

import numpy as np

from ..fem.kinematics import CellGeometry, cell_geometry
from ..model import LoadState, Model


def nodal_body_force(model: Model, geometry: CellGeometry | None = None) -> np.ndarray:
    """The consistent nodal force ``f`` ``(n_dofs,)`` of the model's gravity at load factor
    1 (zeros without gravity)."""
    mesh = model.mesh
    dim = mesh.dim
    f = np.zeros(mesh.n_nodes * dim)
    g = model.gravity
    if g is None:
        return f
    geo = geometry or cell_geometry(mesh.points, mesh.cells, mesh.element)
    dens = np.zeros(mesh.n_cells)
    owner = model.material_of_cell()
    for i, (region, mat) in enumerate(model.materials.items()):
        dens[owner == i] = (g.density or {}).get(region, mat.density)
    nodal = np.einsum("qa,cq,c->ca", geo.N, geo.dV, dens)  # (n_cells, npe)
    acc = np.asarray(g.acceleration, dtype=float)
    cell_dofs = (mesh.cells[:, :, None] * dim + np.arange(dim)).reshape(mesh.n_cells, -1)
    for k in range(dim):
        f += np.bincount(cell_dofs[:, k::dim].ravel(), (nodal * acc[k]).ravel(),
                         minlength=f.size)
    return f


class ExternalForce:
    """The energy term ``-s f . u`` of fixed nodal forces ``force`` ``(n_dofs,)``
    (node-major), named ``name``."""

    def __init__(self, force: np.ndarray, name: str = "external"):
        self.force = np.asarray(force, dtype=float)
        self.name = name

    def value(self, u: np.ndarray, load: LoadState) -> float:
        return -load.load_factor * float(self.force @ u)

    def gradient(self, u: np.ndarray, load: LoadState) -> np.ndarray:
        return -load.load_factor * self.force

    def hessian(self, u: np.ndarray, load: LoadState, projected: bool = False,
                storage: str = "upper") -> None:
        """None: the potential is linear."""
        return None

    def max_step(self, u: np.ndarray, du: np.ndarray) -> float:
        return 1.0

    def begin_solve(self, u: np.ndarray, load: LoadState, force) -> None:
        """Nothing to adapt between solves."""

    def smooth(self, u: np.ndarray) -> bool:
        """True: the potential is linear."""
        return True


class GravityPotential(ExternalForce):
    """The energy term ``"gravity"`` of the model's body force (see the module docstring)."""

    def __init__(self, model: Model, geometry: CellGeometry | None = None):
        super().__init__(nodal_body_force(model, geometry), "gravity")
