"""Newton, continuation and linear solvers."""

import numpy as np
import pytest

from conftest import neo_hookean_W
from hydrofold._jax import jnp
from hydrofold.solvers import build_potential
from hydrofold.errors import ConvergenceError
from hydrofold.materials import UserMaterial
from hydrofold.mesh import box, grid
from hydrofold.model import Clamp, LoadState, Model, Prescribed
from hydrofold.solvers import (ContinuationOptions, ContinuationState, EquilibriumSolver,
                               NewtonOptions, Schedule, continuation, simulate)
from hydrofold.solvers.newton import NewtonResult
from hydrofold.structures import layered_beam


def linear_elastic_W(F, T, p):
    eps = 0.5 * (F + F.T) - jnp.eye(3)
    return (p["shear_modulus"] * jnp.sum(eps * eps)
            + 0.5 * p["lame_lambda"] * jnp.trace(eps) ** 2)


@pytest.mark.parametrize("linear_solver", ["superlu", "pardiso", "amg"])
def test_linear_problem_converges_in_one_iteration(linear_solver):
    mesh = grid([[0, 4.0], [0, 1.0]], [8, 2], "quad9")
    params = {"shear_modulus": 1.0, "lame_lambda": 2.0}
    model = Model(mesh, {"all": UserMaterial(linear_elastic_W, params)},
                  [Clamp("left"), Prescribed("right", 1, 0.3)])
    solver = EquilibriumSolver(build_potential(model), NewtonOptions(tangent="exact", rtol=1e-9),
                    linear_solver=linear_solver)
    res = solver.solve(LoadState(300.0, 1.0), np.zeros(solver.potential.n_free))
    assert res.converged and res.iterations == 1


def test_newton_converges_quadratically():
    mesh = box(1, 1, 1, 3, 3, 3, "hexahedron")
    params = {"shear_modulus": 1.0, "lame_lambda": 10.0}
    model = Model(mesh, {"all": UserMaterial(neo_hookean_W, params)},
                  [Clamp("xmin"), Prescribed("xmax", 0, 0.3), Prescribed("xmax", 1, 0.1)])
    system = build_potential(model)
    solver = EquilibriumSolver(system, NewtonOptions(tangent="exact", rtol=1e-13, atol=1e-14))
    x, _ = solver.dirichlet_predictor(LoadState(300.0, 1.0), 0.0, np.zeros(system.n_free))
    res = solver.solve(LoadState(300.0, 1.0), x)
    r = np.array(res.residual_history)
    assert res.converged and len(r) >= 4
    # r_{k+1} <= C r_k^2 over the last iterations: the ratio stays bounded while r drops
    above_roundoff = r[1:] > 1e-12 * r[0]
    ratios = (r[2:] / r[1:-1] ** 2)[above_roundoff[1:]]
    assert ratios.size >= 2 and np.all(ratios < 10.0)
    # superlinear: each reduction factor is smaller than the one before
    factors = r[1:] / r[:-1]
    assert np.all(np.diff(factors) < 0)
    assert r[-1] < 1e-12 * r[0]


def test_neo_hookean_cube_benchmark_reaction():
    """The cube of benchmarks/cube.py at n = 10: two independent codes give 1.12847357."""
    mesh = box(1, 1, 1, 10, 10, 10, "hexahedron")
    params = {"shear_modulus": 1.0, "lame_lambda": 10.0}
    model = Model(mesh, {"all": UserMaterial(neo_hookean_W, params)},
                  [Clamp("xmin"), Prescribed("xmax", 0, 0.5)])
    res = simulate(model, Schedule("load", 0.0, 1.0, outputs=[0.2, 0.4, 0.6, 0.8],
                                   steps=ContinuationOptions(initial_step=0.2, max_step=0.2)),
                   NewtonOptions(tangent="exact", rtol=1e-8))
    R = res.potential.reactions(res.displacement.ravel(), LoadState(300.0, 1.0))
    assert R[mesh.nodes_of("xmax"), 0].sum() == pytest.approx(1.12847357, rel=1e-7)
    assert [s.record.iterations for s in res.steps[1:]] == [4, 4, 4, 4, 4]


