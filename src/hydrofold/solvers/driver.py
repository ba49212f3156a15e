"""Static solves and load or temperature continuation of a model: the Newton solves of one
total potential (:class:`EquilibriumSolver`), the Dirichlet predictor, the limit-point rule
and :func:`simulate` along a :class:`~hydrofold.solvers.schedules.Schedule`."""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping

import numpy as np

from ..errors import ConfigError, ConvergenceError
from ..model import LoadState, Model
from .arclength import ArcLengthOptions, PathEvent, PathFunctions, arclength
from .continuation import (ContinuationState, StepRecord,
                           continuation)
from .linear import NotPositiveDefinite, PardisoSolver, SuperLUSolver, make_linear_solver
from .newton import NewtonOptions, NewtonResult, newton
from .potential import TotalPotential, build_potential
from .schedules import Schedule
from .snaps import TrendPoint, is_snap, locate_fold, released, trend_point
from .stability import Stability, analyse, lowest_of_positive_definite

log = logging.getLogger(__name__)

#: linear solvers whose factorization is exact (a Cholesky): stability() may use it
DIRECT_SOLVERS = (PardisoSolver, SuperLUSolver)


@dataclass
class StepState:
    """A converged step as handed to writers: the record, (T, load factor), displacement
    ``(n_nodes, dim)`` and the continuation state after it (what a checkpoint keeps);
    ``stability`` of the state where it was computed (outputs; every arc-length point) and
    the limit points and bifurcations found on the step that led to it (``events``)."""

    record: StepRecord
    temperature: float
    load_factor: float
    displacement: np.ndarray
    continuation: ContinuationState
    # keyword-only: subclasses (the kinetic step state) add positional fields after these
    stability: Stability | None = field(default=None, kw_only=True)
    events: tuple[PathEvent, ...] = field(default=(), kw_only=True)


@dataclass
class SimulationResult:
    potential: TotalPotential
    schedule: Schedule
    steps: list = field(default_factory=list)  # StepState of every converged step
    outputs: list = field(default_factory=list)  # StepState at output values
    wall_time_s: float = 0.0
    linear_solver: str = ""
    events: list = field(default_factory=list)  # PathEvent: limit points, bifurcations

    @property
    def limit_points(self) -> list:
        return [e for e in self.events if e.kind == "limit point"]

    @property
    def bifurcations(self) -> list:
        return [e for e in self.events if e.kind == "bifurcation"]

    @property
    def displacement(self) -> np.ndarray:
        return self.steps[-1].displacement if self.steps else np.zeros(
            (self.potential.mesh.n_nodes, self.potential.dim))


