"""Assembly: patch test, AD residual and tangent vs finite differences, no recompiles."""

import numpy as np
import pytest
import scipy.sparse as sp

from conftest import distort, neo_hookean_W
from hydrofold.solvers import build_potential
from hydrofold.materials import NeoHookean, UserMaterial
from hydrofold.mesh import grid
from hydrofold.model import Clamp, Model

TYPES_2D = ["quad", "quad8", "quad9", "triangle", "triangle6"]
TYPES_3D = ["hexahedron", "hexahedron20", "hexahedron27", "tetra", "tetra10"]


def _mesh(cell_type):
    if cell_type in TYPES_2D:
        return grid([[0, 2.0], [0, 1.0]], [4, 3], cell_type)
    return grid([[0, 1.0], [0, 1.0], [0, 1.0]], [2, 2, 2], cell_type)


@pytest.mark.parametrize("cell_type", TYPES_2D + TYPES_3D)
def test_patch_affine_field_has_constant_F_and_zero_interior_residual(cell_type):
    mesh = distort(_mesh(cell_type))
    dim = mesh.dim
    rng = np.random.default_rng(3)
    H = 0.2 * rng.uniform(-1, 1, size=(dim, dim))
    u = (mesh.points @ H.T).ravel()
    model = Model(mesh, {"all": NeoHookean(E=2.0, nu=0.3)}, [Clamp("boundary")])
    system = build_potential(model)
    for grp in system.elastic.groups:
        F = system.elastic._deformation_gradients(grp, u)
        assert np.allclose(F, np.eye(dim) + H, atol=1e-12)
    g = system.gradient(u, 300.0)
    scale = np.abs(system.elastic.internal_force(u, 300.0)).max()
    assert scale > 1e-3  # non-vacuous: boundary reactions are not zero
    assert np.abs(g[system.free_dofs]).max() < 1e-11 * max(1.0, scale)


@pytest.mark.parametrize("cell_type", ["quad", "quad8", "quad9", "triangle6", "hexahedron", "tetra10"])
@pytest.mark.parametrize("storage", ["upper", "full"])
def test_residual_and_tangent_match_finite_differences(cell_type, storage, nh_params):
    mesh = distort(_mesh(cell_type), seed=4)
    model = Model(mesh, {"all": UserMaterial(neo_hookean_W, nh_params)}, [Clamp("left")])
    system = build_potential(model)
    rng = np.random.default_rng(5)
    u = 0.01 * rng.normal(size=system.n_dofs)
    u[system.dofs.prescribed] = 0.0
    d = np.zeros(system.n_dofs)
    d[system.free_dofs] = rng.normal(size=system.n_free)
    h = 1e-6
    g = system.gradient(u, 300.0)
    fd = (system.energy(u + h * d, 300.0) - system.energy(u - h * d, 300.0)) / (2 * h)
    assert abs(g @ d) > 1e-3
    assert fd == pytest.approx(g @ d, rel=1e-6)
    r, K = system.gradient_and_tangent(u, 300.0, storage=storage)
    assert np.allclose(r, g, atol=1e-13)
    if storage == "upper":
        K = K + sp.triu(K, 1).T
    Kd = K @ d[system.free_dofs]
    fdK = (system.gradient(u + h * d, 300.0) - system.gradient(u - h * d, 300.0)) / (2 * h)
    assert np.abs(Kd).max() > 1e-2
    assert np.allclose(Kd, fdK[system.free_dofs], rtol=1e-5, atol=1e-6 * np.abs(Kd).max())
    assert abs(K - K.T).max() < 1e-12  # symmetric