def test_continuation_cuts_failed_steps_and_recovers():
    calls = []

    def solve(t, last, guess):
        calls.append((last.value, t))
        if abs(t - last.value) > 0.1:  # steps longer than 0.1 fail
            raise ConvergenceError("too long")
        return NewtonResult(np.array([t]), True, 3, -t, 0.0)

    options = ContinuationOptions(initial_step=0.4, min_step=1e-3)
    start = ContinuationState.start(np.array([0.0]), 0.0, 1.0, [0.5], options)
    done = list(continuation(solve, start, 0.0, 1.0, options))
    steps = [d.record for d in done]
    assert done[-1].state.x[0] == pytest.approx(1.0)
    assert done[-1].state.cuts == sum(s.cuts for s in steps) > 0
    values = [s.value for s in steps]
    assert 0.5 in values and values[-1] == 1.0  # landed exactly on the outputs
    assert np.all(np.diff([0.0] + values) <= 0.1 + 1e-12)
    assert any(s.cuts > 0 for s in steps)
    assert [s.output for s in steps].count(True) == 2


def test_continuation_reports_where_it_failed():
    def solve(t, last, guess):
        if t > 0.3:
            raise ConvergenceError("line search failed")
        return NewtonResult(np.array([t]), True, 2, 0.0, 0.0)

    options = ContinuationOptions(initial_step=0.1, min_step=0.01)
    with pytest.raises(ConvergenceError) as info:
        list(continuation(solve, ContinuationState.start(np.array([0.0]), 0.0, 1.0, (),
                                                         options), 0.0, 1.0, options))
    assert info.value.step is not None and 0.3 < info.value.value <= 0.4
    assert "line search failed" in str(info.value)


def test_energy_decreases_over_accepted_newton_steps():
    mesh = grid([[0, 10.0], [0, 1.0]], [10, 2], "quad9")
    params = {"shear_modulus": 1.0, "lame_lambda": 5.0}
    model = Model(mesh, {"all": UserMaterial(neo_hookean_W, params)},
                  [Clamp("left"), Prescribed("right", 1, 3.0)])
    system = build_potential(model)
    energies = []
    orig = system.energy

    def recording(u, load):
        e = orig(u, load)
        energies.append(e)
        return e

    system.energy = recording
    solver = EquilibriumSolver(system, NewtonOptions())
    x, _ = solver.dirichlet_predictor(LoadState(300.0, 1.0), 0.0, np.zeros(system.n_free))
    energies.clear()
    res = solver.solve(LoadState(300.0, 1.0), x)
    assert res.converged
    # the accepted energies are the running minima of the evaluated ones
    accepted = [energies[0]]
    for e in energies[1:]:
        if e <= accepted[-1]:
            accepted.append(e)
    assert len(accepted) >= 3 and np.all(np.diff(accepted) <= 1e-12 * abs(accepted[0]))


@pytest.mark.parametrize("name", ["pardiso", "superlu"])
def test_linear_solvers_solve_spd_and_detect_indefinite(name):
    import scipy.sparse as sp

    from hydrofold.solvers import NotPositiveDefinite, make_linear_solver
    solver = make_linear_solver(name)
    rng = np.random.default_rng(0)
    M = rng.normal(size=(30, 30))
    spd = sp.csr_matrix(M @ M.T + 30 * np.eye(30))
    indef = sp.csr_matrix(M + M.T)
    b = rng.normal(size=30)

    def fmt(A):
        return sp.triu(A, format="csr") if solver.storage == "upper" else A

    assert np.allclose(spd @ solver.solve(fmt(spd), b), b)
    with pytest.raises(NotPositiveDefinite):
        solver.solve(fmt(indef), b)
    assert np.allclose(spd @ solver.solve(fmt(spd), b), b)  # usable after a failure


