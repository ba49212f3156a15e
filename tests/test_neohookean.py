"""Neo-Hookean material: reference state, small-strain limit, uniaxial stretch closed form."""

import numpy as np
import pytest
from scipy.optimize import brentq

from hydrofold._jax import jax, jnp
from hydrofold.errors import ConfigError
from hydrofold.materials import NeoHookean
from hydrofold.mesh import box
from hydrofold.model import Clamp, LoadState, Model, Prescribed
from hydrofold.solvers import ContinuationOptions, NewtonOptions, Schedule, simulate


def _P_A(mat, F):
    W = mat.energy_fn()
    p = {k: float(v) for k, v in mat.parameters().items()}
    return jax.grad(W)(F, 300.0, p), jax.jacfwd(jax.grad(W))(F, 300.0, p)


def test_zero_stress_and_linear_elastic_tangent_at_identity():
    E, nu = 2.5, 0.3
    mat = NeoHookean(E=E, nu=nu)
    P, A = _P_A(mat, jnp.eye(3))
    assert np.abs(P).max() < 1e-14
    mu = E / (2 * (1 + nu))
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    d = np.eye(3)
    C = (lam * np.einsum("ij,kl->ijkl", d, d)
         + mu * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d)))
    # at F = I the tangent dP/dF = C + mu (d_il d_jk - ...) reduces on symmetric strains to C
    eps = np.array([[0.3, 0.1, 0.0], [0.1, -0.2, 0.05], [0.0, 0.05, 0.1]])
    assert np.allclose(np.einsum("ijkl,kl->ij", A, eps), np.einsum("ijkl,kl->ij", C, eps))
    # major symmetry of the tangent
    A = np.asarray(A).reshape(9, 9)
    assert np.allclose(A, A.T)


@pytest.mark.parametrize("field,kwargs", [("E", {"E": -1.0}), ("nu", {"E": 1.0, "nu": 0.5}),
                                          ("nu", {"E": 1.0, "nu": -1.2})])
def test_bad_parameters_name_the_field(field, kwargs):
    with pytest.raises(ConfigError, match=field):
        NeoHookean(**kwargs)


def _uniaxial_closed_form(stretch, mu, lam):
    # uniaxial stress: lateral stretch t solves P_22 = mu (t - 1/t) + lam ln(J) / t = 0
    def lateral(t):
        J = stretch * t * t
        return mu * (t - 1 / t) + lam * np.log(J) / t
    t = brentq(lateral, 0.2, 1.5)
    J = stretch * t * t
    return mu * (stretch - 1 / stretch) + lam * np.log(J) / stretch


def test_uniaxial_stretch_of_a_block_matches_closed_form():
    E, nu = 1.0, 0.35
    mat = NeoHookean(E=E, nu=nu)
    mesh = box(2.0, 1.0, 1.0, 2, 1, 1, "hexahedron")
    mesh = mesh.with_node_region("origin", lambda x: np.linalg.norm(x, axis=1) < 1e-12)
    mesh = mesh.with_node_region("y0z0", lambda x: (np.abs(x[:, 1]) < 1e-12)
                                 & (np.abs(x[:, 2]) < 1e-12))
    # rollers: x fixed on xmin, y fixed on ymin (front), z fixed on zmin (bottom)
    model = Model(mesh, {"all": mat}, [Clamp("xmin", (0,)), Clamp("front", (1,)),
                                       Clamp("bottom", (2,)), Prescribed("xmax", 0, 1.0)])
    res = simulate(model, Schedule("load", 0.0, 1.0, outputs=[0.5],
                                   steps=ContinuationOptions(initial_step=0.25)),
                   NewtonOptions(tangent="exact"))
    system = res.potential
    for st in res.outputs[1:]:
        stretch = 1.0 + 1.0 * st.load_factor / 2.0
        R = system.reactions(st.displacement.ravel(), LoadState(300.0, st.load_factor))
        force = R[mesh.nodes_of("xmax"), 0].sum()
        mu, lam = (float(v) for v in mat.parameters().values())
        assert force == pytest.approx(_uniaxial_closed_form(stretch, mu, lam) * 1.0, rel=1e-9)
