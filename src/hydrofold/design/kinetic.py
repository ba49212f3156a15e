"""A design through time: design variables -> structure -> a swelling-kinetics path on fixed
times -> objective terms on the states at chosen times and the gradient by the kinetic
adjoint (:mod:`hydrofold.solvers.kinetics_adjoint`).

:class:`KineticDesignProblem` is a :class:`~hydrofold.design.DesignProblem` on a
:class:`~hydrofold.solvers.TimeSchedule`: the same variables (builder lengths that move the
mesh, material fields of the passive regions), the same frozen contact barrier (its stiffness
and activation distance those of the starting design), the same objective terms
(:mod:`hydrofold.analysis.objectives`), each reading the state at its ``temperature`` field,
which here is a *time* on the schedule (:class:`~hydrofold.analysis.objectives.
FoldFraction` is the term made for it: how far chosen hinges have folded by then).

The step times are fixed numbers, the same for every design (the adjoint differentiates the
discrete path along them, :func:`~hydrofold.solvers.kinetics_adjoint.follow_times`): either
``times`` as given, or, by default, the accepted times of the starting design's own path
(the schedule's step control from its start to the objective's last time, the objective's
times made outputs so that the steps land on them). A design whose path cannot take those
steps (Newton fails on one) is a failed evaluation (:mod:`hydrofold.design.optimize`).

Per evaluation: one forward path (every step from the initial equilibrium, no warm start
across designs: a path is cheap against a design's number of steps, and the times are fixed),
one backward sweep. The gradient of a builder length ``v`` is ``sum_X (dJ/dX + sum_n dJ/dx_n
+ sum_n lambda_n . dR_n/dX) . dX/dv`` (``x_n = X + u_n``; the kinetic adjoint's sign: ``K
lambda = -dJ/dy``), ``dX/dv`` from the builder as for equilibria (:meth:`DesignProblem.
coordinate_map`); of a material field, the parameter map's vector-Jacobian product with
``sum_n lambda_n . dR_n/dp``. Not taken here: cell fields, total variation and volume
constraints, gravity (ConfigError).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._jax import jax, jnp
from ..analysis.objectives import evaluate as evaluate_term
from ..assembly.mixed import SolventBoundary
from ..errors import ConfigError, ConvergenceError
from ..materials.design_fields import parameter_map
from ..solvers import KineticProblem, NewtonOptions, TimeSchedule, simulate_kinetics
from ..solvers.kinetics_adjoint import (KineticAdjoint, KineticAdjointStats, KineticPath,
                                        follow_times)
from ..structures import Structure
from .check import TIGHT_NEWTON, GradientCheck, check_gradient
from .problem import DesignProblem, Evaluation, _jax_value
from .variables import CellField, MaterialVariable, StructureVariable

log = logging.getLogger(__name__)

__all__ = ["CHECKPOINT_ABOVE", "CHECK_STEPS", "KineticDesignProblem"]

#: the steps of the gradient check's sweep for a design through time, largest first
CHECK_STEPS = (1e-3, 3e-4, 1e-4, 3e-5)
#: a path of more fixed steps than this keeps every ceil(sqrt(N))-th state only (a
#: CheckpointedPath: the backward sweep recomputes the others in segments)
CHECKPOINT_ABOVE = 100


class KineticDesignProblem(DesignProblem):
    """A design of a kinetic path (see the module docstring).

    build, params, variables, objective : as :class:`DesignProblem` (each term's
        ``temperature`` is the time of the state it reads).
    schedule : the time schedule (default: the structure's); the path runs from its start to
        the objective's last time.
    times : the fixed step times (after the start, up to the objective's last time; the
        objective's times and the schedule's breakpoints are added); None: the starting
        design's accepted times.
    boundary : the gel's immersed and sealed surfaces.
    """

    def __init__(self, build: Callable[[Mapping[str, Any]], Structure],
                 params: Mapping[str, Any], variables: Sequence, objective: Sequence,
                 schedule: TimeSchedule | None = None, newton: NewtonOptions = NewtonOptions(),
                 linear_solver: str = "auto", times: Sequence[float] | None = None,
                 boundary: SolventBoundary = SolventBoundary()):
        self.boundary = boundary
        self.linear_name = linear_solver
        super().__init__(build, params, variables, objective, (), (), schedule, newton,
                         linear_solver, warm_start=False)
        for v in self.variables:
            if isinstance(v, CellField):
                raise ConfigError(f"design.variables.{v.name}.per_cell", "a design through "
                                  "time takes scalar variables (no per-cell fields)")
        if self.base.model.gravity is not None and any(
                isinstance(v, StructureVariable) for v in self.variables):
            raise ConfigError("gravity", "a design through time that moves the mesh does not "
                              "take gravity; switch it off")
        self._fixed = None if times is None else self._checked_times(times)
        self.initial_forward_s = 0.0
        self._recent: dict[tuple[bytes, str], Evaluation] = {}

    # ------------------------------------------------------------------ set-up
    def _temperatures(self) -> tuple[float, ...]:
        """The objective's times (the keys of the states it reads), ascending."""
        sched = self.schedule
        if not isinstance(sched, TimeSchedule):
            raise ConfigError("schedule.parameter", "a design through time needs a time "
                              "schedule (parameter = 'time')")
        times = sorted({float(t.temperature) for t in self.objective})
        for t in times:
            if not sched.start < t <= sched.stop + 1e-12 * (sched.stop - sched.start):
                raise ConfigError("design.objective.time", f"{t:g} is outside the allowed "
                                  f"range ({sched.start:g}, {sched.stop:g}] (the schedule)")
        return tuple(times)

    def _path_schedule(self) -> TimeSchedule:
        last = self.temperatures[-1]
        outputs = tuple(t for t in self.temperatures[:-1])
        return replace(self.schedule, stop=last, outputs=outputs)

    def _checked_times(self, times: Sequence[float]) -> tuple[float, ...]:
        sched = self._path_schedule()
        out = sorted({float(t) for t in times} | set(self.temperatures)
                     | {float(b) for b in sched.breakpoints if sched.start < b < sched.stop})
        for t in out:
            if not sched.start < t <= sched.stop:
                raise ConfigError("design.times", f"{t:g} is outside the allowed range "
                                  f"({sched.start:g}, {sched.stop:g}] (the schedule up to the "
                                  "objective's last time)")
        return tuple(out)

    @property
    def step_times(self) -> tuple[float, ...]:
        """The fixed step times of every design's path (the starting design's accepted
        times unless given; computed on first use)."""
        if self._fixed is None:
            t0 = time.perf_counter()
            problem = KineticProblem(self.structure(self.values(self.z0)).model,
                                     self.boundary, self.linear_name)
            result = simulate_kinetics(problem, self._path_schedule(), self.newton)
            self.initial_forward_s = time.perf_counter() - t0
            self._fixed = tuple(float(s.time) for s in result.steps[1:])
            log.info("design through time: %d steps fixed by the starting design's path "
                     "(%.1f s)", len(self._fixed), self.initial_forward_s)
        return self._fixed

    # ------------------------------------------------------------------ forward
    def path(self, structure: Structure, newton: NewtonOptions) -> KineticPath:
        """The kinetic path of ``structure`` on the fixed step times; a ConvergenceError
        where a step could not be taken at its fixed size."""
        problem = KineticProblem(structure.model, self.boundary, self.linear_name)
        n = len(self.step_times)
        # a long path keeps every sqrt(N)-th state and recomputes the others in segments for
        # the backward sweep (memory ~ 3 sqrt(N) states, one more forward path in time)
        segment = None if n <= CHECKPOINT_ABOVE else int(math.ceil(math.sqrt(n)))
        try:
            return follow_times(problem, self._path_schedule(), self.step_times, newton,
                                segment)
        except ConfigError as exc:
            if exc.field != "times":
                raise
            raise ConvergenceError(f"the path does not follow the fixed times ({exc.message})"
                                   ) from None

    def states_by_time(self, path: KineticPath) -> dict[float, int]:
        """The step index of each objective time on ``path``."""
        out = {}
        span = path.times[-1] - path.times[0]
        for t in self.temperatures:
            k = int(np.argmin(np.abs(path.times - t)))
            if abs(path.times[k] - t) > 1e-9 * span:
                raise ConfigError("design.objective.time", f"{t:g} is not a step of the path")
            out[t] = k
        return out

    # ------------------------------------------------------------------ evaluate
    def evaluate(self, z: np.ndarray, gradient: bool = True, newton: NewtonOptions | None = None,
                 warm=None) -> Evaluation:
        """The objective (and gradient) at ``z`` by one path on the fixed times (and one
        backward sweep); ``warm`` is ignored (every design follows its path from the
        start)."""
        z = np.asarray(z, dtype=float)
        # the last designs' evaluations answer again (the runner's pictures ask for the start
        # and the best design after the optimiser had them: each would be a whole path)
        key = (z.tobytes(), repr(newton or self.newton))
        cached = self._recent.get(key)
        if cached is not None and (cached.gradient is not None or not gradient):
            return cached
        ev = self._evaluate(z, gradient, newton)
        self._recent[key] = ev
        while len(self._recent) > 8:
            self._recent.pop(next(iter(self._recent)))
        return ev

    def _evaluate(self, z: np.ndarray, gradient: bool, newton: NewtonOptions | None
                  ) -> Evaluation:
        self.step_times  # noqa: B018 (fixed before the clock of this design's path)
        t0 = time.perf_counter()
        values = self.values(z)
        structure = self.structure(values)
        path = self.path(structure, newton or self.newton)
        t1 = time.perf_counter()
        at = self.states_by_time(path)
        X = structure.mesh.points
        total, terms = 0.0, {}
        dJdx = {t: np.zeros(X.shape) for t in self.temperatures}
        dJdX = np.zeros(X.shape)
        for term in self.prepared_terms(structure):
            u = path.fields(at[term.temperature])[0]
            value, gx, gX = evaluate_term(term, X + u.reshape(X.shape), X)
            total += value
            key = f"{term.name}@{term.temperature:g}"
            terms[key] = terms.get(key, 0.0) + value
            dJdx[term.temperature] += gx
            dJdX += gX
        grad, stats = None, None
        if gradient:
            grad, stats = self._kinetic_gradient(z, values, structure, path, at, dJdx, dJdX)
        t2 = time.perf_counter()
        n_u = path.problem.n_free_u  # the free displacements (as an equilibrium design's)
        states = {t: np.array(path.state(k)[:n_u]) for t, k in at.items()}
        return Evaluation(z.copy(), total, grad, terms, np.zeros(0), np.zeros((0, self.n)),
                          "path", states, t1 - t0, t2 - t1, stats, None, {})

    def check_gradient(self, z: np.ndarray | None = None, directions: int = 3, seed: int = 0,
                       steps: Sequence[float] = CHECK_STEPS,
                       newton: NewtonOptions = TIGHT_NEWTON, tolerance: float = 1e-6,
                       warm=None) -> GradientCheck:
        """As :meth:`DesignProblem.check_gradient` with fewer directions and steps by default
        (every difference is two whole paths): 3 directions, steps 1e-3 ... 3e-5 (the
        scaled variables; differences of paths on fixed times are smooth in them)."""
        return check_gradient(self, z, directions, seed, steps, newton, tolerance, warm)

    def _kinetic_gradient(self, z, values, structure, path, at, dJdx, dJdX
                          ) -> tuple[np.ndarray, KineticAdjointStats]:
        adjoint = KineticAdjoint(path)
        geometric = any(isinstance(v, StructureVariable) for v in self.variables)
        dJ = {at[t]: (dJdx[t].ravel(), None) for t in self.temperatures}
        sens = adjoint.sensitivities(dJ, coordinates=geometric)
        grad = np.zeros(self.n)
        params = self.structure_params(values)
        materials = structure.model.materials
        for v, a in zip(self.variables, self.offsets[:-1]):
            z_a = float(z[a])
            dz = float(jax.grad(lambda s, v=v: _jax_value(v, s))(z_a))
            if isinstance(v, StructureVariable):
                dX = self.coordinate_map(v, params)
                total = dJdX + sum(dJdx.values()) + sens.coordinates
                grad[a] = float(np.sum(total * dX)) * dz
                continue
            assert isinstance(v, MaterialVariable)
            n = structure.mesh.cells_of(v.region).size
            pmap = parameter_map(materials[v.region], v.field, n)
            got = sens.parameters[v.region]
            out = pmap(jnp.full(n, float(values[v.name])))
            missing = [k for k in out if k not in got]
            if missing:
                raise ConfigError(f"design.variables.{v.name}.parameter", f"{v.field!r} of "
                                  f"region {v.region!r} moves {', '.join(missing)}, which the "
                                  "kinetic adjoint does not differentiate")
            cot = {k: jnp.asarray(got[k]) for k in out}

            def chain(s, v=v, pmap=pmap, n=n):
                return pmap(jnp.full(n, _jax_value(v, s)))
            _, vjp = jax.vjp(chain, jnp.asarray(z_a))
            grad[a] = float(vjp(cot)[0])
        return grad, adjoint.stats

