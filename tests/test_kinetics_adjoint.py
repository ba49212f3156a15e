"""The discrete adjoint of a kinetic path (hydrofold.solvers.kinetics_adjoint) against central
finite differences of the whole path along the same fixed times.

The bilayer: plane strain, quad9, 3 x 3 cells on [0, 3] x [0, 1], the gel (two rows, y < 0.5)
under a passive neo-Hookean layer (one row), clamped at the left end, every free gel facet
immersed; cooled from 300 K by a ramp to 294 K at t = 4, then held, over 8 fixed steps to
t = 6 (the ramp's end is a breakpoint the steps land on). Then the strip with the gel on top
(the polymer's two rows below), bent down onto a floor: the contact barrier (fixed
stiffness) active from step 3 on. The objective reads the tip's rise at two steps and mu at
an interface node (a free mu node) at a third, so that both parts of the multipliers and the
cross term between steps (the start's content and mobility) carry it. Also: the sweep
without the cross term is wrong, a derived (stress-free) mu chained through the bath's
derivative, and a time integral along a path of the step control.
"""

from dataclasses import replace

import numpy as np
import pytest

from hydrofold.materials import NeoHookean, lame_from_young
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.mesh import grid
from hydrofold.model import Clamp, ContactOptions, Model
from hydrofold.solvers import (ContinuationOptions, History, KineticProblem, NewtonOptions,
                               TimeSchedule, simulate_kinetics)
from hydrofold.solvers.kinetics_adjoint import (CheckpointedPath, KineticAdjoint, KineticPath,
                                                follow_times, trapezoid_weights)

# mu given: the gel parameters' gradients are partial derivatives at fixed mu, and mu's
# (a shift of the bath) is one of its own; a derived mu is chained (the last test)
MU = PNIPAMGel.pnipam().chemical_potential
BASE = {"E": 0.05, "diffusivity": 1.0, "nv": 0.01, "lambda0": 1.5, "a0": -12.947, "mu": MU}
TIGHT = NewtonOptions(rtol=1e-13, atol=1e-15)
TIMES = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0)
SCHEDULE = TimeSchedule(stop=6.0, temperature=History(((0.0, 300.0), (4.0, 294.0))))
TOL = 1e-6


def bilayer(contact=False, **values):
    v = {**BASE, **values}
    gel = PNIPAMGel.pnipam(mu=v["mu"], diffusivity=v["diffusivity"], nv=v["nv"],
                           lambda0=v["lambda0"], a0=v["a0"])
    polymer = NeoHookean(E=v["E"], nu=0.3)
    mesh = grid([[0.0, 3.0], [0.0, 0.5, 1.0]], [3, [2, 1]], "quad9")
    if not contact:
        return Model(mesh, {"y0": gel, "y1": polymer}, [Clamp("left")])
    # the gel on top: it swells on cooling and bends the strip down onto a floor
    floor = ContactOptions(floor=((0.0, -0.55), (0.0, 1.0)), dhat=0.1, stiffness=1e-2)
    return Model(mesh, {"y0": polymer, "y1": gel}, [Clamp("left")], contact=floor)


class Objective:
    """J = u_y(tip, step 3) + u_y(tip, step 7) + 100 mu(interface node, step 5)."""

    def __init__(self, model, problem):
        pts = model.mesh.points
        tip = int(np.argmin(np.sum((pts - [3.0, 1.0]) ** 2, axis=1)))
        self.dof = 2 * tip + 1
        node = int(np.argmin(np.sum((pts - [2.0, 0.5]) ** 2, axis=1)))
        gel = problem.gel
        self.mu_node = int(gel.mu_index[node])
        assert self.mu_node in gel.free_mu  # an interface node: sealed, mu is an unknown
        self.n_dofs, self.n_mu = model.dofs.n_dofs, gel.n_mu

    def value(self, path):
        return (path.fields(3)[0][self.dof] + path.fields(7)[0][self.dof]
                + 100.0 * path.fields(5)[1][self.mu_node])

    def gradient(self):
        du = np.zeros(self.n_dofs)
        du[self.dof] = 1.0
        dmu = np.zeros(self.n_mu)
        dmu[self.mu_node] = 100.0
        return {3: (du, None), 7: (du, None), 5: (None, dmu)}