class EquilibriumSolver:
    """Newton solves of one total potential at given loads."""

    def __init__(self, potential: TotalPotential,
                 newton_options: NewtonOptions = NewtonOptions(), linear_solver: str = "auto"):
        self.potential = potential
        self.options = newton_options
        self.linear = make_linear_solver(linear_solver, potential.mesh.points,
                                         potential.free_dofs, potential.dim,
                                         newton_options.linear_method)
        self.on_iteration: Callable[[int, float], None] | None = None
        self.total_iterations = 0

    def solve(self, load: LoadState, x_guess: np.ndarray,
              residual_reference: float | None = None,
              adapted: Mapping[str, float] | None = None) -> NewtonResult:
        """Minimize the potential at ``load`` from the free values ``x_guess``; ``adapted``:
        the adapted numbers of the converged state the solve starts from (the barrier
        stiffness; None at a path's start). The result carries this solve's (``adapted``)."""
        pot = self.potential
        storage = self.linear.storage
        free = pot.free_dofs
        s = load.load_factor

        def full(xf):
            return pot.full_vector(xf, s)

        def energy(xf):
            return pot.energy(full(xf), load)

        def gradient(xf):
            return pot.gradient(full(xf), load)[free]

        def grad_tangent(xf, projected):
            g, K = pot.gradient_and_tangent(full(xf), load, projected, storage)
            return g[free], K

        def max_step(xf, df):
            du = np.zeros(pot.n_dofs)
            du[free] = df
            return pot.max_step(full(xf), du)

        def count(it, r):
            if it > 0:
                self.total_iterations += 1
            if self.on_iteration is not None:
                self.on_iteration(it, r)

        # e.g. adapt the barrier stiffness: only between solves, never inside one
        new = pot.begin_solve(full(x_guess), load, adapted)
        res = newton(x_guess, energy, gradient, grad_tangent, self.linear.solve, self.options,
                     max_step, residual_reference, count)
        res.adapted = new
        return res

    def residual_derivative(self, schedule: Schedule, value: float, x: np.ndarray,
                            h: float | None = None) -> np.ndarray:
        """d r / d lambda: the derivative of the free residual ``r(x, lambda)`` with respect
        to the schedule's parameter at fixed free values ``x`` (temperature: through chi and
        the gel's stress-free state; load factor: through gravity and the prescribed values).

        A central difference of the assembled gradient with step ``h`` (default 1e-4 of
        ``max(1, |value|)``): the residual is smooth in the parameter and its truncation error
        (h^2 ~ 1e-8 relative) is far below what a predictor or the parameter column of a
        bordered Newton system needs; the gradient costs a fraction of a tangent."""
        pot = self.potential
        free = pot.free_dofs
        h = 1e-4 * max(1.0, abs(value)) if h is None else float(h)

        def r(v):
            load = schedule.load(v)
            return pot.gradient(pot.full_vector(x, load.load_factor), load)[free]

        return (r(value + h) - r(value - h)) / (2.0 * h)

    def path_functions(self, schedule: Schedule) -> PathFunctions:
        """The potential along ``schedule`` as the arc-length continuation sees it: the free
        residual, exact tangent, d r / d lambda, energy, CCD cap and the solve hook as
        functions of the free values and the parameter (prescribed values follow the load
        factor)."""
        pot = self.potential
        free = pot.free_dofs

        def full(x, lam):
            return pot.full_vector(x, schedule.load(lam).load_factor)

        def residual_and_tangent(x, lam, storage):
            g, K = pot.gradient_and_tangent(full(x, lam), schedule.load(lam), False, storage)
            self.total_iterations += 1
            return g[free], K

        def residual(x, lam):
            return pot.gradient(full(x, lam), schedule.load(lam))[free]

        def energy(x, lam):
            return pot.energy(full(x, lam), schedule.load(lam))

        def max_step(x, lam, x1, lam1):
            u0 = full(x, lam)
            return pot.max_step(u0, full(x1, lam1) - u0)

        def begin_solve(x, lam, adapted):
            return pot.begin_solve(full(x, lam), schedule.load(lam), adapted)

        return PathFunctions(residual_and_tangent, residual,
                             lambda x, lam: self.residual_derivative(schedule, lam, x),
                             energy, max_step, begin_solve, pot.n_free)

    def stability(self, schedule: Schedule, value: float, x: np.ndarray,
                  K=None, storage: str = "full", k: int = 4) -> Stability:
        """The stability of the converged state ``x`` at ``value``: the ``k`` eigenvalues of
        the exact tangent over the free dofs nearest zero and its inertia
        (:func:`hydrofold.solvers.stability.analyse`); ``K`` in ``storage`` if already
        assembled."""
        pot = self.potential
        if K is None:
            # in the linear solver's storage, whose scatter the Newton solves have set up
            # (measured on the box example at smoke size, 7,002 unknowns: the first assembly
            # in another storage took 1-3 s, later ones 0.1-0.2 s)
            load = schedule.load(value)
            storage = self.linear.storage
            _, K = pot.gradient_and_tangent(pot.full_vector(x, load.load_factor), load,
                                            False, storage)
        if storage == self.linear.storage and isinstance(self.linear, DIRECT_SOLVERS):
            # A Cholesky factorization that succeeds proves the tangent positive definite
            # (no negative eigenvalue: stable), and its lowest eigenvalues then cost a few
            # back substitutions on it. The solver's own handle keeps the ordering of the
            # Newton solves, where analyse() makes a new indefinite factorization (symbolic
            # analysis included) and refines each of its solves: on the star-fish at full
            # size (15,009 unknowns) 0.6-0.7 s an output against 2.3 s
            # (benchmarks/README.md, "box.py").
            try:
                fac = self.linear.factorize(K)
            except NotPositiveDefinite:
                pass  # indefinite or singular: the inertia and the eigenvalues by analyse()
            else:
                return lowest_of_positive_definite(K, storage, fac.solve, k, tol=1e-10,
                                                   ncv=max(2 * k + 1, 20))
        return analyse(K, storage, k)

    def path_tangent(self, schedule: Schedule, value: float, x: np.ndarray
                     ) -> np.ndarray | None:
        """dx/dlambda at a converged state: K dx = -d r / d lambda with the exact tangent (the
        one Newton assembled last, so its factorization is the last one), or the projected
        one where the exact tangent is indefinite; None where neither factorizes."""
        pot = self.potential
        load = schedule.load(value)
        rhs = -self.residual_derivative(schedule, value, x)
        u = pot.full_vector(x, load.load_factor)
        for projected in (False, True):
            _, K = pot.gradient_and_tangent(u, load, projected, self.linear.storage)
            try:
                return self.linear.solve(K, rhs)
            except NotPositiveDefinite:
                continue
        return None

    def dirichlet_predictor(self, load: LoadState, s_old: float,
                            x_old: np.ndarray) -> tuple[np.ndarray, int]:
        """Free dofs after the linearized response to the change of the prescribed values
        from load factor ``s_old`` to ``load.load_factor``.

        Solves K_ff dx = -(g_f + K_fp du_p) at the old state (one Newton iteration that
        includes the jump of the prescribed dofs), with the exact tangent or, where that is
        indefinite (past a buckling or limit point), the projected one. Returns (x, 1), or
        (x_old, 0) when there is nothing to predict or neither tangent can be factorized."""
        pot = self.potential
        dofs = pot.dofs
        dvals = (load.load_factor - s_old) * dofs.values
        if not np.any(dvals):
            return x_old, 0
        old = LoadState(load.temperature, s_old)
        u_old = pot.full_vector(x_old, s_old)
        du = np.zeros(pot.n_dofs)
        du[dofs.prescribed] = dvals
        rhs = None
        for projected in (False, True):
            g, K = pot.gradient_and_tangent(u_old, old, projected, self.linear.storage)
            if rhs is None:  # K_fp du_p from the exact quadrature-point tangents
                rhs = -(g + pot.tangent_action(u_old, old, du))[dofs.free]
            try:
                dx = self.linear.solve(K, rhs)
            except NotPositiveDefinite:
                continue
            self.total_iterations += 1
            return x_old + dx, 1
        return x_old, 0


