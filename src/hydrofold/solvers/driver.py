"""Static solves and load or temperature continuation of a model."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..errors import ConfigError, ConvergenceError
from ..model import LoadState, Model
from .continuation import (ContinuationOptions, ContinuationState, StepRecord,
                           continuation)
from .linear import NotPositiveDefinite, make_linear_solver
from .newton import NewtonOptions, NewtonResult, newton
from .potential import TotalPotential, build_potential

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Schedule:
    """What is varied.

    parameter : "temperature" (T from ``start`` to ``stop`` K, load factor 1) or "load"
        (load factor from ``start`` to ``stop`` at fixed ``temperature``).
    outputs : values where results are written (``stop`` always is one).
    temperature : the fixed temperature of a load schedule (K).
    steps : step control.
    """

    parameter: str = "temperature"
    start: float = 300.0
    stop: float = 284.0
    outputs: Sequence[float] = ()
    temperature: float = 300.0
    steps: ContinuationOptions = ContinuationOptions()

    def __post_init__(self):
        if self.parameter not in ("temperature", "load"):
            raise ConfigError("schedule.parameter", f"{self.parameter!r} is not one of "
                              "'temperature', 'load'")
        if self.parameter == "temperature":
            for name, v in (("start", self.start), ("stop", self.stop)):
                if not v > 0:
                    raise ConfigError(f"schedule.{name}", f"temperature {v:g} K is outside "
                                      "the allowed range (0, inf)")
        if not self.temperature > 0:
            raise ConfigError("schedule.temperature", f"{self.temperature:g} K is outside "
                              "the allowed range (0, inf)")
        object.__setattr__(self, "outputs", tuple(float(v) for v in self.outputs))

    def load(self, value: float) -> LoadState:
        """The (temperature, load factor) at parameter ``value``."""
        if self.parameter == "temperature":
            return LoadState(float(value), 1.0)
        return LoadState(float(self.temperature), float(value))

    def state(self, value: float) -> tuple[float, float]:
        """(temperature, load factor) at parameter ``value``."""
        load = self.load(value)
        return load.temperature, load.load_factor

    def where(self, value: float) -> str:
        """A parameter value in words: ``T = 299.5 K`` or ``load factor 0.5``."""
        return (f"T = {value:g} K" if self.parameter == "temperature"
                else f"load factor {value:g}")


@dataclass
class StepState:
    """A converged step as handed to writers: the record, (T, load factor), displacement
    ``(n_nodes, dim)`` and the continuation state after it (what a checkpoint keeps)."""

    record: StepRecord
    temperature: float
    load_factor: float
    displacement: np.ndarray
    continuation: ContinuationState


@dataclass
class SimulationResult:
    potential: TotalPotential
    schedule: Schedule
    steps: list = field(default_factory=list)  # StepState of every converged step
    outputs: list = field(default_factory=list)  # StepState at output values
    wall_time_s: float = 0.0
    linear_solver: str = ""

    @property
    def displacement(self) -> np.ndarray:
        return self.steps[-1].displacement if self.steps else np.zeros(
            (self.potential.mesh.n_nodes, self.potential.dim))


class Solver:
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
              residual_reference: float | None = None) -> NewtonResult:
        """Minimize the potential at ``load`` from the free values ``x_guess``."""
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
        pot.begin_solve(full(x_guess), load)
        return newton(x_guess, energy, gradient, grad_tangent, self.linear.solve, self.options,
                      max_step, residual_reference, count)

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
    solver = Solver(potential, newton_options, linear_solver)
    solver.on_iteration = on_iteration
    result = SimulationResult(potential, schedule, linear_solver=solver.linear.name)

    def record(rec: StepRecord, cstate: ContinuationState):
        load = schedule.load(rec.value)
        u = potential.full_vector(cstate.x, load.load_factor).reshape(-1, potential.dim)
        st = StepState(rec, load.temperature, load.load_factor, u, cstate)
        result.steps.append(st)
        if rec.output:
            result.outputs.append(st)
        if on_step is not None:
            on_step(st)

    if state is None:
        x0 = np.zeros(potential.n_free)
        try:
            first = solver.solve(schedule.load(schedule.start), x0)
        except ConvergenceError as exc:
            raise ConvergenceError(f"initial state: {exc.reason}", step=0,
                                   value=schedule.start) from None
        state = ContinuationState.start(first.x, schedule.start, schedule.stop,
                                        schedule.outputs, schedule.steps)
        record(StepRecord(0, float(schedule.start), first.iterations, first.energy,
                          first.residual_norm, True), state)
    elif state.x.shape != (potential.n_free,):
        raise ConfigError("state", f"the continuation state has {state.x.size} unknowns; "
                          f"the model has {potential.n_free}")

    def step(value: float, last: ContinuationState, guess: np.ndarray) -> NewtonResult:
        load = schedule.load(value)
        s_old = schedule.load(last.value).load_factor
        extra = 0
        if load.load_factor != s_old and np.any(potential.dofs.values):
            guess, extra = solver.dirichlet_predictor(load, s_old, last.x)
        guess = _collision_free_guess(potential, last.x, s_old, guess, load.load_factor)
        # one force scale for the whole path: the first step's initial residual. A step's own
        # initial residual would loosen the tolerance exactly where it is large (a contact
        # barrier switching on) and tighten it below round-off after a very good predictor.
        res = solver.solve(load, guess, residual_reference=last.force_scale)
        res.iterations += extra
        return res

    def tangent(value: float, x: np.ndarray) -> np.ndarray | None:
        # prescribed values that move with the load factor: the Dirichlet predictor replaces
        # the continuation's guess (step above), so a path tangent would be wasted
        if schedule.parameter == "load" and np.any(potential.dofs.values):
            return None
        return solver.path_tangent(schedule, value, x)

    for done in continuation(step, state, schedule.start, schedule.stop, schedule.steps,
                             on_attempt, tangent):
        record(done.record, done.state)
    result.wall_time_s = time.perf_counter() - t0
    return result


def solve_static(model: Model | TotalPotential, temperature: float = 300.0,
                 load_factor: float = 1.0, newton_options: NewtonOptions = NewtonOptions(),
                 linear_solver: str = "auto", x0: np.ndarray | None = None
                 ) -> tuple[np.ndarray, NewtonResult]:
    """One Newton solve; returns (displacement ``(n_nodes, dim)``, NewtonResult)."""
    potential = model if isinstance(model, TotalPotential) else build_potential(model)
    solver = Solver(potential, newton_options, linear_solver)
    res = solver.solve(LoadState(temperature, load_factor),
                       np.zeros(potential.n_free) if x0 is None else x0)
    return potential.full_vector(res.x, load_factor).reshape(-1, potential.dim), res