def path_of(contact=False, times=TIMES, **values):
    model = bilayer(contact, **values)
    problem = KineticProblem(model, linear_solver="superlu")
    return model, problem, follow_times(problem, SCHEDULE, times, TIGHT)


def gradients(sens, contact=False):
    """The region totals of dJ/dp: Young's modulus of the polymer (both Lame parameters are
    linear in E) and the gel's parameters."""
    gel, polymer = ("y1", "y0") if contact else ("y0", "y1")
    p = sens.parameters
    G, lam = lame_from_young(1.0, 0.3)
    out = {"E": float(np.sum(p[polymer]["shear_modulus"]) * G
                      + np.sum(p[polymer]["lame_lambda"]) * lam)}
    out.update({k: float(np.sum(p[gel][k])) for k in BASE if k not in ("E", "mu")})
    out["mu"] = sens.bath
    return out


def central_difference(objective, name, contact=False, **fixed):
    # lambda0 on the floor: the difference's truncation error at 1e-4 is 2e-6
    h = {"a0": 1e-5, "lambda0": 1.5e-5, "mu": 1e-6}.get(name, 1e-4 * abs(BASE[name]))
    plus = objective.value(path_of(contact, **fixed, **{name: BASE[name] + h})[2])
    minus = objective.value(path_of(contact, **fixed, **{name: BASE[name] - h})[2])
    return (plus - minus) / (2.0 * h)


@pytest.fixture(scope="module")
def free_strip():
    model, problem, path = path_of()
    objective = Objective(model, problem)
    adjoint = KineticAdjoint(path)
    sens = adjoint.sensitivities(objective.gradient())
    return objective, path, gradients(sens), {}


@pytest.mark.parametrize("name", list(BASE))
def test_path_gradient_matches_central_differences(free_strip, name):
    """dJ/dE of the polymer, dJ/dD of the gel (through the mobility only), the gel's Nv,
    lambda0 and chi's A0 at fixed mu, and mu (the bath's: the immersed values and the
    initial equilibrium): the adjoint against central differences of the whole path."""
    objective, path, grad, fd = free_strip
    assert np.allclose(path.times, (0.0,) + TIMES)
    fd[name] = central_difference(objective, name)
    assert abs(fd[name]) > 1e-3
    assert grad[name] == pytest.approx(fd[name], rel=TOL)


class WithoutCrossTerm(KineticAdjoint):
    """The sweep with (dR_{n+1}/du_n)^T lambda_{n+1} dropped: every step as if it were an
    equilibrium of its own."""

    def _work(self, n, step, lam, out):
        super()._work(n, step, lam, out)
        return np.zeros(self.gel.n_free_u)


def test_the_cross_term_between_steps_carries_the_history(free_strip):
    """Without the cross term the gradient is wrong by far more than the tolerance: the test
    above can fail."""
    objective, path, grad, fd = free_strip
    wrong = gradients(WithoutCrossTerm(path).sensitivities(objective.gradient()))
    for name in ("E", "diffusivity"):
        exact = fd.get(name) or central_difference(objective, name)
        assert abs(wrong[name] - exact) > 1e-2 * abs(exact), name


@pytest.fixture(scope="module")
def on_the_floor():
    model, problem, path = path_of(contact=True)
    objective = Objective(model, problem)
    contact = problem.terms[-1]
    assert contact.name == "contact"
    active = [contact.n_active(path.fields(n)[0]) for n in range(len(path))]
    assert active[:3] == [0, 0, 0] and min(active[3:]) > 0
    sens = KineticAdjoint(path).sensitivities(objective.gradient())
    return objective, path, gradients(sens, contact=True)