def _collision_free_guess(potential: TotalPotential, x_old: np.ndarray, s_old: float,
                          guess: np.ndarray, s: float) -> np.ndarray:
    """The predictor's guess, shortened so that the straight path from the last converged
    state to it is admissible for every term (the CCD bound of contact). With a change of
    the prescribed values the guess is taken whole or not at all (falling back to the old
    free values); if even that path collides the step fails and the continuation cuts it."""
    u_old = potential.full_vector(x_old, s_old)
    if s == s_old or not np.any(potential.dofs.values):
        alpha = potential.max_step(u_old, potential.full_vector(guess, s) - u_old)
        return guess if alpha >= 1.0 else x_old + alpha * (guess - x_old)
    for x in (guess, x_old):
        if potential.max_step(u_old, potential.full_vector(x, s) - u_old) >= 1.0:
            return x
    raise ConvergenceError("the prescribed displacements of this step move surfaces "
                           "through each other")


def simulate(model: Model | TotalPotential, schedule: Schedule,
             newton_options: NewtonOptions = NewtonOptions(), linear_solver: str = "auto",
             on_step: Callable[[StepState], None] | None = None,
             on_iteration: Callable[[int, float], None] | None = None,
             on_attempt: Callable[[float, float], None] | None = None,
             state: ContinuationState | None = None) -> SimulationResult:
    """Follow ``model`` along ``schedule``.

    Without ``state`` the path starts from the undeformed reference at ``schedule.start``,
    which is solved for first (it need not be stress free) and delivered as step 0; with a
    :class:`~hydrofold.solvers.continuation.ContinuationState` (a checkpoint's) it goes on
    from there exactly as the uninterrupted path would have. ``on_step`` receives every
    converged step, in order, before the next step begins.

    Raises ConvergenceError (with the step and value) when the step size falls below the
    minimum; every step converged before stays delivered through ``on_step``.
    """
    t0 = time.perf_counter()
    potential = model if isinstance(model, TotalPotential) else build_potential(model)
    solver = EquilibriumSolver(potential, newton_options, linear_solver)
    solver.on_iteration = on_iteration
    result = SimulationResult(potential, schedule, linear_solver=solver.linear.name)

    def record(rec: StepRecord, cstate: ContinuationState, stability: Stability | None = None,
               events: tuple[PathEvent, ...] = ()):
        load = schedule.load(rec.value)
        u = potential.full_vector(cstate.x, load.load_factor).reshape(-1, potential.dim)
        st = StepState(rec, load.temperature, load.load_factor, u, cstate,
                       stability=stability, events=events)
        result.steps.append(st)
        result.events.extend(events)
        if rec.output:
            result.outputs.append(st)
        if on_step is not None:
            on_step(st)

    first_stability = None
    if state is None:
        x0 = np.zeros(potential.n_free)
        try:
            first = solver.solve(schedule.load(schedule.start), x0)
        except ConvergenceError as exc:
            raise ConvergenceError(f"initial state: {exc.reason}", step=0,
                                   value=schedule.start) from None
        state = replace(ContinuationState.start(first.x, schedule.start, schedule.stop,
                                                schedule.outputs, schedule.steps),
                        adapted=first.adapted or {})
        first_stability = (_stability_or_none(solver, schedule, state) if schedule.stability
                           else None)
        record(StepRecord(0, float(schedule.start), first.iterations, first.energy,
                          first.residual_norm, True), state, first_stability)
    elif state.x.shape != (potential.n_free,):
        raise ConfigError("state", f"the continuation state has {state.x.size} unknowns; "
                          f"the model has {potential.n_free}")
    else:  # resumed: the terms evaluate with the state's adapted numbers (barrier kappa)
        potential.adopt(state.adapted)

    def step(value: float, last: ContinuationState, guess: np.ndarray) -> NewtonResult:
        # the predictor below and the solve start from the last state's adapted numbers,
        # not from those of a failed attempt
        potential.adopt(last.adapted)
        load = schedule.load(value)
        s_old = schedule.load(last.value).load_factor
        extra = 0
        if load.load_factor != s_old and np.any(potential.dofs.values):
            guess, extra = solver.dirichlet_predictor(load, s_old, last.x)
        guess = _collision_free_guess(potential, last.x, s_old, guess, load.load_factor)
        # one force scale for the whole path: the first step's initial residual. A step's own
        # initial residual would loosen the tolerance exactly where it is large (a contact
        # barrier switching on) and tighten it below round-off after a very good predictor.
        res = solver.solve(load, guess, residual_reference=last.force_scale,
                           adapted=last.adapted)
        res.iterations += extra
        res.smooth = potential.smooth(potential.full_vector(res.x, load.load_factor))
        return res

    def tangent(value: float, x: np.ndarray) -> np.ndarray | None:
        # prescribed values that move with the load factor: the Dirichlet predictor replaces
        # the continuation's guess (step above), so a path tangent would be wasted
        if schedule.parameter == "load" and np.any(potential.dofs.values):
            return None
        return solver.path_tangent(schedule, value, x)

    length = abs(schedule.stop - schedule.start)
    sizes = schedule.steps.sizes(length)
    if state.path != "arclength" and schedule.path != "arclength":
        last = state
        stable_before = None
        # the lowest tangent eigenvalue where the path began: the scale against which a
        # limit point's vanishing eigenvalue is judged
        lowest = (min(first_stability.eigenvalues) if first_stability is not None
                  and first_stability.eigenvalues else None)
        # the energy trend of the last converged state: a step that loses energy against it
        # snapped over a limit point between outputs (solvers/snaps.py)
        trend = (_trend(potential, schedule, state) if schedule.stability else None)
        try:
            for done in continuation(step, state, schedule.start, schedule.stop,
                                     schedule.steps, on_attempt, tangent):
                before, last = last, done.state
                stab = None
                if done.record.output and schedule.stability:
                    stab = _stability_or_none(solver, schedule, done.state)
                events = ()
                if schedule.stability:
                    point = _trend(potential, schedule, done.state, done.record.energy)
                    if trend is not None and point is not None and is_snap(trend, point):
                        events = (_snap(solver, schedule, step, before, done, trend,
                                        point),)
                    trend = point
                if stab is not None and stable_before is True and not stab.stable:
                    # plain continuation cannot pass a limit point: a loss of stability on
                    # its path is a bifurcation (a branch crossing this one)
                    events += (PathEvent("bifurcation", done.record.value, done.state.x,
                                         done.record.index),)
                if stab is not None:
                    stable_before = stab.stable
                    if lowest is None and stab.eigenvalues:
                        lowest = min(stab.eigenvalues)
                record(done.record, done.state, stab, events)
            state = None
        except ConvergenceError as exc:
            potential.adopt(last.adapted)  # not a failed attempt's barrier
            if schedule.path == "plain" or not _at_limit_point(solver, schedule, last,
                                                               sizes[1], lowest):
                raise
            log.info("plain continuation failed at %s (%s): a limit point; switching to arc "
                     "length", schedule.where(last.value), exc.reason)
            state = last
    if state is not None:
        orient = None
        if state.previous_x is not None and state.tangent is None:
            orient = np.append(state.x - state.previous_x, state.value - state.previous_value)
        path = arclength(solver.path_functions(schedule), state, schedule.start,
                         schedule.stop, (*schedule.outputs, schedule.stop), newton_options,
                         ArcLengthOptions(), sizes, orient,
                         "superlu" if solver.linear.name == "superlu" else "auto", on_attempt,
                         (lambda x, lam, K: solver.stability(schedule, lam, x))
                         if schedule.stability else None)
        for point in path:
            record(point.record, point.state, point.stability, point.events)
    result.wall_time_s = time.perf_counter() - t0
    return result


