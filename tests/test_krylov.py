"""Factorization reuse, Newton-Krylov, and the continuation's tangent predictors."""

import numpy as np
import pytest
import scipy.sparse as sp

from hydrofold.materials import NeoHookean
from hydrofold.mesh import box
from hydrofold.model import Clamp, LoadState, Model, Prescribed
from hydrofold.solvers import (ContinuationOptions, ContinuationState, EquilibriumSolver,
                               NewtonOptions, Schedule, build_potential, continuation, simulate)
from hydrofold.solvers.continuation import AT_AIM, predictions
from hydrofold.solvers.linear import (KrylovSolver, make_linear_solver, pardiso_available,
                                      preconditioned_cg, symmetric_matvec)
from hydrofold.solvers.newton import NewtonResult, forcing_term
from hydrofold.structures import layered_beam

DIRECT = ["superlu"] + (["pardiso"] if pardiso_available() else [])


def spd_pair(n=40, seed=0, perturbation=1e-3):
    """An SPD matrix and a nearby SPD one (a Newton tangent one iteration later)."""
    rng = np.random.default_rng(seed)
    M = sp.random(n, n, 0.1, random_state=seed)
    A = sp.csr_matrix(M @ M.T + n * sp.identity(n))
    D = sp.diags(1.0 + perturbation * rng.standard_normal(n))
    return A, sp.csr_matrix(D @ A @ D), rng.standard_normal(n)


def stored(solver, A):
    return sp.triu(A, format="csr") if solver.storage == "upper" else A


@pytest.mark.parametrize("name", DIRECT)
def test_a_factorization_solves_further_right_hand_sides(name):
    solver = make_linear_solver(name)
    A, _, b = spd_pair()
    fact = solver.factorize(stored(solver, A))
    for k in range(3):
        rhs = np.roll(b, k)
        assert np.allclose(A @ fact.solve(rhs), rhs, rtol=0, atol=1e-10)
    assert solver.stats.factorizations == 1 and solver.stats.back_substitutions == 3
    solver.factorize(stored(solver, 2 * A))
    if name == "pardiso":  # one handle: the older factorization is gone
        assert fact.stale
        with pytest.raises(RuntimeError):
            fact.solve(b)


def test_preconditioned_cg_solves_spd_and_stops_at_non_positive_curvature():
    A, B, b = spd_pair()
    A_inv = np.linalg.inv(A.toarray())
    x, its, reason = preconditioned_cg(lambda v: B @ v, b, lambda r: A_inv @ r, 1e-10, 50)
    assert reason == "" and 1 < its <= 10
    assert np.linalg.norm(B @ x - b) <= 1e-10 * np.linalg.norm(b)
    # an indefinite matrix (one negative eigenvalue) preconditioned by an SPD inverse
    w, V = np.linalg.eigh(B.toarray())
    w[0] = -abs(w[-1])
    indefinite = (V * w) @ V.T
    x, its, reason = preconditioned_cg(lambda v: indefinite @ v, b, lambda r: A_inv @ r,
                                       1e-10, 50)
    assert x is None and reason == "curvature"


def test_symmetric_matvec_of_the_upper_triangle():
    A, _, b = spd_pair()
    assert np.allclose(symmetric_matvec(sp.triu(A, format="csr"), "upper")(b), A @ b)


@pytest.mark.parametrize("name", DIRECT)
def test_krylov_solver_refactorizes_only_when_cg_needs_too_many_iterations(name):
    krylov = KrylovSolver(make_linear_solver(name), rtol=1e-10, max_iterations=8)
    A, B, b = spd_pair()
    x = krylov.solve(stored(krylov, A), b)  # nothing to precondition with: factorizes
    assert krylov.stats.factorizations == 1
    x = krylov.solve(stored(krylov, B), b)  # the nearby matrix: CG on A's factorization
    assert krylov.stats.factorizations == 1 and krylov.stats.krylov_solves == 1
    assert np.linalg.norm(B @ x - b) <= 1e-10 * np.linalg.norm(b)
    _, far, _ = spd_pair(seed=1, perturbation=0.8)
    x = krylov.solve(stored(krylov, far), b)  # too far: CG gives up, a factorization
    assert krylov.stats.factorizations == 2 and krylov.stats.refactorizations["iterations"] == 1
    assert np.allclose(far @ x, b, rtol=0, atol=1e-10)


def test_forcing_term_is_loose_far_and_tight_near_convergence():
    assert forcing_term(1.0, None, 0.1, 1e-12) == 0.1
    assert forcing_term(1e-4, 1e-2, 0.1, 1e-14) == pytest.approx(0.9e-4)
    # never tighter than the Newton tolerance needs
    assert forcing_term(1e-9, 1e-5, 1e-3, 1e-10) == pytest.approx(0.05)


def cube_model(n=4):
    mesh = box(1, 1, 1, n, n, n, "hexahedron")
    return Model(mesh, {"all": NeoHookean(E=3 * 1.0 * (3 * 10 + 2) / (3 * 11), nu=10 / 22)},
                 [Clamp("xmin"), Prescribed("xmax", 0, 0.5)]), mesh


