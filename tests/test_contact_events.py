"""Contact events: strips whose ends meet, rolls of several turns and their measures.

The roll measures are checked on exact shapes (a circle and the involute of a circle, whose
turns, radius and gap between turns are known in closed form); the solver is checked on the
runs that used to stall at a contact event (docs/contact.md, "Contact events").
"""

from __future__ import annotations

from dataclasses import replace

import ipctk
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from hydrofold.analysis.shapes import (_stations, measure, roll_measures, section_rotations,
                                      shape_measures)
from hydrofold.errors import ConvergenceError
from hydrofold.contact.barrier import STIFFNESS_KEY
from hydrofold.solvers import (ContinuationOptions, ContinuationState, NewtonOptions, Schedule,
                               build_potential, newton, simulate)
from hydrofold.solvers.potential import TotalPotential
from hydrofold.structures import BUILDERS
from hydrofold.structures.structure import RollGeometry


def _strip_on_curve(mesh, length, thickness, centre_fn, normal_fn, t0, t1):
    """Displacement ``(n_nodes, 2)`` that maps the straight strip ``x in [0, length]``,
    ``y in [0, thickness]`` onto a curve: station x goes to parameter
    ``t = t0 + (t1 - t0) x / length`` and the section to ``centre(t) + (y - h/2) n(t)``."""
    X = mesh.points
    t = t0 + (t1 - t0) * X[:, 0] / length
    x = centre_fn(t) + (X[:, 1] - 0.5 * thickness)[:, None] * normal_fn(t)
    return x - X


@pytest.mark.parametrize("turns", [0.75, 1.0, 2.5])
def test_roll_measures_of_a_circle(turns):
    """A strip laid on a circle of mid radius R: turns exact, hollow radius R - h/2, and
    (past one turn) zero gap: the turns lie on each other's mid-lines, so the clear gap
    is minus the thickness."""
    R, h = 2.0, 0.4
    st = BUILDERS["swiss_roll"](length=2 * np.pi * R * turns, cells_along=200 * turns,
                               layers=(("gel", 0.2, "gel"), ("polymer", 0.2, 0.05)))
    L = st.geometry.length

    def centre(t):
        return R * np.column_stack([np.sin(t), 1.0 - np.cos(t)])

    def normal(t):  # inward normal: the section's +y turns with the tangent
        return np.column_stack([-np.sin(t), np.cos(t)])

    u = _strip_on_curve(st.model.mesh, L, h, centre, normal, 0.0, 2 * np.pi * turns)
    m = shape_measures(st.geometry, st.model.mesh, u)
    assert m["turns"] == pytest.approx(turns, rel=1e-9)
    assert m["inner_radius"] == pytest.approx(R - 0.5 * h, rel=1e-4)
    if turns >= 1.0:
        assert m["layer_gap"] == pytest.approx(-h, abs=1e-6)
    else:
        assert "layer_gap" not in m


def test_roll_measures_of_an_involute():
    """The involute of a circle of radius a, c(t) = a (cos t + t sin t, sin t - t cos t),
    has tangent angle t, radius of curvature a t, and its turns are exactly 2 pi a apart
    along the normal: a strip of thickness h laid on it has gap 2 pi a - h between turns,
    (t1 - t0) / 2 pi turns and inner radius a (t0 + pi) - h / 2 (the mean radius of
    curvature of the first turn)."""
    a, h, t0, t1 = 0.3, 0.5, 4.0, 4.0 + 2 * np.pi * 2.25
    st = BUILDERS["swiss_roll"](length=30.0, cells_along=600)

    def centre(t):
        return a * np.column_stack([np.cos(t) + t * np.sin(t), np.sin(t) - t * np.cos(t)])

    def normal(t):
        return np.column_stack([-np.sin(t), np.cos(t)])

    thickness = st.geometry.thickness
    assert thickness == pytest.approx(h)
    u = _strip_on_curve(st.model.mesh, st.geometry.length, h, centre, normal, t0, t1)
    m = shape_measures(st.geometry, st.model.mesh, u)
    assert m["turns"] == pytest.approx(2.25, rel=1e-9)
    assert m["inner_radius"] == pytest.approx(a * (t0 + np.pi) - h / 2, rel=1e-4)
    assert m["layer_gap"] == pytest.approx(2 * np.pi * a - h, rel=1e-4)
    assert m["layer_gap_min"] == pytest.approx(2 * np.pi * a - h, rel=1e-4)
    # the same numbers from the roll's far end (the inner end is found, not assumed)
    rev = roll_measures(*(np.asarray(v)[::-1] for v in _midline(st, u)))
    assert rev["inner_radius"] == pytest.approx(m["inner_radius"], rel=1e-9)
    assert rev["turns"] == pytest.approx(m["turns"], rel=1e-12)