def _trend(potential: TotalPotential, schedule: Schedule, state: ContinuationState,
           energy: float | None = None) -> TrendPoint | None:
    """The energy trend point (:mod:`hydrofold.solvers.snaps`) of the converged ``state``
    (its ``energy`` if known), with the rate of the step that led to it."""
    x = state.x

    def energy_at(v: float) -> float:
        load = schedule.load(v)
        return potential.energy(potential.full_vector(x, load.load_factor), load)

    rate = None
    if state.previous_x is not None and state.previous_value != state.value:
        rate = float(np.linalg.norm(x - state.previous_x)
                     / abs(state.value - state.previous_value))
    return trend_point(energy_at, state.value,
                       energy_at(state.value) if energy is None else energy, rate)


def _snap(solver: EquilibriumSolver, schedule: Schedule, step, before: ContinuationState,
          done, a: TrendPoint, b: TrendPoint) -> PathEvent:
    """The limit point the plain step from ``before`` to ``done`` stepped over (it snapped),
    located by bisecting the step (:func:`~hydrofold.solvers.snaps.locate_fold`) with Newton
    solves from the last state found on the branch (``step``: the continuation's solve; no
    snap allowance, so a solve past the fold fails within ``max_iterations`` or snaps).
    The event holds the last state found on the branch and the step's two parameters."""
    potential = solver.potential
    options, on_iteration = solver.options, solver.on_iteration
    solver.options = replace(options, snap_iterations=0)
    solver.on_iteration = None  # the search is not the path: no progress lines
    states = {a.value: before}

    def solve(value: float, start: TrendPoint):
        last = states[start.value]
        try:
            res = step(value, last, last.x)
        except ConvergenceError:
            return None
        got = replace(last, value=value, x=res.x, previous_value=last.value,
                      previous_x=last.x, adapted=res.adapted or last.adapted)
        point = _trend(potential, schedule, got, res.energy)
        if point is not None:
            states[value] = got
        return None if point is None else (point, got)

    try:
        value, branch = locate_fold(a, b.value, solve)
    finally:
        solver.options, solver.on_iteration = options, on_iteration
        potential.adopt(done.state.adapted)
    log.info("plain continuation snapped over a limit point between %s and %s, at about %s "
             "(%.3g of energy released against the trend; the step changed it by %.3g)",
             schedule.where(before.value), schedule.where(done.record.value),
             schedule.where(value), released(a, b), b.energy - a.energy)
    return PathEvent("limit point", value, (branch or before).x, done.record.index,
                     between=(before.value, done.record.value))