def test_pardiso_uses_a_nested_dissection_ordering():
    import scipy.sparse as sp

    from hydrofold.solvers.linear import PardisoSolver, pardiso_available
    if not pardiso_available():
        pytest.skip("MKL is not installed")
    solver = PardisoSolver()
    A = sp.random(300, 300, 0.03, random_state=1)
    A = sp.csr_matrix(A @ A.T + 5 * sp.identity(300))
    solver.solve(sp.triu(A, format="csr"), np.ones(300))
    # MKL writes back the ordering it used: 2 = METIS, 3 = parallel METIS (0 would be AMD,
    # 2-3x slower factorizations of 3D meshes)
    assert solver.factorization.ordering in (2, 3)


def test_tangent_at_the_same_state_is_reused():
    mesh = grid([[0, 4.0], [0, 1.0]], [4, 1], "quad9")
    params = {"shear_modulus": 1.0, "lame_lambda": 2.0}
    model = Model(mesh, {"all": UserMaterial(neo_hookean_W, params)},
                  [Clamp("left")])
    system = build_potential(model)
    u = np.zeros(system.n_dofs)
    g1, K1 = system.gradient_and_tangent(u, 300.0)
    g2, K2 = system.gradient_and_tangent(u.copy(), 300.0)
    assert K2 is K1
    u[-1] = 1e-3
    g3, K3 = system.gradient_and_tangent(u, 300.0)
    assert K3 is not K1 and abs(g3 - g1).max() > 0


def test_prescribed_displacement_past_buckling_continues():
    """A strip pushed along its axis past Euler buckling: at the converged straight states the
    exact tangent is indefinite, so the Dirichlet predictor must fall back to the projected
    tangent instead of failing the run (it raised NotPositiveDefinite before). The end is free
    sideways (no lateral force): the buckled strip is Euler's elastica of a cantilever under an
    axial end load, x_tip / L = 2 E(k) / K(k) - 1, y_tip / L = 2 k / K(k)."""
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipk

    from hydrofold.materials import NeoHookean

    length, shortening = 10.0, 1.0
    mesh = grid([[0.0, length], [0.0, 0.5]], [20, 1], "quad9")
    model = Model(mesh, {"all": NeoHookean(E=1.0, nu=0.3)},
                  [Clamp("left"), Prescribed("right", 0, -shortening)])
    result = simulate(model, Schedule("load", 0.0, 1.0))
    assert result.steps[-1].load_factor == 1.0
    tip = result.steps[-1].displacement[mesh.nodes_of("right")].mean(axis=0)
    assert tip[0] == pytest.approx(-shortening)
    m = brentq(lambda m: 2 * ellipe(m) / ellipk(m) - 1 - (1 - shortening / length), 1e-9, 0.99)
    lateral = 2 * np.sqrt(m) / ellipk(m) * length  # 3.898 (inextensible, thin)
    assert abs(tip[1]) == pytest.approx(lateral, rel=0.02)


def test_residual_derivative_matches_the_change_of_the_residual():
    """d r / d T of the gel bilayer against the residual at two temperatures (a secant over
    0.02 K: agreement to the secant's own O(h^2) error), and d r / d s of a load schedule
    with prescribed values against the exact linear change."""
    structure = layered_beam(length=4.0, cells_along=8)
    pot = build_potential(structure.model)
    solver = EquilibriumSolver(pot, linear_solver="superlu")
    sched = Schedule("temperature", 300.0, 299.0)
    rng = np.random.default_rng(0)
    x = 1e-3 * rng.standard_normal(pot.n_free)
    d = solver.residual_derivative(sched, 299.5, x)
    free = pot.free_dofs

    def r(T):
        return pot.gradient(pot.full_vector(x, 1.0), T)[free]

    secant = (r(299.51) - r(299.49)) / 0.02
    assert np.linalg.norm(d) > 0
    assert np.linalg.norm(d - secant) <= 1e-5 * np.linalg.norm(d)