def test_projected_tangent_is_positive_semidefinite_and_exact_when_convex(nh_params):
    mesh = _mesh("quad9")
    model = Model(mesh, {"all": UserMaterial(neo_hookean_W, nh_params)}, [Clamp("left")])
    system = build_potential(model)
    u0 = np.zeros(system.n_dofs)
    _, K = system.gradient_and_tangent(u0, 300.0, storage="full")
    _, Kp = system.gradient_and_tangent(u0, 300.0, projected=True, storage="full")
    assert abs(K - Kp).max() < 1e-10  # the reference tangent is already PSD
    # a strongly compressed state: the exact tangent is indefinite, the projected one is not
    u = (mesh.points * np.array([-0.6, 0.0])).ravel()
    u[system.dofs.prescribed] = 0.0
    _, K = system.gradient_and_tangent(u, 300.0, storage="full")
    _, Kp = system.gradient_and_tangent(u, 300.0, projected=True, storage="full")
    eig = np.linalg.eigvalsh(K.toarray())
    eigp = np.linalg.eigvalsh(Kp.toarray())
    assert eig.min() < -1e-6
    assert eigp.min() > -1e-10


def test_changing_temperature_or_parameters_does_not_recompile():
    mesh = _mesh("quad9")
    E = np.linspace(1.0, 2.0, mesh.n_cells)
    sys1 = build_potential(Model(mesh, {"all": NeoHookean(E=E, nu=0.3)}, [Clamp("left")]))
    u = np.zeros(sys1.n_dofs)
    sys1.gradient_and_tangent(u, 300.0)
    assert sys1.elastic.groups[0].isotropic  # the invariant kernels: derivatives in (I1, I2, J)
    kern = sys1.elastic.groups[0].kernels.derivatives
    n0 = kern._cache_size()
    sys2 = build_potential(Model(mesh, {"all": NeoHookean(E=2 * E, nu=0.25)}, [Clamp("left")]))
    sys2.gradient_and_tangent(u, 284.0)
    sys1.gradient_and_tangent(u, 273.0)
    assert sys2.elastic.groups[0].kernels.derivatives is kern
    assert kern._cache_size() == n0


def test_changing_parameters_of_a_user_energy_does_not_recompile(nh_params):
    mesh = _mesh("quad9")
    sys1 = build_potential(Model(mesh, {"all": UserMaterial(neo_hookean_W, nh_params)}, [Clamp("left")]))
    u = np.zeros(sys1.n_dofs)
    sys1.gradient_and_tangent(u, 300.0)
    assert not sys1.elastic.groups[0].isotropic  # W(F): P and A by JAX in F
    kern = sys1.elastic.groups[0].kernels.stress_tangent
    n0 = kern._cache_size()
    doubled = {k: 2 * np.asarray(v) for k, v in nh_params.items()}
    sys2 = build_potential(Model(mesh, {"all": UserMaterial(neo_hookean_W, doubled)}, [Clamp("left")]))
    sys2.gradient_and_tangent(u, 284.0)
    assert sys2.elastic.groups[0].kernels.stress_tangent is kern
    assert kern._cache_size() == n0


def test_per_cell_moduli_scale_the_tangent():
    mesh = grid([[0, 2.0], [0, 1.0]], [2, 1], "quad")
    sysA = build_potential(Model(mesh, {"all": NeoHookean(E=[1.0, 1.0], nu=0.3)}))
    sysB = build_potential(Model(mesh, {"all": NeoHookean(E=[1.0, 3.0], nu=0.3)}))
    u = np.zeros(sysA.n_dofs)
    KA = sysA.gradient_and_tangent(u, 300.0, storage="full")[1].toarray()
    KB = sysB.gradient_and_tangent(u, 300.0, storage="full")[1].toarray()
    right = mesh.cells[1]
    only_right = np.setdiff1d(right, mesh.cells[0])
    dofs = (only_right[:, None] * 2 + np.arange(2)).ravel()
    assert np.allclose(KB[np.ix_(dofs, dofs)], 3 * KA[np.ix_(dofs, dofs)])


def test_gravity_work_is_weight_times_displacement():
    from hydrofold.model import Gravity
    mesh = grid([[0, 2.0], [0, 0.5]], [4, 1], "quad9")
    model = Model(mesh, {"all": NeoHookean(E=1.0, nu=0.3, density=2.0)},
                  gravity=Gravity((0.0, -0.5)))
    system = build_potential(model)
    # total nodal force = rho g * area
    fy = system.term("gravity").force[1::2].sum()
    assert fy == pytest.approx(2.0 * -0.5 * 1.0)
    u = np.zeros(system.n_dofs)
    u[1::2] = -0.1  # rigid translation down: energy drops by weight * 0.1
    assert system.energy(u, 300.0) == pytest.approx(-(1.0 * 0.1), rel=1e-12)