@pytest.mark.parametrize("name", list(BASE))
def test_path_gradient_with_the_contact_floor_active(on_the_floor, name):
    """The bilayer pressed onto the floor by its own swelling: the barrier's exact Hessian
    in every step's tangent."""
    objective, path, grad = on_the_floor
    fd = central_difference(objective, name, contact=True)
    assert abs(fd) > 1e-3
    assert grad[name] == pytest.approx(fd, rel=TOL)


@pytest.mark.parametrize("name", ["lambda0", "a0"])
def test_a_derived_mu_chains_through_the_bath(name):
    """mu = None (stress free at T_ref: it moves with lambda0 and A0): the total derivative
    is the partial one plus the bath's times dmu/dp."""
    model, problem, path = path_of(mu=None)
    objective = Objective(model, problem)
    grad = gradients(KineticAdjoint(path).sensitivities(objective.gradient()))
    h = 1e-6
    mu = [PNIPAMGel.pnipam(**{name: BASE[name] + s * h}).stress_free_mu() for s in (1, -1)]
    total = grad[name] + grad["mu"] * (mu[0] - mu[1]) / (2.0 * h)
    fd = central_difference(objective, name, mu=None)
    assert abs(grad["mu"] * (mu[0] - mu[1]) / (2.0 * h)) > 0.1 * abs(fd)  # the chain matters
    assert total == pytest.approx(fd, rel=TOL)


def test_time_integral_along_a_path_of_the_step_control():
    """A path of simulate_kinetics with its own step control (grown steps) recorded by
    KineticPath.from_result, J = int u_y(tip) dt by the trapezoidal rule over its steps (the
    initial equilibrium's share included), against differences of paths on its times."""
    model = bilayer()
    problem = KineticProblem(model, linear_solver="superlu")
    steps = ContinuationOptions(initial_step=0.2, grow=1.5, max_step=1.5)
    result = simulate_kinetics(problem, replace(SCHEDULE, steps=steps), TIGHT)
    path = KineticPath.from_result(result)
    times = path.times[1:]
    assert len(set(np.round(np.diff(path.times), 9))) > 3  # the steps grew
    dof = Objective(model, problem).dof
    w = trapezoid_weights(path.times)

    def value(p):
        return sum(w[n] * p.fields(n)[0][dof] for n in range(len(p)))

    dJ = {}
    for n in range(len(path)):
        du = np.zeros(model.dofs.n_dofs)
        du[dof] = w[n]
        dJ[n] = (du, None)
    grad = gradients(KineticAdjoint(path).sensitivities(dJ))
    assert value(path) == pytest.approx(value(path_of(times=times)[2]), rel=1e-10)
    for name in ("E", "diffusivity"):
        h = 1e-4 * BASE[name]
        fd = (value(path_of(times=times, **{name: BASE[name] + h})[2])
              - value(path_of(times=times, **{name: BASE[name] - h})[2])) / (2.0 * h)
        assert grad[name] == pytest.approx(fd, rel=TOL), name


# ---------------------------------------------------------------- reference coordinates
def moved_path(field, s, contact=False):
    """The path of the bilayer whose reference nodes are moved by ``s * field(X)``."""
    model = bilayer(contact)
    mesh = model.mesh
    moved = replace(model, mesh=replace(mesh, points=mesh.points + s * field(mesh.points)))
    problem = KineticProblem(moved, linear_solver="superlu")
    return moved, problem, follow_times(problem, SCHEDULE, TIMES, TIGHT)


#: Fields dX/ds: the strip's length (x stretched, 3 -> 3 + s), the thickness (every layer
#: scaled: the gel's depth moves with it) and a smooth distortion of every cell (curved
#: edges, the clamped nodes moved too).
FIELDS = {
    "length": lambda X: np.column_stack([X[:, 0] / 3.0, 0.0 * X[:, 1]]),
    "thickness": lambda X: np.column_stack([0.0 * X[:, 0], X[:, 1]]),
    "distortion": lambda X: 0.2 * np.column_stack([np.sin(2.0 * X[:, 0] + X[:, 1]),
                                                   np.cos(X[:, 0] - 3.0 * X[:, 1])]),
}


