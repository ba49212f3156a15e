"""The isotropic (invariant) assembly path against the general path in F and against
closed forms.

Energies written as ``w(I1, I2, J)`` (:class:`IsotropicEnergy`) are assembled from JAX
derivatives in the three invariants and the chain rule in the numba kernel; energies in F go
through JAX P and A. The two must give the same energy, residual, tangent (exact and
PSD-projected) and tangent action to round-off on every element type; an energy with I2
(Mooney-Rivlin) exercises the d2I2 terms; the gel exercises the temperature and the guard.
"""

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import distort, neo_hookean_W

from hydrofold._jax import jnp
from hydrofold.assembly import cpu
from hydrofold.solvers import build_potential
from hydrofold.materials import IsotropicEnergy, NeoHookean, PNIPAMGel, UserMaterial, invariants
from hydrofold.mesh import grid
from hydrofold.model import Clamp, Model


def mooney_rivlin(I1, I2, J, T, p):
    """Compressible Mooney-Rivlin in the isochoric invariants (depends on I1, I2 and J)."""
    return (p["c10"] * (I1 * J ** (-2 / 3) - 3) + p["c01"] * (I2 * J ** (-4 / 3) - 3)
            + 0.5 * p["k"] * (J - 1) ** 2)


def mooney_rivlin_F(F, T, p):
    """The same energy written in F (an independent oracle: C, tr C^2, det by hand)."""
    C = F.T @ F
    J = jnp.linalg.det(F)
    I1 = jnp.trace(C)
    I2 = 0.5 * (I1**2 - jnp.trace(C @ C))
    return (p["c10"] * (I1 * J ** (-2 / 3) - 3) + p["c01"] * (I2 * J ** (-4 / 3) - 3)
            + 0.5 * p["k"] * (J - 1) ** 2)


MR = {"c10": 0.5, "c01": 0.2, "k": 5.0}
CELL_TYPES = ["quad", "quad9", "triangle6", "hexahedron", "hexahedron27", "tetra10"]


def _mesh(cell_type):
    if cell_type in ("quad", "quad9", "triangle6"):
        return distort(grid([[0, 2.0], [0, 1.0]], [4, 2], cell_type), seed=2)
    return distort(grid([[0, 1.0], [0, 1.0], [0, 1.0]], [2, 2, 2], cell_type), seed=2)


def _pair(mesh, iso, plain):
    a = build_potential(Model(mesh, {"all": iso}, [Clamp("left")]))
    b = build_potential(Model(mesh, {"all": plain}, [Clamp("left")]))
    assert a.elastic.groups[0].isotropic and not b.elastic.groups[0].isotropic
    return a, b


def _compare(a, b, u, T):
    assert a.energy(u, T) == pytest.approx(b.energy(u, T), rel=1e-13, abs=1e-14)
    for projected in (False, True):
        ra, Ka = a.gradient_and_tangent(u, T, projected=projected, storage="full")
        rb, Kb = b.gradient_and_tangent(u, T, projected=projected, storage="full")
        assert np.abs(rb).max() > 1e-3
        assert np.allclose(ra, rb, rtol=0, atol=1e-12 * np.abs(rb).max())
        assert abs(Ka - Kb).max() <= 1e-12 * abs(Kb).max()
    rng = np.random.default_rng(11)
    d = rng.normal(size=a.n_dofs)
    for system in (a, b):
        system._last_qp_tangents = None
    ka, kb = a.tangent_action(u, T, d), b.tangent_action(u, T, d)
    assert np.allclose(ka, kb, rtol=0, atol=1e-12 * np.abs(kb).max())


@pytest.mark.parametrize("cell_type", CELL_TYPES)
def test_isotropic_path_equals_the_path_in_F_neo_hookean(cell_type, nh_params):
    mesh = _mesh(cell_type)
    a, b = _pair(mesh, NeoHookean(E=2.0, nu=0.3), UserMaterial(
        neo_hookean_W, NeoHookean(E=2.0, nu=0.3).parameters()))
    u = 0.03 * np.random.default_rng(1).normal(size=a.n_dofs)
    _compare(a, b, u, 300.0)