@pytest.mark.parametrize("cell_type", ["quad9", "hexahedron"])
def test_matrix_free_tangent_action_equals_the_assembled_tangent(cell_type, nh_params):
    mesh = distort(_mesh(cell_type), seed=6)
    model = Model(mesh, {"all": UserMaterial(neo_hookean_W, nh_params)}, [Clamp("left")])
    system = build_potential(model)
    rng = np.random.default_rng(7)
    u = 0.01 * rng.normal(size=system.n_dofs)
    d = rng.normal(size=system.n_dofs)
    _, K = system.gradient_and_tangent(u, 300.0, storage="full")
    system.elastic._last_qp_tangents = None  # force the recomputation path too
    for _ in range(2):
        Kd = system.tangent_action(u, 300.0, d)
        df = np.zeros(system.n_dofs)
        df[system.free_dofs] = d[system.free_dofs]
        assert np.allclose(system.tangent_action(u, 300.0, df)[system.free_dofs],
                           K @ d[system.free_dofs], rtol=1e-12, atol=1e-12)
        assert np.abs(Kd).max() > 1e-3
        system.gradient_and_tangent(u, 300.0, storage="full")  # now from the cache


def test_colouring_of_a_node_shared_by_hundreds_of_cells():
    """A fan of 600 triangles around one node: every cell needs its own colour (600 > the
    256 colours a fixed table held); the colouring is complete and no two cells of a colour
    share a node."""
    from hydrofold.assembly import cpu

    n = 600
    rim = np.arange(1, n + 1)
    cells = np.column_stack([np.zeros(n, int), rim, np.roll(rim, -1)])
    order, ptr = cpu.greedy_coloring(cells, n + 1)
    assert sorted(order.tolist()) == list(range(n))
    assert ptr.size - 1 == n  # the centre node is in every cell
    for k in range(ptr.size - 1):
        members = cells[order[ptr[k]:ptr[k + 1]]]
        assert np.unique(members).size == members.size


def _layered_materials(cell_type, integration="full"):
    """Four layers, each its own energy (four groups of one element type): a neo-Hookean
    polymer and the PNIPAM gel (isotropic energies: invariant kernels), a neo-Hookean with a
    thermal eigenstrain and a user neo-Hookean W(F) (P and A by JAX in F)."""
    from hydrofold.materials import EigenstrainNeoHookean, PNIPAMGel

    breaks = [0, 0.3, 0.6, 0.9, 1.2]
    if cell_type in TYPES_2D:
        mesh = grid([[0, 3.0], breaks], [6, [1, 1, 1, 1]], cell_type)
    else:
        mesh = grid([[0, 3.0], [0, 1.0], breaks], [3, 1, [1, 1, 1, 1]], cell_type)
    layers = [f"{'yz'[mesh.dim - 2]}{k}" for k in range(4)]  # the layers' regions
    materials = dict(zip(layers, [NeoHookean(E=2.0, nu=0.3), PNIPAMGel.pnipam(),
                                  EigenstrainNeoHookean(E=0.5, eigenstrain=0.02,
                                                        expansion=1e-3),
                                  UserMaterial(neo_hookean_W, {"shear_modulus": 0.3,
                                                               "lame_lambda": 2.0})]))
    return Model(distort(mesh, seed=8), materials, [Clamp("left")],
                 volumetric_integration=integration)


@pytest.mark.parametrize(("cell_type", "integration"),
                         [("quad9", "full"), ("hexahedron27", "full"), ("hexahedron", "reduced")])
