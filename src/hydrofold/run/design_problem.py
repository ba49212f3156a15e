"""A design problem: design variables -> structure -> equilibria at the objective's
temperatures -> objective and its gradient by the adjoint, and the finite-difference check.

:class:`DesignProblem` takes a builder (``params -> Structure``), the builder's arguments, the
variables (:mod:`hydrofold.run.design_variables`), the objective terms
(:mod:`hydrofold.analysis.objectives`), penalties and constraints. :meth:`DesignProblem.
evaluate` at a scaled design vector ``z`` in [0, 1]:

1. builds the structure (structure variables go to the builder; material variables and cell
   fields replace the regions' materials; the contact barrier's distance and stiffness are
   fixed at the starting design's values, so that the barrier depends on positions only);
2. solves for the equilibria at the objective's temperatures: warm, by one Newton solve per
   temperature from the previous design's solution, when the previous design had the same
   unknowns and the new solution stays near it (the same branch: the largest nodal move below
   ``max_jump`` of the structure's size, and Newton converged); otherwise by the temperature
   path from the start of the schedule;
3. adds up the objective terms and, with ``gradient``, chains the adjoint's sensitivities
   (:class:`hydrofold.solvers.adjoint.Adjoint`) to the variables: material parameters
   through the JAX parameter maps of :mod:`hydrofold.materials.design` (and the cell field's
   filter and interpolation), reference coordinates through ``dX/dv`` of the builder, taken
   as ``(X(v + h) - X(v - h)) / 2h`` (the structured builders are affine in their lengths at
   fixed cell counts, which :meth:`coordinate_map` checks).

:meth:`DesignProblem.check_gradient` compares the adjoint gradient with central differences
along random directions, the step chosen by a sweep.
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
from ..materials.design import design_fields, field_value, parameter_map, with_field
from ..materials.neohookean import NeoHookean
from ..solvers import (NewtonOptions, Schedule, Solver, build_potential, make_linear_solver,
                       simulate)
from ..solvers.adjoint import Adjoint, AdjointStats, EquilibriumState
from ..structures import Structure, label_of
from .design_variables import (CellField, MaterialVariable, StructureVariable, TotalVariation,
                               VolumeFraction, density_filter, from_scaled, get_path,
                               neighbour_pairs, scaled_jnp, set_path, to_scaled)

log = logging.getLogger(__name__)

__all__ = ["DesignProblem", "Evaluation", "TIGHT_NEWTON", "WarmStart"]

#: Newton settings of the gradient check: forward solves converged to round-off.
TIGHT_NEWTON = NewtonOptions(rtol=1e-12, atol=1e-14, xtol=1e-14, max_iterations=60)


@dataclass(eq=False)
class Evaluation:
    """One design evaluated: the scaled vector ``z``, the objective, its gradient in ``z``
    (None without one), the objective terms by name, the constraint values (``<= 0``) and
    gradients, how the equilibria were found (``"warm"`` or ``"path"``), the states (free
    unknowns per temperature) and wall times (s)."""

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


@dataclass(eq=False)
class WarmStart:
    """The previous design's equilibria: free unknowns per temperature, and the path's
    residual reference (the Newton tolerance's force scale)."""

    n_free: int
    states: dict[float, np.ndarray]
    force_scale: float | None
    extra: dict = field(default_factory=dict)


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
        self._filters = {v.name: density_filter(base.mesh, base.mesh.cells_of(v.region),
                                                float(v.filter_radius)).toarray()
                         for v in self.variables if isinstance(v, CellField)}
        self.z0 = self._initial(base)
        self.warm: WarmStart | None = None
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
            if isinstance(v, StructureVariable):
                # checks that it moves X only
                self.coordinate_map(v, set_path(self.params, v.key, self.initial_value(v, base)))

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
        """The structure of the design ``values`` (see the module docstring, step 1)."""
        built = self.build(self.structure_params(values) if params is None else params)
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
                solver = Solver(potential, newton, self.linear_solver)
                states, xs = {}, {}
                for T in self.temperatures:
                    load = self.schedule.load(T)
                    res = solver.solve(load, warm.states[T], warm.force_scale)
                    jump = np.max(np.abs(res.x - warm.states[T])) / size
                    if jump > self.max_jump:
                        raise ConvergenceError(f"the warm start moved nodes by {jump:.3g} of "
                                               "the size (another branch?)")
                    xs[T] = res.x
                    states[T] = EquilibriumState(potential.full_vector(res.x,
                                                                       load.load_factor), load)
                return states, "warm", WarmStart(n_free, xs, warm.force_scale)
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
        return states, "path", WarmStart(n_free, xs, scale)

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
                 warm: WarmStart | None = None, keep: bool = True) -> Evaluation:
        """The objective (and gradient) at ``z``; ``warm`` (default: the last design's)
        seeds the forward solves; ``keep`` makes this design the next one's warm start."""
        z = np.asarray(z, dtype=float)
        t0 = time.perf_counter()
        values = self.values(z)
        structure = self.structure(values)
        potential = build_potential(structure.model)
        states, mode, new_warm = self.forward(structure, potential, newton or self.newton,
                                              self.warm if warm is None else warm)
        if keep:
            self.warm = new_warm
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
        if gradient:
            grad, stats = self._gradient(z, values, structure, potential, states, dJdx, dJdX)
            grad += penalty_grad
        t2 = time.perf_counter()
        return Evaluation(z.copy(), total, grad, terms, cons, cons_grad, mode,
                          dict(new_warm.states), t1 - t0, t2 - t1, stats)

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
                W = jnp.asarray(self._filters[v.name])

                def chain(rho, v=v, W=W, pmap=pmap):
                    return pmap(v.interpolate(W @ rho))
                _, vjp = jax.vjp(chain, jnp.asarray(z[a:b]))
                grad[a:b] = np.asarray(vjp(cot)[0])
            else:
                def chain(s, v=v, pmap=pmap, n=n):
                    return pmap(jnp.full(n, _jax_value(v, s)))
                _, vjp = jax.vjp(chain, jnp.asarray(float(z[a])))
                grad[a] = float(vjp(cot)[0])
        return grad, adjoint.stats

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
            weights = (vol @ W) / vol.sum()
            g = np.zeros(self.n)
            g[a:b] = weights
            values.append(float(weights @ z[a:b]) - c.maximum)
            grads.append(g)
        return np.asarray(values), np.asarray(grads).reshape(len(values), self.n)

    # ------------------------------------------------------------------ the check
    def check_gradient(self, z: np.ndarray | None = None, directions: int = 10, seed: int = 0,
                       steps: Sequence[float] = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5,
                                                 3e-6, 1e-6),
                       newton: NewtonOptions = TIGHT_NEWTON, tolerance: float = 1e-6
                       ) -> dict[str, Any]:
        """The adjoint gradient at ``z`` (default the start) against central differences
        ``(J(z + h d) - J(z - h d)) / 2h`` along ``directions`` random unit directions ``d``
        (seeded), every forward solve converged with ``newton`` and warm-started from the
        solution at ``z``. The step ``h`` is chosen by a sweep over ``steps`` along the first
        direction: the step whose difference agrees best with the next smaller one (the
        plateau between truncation and round-off; small steps matter where a contact pair
        sits at the barrier's activation distance, whose third derivative jumps there, so
        that the central difference converges only linearly). Returns a JSON-ready dict."""
        z = self.z0 if z is None else np.asarray(z, dtype=float)
        base = self.evaluate(z, gradient=True, newton=newton)
        warm = self.warm
        rng = np.random.default_rng(seed)
        dirs = rng.standard_normal((directions, self.n))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)

        base_cells = self.structure(self.values(z)).mesh.cells

        def objective(zz):
            # a step that changes the cell counts (a mesh-moving variable near a rounding of
            # the builder's divisions) leaves the objective's node set: no difference there
            if any(isinstance(v, StructureVariable) for v in self.variables):
                cells = self.structure(self.values(zz)).mesh.cells
                if cells.shape != base_cells.shape or not np.array_equal(cells, base_cells):
                    return np.nan
            return self.evaluate(zz, gradient=False, newton=newton, warm=warm,
                                 keep=False).objective

        def fd(d, h):
            return (objective(z + h * d) - objective(z - h * d)) / (2.0 * h)
        sweep = [(float(h), fd(dirs[0], h)) for h in steps]
        spread = [abs(sweep[i][1] - sweep[i + 1][1]) for i in range(len(sweep) - 1)]
        spread = [np.inf if not np.isfinite(v) else v for v in spread]
        h_best = sweep[int(np.argmin(spread))][0]
        adjoint, finite, errors = [], [], []
        for k, d in enumerate(dirs):
            a = float(base.gradient @ d)
            f = sweep[[s[0] for s in sweep].index(h_best)][1] if k == 0 else fd(d, h_best)
            adjoint.append(a)
            finite.append(f)
            errors.append(abs(a - f) / max(abs(a), 1e-300))
        self.warm = warm
        return {"directions": int(directions), "step": h_best,
                "sweep": [[h, f] for h, f in sweep], "adjoint": adjoint,
                "finite_difference": finite, "relative_errors": errors,
                "max_relative_error": float(max(errors)), "tolerance": float(tolerance),
                "passed": bool(max(errors) <= tolerance),
                "gradient_norm": float(np.linalg.norm(base.gradient)),
                "objective": base.objective, "forward": base.forward}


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
