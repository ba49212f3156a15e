"""Step control and Newton safeguards for paths that are only piecewise smooth (sliding
contact): the iteration target applies where the potential is smooth; a stalled Newton solve
extends its full steps; a slowly converging one may go on past its iteration cap."""

import numpy as np
import pytest
import scipy.sparse as sp

from hydrofold.errors import ConvergenceError
from hydrofold.solvers import ContinuationOptions, ContinuationState, NewtonOptions
from hydrofold.solvers.continuation import continuation, step_factor
from hydrofold.solvers.newton import NewtonResult, newton


def result(iterations, smooth=True):
    return NewtonResult(np.zeros(1), True, iterations, 0.0, 0.0, [1.0], smooth=smooth)


@pytest.mark.parametrize("iterations, smooth, factor", [
    (2, True, 1.5), (4, True, 1.5 ** 0.5), (8, True, 0.5), (5, True, 0.8),
    (2, False, 1.5), (5, False, 1.5), (6, False, 1.0), (40, False, 1.0)])
def test_step_factor_aims_only_where_the_potential_is_smooth(iterations, smooth, factor):
    opts = ContinuationOptions()
    assert step_factor(opts, 4, result(iterations, smooth)) == pytest.approx(factor)


def test_step_factor_without_an_aim_is_the_grow_after_easy_rule():
    opts = ContinuationOptions()
    assert step_factor(opts, 0, result(5)) == 1.5
    assert step_factor(opts, 0, result(6)) == 1.0


def _walk(smooth):
    """Steps of a path whose solves take 6 iterations at any step length (a floor above
    the target of 4, as along a sliding contact)."""
    def solve(value, last, guess):
        return NewtonResult(guess, True, 6, 0.0, 0.0, [1.0], smooth=smooth)

    opts = ContinuationOptions(initial_step=0.5, target_iterations=4)
    state = ContinuationState.start(np.zeros(1), 0.0, 16.0, (), opts)
    return [abs(d.record.value - v0) for d, v0 in
            _with_previous(continuation(solve, state, 0.0, 16.0, opts), 0.0)]


def _with_previous(steps, start):
    value = start
    for done in steps:
        yield done, value
        value = done.record.value


def test_an_iteration_floor_walks_a_smooth_path_down_but_not_a_contact_path():
    """On a smooth potential every step of 6 iterations shrinks the next by 4/6 down to the
    minimum (16/2000); where contact pairs are active the step keeps its size."""
    smooth = _walk(True)[:-1]  # the last step is shortened to land on the stop
    assert smooth[-1] == pytest.approx(16.0 / 2000.0) and len(smooth) > 1800
    contact = _walk(False)
    assert all(h == pytest.approx(0.5) for h in contact)  # 16 / 0.5 steps
    assert len(contact) == 32


def _quadratic(a, curvature_given):
    """E = a/2 |x|^2 in 3 unknowns, with a tangent that claims ``curvature_given``."""
    def energy(x):
        return 0.5 * a * float(x @ x)

    def gradient(x):
        return a * x

    def grad_tangent(x, projected):
        return a * x, sp.identity(x.size, format="csr") * curvature_given

    def solve(K, b, rtol=None):
        return b / K.diagonal()

    return energy, gradient, grad_tangent, solve


def test_a_stalled_newton_solve_extends_its_full_steps():
    """A tangent that overestimates the curvature 1000 times: every full step removes 0.1 %
    of the residual (a stall); doubling the accepted step while the energy falls reaches
    the minimum in a few iterations."""
    energy, gradient, grad_tangent, solve = _quadratic(1.0, 1000.0)
    x0 = np.array([1.0, -2.0, 0.5])
    res = newton(x0, energy, gradient, grad_tangent, solve, NewtonOptions(tangent="exact"))
    assert res.converged and res.iterations <= 20  # without: ~20,000
    assert np.max(np.abs(res.x)) < 1e-5  # from 2


def test_a_solve_whose_residual_keeps_falling_goes_on_past_its_cap():
    """A tangent 3 times too stiff converges linearly (residual x 2/3 an iteration): it
    needs about 50 iterations, more than ``max_iterations``; it goes on while the residual
    halves every 10 iterations, and stops with an error when the cap is final."""
    energy, gradient, grad_tangent, solve = _quadratic(1.0, 3.0)
    x0 = np.array([1.0, -2.0, 0.5])
    opts = NewtonOptions(tangent="exact", max_iterations=30, rtol=1e-10, atol=0.0)
    res = newton(x0, energy, gradient, grad_tangent, solve, opts)
    assert res.converged and 30 < res.iterations < 80
    with pytest.raises(ConvergenceError, match="no convergence in 30 iterations"):
        newton(x0, energy, gradient, grad_tangent, solve,
               NewtonOptions(tangent="exact", max_iterations=30, rtol=1e-10, atol=0.0,
                             snap_iterations=0))