def _stability_or_none(solver: EquilibriumSolver, schedule: Schedule,
                       state: ContinuationState) -> Stability | None:
    try:
        return solver.stability(schedule, state.value, state.x)
    except (ConvergenceError, RuntimeError, ValueError) as exc:  # eigsh: ARPACK errors
        log.warning("stability at %s not computed: %s", schedule.where(state.value), exc)
        return None


def _at_limit_point(solver: EquilibriumSolver, schedule: Schedule, state: ContinuationState,
                    min_step: float, lowest: float | None = None) -> bool:
    """Whether the plain path that failed after ``state`` stands at a limit point: the
    exact tangent there has a negative eigenvalue, or its lowest eigenvalue has fallen below
    1/20 of ``lowest`` (the lowest where the path began; measured on heart-gravity with 4x
    gravity: 2.7e-7 at the failure against 3.3e-6 eight kelvin before, the pair of the two
    lobes' modes, while the next ones stayed at 2e-5-1e-4), or it falls from the state before
    and, extrapolated linearly in the parameter, reaches zero within
    ``max(20 |last step|, 50 min_step)`` (near a fold it vanishes like the square root of
    the distance, so the linear extrapolation overestimates that distance by a factor of 2-20
    at the step sizes where plain continuation gives up)."""
    now = _stability_or_none(solver, schedule, state)
    if now is None or not now.eigenvalues:
        return False
    e1 = min(now.eigenvalues)
    log.info("lowest tangent eigenvalue %.3g at the failure (%.3g where the path began)", e1,
             math.nan if lowest is None else lowest)
    if not now.stable or (lowest is not None and lowest > 0 and e1 <= 0.05 * lowest):
        return True
    if state.previous_x is None:
        return False
    before = _stability_or_none(solver, schedule, replace(state, value=state.previous_value,
                                                          x=state.previous_x))
    if before is None or not before.eigenvalues:
        return False
    e0 = min(before.eigenvalues)
    dv = abs(state.value - state.previous_value)
    if not e1 < e0:
        return False
    reach = e1 * dv / (e0 - e1)
    log.info("lowest tangent eigenvalue %.3g -> %.3g: zero in about %.3g", e0, e1, reach)
    return reach <= max(20.0 * dv, 50.0 * min_step)


def solve_static(model: Model | TotalPotential, temperature: float = 300.0,
                 load_factor: float = 1.0, newton_options: NewtonOptions = NewtonOptions(),
                 linear_solver: str = "auto", x0: np.ndarray | None = None
                 ) -> tuple[np.ndarray, NewtonResult]:
    """One Newton solve; returns (displacement ``(n_nodes, dim)``, NewtonResult)."""
    potential = model if isinstance(model, TotalPotential) else build_potential(model)
    solver = EquilibriumSolver(potential, newton_options, linear_solver)
    res = solver.solve(LoadState(temperature, load_factor),
                       np.zeros(potential.n_free) if x0 is None else x0)
    return potential.full_vector(res.x, load_factor).reshape(-1, potential.dim), res