def _midline(st, u):
    mesh = st.model.mesh
    _, bot, top = _stations(mesh.points, np.arange(mesh.n_nodes), 0.0, st.geometry.thickness)
    x = mesh.points + u
    return (0.5 * (x[bot] + x[top]), section_rotations(mesh.points, u, bot, top),
            np.linalg.norm(x[top] - x[bot], axis=1))


def test_roll_geometry_is_a_beam_geometry():
    st = BUILDERS["swiss_roll"](smoke=True)
    assert isinstance(st.geometry, RollGeometry)
    m = shape_measures(st.geometry, st.model.mesh, np.zeros_like(st.model.mesh.points))
    assert m["turns"] == 0.0 and "end_rotation_deg" in m


# ------------------------------------------------------------------ through contact events
class IntersectionWatch:
    """An energy term that adds nothing and records, at every state Newton evaluates the
    energy at (every line-search trial, so every accepted iterate), whether the contact
    surface intersects itself there."""

    name = "watch"

    def __init__(self, contact):
        self.contact = contact
        self.states = 0
        self.intersecting = 0

    def value(self, u, load):
        self.states += 1
        self.intersecting += bool(self.contact.has_intersections(u))
        return 0.0

    def gradient(self, u, load):
        return np.zeros(self.contact.n_dofs)

    def hessian(self, u, load, projected=False, storage="upper"):
        return None

    def max_step(self, u, du):
        return 1.0

    def begin_solve(self, u, load, force):
        pass

    def smooth(self, u):
        return True


def watched(model):
    """(total potential with an :class:`IntersectionWatch`, the watch)."""
    pot = build_potential(model)
    watch = IntersectionWatch(pot.term("contact"))
    return TotalPotential(pot.elastic, [*pot.terms[1:], watch]), watch


def follow(structure, schedule):
    """Follow ``structure`` along ``schedule`` with every evaluated state watched; returns
    (result, watch, measures of the last step)."""
    pot, watch = watched(structure.model)
    result = simulate(pot, schedule, linear_solver="superlu")
    return result, watch, measure(structure, result.displacement)


# ------------------------------------------------------------------ the snap allowance
def _travel_problem(stiffness):
    """E(x) = sqrt(1 + x^2) from x = 100 with the tangent ``stiffness * I``: each Newton step
    moves x by about 1/stiffness towards 0 while the energy falls steadily by as much (a
    solve that must travel far, as after a contact slips off a corner)."""
    def energy(x):
        return float(np.sqrt(1.0 + x @ x))

    def gradient(x):
        return x / np.sqrt(1.0 + x @ x)

    def gradient_and_tangent(x, projected):
        return gradient(x), sp.identity(x.size, format="csr") * stiffness

    return np.array([100.0]), energy, gradient, gradient_and_tangent


def _solve(K, b, rtol=None):  # a direct solve: Newton's forcing term does not apply
    return spla.spsolve(sp.csc_matrix(K), b).reshape(b.shape)


def _unit_moves(x, dx):
    """A step cap of one unit of travel (as a CCD bound caps a contact's slide), so that a
    stalled solve cannot extend its steps."""
    return min(1.0, 1.0 / max(float(np.max(np.abs(dx))), 1e-300))