@pytest.mark.parametrize("name", DIRECT)
def test_newton_krylov_gives_the_direct_solution_with_fewer_factorizations(name):
    """The neo-Hookean cube of benchmarks/cube.py (n = 4) pulled in 5 load steps: the path
    with Newton-Krylov equals the direct one to the Newton tolerance, in a few factorizations
    (the CG systems are solved to Eisenstat-Walker tolerances)."""
    model, mesh = cube_model()
    pot = build_potential(model)
    sched = Schedule("load", 0.0, 1.0, steps=ContinuationOptions(initial_step=0.2,
                                                                 max_step=0.2))
    out = {}
    for method in ("direct", "krylov"):
        opts = NewtonOptions(tangent="exact", rtol=1e-10, linear_method=method)
        linear = make_linear_solver(name, mesh.points, pot.free_dofs, 3, method)
        res = simulate(pot, sched, opts, linear)
        out[method] = (res.displacement, sum(st.record.iterations for st in res.steps),
                       linear.stats)
    u_d, its_d, stats_d = out["direct"]
    u_k, its_k, stats_k = out["krylov"]
    assert np.max(np.abs(u_k - u_d)) <= 1e-8 * np.max(np.abs(u_d))
    assert stats_d.factorizations >= its_d  # one per iteration (+ the tangents)
    assert stats_k.krylov_solves > 0 and stats_k.factorizations < stats_d.factorizations / 2
    assert its_k <= 1.5 * its_d  # inexact steps cost a few more Newton iterations


def test_path_tangent_is_the_derivative_of_the_converged_path():
    """dx/dT from K dx = -dr/dT at a converged bilayer state against a central difference of
    two tightly converged states 0.02 K apart (agreement to the difference's O(h^2))."""
    structure = layered_beam(length=4.0, cells_along=8)
    pot = build_potential(structure.model)
    opts = NewtonOptions(rtol=1e-13, atol=1e-15, xtol=1e-15, max_iterations=60)
    solver = EquilibriumSolver(pot, opts, "superlu")
    sched = Schedule("temperature", 300.0, 299.0)

    def state(T, x0):
        return solver.solve(LoadState(T, 1.0), x0).x

    x = state(299.5, np.zeros(pot.n_free))
    v = solver.path_tangent(sched, 299.5, x)
    fd = (state(299.51, x) - state(299.49, x)) / 0.02
    assert np.linalg.norm(v) > 0
    assert np.linalg.norm(v - fd) <= 1e-4 * np.linalg.norm(v)


def test_hermite_predictor_is_exact_on_a_quadratic_path():
    a, b, c = np.array([1.0, -2.0]), np.array([0.5, 3.0]), np.array([-4.0, 1.0])

    def path(t):
        return a + b * t + c * t * t

    state = ContinuationState(0.3, path(0.3), 0.1, (1.0,), 2, previous_value=0.1,
                              previous_x=path(0.1))
    tangent = b + 2 * c * 0.3
    for predictor, exact in (("hermite", True), ("tangent", False), ("extrapolate", False)):
        guess = predictions(ContinuationOptions(predictor=predictor), state, 0.55, tangent)[0]
        error = np.linalg.norm(guess - path(0.55))
        assert (error < 1e-12) == exact, predictor
    # the tangent predictor errs by c h^2; the secant by c h (h + h_prev)
    tangent_guess = predictions(ContinuationOptions(predictor="tangent"), state, 0.55,
                                tangent)[0]
    assert np.allclose(tangent_guess - path(0.55), -c * 0.25**2)


def test_step_control_scales_steps_to_the_target_iterations():
    """A solve whose iterations grow with the step: the steps settle about where they take
    the target; a step over the target shrinks by target / iterations (at least by cut), one
    at the target grows by grow^AT_AIM (1/2), one under it by grow."""
    def solve(value, last, guess):
        h = abs(value - last.value)
        return NewtonResult(guess, True, int(np.ceil(h / 0.05)), 0.0, 0.0, [1.0])

    opts = ContinuationOptions(initial_step=0.5, target_iterations=4, max_step=1.0)
    state = ContinuationState.start(np.zeros(1), 0.0, 10.0, (), opts)
    sizes = []
    for done in continuation(solve, state, 0.0, 10.0, opts):
        sizes.append(done.state.step)
        if len(sizes) == 6:
            break
    # 0.5 K takes 10 iterations: cut by 0.5 (the floor), then 0.25 -> 5 its -> x0.8, 0.2 ->
    # exactly 4 -> x1.5^(1/2), 0.245 -> 5 -> x0.8, ...
    assert sizes[0] == pytest.approx(0.25)
    assert sizes[1] == pytest.approx(0.2)
    assert AT_AIM == 0.5
    assert sizes[2] == pytest.approx(0.2 * 1.5**0.5)
    assert sizes[3] == pytest.approx(0.2 * 1.5**0.5 * 0.8)
    assert all(0.15 < s < 0.25 for s in sizes[1:])  # about where a step takes 4


def test_step_control_grows_steps_that_take_fewer_than_the_target():
    """A solve that takes 2 iterations at any step: each step grows by grow up to max_step."""
    def solve(value, last, guess):
        return NewtonResult(guess, True, 2, 0.0, 0.0, [1.0])

    opts = ContinuationOptions(initial_step=0.1, target_iterations=4, max_step=1.0)
    state = ContinuationState.start(np.zeros(1), 0.0, 10.0, (), opts)
    sizes = [done.state.step for done in continuation(solve, state, 0.0, 10.0, opts)][:6]
    assert sizes == pytest.approx([0.15, 0.225, 0.3375, 0.50625, 0.759375, 1.0])


@pytest.mark.slow
def test_bilayer_path_takes_at_most_six_newton_iterations_per_step():
    """The benchmarks/bilayer.py problem (quad9 80 x 4, 300 -> 290 K) with the default
    predictor and step control (183 iterations in 16 steps before them)."""
    structure = layered_beam(cells_along=80, cells_per_layer=[2, 2], clamp="left")
    res = simulate(structure.model, Schedule("temperature", 300.0, 290.0))
    its = [st.record.iterations for st in res.steps[1:]]
    assert np.mean(its) <= 6.0 and sum(its) < 150