@pytest.fixture(scope="module", params=[False, True], ids=["free", "floor"])
def coordinate_gradient(request):
    contact = request.param
    model, problem, path = moved_path(FIELDS["length"], 0.0, contact)
    objective = Objective(model, problem)
    sens = KineticAdjoint(path).sensitivities(objective.gradient(), coordinates=True)
    return contact, objective, sens.coordinates


@pytest.mark.parametrize("name", list(FIELDS))
def test_coordinate_gradient_matches_central_differences(coordinate_gradient, name):
    """dJ/ds = sum_nodes dJ/dX . dX/ds (the gel's residual through dN/dX and dV of both
    interpolations, the start's content and mobility; the passive polymer's; the contact
    barrier's on the floor) against central differences of whole paths on the moved mesh."""
    contact, objective, dJdX = coordinate_gradient
    X = bilayer(contact).mesh.points
    adjoint = float(np.sum(dJdX * FIELDS[name](X)))
    h = 1e-4
    plus = objective.value(moved_path(FIELDS[name], h, contact)[2])
    minus = objective.value(moved_path(FIELDS[name], -h, contact)[2])
    fd = (plus - minus) / (2.0 * h)
    assert abs(fd) > 1e-3
    assert adjoint == pytest.approx(fd, rel=TOL)


class WithoutGelCoordinates(KineticAdjoint):
    """The sweep with the gel's share of dR/dX left out (only the passive and contact
    terms'): what a design would get by reusing the equilibrium adjoint's coordinate work."""

    def _work(self, n, step, lam, out):
        saved = self.gel.residual_work_coordinates
        self.gel.residual_work_coordinates = lambda *a: np.zeros(self.problem.mesh.points.shape)
        try:
            return super()._work(n, step, lam, out)
        finally:
            self.gel.residual_work_coordinates = saved


def test_the_gel_share_of_the_coordinate_gradient_matters():
    """Without the gel's dR/dX the coordinate gradient is far off: the test above can
    fail."""
    model, problem, path = moved_path(FIELDS["thickness"], 0.0)
    objective = Objective(model, problem)
    exact = KineticAdjoint(path).sensitivities(objective.gradient(), coordinates=True)
    wrong = WithoutGelCoordinates(path).sensitivities(objective.gradient(), coordinates=True)
    V = FIELDS["thickness"](model.mesh.points)
    a, b = float(np.sum(exact.coordinates * V)), float(np.sum(wrong.coordinates * V))
    assert abs(a - b) > 0.1 * abs(a)


@pytest.mark.parametrize("contact", [False, True])
def test_a_checkpointed_path_gives_the_same_gradient_with_bounded_memory(contact):
    """A path that keeps every third state (CheckpointedPath) and recomputes the others in
    segments for the backward sweep: the recomputed states are the stored path's bit for bit
    (the resumed continuation takes the same steps), the sensitivities equal the stored
    path's, and no more than two segments and the checkpoints are held at once."""
    model = bilayer(contact)
    problem = KineticProblem(model, linear_solver="superlu")
    full = follow_times(problem, SCHEDULE, TIMES, TIGHT)
    cut = follow_times(KineticProblem(model, linear_solver="superlu"), SCHEDULE, TIMES,
                       TIGHT, segment=3)
    assert isinstance(cut, CheckpointedPath) and cut.states == ()
    assert sorted(cut.checkpoints) == [0, 3, 6] and len(cut) == len(full) == 9
    np.testing.assert_array_equal(cut.times, full.times)
    objective = Objective(model, problem)
    a = KineticAdjoint(full).sensitivities(objective.gradient())
    b = KineticAdjoint(cut).sensitivities(objective.gradient())
    ga, gb = gradients(a, contact), gradients(b, contact)
    for name in ga:
        assert gb[name] == pytest.approx(ga[name], rel=1e-12, abs=1e-15), name
    assert len(cut._held) <= 2 and b.multipliers == ()
    # the objective's last state is step 7: segments 6 and 3 and 0 were recomputed once each
    assert sorted(cut.recomputed) == [0, 3, 6]
    for n in range(len(full)):
        np.testing.assert_array_equal(cut.state(n), full.state(n))