@pytest.mark.parametrize("projected", [False, True])
def test_stacked_kernel_equals_the_per_group_kernels(cell_type, integration, projected):
    """One tangent-kernel call over all material groups of an element type (their cells
    stacked, coloured together) gives the residual and tangent of one call per group, to
    round-off (only the order of the sums differs); so does the matrix-free action."""
    from hydrofold.assembly.elastic import ElasticEnergy

    model = _layered_materials(cell_type, integration)
    stacked, per_group = ElasticEnergy(model), ElasticEnergy(model, stacked=False)
    assert len(per_group.stacks) == len(stacked.groups) >= 4
    # one stack per kind (invariant or F kernels) and quadrature rule, each of several groups
    kinds = {(rule, grp.isotropic) for rule, grp in zip(stacked.group_rules, stacked.groups)}
    assert len(stacked.stacks) == len(kinds) < len(stacked.groups)
    assert {st.isotropic for st in stacked.stacks if len(st.groups) > 1} == {True, False}
    rng = np.random.default_rng(12)
    u = 0.01 * rng.normal(size=stacked.n_dofs)  # within every energy's admissible range
    du = rng.normal(size=stacked.n_dofs)
    for T in (300.0, 296.0):
        r1, K1 = stacked.gradient_and_tangent(u, T, projected, "full")
        r2, K2 = per_group.gradient_and_tangent(u, T, projected, "full")
        assert np.abs(r2).max() > 1e-3 and abs(K2).max() > 1e-3  # non-vacuous
        assert np.allclose(r1, r2, rtol=0, atol=1e-13 * np.abs(r2).max())
        assert abs(K1 - K2).max() <= 1e-13 * abs(K2).max()
        assert np.allclose(stacked.tangent_action(u, T, du), per_group.tangent_action(u, T, du),
                           rtol=0, atol=1e-12 * abs(K2).max())
    # the stacked residual is the gradient of the energy (a central difference)
    h = 1e-6
    free = model.dofs.free
    i = free[np.argmax(np.abs(r1[free]))]
    e = np.zeros_like(u)
    e[i] = h
    fd = (stacked.strain_energy(u + e, 296.0) - stacked.strain_energy(u - e, 296.0)) / (2 * h)
    assert fd == pytest.approx(r1[i], rel=1e-6)


def test_projected_after_exact_reuses_the_quadrature_point_data_and_equals_a_fresh_one():
    """Newton asks for the projected tangent at the state where the exact one failed: it
    comes from the cached F and JAX derivatives, equal to one assembled from scratch."""
    from hydrofold.assembly.elastic import ElasticEnergy

    model = _layered_materials("quad9")
    a, b = ElasticEnergy(model), ElasticEnergy(model)
    u = 0.01 * np.random.default_rng(13).normal(size=a.n_dofs)
    a.gradient_and_tangent(u, 296.0, False)
    cached = a._last_qp_tangents
    ra, Ka = a.gradient_and_tangent(u, 296.0, True)
    assert a._last_qp_tangents is cached  # not recomputed
    rb, Kb = b.gradient_and_tangent(u, 296.0, True)
    assert np.array_equal(ra, rb) and abs(Ka - Kb).max() == 0.0
    # another state afterwards is not served from the stale data
    u2 = u + 0.01
    assert abs(a.gradient_and_tangent(u2, 296.0, True)[1]
               - b.gradient_and_tangent(u2, 296.0, True)[1]).max() == 0.0


def test_tangent_does_not_depend_on_the_block_size():
    """Blocks of any number of cells (padding lanes in the last block of a colour) give the
    same residual and tangent to round-off; hex27 blocks are a multiple of 8 cells."""
    from hydrofold.assembly import cpu
    from hydrofold.assembly.elastic import ElasticEnergy

    assert cpu.block_size(81) % 8 == 0 and cpu.block_size(81) * 81**2 * 8 < 1.3 * 2**20
    model = _layered_materials("hexahedron27")
    energy = ElasticEnergy(model)
    u = 0.01 * np.random.default_rng(14).normal(size=energy.n_dofs)
    r0, K0 = energy.gradient_and_tangent(u, 296.0, True, "full")
    r0, K0 = r0.copy(), K0.copy()
    for n_lanes in (3, 19):
        for st in energy.stacks:
            st.blocks = cpu.cell_blocks(st.dNdX, st.dV, st.color_order, st.color_ptr, n_lanes)
        energy._last_tangent = energy._last_qp_tangents = None
        r, K = energy.gradient_and_tangent(u, 296.0, True, "full")
        assert np.abs(r - r0).max() <= 1e-13 * np.abs(r0).max()
        assert abs(K - K0).max() <= 1e-13 * abs(K0).max()
