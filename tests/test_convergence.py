"""Convergence order on a manufactured finite-strain solution (plane strain neo-Hookean).

u*(X) = a sin(pi x) sin(pi y) (1, 1/2) vanishes on the boundary of the unit square; the body
force b = -Div P(I + grad u*) is computed by JAX at the quadrature points, so the discrete
solution converges to u* with slopes p + 1 in L2 and p in H1 (p: element degree).
"""

import numpy as np
import pytest

from conftest import neo_hookean_W
from hydrofold._jax import jax, jnp
from hydrofold.assembly import ElasticEnergy, ExternalForce
from hydrofold.model import LoadState
from hydrofold.solvers import TotalPotential
from hydrofold.fem.kinematics import cell_geometry
from hydrofold.fem.quadrature import simplex_rule, tensor_rule
from hydrofold.materials import UserMaterial
from hydrofold.mesh import rectangle
from hydrofold.model import Clamp, Model
from hydrofold.solvers import EquilibriumSolver, NewtonOptions

PARAMS = {"shear_modulus": 1.0, "lame_lambda": 2.0}
AMP = 0.15


def u_exact(X):
    s = AMP * jnp.sin(jnp.pi * X[0]) * jnp.sin(jnp.pi * X[1])
    return jnp.array([s, 0.5 * s])


def _P_of_X(X):
    F2 = jnp.eye(2) + jax.jacfwd(u_exact)(X)
    F = jnp.zeros((3, 3)).at[:2, :2].set(F2).at[2, 2].set(1.0)
    return jax.grad(neo_hookean_W)(F, 300.0, PARAMS)[:2, :2]


def _body_force(X):
    dP = jax.jacfwd(_P_of_X)(X)  # (i, J, K): d P_iJ / d X_K
    return -jnp.einsum("iJJ->i", dP)


def errors(cell_type, n):
    mesh = rectangle(1.0, 1.0, n, n, cell_type)
    model = Model(mesh, {"all": UserMaterial(neo_hookean_W, PARAMS)}, [Clamp("boundary")])
    elastic = ElasticEnergy(model)
    geo = elastic.geometry
    Xq = geo.X.reshape(-1, 2)
    b = np.asarray(jax.vmap(_body_force)(Xq)).reshape(geo.X.shape)
    f = np.zeros(elastic.n_dofs)
    nodal = np.einsum("qa,cq,cqi->cai", geo.N, geo.dV, b)
    np.add.at(f, elastic.cell_dofs.ravel(), nodal.reshape(mesh.n_cells, -1).ravel())
    system = TotalPotential(elastic, [ExternalForce(f, "body force")])
    solver = EquilibriumSolver(system, NewtonOptions(tangent="exact", rtol=1e-12, atol=1e-14))
    res = solver.solve(LoadState(300.0), np.zeros(system.n_free))
    assert res.converged
    u = system.full_vector(res.x).reshape(-1, 2)
    # errors with a rich rule, not at the (possibly superconvergent) stiffness points
    rule = tensor_rule(5, 2) if mesh.element.shape == "cube" else simplex_rule(6, 2)
    geo = cell_geometry(mesh.points, mesh.cells, mesh.element, rule)
    Xq = geo.X.reshape(-1, 2)
    uq = np.einsum("qa,cai->cqi", geo.N, u[mesh.cells])
    gq = np.einsum("cai,cqaj->cqij", u[mesh.cells], geo.dNdX)
    ue = np.asarray(jax.vmap(u_exact)(Xq)).reshape(uq.shape)
    ge = np.asarray(jax.vmap(jax.jacfwd(u_exact))(Xq)).reshape(gq.shape)
    l2 = np.sqrt(np.sum(np.sum((uq - ue) ** 2, axis=-1) * geo.dV))
    h1 = np.sqrt(np.sum(np.sum((gq - ge) ** 2, axis=(-1, -2)) * geo.dV))
    return l2, h1


@pytest.mark.parametrize("cell_type,p,sizes", [("quad", 1, (8, 16, 32)),
                                               ("quad9", 2, (4, 8, 16)),
                                               ("triangle6", 2, (4, 8, 16))])
def test_error_slopes(cell_type, p, sizes):
    errs = np.array([errors(cell_type, n) for n in sizes])
    h = 1.0 / np.array(sizes)
    slope_l2 = np.polyfit(np.log(h[-2:]), np.log(errs[-2:, 0]), 1)[0]
    slope_h1 = np.polyfit(np.log(h[-2:]), np.log(errs[-2:, 1]), 1)[0]
    assert slope_l2 == pytest.approx(p + 1, abs=0.1)
    assert slope_h1 == pytest.approx(p, abs=0.1)
