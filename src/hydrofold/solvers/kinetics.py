"""Swelling kinetics: a model followed in time, solvent diffusion coupled with large deformation
(Hong, Zhao, Zhou & Suo 2008; ``docs/kinetics.md``).

A :class:`KineticProblem` holds the monolithic unknowns ``x = (u free, mu free)``: the gel cells
as mixed (u, mu) elements (:class:`hydrofold.assembly.mixed.MixedGel`) and every other energy
of the model acting on u alone (the passive polymers' strain energy, gravity, the contact
barrier). One backward-Euler step from ``t_n`` to ``t`` is the saddle point of

    Pi(u, mu) = int_gel [W(F, T(t), mu) + s C_n mu - s dt/2 Grad mu . M_n Grad mu] dV
                + E_passive(u) + E_gravity(u) + B_contact(u)

(mobility frozen at ``t_n``), solved by :func:`hydrofold.solvers.saddle.saddle_newton`. The
steps come from :func:`hydrofold.solvers.continuation.continuation` with the parameter = time:
cut on failure, grown after easy steps, landing on the output times; its state (time,
monolithic solution, previous solution, ...) is what a run checkpoints, and everything a step
needs (the content and mobility at ``t_n``) is recomputed from it, so a resumed run goes on
exactly as the uninterrupted one.

:func:`simulate_kinetics` starts from the equilibrium at the initial temperature (the
equilibrium solver of :mod:`hydrofold.solvers.driver`, mu uniform at the bath's value).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..assembly import ElasticEnergy, GravityPotential, cell_fields
from ..assembly.mixed import MixedGel, SolventAtStepStart, SolventBoundary, kinetic_regions
from ..contact import make_contact_term
from ..errors import ConfigError, ConvergenceError
from ..fem.kinematics import cell_geometry
from ..materials.gel import PNIPAMGel
from ..mesh.mesh import Mesh
from ..model import LoadState, Model
from .continuation import ContinuationState, StepRecord, continuation
from .driver import StepState, solve_static
from .newton import NewtonOptions, NewtonResult
from .potential import EnergyTerm, adopt_terms, begin_terms
from .saddle import SaddleFunctions, SymmetricIndefiniteSolver, saddle_newton
from .schedules import TimeSchedule

log = logging.getLogger(__name__)

__all__ = ["KineticProblem", "KineticResult", "KineticStepState", "simulate_kinetics"]


def _passive_model(model: Model, regions: list[str]) -> Model:
    """The model of the cells of ``regions`` only, on the same nodes and with the same
    constraints (so that its dofs are the model's)."""
    mesh = model.mesh
    owner = model.material_of_cell()
    names = list(model.materials)
    keep = np.flatnonzero(np.isin(owner, [names.index(r) for r in regions]))
    new = -np.ones(mesh.n_cells, dtype=np.int64)
    new[keep] = np.arange(keep.size)
    cell_regions = {r: new[mesh.cells_of(r)] for r in regions}
    node_regions = {f"constraint_{k}": mesh.nodes_of(c.region)
                    for k, c in enumerate(model.constraints)}
    sub = Mesh(mesh.points, mesh.cells[keep], mesh.cell_type, cell_regions, {}, node_regions)
    constraints = [replace(c, region=f"constraint_{k}")
                   for k, c in enumerate(model.constraints)]
    return Model(sub, {r: model.materials[r] for r in regions}, constraints,
                 volumetric_integration=model.volumetric_integration)


def displacement_terms(model: Model) -> list[EnergyTerm]:
    """The energies of ``model`` that act on u alone: the strain energy of the materials that
    carry no solvent, gravity and contact."""
    passive = [r for r in model.materials if r not in kinetic_regions(model)]
    terms: list[EnergyTerm] = []
    if passive:
        terms.append(ElasticEnergy(_passive_model(model, passive)))
    if model.gravity is not None:
        terms.append(GravityPotential(model))
    if model.contact is not None and model.contact.enabled:
        terms.append(make_contact_term(model))
    return terms


@dataclass(frozen=True, eq=False)
class KineticStep:
    """One backward-Euler step being solved: from ``t_n`` to ``t`` (``dt``), at ``load``
    (T(t)), with the state at its start, the immersed values of mu and the factorized
    diffusion matrix over the free mu nodes."""

    t: float
    dt: float
    load: LoadState
    start: SolventAtStepStart
    mu_immersed: np.ndarray
    H_free: object | None  # splu of H over the free mu nodes (None: a sealed piece)
    H_coupling: sp.csr_matrix


@dataclass
class KineticStepState(StepState):
    """A converged step of a kinetic path: a :class:`~hydrofold.solvers.StepState` (its
    record's ``value`` is the time) with the time, the chemical potential and the solvent
    content at every node ``(n_nodes,)`` (NaN off the gel), the mean mu per cell
    ``(n_cells,)`` (NaN off the gel), and the gel's volume and solvent totals."""

    time: float = 0.0
    chemical_potential: np.ndarray | None = None
    concentration: np.ndarray | None = None
    cell_mu: np.ndarray | None = None
    gel_volume_ratio: float = 1.0
    solvent_volume: float = 0.0


@dataclass
class KineticResult:
    problem: KineticProblem
    schedule: TimeSchedule
    steps: list = field(default_factory=list)
    outputs: list = field(default_factory=list)
    wall_time_s: float = 0.0
    linear_solver: str = ""

    @property
    def displacement(self) -> np.ndarray:
        return self.steps[-1].displacement


class KineticProblem:
    """The monolithic saddle problem of a model's kinetics (see the module docstring).

    Attributes: ``model``, ``gel`` (the mixed element), ``terms`` (the u-only energies),
    ``n_free`` (monolithic unknowns), ``n_free_u``, ``geometry`` (the cell geometry of the whole
    mesh, for output fields), ``merit`` (``"energy"``: Phi with the inner solve, or
    ``"residual"`` where a piece of gel is sealed all round).
    """

    def __init__(self, model: Model, boundary: SolventBoundary = SolventBoundary(),
                 linear_solver: str = "auto"):
        self.model = model
        self.gel = MixedGel(model, boundary)
        for region, material in model.materials.items():
            if material.kind == "gel" and not isinstance(material, PNIPAMGel):
                log.warning("region %r: a user material of kind 'gel' carries no solvent in "
                            "kinetics (only the PNIPAM gel's energy has mu; write its mixing "
                            "law as type = 'gel', chi = 'user'); it is passive", region)
        self.terms = displacement_terms(model)
        self.dofs = model.dofs
        self.n_free_u = self.gel.n_free_u
        self.n_free = self.gel.n_free
        self.mesh = model.mesh
        self.geometry = cell_geometry(model.mesh.points, model.mesh.cells, model.mesh.element)
        self.merit = "energy" if self.gel.sealed_components == 0 else "residual"
        self.solver = SymmetricIndefiniteSolver(linear_solver)
        if self.merit == "residual":
            log.info("%d piece(s) of gel are sealed all round: line search on the residual "
                     "norm", self.gel.sealed_components)

    # ------------------------------------------------------------------ a step
    def begin_step(self, x_n: np.ndarray, t_n: float, t: float,
                   schedule: TimeSchedule) -> KineticStep:
        """The step from the converged ``x_n`` at ``t_n`` to ``t``."""
        gel = self.gel
        dt = float(t - t_n)
        u_n, _ = gel.split(x_n, gel.bath(schedule.bath_at(t_n)))
        start = gel.start(u_n)
        load = schedule.load(t)
        H = gel.diffusion_matrix(start, load.temperature, dt)
        free = gel.free_mu
        H_ff = H[free][:, free]
        factor = None
        if self.merit == "energy" and free.size:
            factor = spla.splu(sp.csc_matrix(H_ff))
        return KineticStep(float(t), dt, load, start, gel.bath(schedule.bath_at(t)), factor,
                           sp.csr_matrix(H[free][:, gel.immersed]))

    def _full(self, x: np.ndarray, step: KineticStep) -> tuple[np.ndarray, np.ndarray]:
        return self.gel.split(x, step.mu_immersed)

    def inner(self, u_free: np.ndarray, step: KineticStep) -> np.ndarray:
        """mu*(u) over the free mu nodes: the maximiser of the step's functional."""
        gel = self.gel
        u = self.dofs.full(u_free)
        b = gel.content_load(u, step.start, step.load.temperature)
        rhs = b[gel.free_mu] - step.H_coupling @ step.mu_immersed
        return step.H_free.solve(rhs) if step.H_free is not None else np.zeros(0)

    def energy(self, x: np.ndarray, step: KineticStep) -> float:
        """The step's functional at ``x`` (inf where inadmissible)."""
        u, mu = self._full(x, step)
        total = self.gel.value(u, mu, step.load.temperature, step.start, step.dt)
        for term in self.terms:
            if not np.isfinite(total):
                return np.inf
            total += term.value(u, step.load)
        return total

    def gradient_and_tangent(self, x: np.ndarray, step: KineticStep, projected: bool = False
                             ) -> tuple[np.ndarray, sp.csr_matrix]:
        """(gradient over the monolithic free unknowns, Hessian in the solver's storage)."""
        gel = self.gel
        u, mu = self._full(x, step)
        storage = self.solver.storage
        g_u, g_mu, K = gel.gradient_and_hessian(u, mu, step.load.temperature, step.start,
                                                step.dt, projected, storage)
        n_m = self.n_free - self.n_free_u
        for term in self.terms:
            H = term.hessian(u, step.load, projected, storage)
            g_u = g_u + term.gradient(u, step.load)
            if H is not None and H.nnz:
                H = sp.csr_matrix(H)
                K = K + sp.csr_matrix((H.data, H.indices, np.concatenate(
                    [H.indptr, np.full(n_m, H.indptr[-1])])), shape=K.shape)
        g = np.concatenate([g_u[self.dofs.free], g_mu[gel.free_mu]])
        return g, sp.csr_matrix(K)

    def max_step(self, x: np.ndarray, dx: np.ndarray) -> float:
        alpha = 1.0
        if not self.terms:
            return alpha
        u = self.dofs.full(x[:self.n_free_u])
        du = np.zeros(self.dofs.n_dofs)
        du[self.dofs.free] = dx[:self.n_free_u]
        for term in self.terms:
            alpha = min(alpha, term.max_step(u, du))
        return alpha

    def solve(self, step: KineticStep, guess: np.ndarray, options: NewtonOptions,
              residual_reference: float | None = None,
              on_iteration: Callable[[int, float], None] | None = None,
              adapted: Mapping[str, float] | None = None) -> NewtonResult:
        """Newton on the step from ``guess`` (monolithic); ``adapted``: the adapted numbers
        (the barrier stiffness) of the converged state the step starts from, the result
        carrying the solve's (as :meth:`hydrofold.solvers.EquilibriumSolver.solve`)."""
        n_u = self.n_free_u
        inner = (lambda uf: self.inner(uf, step)) if self.merit == "energy" else None
        f = SaddleFunctions(n_u, inner, lambda x: self.energy(x, step),
                            lambda x, projected: self.gradient_and_tangent(x, step, projected),
                            self.max_step if self.terms else None)
        x0 = np.array(guess, dtype=float)
        new: dict[str, float] = {}
        if self.terms:  # the terms' hooks (the barrier stiffness), between solves only
            if inner is not None:
                x0[n_u:] = inner(x0[:n_u])
            u, mu = self._full(x0, step)
            new = begin_terms(self.terms, u, step.load, adapted,
                              lambda term: self._force_without(term, x0, step))
        res = saddle_newton(x0, f, self.solver, options, residual_reference, on_iteration)
        res.adapted = new
        return res

    def _force_without(self, skipped: EnergyTerm, x: np.ndarray, step: KineticStep):
        def force() -> np.ndarray:
            u, mu = self._full(x, step)
            g = self.gel.gradient_and_hessian(u, mu, step.load.temperature, step.start,
                                              step.dt)[0]
            for term in self.terms:
                if term is not skipped:
                    g = g + term.gradient(u, step.load)
            return g
        return force

    # ------------------------------------------------------------------ states
    def step_state(self, record: StepRecord, cstate: ContinuationState,
                   schedule: TimeSchedule) -> KineticStepState:
        """The converged step ``record`` with the state ``cstate`` after it, for writers."""
        gel, t = self.gel, record.value
        u, mu = gel.split(cstate.x, gel.bath(schedule.bath_at(t)))
        load = schedule.load(t)
        v_ref, v_now, solvent = gel.totals(u)
        cell_mu = np.full(self.mesh.n_cells, np.nan)
        cell_mu[gel.cells] = gel.mean_mu(mu)
        return KineticStepState(record, load.temperature, 1.0, u.reshape(-1, self.mesh.dim),
                                cstate, float(t), gel.nodal_mu(mu), gel.nodal_content(u),
                                cell_mu, v_now / v_ref, solvent)


    def cell_fields(self, st: KineticStepState) -> dict[str, np.ndarray]:
        """The output fields per cell of :func:`hydrofold.assembly.cell_fields` at the step
        ``st``, with the gel's Cauchy stress at its own mu: the energy's mu term is the
        pressure ``sigma = -s mu I`` exactly (``docs/kinetics.md``), so the stress computed
        at the material's bath mu is shifted by ``-s (mu_cell - mu_bath) I`` with
        ``mu_cell`` the cell's mean mu (von Mises is unchanged by a pressure). Also the
        scalar fields of :data:`hydrofold.assembly.KINETIC_FIELDS`: ``mu``, each gel cell's
        mean mu (kT), and ``solvent_concentration``, its mean content ``v C``; NaN off the
        gel."""
        fields = cell_fields(self.model, st.displacement, st.temperature, self.geometry)
        gel = self.gel
        shift = gel.scale(st.temperature) * (st.cell_mu[gel.cells] - gel.cell_bath_mu())
        sigma = fields["cauchy_stress"].reshape(-1, 3, 3)
        sigma[gel.cells] -= shift[:, None, None] * np.eye(3)
        fields["cauchy_stress"] = sigma.reshape(-1, 9)
        fields["mu"] = np.array(st.cell_mu, dtype=float)
        content = np.full(self.mesh.n_cells, np.nan)
        content[gel.cells] = gel.mean_content(np.asarray(st.displacement).ravel())
        fields["solvent_concentration"] = content
        return fields


def _shifted(model: Model, shift: float) -> Model:
    """``model`` with every gel's mu raised by ``shift`` (the bath's initial shift)."""
    if shift == 0.0:
        return model
    materials = {r: (replace(m, mu=m.chemical_potential + shift)
                     if isinstance(m, PNIPAMGel) else m) for r, m in model.materials.items()}
    return replace(model, materials=materials)


def simulate_kinetics(model: Model | KineticProblem, schedule: TimeSchedule,
                      newton_options: NewtonOptions = NewtonOptions(),
                      linear_solver: str = "auto",
                      boundary: SolventBoundary = SolventBoundary(),
                      on_step: Callable[[KineticStepState], None] | None = None,
                      on_iteration: Callable[[int, float], None] | None = None,
                      on_attempt: Callable[[float, float], None] | None = None,
                      state: ContinuationState | None = None,
                      keep: Callable[[int], bool] | None = None) -> KineticResult:
    """Follow ``model`` along the time ``schedule``.

    Without ``state`` the path starts from the equilibrium at ``schedule.temperature.initial``
    with mu uniform at the bath's value (solved by the equilibrium solver and delivered as
    step 0); with a :class:`~hydrofold.solvers.continuation.ContinuationState` (a
    checkpoint's) it goes on from there exactly as the uninterrupted path would have.
    ``boundary`` (ignored when a problem is given) chooses the immersed surfaces.
    ``on_step`` receives every converged step before the next begins; ``keep`` (None: all)
    says which steps (by index) the result keeps, so that a long path need not hold every
    state (the kinetic adjoint's checkpoints, :mod:`hydrofold.solvers.kinetics_adjoint`).

    Raises ConvergenceError (with the step and the time) when the step size falls below the
    minimum; every step converged before stays delivered.
    """
    t0 = time.perf_counter()
    problem = model if isinstance(model, KineticProblem) else \
        KineticProblem(model, boundary, linear_solver)
    gel = problem.gel
    result = KineticResult(problem, schedule, linear_solver=problem.solver.name)

    def record(rec: StepRecord, cstate: ContinuationState):
        st = problem.step_state(rec, cstate, schedule)
        if keep is None or keep(rec.index):
            result.steps.append(st)
            if rec.output:
                result.outputs.append(st)
        if on_step is not None:
            on_step(st)

    if state is None:
        T0, shift0 = schedule.temperature.initial, schedule.bath.initial
        try:
            u0, first = solve_static(_shifted(problem.model, shift0), T0, 1.0, newton_options,
                                     linear_solver)
        except ConvergenceError as exc:
            raise ConvergenceError(f"initial equilibrium: {exc.reason}", step=0,
                                   value=schedule.start) from None
        x0 = gel.join(first.x, gel.uniform_mu(shift0))
        state = replace(ContinuationState.start(x0, schedule.start, schedule.stop,
                                                schedule.outputs, schedule.steps),
                        adapted=first.adapted or {})
        record(StepRecord(0, float(schedule.start), first.iterations, first.energy,
                          first.residual_norm, True), state)
    elif state.x.shape != (problem.n_free,):
        raise ConfigError("state", f"the continuation state has {state.x.size} unknowns; "
                          f"the kinetic problem has {problem.n_free}")

    def step(value: float, last: ContinuationState, guess: np.ndarray) -> NewtonResult:
        adopt_terms(problem.terms, last.adapted)
        kstep = problem.begin_step(last.x, last.value, value, schedule)
        return problem.solve(kstep, guess, newton_options, last.force_scale, on_iteration,
                             last.adapted)

    # the steps land on every breakpoint of the histories; after a jump the step starts
    # again from the initial step (the state stands before the jump, whose transient is the
    # one a run starts with): the path goes on from a state whose step is reset, which a
    # checkpoint holds, so a resumed run takes the same steps
    jumps = set(schedule.jumps)
    first_step = schedule.steps.sizes(abs(schedule.stop - schedule.start))[0]
    while state.outputs:
        for done in continuation(step, state, schedule.start, schedule.stop, schedule.steps,
                                 on_attempt, default_target=0,
                                 landings=schedule.breakpoints):
            state = done.state
            if done.record.value in jumps and state.outputs:
                state = replace(state, step=min(state.step, first_step))
                record(done.record, state)
                break
            record(done.record, state)
        else:
            break
    result.wall_time_s = time.perf_counter() - t0
    return result

