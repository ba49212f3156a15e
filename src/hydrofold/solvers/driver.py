"""Static solves and load or temperature continuation of a model."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..assembly.system import System, build_system
from ..errors import ConfigError, ConvergenceError
from ..model import Model
from .continuation import ContinuationOptions, StepRecord, continuation
from .linear import NotPositiveDefinite, make_linear_solver
from .newton import NewtonOptions, NewtonResult, newton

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

    def state(self, value: float) -> tuple[float, float]:
        """(temperature, load factor) at parameter ``value``."""
        if self.parameter == "temperature":
            return float(value), 1.0
        return float(self.temperature), float(value)


@dataclass
class StepState:
    """A converged step as handed to writers: the record, (T, load factor), displacement
    ``(n_nodes, dim)``."""

    record: StepRecord
    temperature: float
    load_factor: float
    displacement: np.ndarray
    residual_reference: float | None = None  # the path's force scale (for resuming)


@dataclass
class SimulationResult:
    system: System
    schedule: Schedule
    steps: list = field(default_factory=list)  # StepState of every converged step
    outputs: list = field(default_factory=list)  # StepState at output values
    wall_time_s: float = 0.0
    linear_solver: str = ""

    @property
    def displacement(self) -> np.ndarray:
        return self.steps[-1].displacement if self.steps else np.zeros(
            (self.system.mesh.n_nodes, self.system.dim))


class Solver:
    """Newton solves of one system at given (temperature, load factor)."""

    def __init__(self, system: System, newton_options: NewtonOptions = NewtonOptions(),
                 linear_solver: str = "auto"):
        self.system = system
        self.options = newton_options
        self.linear = make_linear_solver(linear_solver, system.mesh.points, system.free_dofs,
                                         system.dim)
        self.on_iteration: Callable[[int, float], None] | None = None
        self.total_iterations = 0

    def solve(self, T: float, load_factor: float, x_guess: np.ndarray,
              residual_reference: float | None = None) -> NewtonResult:
        sysm = self.system
        storage = self.linear.storage
        free = sysm.free_dofs

        def full(xf):
            return sysm.full_vector(xf, load_factor)

        def energy(xf):
            return sysm.energy(full(xf), T, load_factor)

        def gradient(xf):
            return sysm.gradient(full(xf), T, load_factor)[free]

        def grad_tangent(xf, projected):
            g, K = sysm.gradient_and_tangent(full(xf), T, load_factor, projected, storage)
            return g[free], K

        def max_step(xf, df):
            du = np.zeros(sysm.n_dofs)
            du[free] = df
            return sysm.max_step(full(xf), du)

        def count(it, r):
            if it > 0:
                self.total_iterations += 1
            if self.on_iteration is not None:
                self.on_iteration(it, r)

        u0 = full(x_guess)
        for term in sysm.extra_terms:
            if hasattr(term, "begin_solve"):
                # e.g. adapt the barrier stiffness: only between solves, never inside one
                term.begin_solve(u0, sysm.internal_force(u0, T) - load_factor * sysm.f_ext)
        res = newton(x_guess, energy, gradient, grad_tangent, self.linear.solve, self.options,
                     max_step if sysm.extra_terms else None, residual_reference, count)
        return res

    def dirichlet_predictor(self, T: float, s_old: float, s_new: float,
                            x_old: np.ndarray) -> tuple[np.ndarray, int]:
        """Free dofs after the linearized response to the change of the prescribed values.

        Solves K_ff dx = -(g_f + K_fp du_p) at the old state (one Newton iteration that
        includes the jump of the prescribed dofs), with the exact tangent or, where that is
        indefinite (past a buckling or limit point), the projected one. Returns (x, 1), or
        (x_old, 0) when there is nothing to predict or neither tangent can be factorized."""
        sysm = self.system
        dvals = (s_new - s_old) * sysm.prescribed_values
        if not np.any(dvals):
            return x_old, 0
        u_old = sysm.full_vector(x_old, s_old)
        du = np.zeros(sysm.n_dofs)
        du[sysm.prescribed_dofs] = dvals
        rhs = None
        for projected in (False, True):
            g, K = sysm.gradient_and_tangent(u_old, T, s_old, projected, self.linear.storage)
            if rhs is None:  # K_fp du_p from the exact quadrature-point tangents
                rhs = -(g + sysm.tangent_action(u_old, T, du))[sysm.free_dofs]
            try:
                dx = self.linear.solve(K, rhs)
            except NotPositiveDefinite:
                continue
            self.total_iterations += 1
            return x_old + dx, 1
        return x_old, 0


def _collision_free_guess(system: System, x_old: np.ndarray, s_old: float,
                          guess: np.ndarray, s: float) -> np.ndarray:
    """The predictor's guess, shortened so that the straight path from the last converged
    state to it is collision free (CCD through ``System.max_step``). With a change of the
    prescribed values the guess is taken whole or not at all (falling back to the old free
    values); if even that path collides the step fails and the continuation cuts it."""
    u_old = system.full_vector(x_old, s_old)
    if s == s_old or not np.any(system.prescribed_values):
        alpha = system.max_step(u_old, system.full_vector(guess, s) - u_old)
        return x_old + alpha * (guess - x_old)
    for x in (guess, x_old):
        if system.max_step(u_old, system.full_vector(x, s) - u_old) >= 1.0:
            return x
    raise ConvergenceError("the prescribed displacements of this step move surfaces "
                           "through each other")


def simulate(model: Model | System, schedule: Schedule,
             newton_options: NewtonOptions = NewtonOptions(), linear_solver: str = "auto",
             on_step: Callable[[StepState], None] | None = None,
             on_iteration: Callable[[int, float], None] | None = None,
             on_attempt: Callable[[float, float], None] | None = None,
             initial: StepState | None = None,
             previous: StepState | None = None,
             residual_reference: float | None = None) -> SimulationResult:
    """Follow ``model`` along ``schedule``.

    The state at ``schedule.start`` is the undeformed reference (or ``initial``, to resume)
    and is solved for first (it need not be stress free). ``on_step`` receives every
    converged step, in order, before the next step begins. ``previous`` (with ``initial``)
    is the converged step before it, so that a resumed run's first predictor extrapolates
    as the uninterrupted run's did; ``residual_reference`` the force scale of the Newton
    tolerance (``StepState.residual_reference`` of the step resumed from; None: the first
    step's initial residual).

    Raises ConvergenceError (with the step and value) when the step size falls below the
    minimum; every step converged before stays delivered through ``on_step``.
    """
    t0 = time.perf_counter()
    system = model if isinstance(model, System) else build_system(model)
    solver = Solver(system, newton_options, linear_solver)
    solver.on_iteration = on_iteration
    result = SimulationResult(system, schedule, linear_solver=solver.linear.name)
    free = system.free_dofs

    load_scale: list = [residual_reference]

    def record(rec: StepRecord, xf: np.ndarray):
        T, s = schedule.state(rec.value)
        st = StepState(rec, T, s, system.full_vector(xf, s).reshape(-1, system.dim),
                       load_scale[0])
        result.steps.append(st)
        if rec.output:
            result.outputs.append(st)
        if on_step is not None:
            on_step(st)

    if initial is None:
        T0, s0 = schedule.state(schedule.start)
        x0 = np.zeros(system.n_free)
        try:
            first = solver.solve(T0, s0, x0)
        except ConvergenceError as exc:
            raise ConvergenceError(f"initial state: {exc.reason}", step=0,
                                   value=schedule.start) from None
        record(StepRecord(0, float(schedule.start), first.iterations, first.energy,
                          first.residual_norm, True), first.x)
        x_start, v_start = first.x, float(schedule.start)
    else:
        x_start = initial.displacement.ravel()[free]
        v_start = initial.record.value
    prior = None
    if initial is not None and previous is not None:
        prior = (float(previous.record.value), previous.displacement.ravel()[free])


    def step(value, value_old, x_old, guess):
        T, s = schedule.state(value)
        T_old, s_old = schedule.state(value_old)
        extra = 0
        if s != s_old and np.any(system.prescribed_values):
            guess, extra = solver.dirichlet_predictor(T, s_old, s, x_old)
        if system.extra_terms:
            guess = _collision_free_guess(system, x_old, s_old, guess, s)
        # one force scale for the whole path: the first step's initial residual. A step's own
        # initial residual would loosen the tolerance exactly where it is large (a contact
        # barrier switching on) and tighten it below round-off after a very good predictor.
        res = solver.solve(T, s, guess, residual_reference=load_scale[0])
        if load_scale[0] is None and res.residual_history and res.residual_history[0] > 0:
            load_scale[0] = res.residual_history[0]
        res.iterations += extra
        return res

    if v_start != schedule.stop:
        continuation(step, x_start, v_start, schedule.stop,
                     [v for v in schedule.outputs
                      if (v - v_start) * (schedule.stop - v_start) > 0],
                     schedule.steps, record, on_attempt, previous=prior)
    result.wall_time_s = time.perf_counter() - t0
    return result


def solve_static(model: Model | System, temperature: float = 300.0, load_factor: float = 1.0,
                 newton_options: NewtonOptions = NewtonOptions(), linear_solver: str = "auto",
                 x0: np.ndarray | None = None) -> tuple[np.ndarray, NewtonResult]:
    """One Newton solve; returns (displacement ``(n_nodes, dim)``, NewtonResult)."""
    system = model if isinstance(model, System) else build_system(model)
    solver = Solver(system, newton_options, linear_solver)
    res = solver.solve(temperature, load_factor,
                       np.zeros(system.n_free) if x0 is None else x0)
    return system.full_vector(res.x, load_factor).reshape(-1, system.dim), res
