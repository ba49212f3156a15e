"""A design problem: design variables -> structure -> equilibria at the objective's
temperatures -> objective and its gradient by the adjoint, and the finite-difference check.

:class:`DesignProblem` takes a builder (``params -> Structure``), the builder's arguments, the
variables (:mod:`hydrofold.design.variables`), the objective terms
(:mod:`hydrofold.analysis.objectives`), penalties and constraints. :meth:`DesignProblem.
evaluate` at a scaled design vector ``z`` in [0, 1] and a warm start (the previous design's
equilibria, a :class:`WarmStart` value the caller holds and passes on, as the continuation's
state is):

1. builds the structure (structure variables go to the builder; material variables and cell
   fields replace the regions' materials; the contact barrier's distance and stiffness are
   fixed at the starting design's values, so that the barrier depends on positions only);
2. solves for the equilibria at the objective's temperatures: warm, by one Newton solve per
   temperature from the warm start's solution, when the previous design had the same
   unknowns and the new solution is on the branch the path gives (checked below); otherwise
   by the temperature path from the start of the schedule;
3. adds up the objective terms and, with ``gradient``, chains the adjoint's sensitivities
   (:class:`hydrofold.solvers.adjoint.Adjoint`) to the variables: material parameters
   through the JAX parameter maps of :mod:`hydrofold.materials.design_fields` (and the cell
   field's filter and interpolation), reference coordinates through ``dX/dv`` of the
   builder, taken as ``(X(v + h) - X(v - h)) / 2h`` (the structured builders are affine in
   their lengths at fixed cell counts, which :meth:`coordinate_map` checks);
4. returns an :class:`Evaluation` whose ``warm`` is the warm start of the next design, and,
   with the gradient, the stability of every differentiated state (the lowest eigenvalues of
   its exact tangent and their inertia, :attr:`Evaluation.stability`).

A warm start is taken for the path's branch when Newton converges, no node moves by more than
``max_jump`` of the structure's size, neither from the warm start nor from the equilibria of
the *last design that followed the path* (``WarmStart.reference``, carried along the chain
of warm starts: a chain may drift, step by small step, onto a branch the path would not give,
and a state within a tenth of the size of a path's state is taken for that state's branch),
and the state is stable (its exact tangent positive definite: the path's plain continuation
follows stable equilibria; Newton converges to unstable ones as readily). Otherwise the
design follows the path, which becomes the next reference.

:meth:`DesignProblem.check_gradient` compares the adjoint gradient with finite differences
along random directions (:mod:`hydrofold.design.check`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._jax import jax, jnp
from ..analysis.objectives import PreparedTerm
from ..analysis.objectives import evaluate as evaluate_term
from ..contact import make_contact_term
from ..errors import ConfigError, ConvergenceError, did_you_mean
from ..fem.kinematics import cell_geometry
from ..materials.design_fields import design_fields, field_value, parameter_map, with_field
from ..materials.neohookean import NeoHookean
from ..solvers import (EquilibriumSolver, NewtonOptions, Schedule, build_potential,
                       make_linear_solver, simulate)
from ..solvers.adjoint import Adjoint, AdjointStats, EquilibriumState
from ..solvers.stability import Stability
from ..structures import Structure, label_of
from .check import DEFAULT_STEPS, TIGHT_NEWTON, GradientCheck, check_gradient
from .variables import (CellField, MaterialVariable, StructureVariable, TotalVariation,
                        VolumeFraction, density_filter, from_scaled, get_path, neighbour_pairs,
                        scaled_jnp, set_path, to_scaled)

log = logging.getLogger(__name__)

__all__ = ["DesignProblem", "Evaluation", "WarmStart"]


@dataclass(eq=False)
class Evaluation:
    """One design evaluated: the scaled vector ``z``, the objective, its gradient in ``z``
    (None without one), the objective terms by name, the constraint values (``<= 0``) and
    gradients, how the equilibria were found (``"warm"`` or ``"path"``; ``"failed"``: a
    failed evaluation, ``failure`` says why), the states (free unknowns per temperature),
    wall times (s), the warm start this design leaves for the next one (None where it was not
    solved here, e.g. read from a checkpoint) and, with a gradient, the stability of the
    exact tangent at each objective temperature (None where not computed)."""

    z: np.ndarray
    objective: float
    gradient: np.ndarray | None
    terms: dict[str, float]
    constraints: np.ndarray
    constraint_gradients: np.ndarray
    forward: str
    states: dict[float, np.ndarray]
    forward_s: float = 0.0
    adjoint_s: float = 0.0
    adjoint: AdjointStats | None = None
    warm: WarmStart | None = None
    stability: dict[float, Stability | None] = field(default_factory=dict)
    failure: str = ""


@dataclass(frozen=True, eq=False)
class WarmStart:
    """The previous design's equilibria (free unknowns per temperature), the path's residual
    reference (the Newton tolerance's force scale) and ``reference``: the equilibria of the
    last design that followed the path (the branch a warm start must stay on; None: no
    check against it)."""

    n_free: int
    states: Mapping[float, np.ndarray]
    force_scale: float | None
    reference: Mapping[float, np.ndarray] | None = None


def _jax_value(variable, z):
    return scaled_jnp(variable, z)


class DesignProblem:
    """Evaluate an objective of a structure's equilibria and its gradient (see the module
    docstring).

    build : ``params -> Structure`` (a builder of :data:`hydrofold.structures.BUILDERS`, or
        the run file's structure with the given ``[structure]`` arguments).
    params : the builder's arguments of the starting design.
    variables, objective : design variables and objective terms (each term names its
        temperature, which must lie on the schedule).
    penalties, constraints : :class:`TotalVariation` terms; :class:`VolumeFraction`
        constraints.
    schedule : the temperature path (default: the structure's); the path runs from its start
        to the objective's farthest temperature.
    newton, linear_solver : forward (and adjoint) solver settings.
    warm_start, max_jump : see the module docstring.
    """

    def __init__(self, build: Callable[[Mapping[str, Any]], Structure],
                 params: Mapping[str, Any], variables: Sequence, objective: Sequence,
                 penalties: Sequence[TotalVariation] = (),
                 constraints: Sequence[VolumeFraction] = (), schedule: Schedule | None = None,
                 newton: NewtonOptions = NewtonOptions(), linear_solver: str = "auto",
                 warm_start: bool = True, max_jump: float = 0.1):
        self.build = build
        self.params = dict(params)
        self.variables = tuple(variables)
        self.objective = tuple(objective)
        self.penalties = tuple(penalties)
        self.constraints = tuple(constraints)
        self.newton = newton
        # one solver object for every solve of the design (a PARDISO handle costs 1-2 s)
        self.linear_solver = make_linear_solver(linear_solver)
        self.warm_start = warm_start
        self.max_jump = float(max_jump)
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise ConfigError("design.variables", f"variable names must be distinct: {names}")
        if not self.variables:
            raise ConfigError("design.variables", "a design needs at least one variable")
        if not self.objective:
            raise ConfigError("design.objective", "a design needs at least one objective term")
        base = build(self.params)
        self.base = base
        self.schedule = schedule or base.schedule
        self.temperatures = self._temperatures()
        self._contact = self._frozen_contact(base)
        self._check_variables(base)
        self.sizes = [self._size(v, base) for v in self.variables]
        self.offsets = np.concatenate([[0], np.cumsum(self.sizes)]).astype(int)
        self.n = int(self.offsets[-1])
        # sparse (KD-tree pairs, O(n) memory), never densified: applied with scipy in the
        # forward map and as its transpose in the gradient (``_gradient``)
        self._filters = {v.name: density_filter(base.mesh, base.mesh.cells_of(v.region),
                                                float(v.filter_radius))
                         for v in self.variables if isinstance(v, CellField)}
        self.z0 = self._initial(base)
        self._prepared: list[PreparedTerm] | None = None
        self.prepared_terms(base)

    # ------------------------------------------------------------------ set-up
    def _temperatures(self) -> tuple[float, ...]:
        sched = self.schedule
        if sched.parameter != "temperature":
            raise ConfigError("schedule.parameter", "a design follows a temperature schedule")
        direction = np.sign(sched.stop - sched.start)
        temps = sorted({float(t.temperature) for t in self.objective},
                       key=lambda v: direction * v)
        for T in temps:
            if not 0.0 < direction * (T - sched.start) <= abs(sched.stop - sched.start) + 1e-9:
                raise ConfigError("design.objective.temperature", f"{T:g} K is outside the "
                                  f"schedule ({sched.start:g} -> {sched.stop:g} K)")
        return tuple(temps)

    def _frozen_contact(self, base: Structure):
        options = base.model.contact
        if options is None or not options.enabled:
            return None
        term = make_contact_term(base.model)
        return replace(options, dhat=float(term.dhat), stiffness=float(term.stiffness))

    def _check_variables(self, base: Structure) -> None:
        materials = base.model.materials
        for v in self.variables:
            where = f"design.variables.{v.name}"
            if isinstance(v, (MaterialVariable, CellField)):
                if v.region not in materials:
                    raise ConfigError(f"{where}.parameter", f"region {v.region!r} has no "
                                      f"material of its own"
                                      f"{did_you_mean(v.region, materials)}; regions: "
                                      f"{', '.join(materials)}")
            if isinstance(v, MaterialVariable):
                if v.field not in design_fields(materials[v.region]):
                    fields = design_fields(materials[v.region])
                    raise ConfigError(f"{where}.parameter", f"{v.field!r} is not a design "
                                      f"field of region {v.region!r}"
                                      f"{did_you_mean(v.field, fields)}; its fields: "
                                      f"{', '.join(design_fields(materials[v.region]))}")
            if isinstance(v, CellField) and not isinstance(materials[v.region], NeoHookean):
                raise ConfigError(f"{where}.region", f"a cell field interpolates Young's "
                                  f"modulus: region {v.region!r} needs a neo-Hookean material")
            if isinstance(v, (MaterialVariable, StructureVariable)):
                if not (v.lower < v.upper) or (v.log and v.lower <= 0.0):
                    raise ConfigError(f"{where}.lower", f"needs lower < upper (and > 0 on a "
                                      f"log scale), got {v.lower:g}, {v.upper:g}")
                self._check_bounds(v, base, where)
            elif isinstance(v, CellField):
                rho = np.asarray(v.initial, dtype=float)
                if not np.all((rho >= 0.0) & (rho <= 1.0)):
                    raise ConfigError(f"{where}.initial", "a density lies in [0, 1], got "
                                      f"{float(rho.min()):g} ... {float(rho.max()):g}")
            if isinstance(v, StructureVariable):
                # checks that it moves X only
                self.coordinate_map(v, set_path(self.params, v.key, self.initial_value(v, base)))

    def _check_bounds(self, v, base: Structure, where: str) -> None:
        """The starting value within the bounds, and the bounds themselves values the
        material or the builder takes (a gel's lambda0 > 1, a positive modulus, a hinge that
        fits), so that no value the optimiser may try is bad input."""
        initial = self.initial_value(v, base)
        if not v.lower <= initial <= v.upper:
            raise ConfigError(f"{where}.initial", f"{initial:g} is outside the bounds "
                              f"[{v.lower:g}, {v.upper:g}]")
        who, what = ("material", v.field) if isinstance(v, MaterialVariable) else \
            ("builder", v.key)
        for key in ("lower", "upper"):
            bound = float(getattr(v, key))
            try:
                if isinstance(v, MaterialVariable):
                    with_field(base.model.materials[v.region], v.field, bound, v.name)
                else:
                    self.build(set_path(self.params, v.key, bound))
            except ConfigError as exc:
                raise ConfigError(f"{where}.{key}", f"{what} = {bound:g} is not a value the "
                                  f"{who} takes: {exc.message}") from None

    def _size(self, v, base: Structure) -> int:
        return base.mesh.cells_of(v.region).size if isinstance(v, CellField) else 1

    def initial_value(self, v, base: Structure | None = None):
        """The starting value of a variable: its ``initial``, else the structure's."""
        base = base or self.base
        if isinstance(v, CellField):
            n = base.mesh.cells_of(v.region).size
            return np.broadcast_to(np.asarray(v.initial, dtype=float), (n,)).copy()
        if v.initial is not None:
            return float(v.initial)
        if isinstance(v, MaterialVariable):
            values = field_value(base.model.materials[v.region], v.field, 1, v.name)
            return float(values[0])
        return float(get_path(self.params, v.key))

    def _initial(self, base: Structure) -> np.ndarray:
        z = np.empty(self.n)
        for v, a, b in zip(self.variables, self.offsets[:-1], self.offsets[1:]):
            value = self.initial_value(v, base)
            z[a:b] = value if isinstance(v, CellField) else to_scaled(v, value)
        return z

    # ------------------------------------------------------------------ z -> structure
    def values(self, z: np.ndarray) -> dict[str, Any]:
        """The variables' values at ``z``: a float, or a cell field's densities ``(n,)``."""
        out: dict[str, Any] = {}
        for v, a, b in zip(self.variables, self.offsets[:-1], self.offsets[1:]):
            out[v.name] = (np.array(z[a:b], dtype=float) if isinstance(v, CellField)
                           else float(from_scaled(v, float(z[a]))))
        return out

    def physical_density(self, v: CellField, rho: np.ndarray) -> np.ndarray:
        return self._filters[v.name] @ np.asarray(rho, dtype=float)

    def structure_params(self, values: Mapping[str, Any]) -> dict[str, Any]:
        params = self.params
        for v in self.variables:
            if isinstance(v, StructureVariable):
                params = set_path(params, v.key, float(values[v.name]))
        return params

    def structure(self, values: Mapping[str, Any], params: Mapping | None = None) -> Structure:
        """The structure of the design ``values`` (see the module docstring, step 1); the
        builder runs again only for other builder arguments (a design of materials alone
        reuses the starting design's mesh, and a user module's functions with it)."""
        params = self.structure_params(values) if params is None else params
        built = self.base if params == self.params else self.build(params)
        materials = dict(built.model.materials)
        for v in self.variables:
            if isinstance(v, MaterialVariable):
                materials[v.region] = with_field(materials[v.region], v.field,
                                                 float(values[v.name]), v.name)
            elif isinstance(v, CellField):
                E = v.interpolate(self.physical_density(v, values[v.name]))
                materials[v.region] = with_field(materials[v.region], "E", E, v.name)
        model = replace(built.model, materials=materials, contact=self._contact
                        if self._contact is not None else built.model.contact)
        labels = {**built.labels, **{v.region: label_of(materials[v.region])
                                     for v in self.variables if not isinstance(
                                         v, StructureVariable)}}
        return built.with_model(model, labels=labels)

    def coordinate_map(self, v: StructureVariable, params: Mapping[str, Any]) -> np.ndarray:
        """``dX/dv`` ``(n_nodes, dim)`` of a structure variable at the builder arguments
        ``params``: the builder's mesh with the variable moved by ``+- h`` (``h`` 1e-4 of
        its range), central where the map is affine there, else one-sided on the side
        without a jump (a cell count that changes)."""
        h = 1e-4 * (v.upper - v.lower)
        value = float(get_path(params, v.key))
        meshes = []
        for t in (value - h, value, value + h):
            built = self.build(set_path(params, v.key, float(t)))
            meshes.append(built)
        pts = [s.mesh.points for s in meshes]
        same = [s.mesh.cells.shape == meshes[1].mesh.cells.shape
                and np.array_equal(s.mesh.cells, meshes[1].mesh.cells) for s in meshes]
        if not (same[0] or same[2]):
            raise ConfigError(f"design.variables.{v.name}", f"{v.key} changes the mesh's "
                              f"cells on both sides of {value:g}; fix the cell counts of the "
                              "builder")
        for s, ok in zip(meshes, same):
            if not ok:
                continue
            for region, m in s.model.materials.items():
                ref = meshes[1].model.materials[region].parameters()
                if any(not np.array_equal(np.asarray(a), np.asarray(ref[k]))
                       for k, a in m.parameters().items()):
                    raise ConfigError(f"design.variables.{v.name}", f"{v.key} changes the "
                                      f"material of region {region!r}; design it as "
                                      f"materials.{region}.<field>")
        if not same[0]:
            return (pts[2] - pts[1]) / h
        if not same[2]:
            return (pts[1] - pts[0]) / h
        left = (pts[1] - pts[0]) / h
        right = (pts[2] - pts[1]) / h
        scale = max(1.0, float(np.max(np.abs(left))), float(np.max(np.abs(right))))
        if np.max(np.abs(left - right)) <= 1e-6 * scale:
            return 0.5 * (left + right)
        log.info("%s: the mesh jumps near %g (a cell count changes); one-sided dX/dv",
                 v.key, value)
        return left if np.max(np.abs(left)) <= np.max(np.abs(right)) else right

    # ------------------------------------------------------------------ forward
    def _path_schedule(self) -> Schedule:
        temps = self.temperatures
        return replace(self.schedule, stop=temps[-1], outputs=temps[:-1])

    def forward(self, structure: Structure, potential, newton: NewtonOptions,
                warm: WarmStart | None) -> tuple[dict[float, EquilibriumState], str, WarmStart]:
        """The equilibria at the objective's temperatures (warm or by the path)."""
        n_free = potential.n_free
        size = float(np.linalg.norm(np.ptp(structure.mesh.points, axis=0)))
        if warm is not None and self.warm_start and warm.n_free == n_free:
            try:
                solver = EquilibriumSolver(potential, newton, self.linear_solver)
                states, xs = {}, {}
                for T in self.temperatures:
                    load = self.schedule.load(T)
                    res = solver.solve(load, warm.states[T], warm.force_scale)
                    jump = np.max(np.abs(res.x - warm.states[T])) / size
                    if jump > self.max_jump:
                        raise ConvergenceError(f"the warm start moved nodes by {jump:.3g} of "
                                               "the size (another branch?)")
                    if warm.reference is not None:
                        drift = np.max(np.abs(res.x - warm.reference[T])) / size
                        if drift > self.max_jump:
                            raise ConvergenceError(
                                f"at {T:g} K the warm state is {drift:.3g} of the size from "
                                "the last path evaluation's")
                    xs[T] = res.x
                    states[T] = EquilibriumState(potential.full_vector(res.x,
                                                                       load.load_factor), load)
                return states, "warm", WarmStart(n_free, xs, warm.force_scale, warm.reference)
            except ConvergenceError as exc:
                log.info("warm start refused (%s); following the path", exc.reason)
        result = simulate(potential, self._path_schedule(), newton, self.linear_solver)
        states, xs = {}, {}
        for st in result.outputs:
            T = float(st.temperature)
            xs[T] = st.continuation.x
            states[T] = EquilibriumState(st.displacement.reshape(-1),
                                         self.schedule.load(T))
        scale = result.steps[-1].continuation.force_scale
        return states, "path", WarmStart(n_free, xs, scale, dict(xs))

    # ------------------------------------------------------------------ evaluate
    def prepared_terms(self, structure: Structure) -> list[PreparedTerm]:
        """The objective terms bound to ``structure``; the earlier preparation is kept while
        its node and station indices stay the same (its constants, such as the length that
        normalises a distance, stay those of the first structure, so that the objective is
        one function of the positions across designs that move the mesh)."""
        fresh = [t.prepare(structure) for t in self.objective]
        cached = self._prepared
        if cached is None or not all(_same_indices(a, b) for a, b in zip(cached, fresh)):
            self._prepared = fresh
        return self._prepared

    def evaluate(self, z: np.ndarray, gradient: bool = True, newton: NewtonOptions | None = None,
                 warm: WarmStart | None = None) -> Evaluation:
        """The objective (and gradient) at ``z``; ``warm`` (an earlier evaluation's
        ``warm``; None: follow the path) seeds the forward solves. The returned evaluation's
        ``warm`` seeds the next design's."""
        z = np.asarray(z, dtype=float)
        t0 = time.perf_counter()
        values = self.values(z)
        structure = self.structure(values)
        potential = build_potential(structure.model)
        states, mode, new_warm = self.forward(structure, potential, newton or self.newton,
                                              warm)
        t1 = time.perf_counter()
        X = structure.mesh.points
        prepared = self.prepared_terms(structure)
        total = 0.0
        terms: dict[str, float] = {}
        dJdx = {T: np.zeros(X.shape) for T in self.temperatures}
        dJdX = np.zeros(X.shape)
        for term in prepared:
            x = X + states[term.temperature].u.reshape(X.shape)
            value, gx, gX = evaluate_term(term, x, X)
            total += value
            key = f"{term.name}@{term.temperature:g}"
            terms[key] = terms.get(key, 0.0) + value
            dJdx[term.temperature] += gx
            dJdX += gX
        penalty, penalty_grad = self._penalties(z, structure)
        total += penalty
        if self.penalties:
            terms["penalty"] = penalty
        cons, cons_grad = self._constraints(z, structure)
        grad = None
        stats = None
        stability: dict[float, Stability | None] = {}
        if gradient:
            grad, stats, stability = self._gradient(z, values, structure, potential, states,
                                                    dJdx, dJdX)
            grad += penalty_grad
            unstable = [T for T, st in stability.items() if st is not None and not st.stable]
            if mode == "warm" and unstable:
                log.info("warm start refused (the state at %g K is unstable: another "
                         "branch); following the path", unstable[0])
                return self.evaluate(z, gradient, newton, warm=None)
        t2 = time.perf_counter()
        return Evaluation(z.copy(), total, grad, terms, cons, cons_grad, mode,
                          dict(new_warm.states), t1 - t0, t2 - t1, stats, new_warm, stability)

    def objective_of(self, z: np.ndarray, structure: Structure,
                     displacements: Mapping[float, np.ndarray]) -> tuple[float, dict]:
        """The objective and its terms at the design ``z`` (its ``structure``) for given
        displacements ``(n_nodes, dim)`` per objective temperature (a run's written states,
        for instance): what :meth:`evaluate` adds up, without solving."""
        X = structure.mesh.points
        total, terms = 0.0, {}
        for term in self.prepared_terms(structure):
            x = X + np.asarray(displacements[term.temperature]).reshape(X.shape)
            value = float(evaluate_term(term, x, X)[0])
            total += value
            key = f"{term.name}@{term.temperature:g}"
            terms[key] = terms.get(key, 0.0) + value
        penalty, _ = self._penalties(np.asarray(z, dtype=float), structure)
        if self.penalties:
            terms["penalty"] = penalty
        return total + penalty, terms

    def _gradient(self, z, values, structure, potential, states, dJdx, dJdX):
        adjoint = Adjoint(potential, self.linear_solver)
        temps = self.temperatures
        geometric = any(isinstance(v, StructureVariable) for v in self.variables)
        sens = adjoint.sensitivities([states[T] for T in temps],
                                     [dJdx[T].ravel() for T in temps], coordinates=geometric)
        grad = np.zeros(self.n)
        materials = structure.model.materials
        mesh = structure.mesh
        params = self.structure_params(values)
        for v, a, b in zip(self.variables, self.offsets[:-1], self.offsets[1:]):
            if isinstance(v, StructureVariable):
                dX = self.coordinate_map(v, params)
                total_dX = dJdX + sum(dJdx.values()) - sens.coordinates
                dv = float(np.sum(total_dX * dX))
                grad[a] = dv * float(jax.grad(lambda s, v=v: _jax_value(v, s))(float(z[a])))
                continue
            n = mesh.cells_of(v.region).size
            material = materials[v.region]
            field = "E" if isinstance(v, CellField) else v.field
            pmap = parameter_map(material, field, n)
            cot = {k: -jnp.asarray(d) for k, d in sens.parameters[v.region].items()}
            if isinstance(v, CellField):
                # the filter is linear and sparse: JAX differentiates the interpolation at
                # the filtered densities, the chain through the filter is its transpose
                # (scipy CSR products cost O(nnz); a BCOO matrix inside JAX was slower,
                # benchmarks/filter.py)
                W = self._filters[v.name]

                def chain(rho_f, v=v, pmap=pmap):
                    return pmap(v.interpolate(rho_f))
                _, vjp = jax.vjp(chain, jnp.asarray(W @ np.asarray(z[a:b], dtype=float)))
                grad[a:b] = W.T @ np.asarray(vjp(cot)[0], dtype=float)
            else:
                def chain(s, v=v, pmap=pmap, n=n):
                    return pmap(jnp.full(n, _jax_value(v, s)))
                _, vjp = jax.vjp(chain, jnp.asarray(float(z[a])))
                grad[a] = float(vjp(cot)[0])
        return grad, adjoint.stats, dict(zip(temps, sens.stability))

    # ------------------------------------------------------------------ penalties
    def _field(self, name: str) -> tuple[CellField, int, int]:
        for v, a, b in zip(self.variables, self.offsets[:-1], self.offsets[1:]):
            if v.name == name:
                if not isinstance(v, CellField):
                    raise ConfigError("design", f"{name!r} is not a cell field")
                return v, int(a), int(b)
        raise ConfigError("design", f"no variable {name!r}")

    def _penalties(self, z, structure) -> tuple[float, np.ndarray]:
        total, grad = 0.0, np.zeros(self.n)
        for p in self.penalties:
            v, a, b = self._field(p.variable)
            pairs = neighbour_pairs(structure.mesh, structure.mesh.cells_of(v.region))
            if not pairs.size:
                continue

            def tv(rho, pairs=pairs, p=p):
                diff = rho[pairs[:, 0]] - rho[pairs[:, 1]]
                return p.weight * jnp.mean(jnp.sqrt(diff * diff + p.epsilon ** 2))
            value, g = jax.value_and_grad(tv)(jnp.asarray(z[a:b]))
            total += float(value)
            grad[a:b] += np.asarray(g)
        return total, grad

    def _constraints(self, z, structure) -> tuple[np.ndarray, np.ndarray]:
        values, grads = [], []
        for c in self.constraints:
            v, a, b = self._field(c.variable)
            vol = _cell_volumes(structure, structure.mesh.cells_of(v.region))
            W = self._filters[v.name]
            weights = (W.T @ vol) / vol.sum()
            g = np.zeros(self.n)
            g[a:b] = weights
            values.append(float(weights @ z[a:b]) - c.maximum)
            grads.append(g)
        return np.asarray(values), np.asarray(grads).reshape(len(values), self.n)

    # ------------------------------------------------------------------ the check
    def check_gradient(self, z: np.ndarray | None = None, directions: int = 10, seed: int = 0,
                       steps: Sequence[float] = DEFAULT_STEPS,
                       newton: NewtonOptions = TIGHT_NEWTON, tolerance: float = 1e-6,
                       warm: WarmStart | None = None) -> GradientCheck:
        """The adjoint gradient at ``z`` (default the start) against finite differences
        along ``directions`` random directions (:func:`hydrofold.design.check.
        check_gradient`); raises GradientCheckError where the check cannot be made."""
        return check_gradient(self, z, directions, seed, steps, newton, tolerance, warm)


def _same_indices(a: PreparedTerm, b: PreparedTerm) -> bool:
    """Whether two preparations of a term select the same nodes and stations (their integer
    data agree)."""
    for key, value in a.data.items():
        other = b.data[key]
        if np.issubdtype(np.asarray(value).dtype, np.integer):
            va, vb = np.asarray(value), np.asarray(other)
            if va.shape != vb.shape or not np.array_equal(va, vb):
                return False
    return True


def _cell_volumes(structure: Structure, cells: np.ndarray) -> np.ndarray:
    """Reference measures ``(n,)`` of ``cells``."""
    mesh = structure.mesh
    return cell_geometry(mesh.points, mesh.cells[cells], mesh.element).dV.sum(axis=1)