def test_a_solve_that_keeps_falling_goes_on_past_max_iterations():
    x0, energy, gradient, grad_tangent = _travel_problem(1.0)
    opts = NewtonOptions(max_iterations=30, tangent="exact")
    res = newton(x0, energy, gradient, grad_tangent, _solve, opts, _unit_moves)
    assert res.converged and 100 < res.iterations <= 30 + opts.snap_iterations
    assert abs(res.x[0]) < 1e-8
    with pytest.raises(ConvergenceError, match="no convergence in 30 iterations"):
        newton(x0, energy, gradient, grad_tangent, _solve, replace(opts, snap_iterations=0),
               _unit_moves)


def test_a_stalled_solve_travels_by_extending_its_steps():
    """Without a step cap the same travel doubles its accepted full steps (a stall: the
    tangent claims the curvature 1 where it is 1e-6) and arrives within max_iterations."""
    x0, energy, gradient, grad_tangent = _travel_problem(1.0)
    res = newton(x0, energy, gradient, grad_tangent, _solve,
                 NewtonOptions(max_iterations=30, tangent="exact", snap_iterations=0))
    assert res.converged and res.iterations < 30 and abs(res.x[0]) < 1e-8


def test_a_solve_that_stagnates_stops_at_max_iterations():
    """Steps of 1e-13 (1e-10 when a stall extends them 1024 times): the energy falls by at
    most 1e-9 per 10 iterations, under snap_decrease (1e-8) of its size (100): no allowance."""
    x0, energy, gradient, grad_tangent = _travel_problem(1e13)
    with pytest.raises(ConvergenceError, match="no convergence in 30 iterations"):
        newton(x0, energy, gradient, grad_tangent, _solve,
               NewtonOptions(max_iterations=30, tangent="exact"))


# ------------------------------------------------------------------ the two stalled runs
def test_the_barrier_runs_on_one_thread_and_repeats_a_contact_solve_exactly():
    """ipctk's parallel reductions sum in a varying order; on one thread the same contact
    path is the same to the last bit."""
    st = BUILDERS["layered_beam"](length=8.0, cells_along=8, clamp="left", contact=True)
    pot = build_potential(st.model)
    assert ipctk.get_num_threads() == 1
    sched = Schedule("temperature", 300.0, 299.0, steps=ContinuationOptions(initial_step=1.0))
    a = simulate(pot, sched, linear_solver="superlu").displacement
    b = simulate(build_potential(st.model), sched, linear_solver="superlu").displacement
    assert np.array_equal(a, b) and np.abs(a).max() > 0.1


def test_free_strip_ends_meet_corner_to_corner_and_slide_past():
    """A free strip of length 30 (coarse: 30 cells along) curls both ends up until they meet
    near 294.7 K, corner on corner (the inner corner of one end on the outer corner of the
    other); that branch ends there and the ends snap past each other (docs/contact.md,
    "Contact events"). The path used to stall at 294.70 K."""
    st = BUILDERS["layered_beam"](length=30.0, cells_along=30, contact=True)
    result, watch, m = follow(st, Schedule("temperature", 300.0, 294.0,
                                           steps=ContinuationOptions(initial_step=1.0)))
    assert result.steps[-1].temperature == 294.0
    assert watch.states > 100 and watch.intersecting == 0
    # the ends have slid past each other: 7 apart instead of one thickness
    assert m["tip_distance_relative"] > 0.1 and not m["intersecting"]
    assert 0.0 < m["min_surface_distance"]


@pytest.mark.slow
def test_free_strip_of_length_30_rolls_to_284_K():
    """The run of the issue: 60 cells along, 300 -> 284 K (used to stall at 294.69 K where
    the two ends meet)."""
    st = BUILDERS["layered_beam"](length=30.0, cells_along=60, contact=True)
    result, watch, m = follow(st, Schedule("temperature", 300.0, 284.0))
    assert result.steps[-1].temperature == 284.0
    assert watch.states > 100 and watch.intersecting == 0
    assert not m["intersecting"] and m["min_surface_distance"] > 0.0
    assert m["end_rotation_deg"] > 360.0