@pytest.mark.parametrize("cell_type", CELL_TYPES)
def test_isotropic_path_equals_the_path_in_F_with_I2(cell_type):
    mesh = _mesh(cell_type)
    a, b = _pair(mesh, UserMaterial(IsotropicEnergy(mooney_rivlin), MR),
                 UserMaterial(mooney_rivlin_F, MR))
    u = 0.03 * np.random.default_rng(2).normal(size=a.n_dofs)
    _compare(a, b, u, 300.0)


@pytest.mark.parametrize("cell_type", ["quad9", "hexahedron"])
def test_isotropic_path_equals_the_path_in_F_gel(cell_type):
    gel = PNIPAMGel.pnipam()
    energy, ok = gel.energy_fn(), gel.admissible_fn()

    def plain(F, T, p):  # the same function, hidden from the isotropic path
        return energy(F, T, p)

    def plain_ok(F, T, p):
        return ok(F, T, p)

    mesh = _mesh(cell_type)
    a, b = _pair(mesh, gel, UserMaterial(plain, gel.parameters(), admissible=plain_ok))
    u = 0.03 * np.random.default_rng(3).normal(size=a.n_dofs)
    _compare(a, b, u, 290.0)


@pytest.mark.parametrize("cell_type", ["quad9", "hexahedron", "tetra10"])
def test_isotropic_tangent_matches_finite_differences_of_its_residual(cell_type):
    """The chain rule checked without JAX in F: K d vs central differences of the residual."""
    mesh = _mesh(cell_type)
    system = build_potential(Model(mesh, {"all": UserMaterial(IsotropicEnergy(mooney_rivlin), MR)},
                          [Clamp("left")]))
    assert system.elastic.groups[0].isotropic
    rng = np.random.default_rng(5)
    u = 0.02 * rng.normal(size=system.n_dofs)
    u[system.dofs.prescribed] = 0.0
    d = np.zeros(system.n_dofs)
    d[system.free_dofs] = rng.normal(size=system.n_free)
    h = 1e-6
    g = system.gradient(u, 300.0)
    fd = (system.energy(u + h * d, 300.0) - system.energy(u - h * d, 300.0)) / (2 * h)
    assert fd == pytest.approx(g @ d, rel=1e-6)
    _, K = system.gradient_and_tangent(u, 300.0, storage="upper")
    K = K + sp.triu(K, 1).T
    Kd = K @ d[system.free_dofs]
    fdK = (system.gradient(u + h * d, 300.0) - system.gradient(u - h * d, 300.0)) / (2 * h)
    assert np.allclose(Kd, fdK[system.free_dofs], rtol=1e-5, atol=1e-6 * np.abs(Kd).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_isotropic_stress_kernel_is_the_closed_form_neo_hookean_stress(dim):
    """P = mu (F - F^-T) + lambda ln J F^-T (the closed form as an oracle)."""
    rng = np.random.default_rng(8)
    F = np.eye(dim) + 0.2 * rng.uniform(-1, 1, size=(5, 4, dim, dim))
    mu, lam = 1.3, 7.0
    J = np.linalg.det(F)
    # the derivatives of w = mu/2 (I1 - 3 - 2 ln J) + lam/2 ln^2 J in (I1, I2, J)
    D = np.zeros(F.shape[:2] + (9,))
    D[..., 0] = mu / 2
    D[..., 2] = (lam * np.log(J) - mu) / J
    P = np.empty_like(F)
    cpu.isotropic_stress(F, D, P)
    FinvT = np.linalg.inv(F).swapaxes(-1, -2)
    expected = mu * (F - FinvT) + lam * np.log(J)[..., None, None] * FinvT
    assert np.allclose(P, expected, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("cell_type", ["quad9", "hexahedron"])
def test_deformation_invariants_kernel_matches_the_definitions(cell_type):
    mesh = _mesh(cell_type)
    system = build_potential(Model(mesh, {"all": NeoHookean(E=2.0, nu=0.3)}))
    grp = system.elastic.groups[0]
    u = 0.1 * np.random.default_rng(9).normal(size=system.n_dofs)
    n_cells, n_qp, _, dim = grp.dNdX.shape
    F = np.empty((n_cells, n_qp, dim, dim))
    out = np.full((n_cells + 3, n_qp, 3), -7.0)  # padded rows are left alone
    cpu.deformation_invariants(u.reshape(-1, dim), grp.conn, grp.dNdX, F, out)
    assert np.array_equal(F, system.elastic._deformation_gradients(grp, u))
    assert np.all(out[n_cells:] == -7.0)
    F3 = np.tile(np.eye(3), (n_cells, n_qp, 1, 1))
    F3[..., :dim, :dim] = F
    C = F3.swapaxes(-1, -2) @ F3
    trC = np.trace(C, axis1=-2, axis2=-1)
    assert np.allclose(out[:n_cells, :, 0], trC, rtol=1e-14)
    assert np.allclose(out[:n_cells, :, 1], 0.5 * (trC**2 - np.sum(C * C, axis=(-2, -1))),
                       rtol=1e-13)
    assert np.allclose(out[:n_cells, :, 2], np.linalg.det(F3), rtol=1e-13)
    I1, I2, J = (np.asarray(x) for x in invariants(jnp.asarray(F3[0, 0])))
    assert np.allclose((I1, I2, J), out[0, 0], rtol=1e-13)


def test_bad_isotropic_energies_are_one_line_errors():
    from hydrofold.errors import ConfigError
    from hydrofold.materials import IsotropicCondition

    with pytest.raises(ConfigError, match=r"^energy: .* must take five arguments: "
                                          r"w\(I1, I2, J, T, params\)$"):
        IsotropicEnergy(lambda I1, I2, J, p: I1)
    with pytest.raises(ConfigError, match="^energy: needs a function"):
        IsotropicEnergy(3.0)
    with pytest.raises(ConfigError, match="^admissible: .* must take five arguments"):
        IsotropicCondition(lambda J: J > 0)
    mesh = grid([[0, 1.0], [0, 1.0]], [1, 1], "quad")
    with pytest.raises(ConfigError, match=r"^materials\.all: IsotropicEnergy is not a material.*"
                                          r"UserMaterial\(energy, params\)"):
        Model(mesh, {"all": IsotropicEnergy(mooney_rivlin)})


def test_closed_form_projection_equals_the_eigen_decomposition_of_the_9x9_tangent():
    """The PSD projection of an isotropic w(I1, J) tangent from the SVD of F (twists, flips,
    scalings) equals the one from a 9 x 9 eigen-decomposition of the explicit A, for
    stretches, rotations (repeated singular values) and indefinite tangents; an energy with
    I2 and an inverted F are left to the general path."""
    from hydrofold.assembly import psd

    rng = np.random.default_rng(21)
    M = np.empty((5, 3, 3))
    dI, V = np.empty((3, 3, 3)), np.empty((3, 3, 3))
    n_indefinite = 0
    for trial in range(300):
        F = np.eye(3) + 0.4 * rng.normal(size=(3, 3))
        if trial % 5 == 0:  # a rotation, scaled: three equal singular values
            Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            F = (1.0 + 0.1 * trial / 300) * Q * np.sign(np.linalg.det(Q))
        if np.linalg.det(F) <= 0:
            F[:, 0] *= -1
        D = np.zeros(9)
        D[[0, 2, 3, 5, 8]] = rng.normal(size=5)  # w_1, w_J, w_11, w_1J, w_JJ
        A = np.empty((9, 9, 1))
        cpu._isotropic_tangent(F, D, dI, V, A, 0, 1.0, 3)
        n_indefinite += np.linalg.eigvalsh(A[:, :, 0])[0] < 0
        expected = A[:, :, 0].copy()
        cpu._project_psd(expected)
        out = np.full((9, 9, 3), 5.0)
        assert psd.project_isotropic_3d(F, D, out, 1, 0.25, M)
        assert np.abs(out[:, :, 1] - 0.25 * expected).max() <= 1e-9 * np.abs(A).max()
        assert np.all(out[:, :, [0, 2]] == 5.0)  # the other lanes untouched
    assert 50 < n_indefinite < 300  # both kinds were met
    D[1] = 0.3  # w_2: an energy in I2
    assert not psd.project_isotropic_3d(F, D, out, 0, 1.0, M)
    D[1] = 0.0
    assert not psd.project_isotropic_3d(-F, D, out, 0, 1.0, M)  # det F < 0