@pytest.mark.slow
def test_runfiles_strip_cooled_on_to_284_K():
    """The clamped strip of docs/runfiles.md (20 long, 40 cells along) cooled on to 284 K: its
    tip reaches the clamped root corner on corner near 289.1 K and slides past it (it used to
    stall at 289.08 K)."""
    st = BUILDERS["layered_beam"](length=20.0, cells_along=40, clamp="left", contact=True)
    sched = Schedule("temperature", 300.0, 284.0, (296.0, 293.0),
                     steps=ContinuationOptions(initial_step=0.5))
    result, watch, m = follow(st, sched)
    assert result.steps[-1].temperature == 284.0
    assert watch.states > 100 and watch.intersecting == 0
    assert not m["intersecting"] and m["min_surface_distance"] > 0.0
    assert m["end_rotation_deg"] > 450.0


def _doubling_potential(model):
    """The potential of ``model`` whose barrier stiffness doubles while the gap is below 0.9
    ``dhat`` and closing (ipctk's rule at a gap a path reaches; at its 1e-9 of the body the
    stiffness does not change on this path)."""
    pot = build_potential(model)
    term = pot.term("contact")
    term.doubling_gap = 0.9 * term.dhat / term.bbox_diagonal
    return pot


def test_a_path_resumed_in_contact_goes_on_as_the_uninterrupted_one():
    """The barrier stiffness is part of the continuation state: from the state (a checkpoint,
    through to_arrays / from_arrays) of a step in contact after kappa was raised, a fresh
    model follows the rest of the path bit for bit; the same state without its adapted
    numbers (a checkpoint of before) goes on with the initial kappa, another path."""
    st = BUILDERS["layered_beam"](length=30.0, cells_along=30, contact=True)
    # to 293 K from steps of 0.5 K: kappa is raised at 296.2 K and again at 293.8 K, so steps
    # in contact follow the first raise
    sched = Schedule("temperature", 300.0, 293.0, steps=ContinuationOptions(initial_step=0.5))
    pot = _doubling_potential(st.model)
    whole = simulate(pot, sched, linear_solver="superlu")
    term = pot.term("contact")
    kappa = [s.continuation.adapted[STIFFNESS_KEY] for s in whole.steps]
    assert kappa[0] == term.initial_stiffness and kappa[-1] >= 2 * kappa[0]
    raised = next(k for k, v in enumerate(kappa) if v > kappa[0])
    start = whole.steps[raised + 1]  # after the raise, in contact, before the end
    assert term.n_active(pot.full_vector(start.continuation.x, 1.0)) > 0
    assert start.record.value > 293.0
    state = ContinuationState.from_arrays(start.continuation.to_arrays())
    # (the minimum distance is NaN where no pair was within reach at the solve's start)
    assert state.adapted.keys() == start.continuation.adapted.keys()
    assert all(np.array_equal(state.adapted[k], start.continuation.adapted[k], equal_nan=True)
               for k in state.adapted)
    resumed = simulate(_doubling_potential(st.model), sched, linear_solver="superlu",
                       state=state)
    assert resumed.steps[-1].temperature == whole.steps[-1].temperature == 293.0
    assert [s.record.value for s in resumed.steps] == \
        [s.record.value for s in whole.steps[raised + 2:]]
    assert np.array_equal(resumed.displacement, whole.displacement)
    forgotten = simulate(_doubling_potential(st.model), sched, linear_solver="superlu",
                         state=replace(state, adapted={}))
    assert not np.array_equal(forgotten.displacement, whole.displacement)


@pytest.mark.slow
def test_swiss_roll_full_size_rolls_past_two_turns():
    """The bundled example's strip (24 long, 48 cells): 2.94 turns at 284 K, the tip inside,
    the turns held apart by the barrier, no intersection at any evaluated state."""
    st = BUILDERS["swiss_roll"]()
    result, watch, m = follow(st, st.schedule)
    assert result.steps[-1].temperature == 284.0
    assert watch.states > 100 and watch.intersecting == 0
    assert m["turns"] == pytest.approx(2.94, abs=0.05) and m["turns"] > 2.0
    assert m["inner_radius"] == pytest.approx(0.75, rel=0.05)
    assert 0.0 < m["layer_gap_min"] < m["layer_gap"] < 0.3 and not m["intersecting"]
