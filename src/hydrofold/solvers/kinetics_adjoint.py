"""The discrete adjoint of a swelling-kinetics path: gradients of an objective of the states
of a backward-Euler path (:mod:`hydrofold.solvers.kinetics`) with respect to material
parameters, one linear solve per step, backwards in time.

The path is ``y_0, y_1, ..., y_N`` (``y_n = x_n``, the monolithic free unknowns (u, mu) at
``t_n``): ``y_0`` the equilibrium at the initial temperature (``R_0(u_0, p) = 0``, the
static residual over the free displacements; mu uniform at the bath's value, no unknown),
and each step the saddle point ``R_n(y_n; u_{n-1}, p) = 0`` of the step's functional, whose
content ``C_{n-1}`` and mobility ``M_{n-1}`` are those of the state at its start: step
``n + 1`` depends on ``y_n`` through ``u_n`` alone (``KineticProblem.begin_step``). For
``J = sum_k j_k(y_{n_k})``::

    K_N lambda_N = -dJ/dy_N
    K_n lambda_n = -dJ/dy_n - (dR_{n+1}/du_n)^T lambda_{n+1}       (n = N-1, ..., 0)
    dJ/dp = dJ/dp|explicit + sum_n lambda_n . dR_n/dp

``K_n`` is the exact tangent of step n at its converged state (symmetric indefinite: the
mobility is frozen over a step; factorized as the forward solver does, PARDISO's
Bunch-Kaufman or SuperLU, :mod:`hydrofold.solvers.factor`); ``K_0`` its displacement block
at the initial temperature (the static tangent: at mu uniform at the bath's value the mixed
element's displacement residual is the equilibrium's). The cross term
``(dR_{n+1}/du_n)^T lambda_{n+1}`` and the gel's ``lambda . dR/dp`` are one JAX gradient of
the gel cells' residual work (:meth:`hydrofold.assembly.mixed.MixedGel.
residual_work_gradients`: the start's content and mobility recomputed inside from
``u_n``); the passive polymers' ``lambda . dR/dp`` comes from
:class:`~hydrofold.assembly.sensitivity.ResidualSensitivity` of the passive model (the
equilibrium adjoint's). Steps after the last state the objective reads have ``lambda = 0``
and cost nothing.

What is held fixed (the gradient is that of the *discrete* path):

- the step sizes: the accepted times ``t_n`` are numbers, not functions of p (a path whose
  steps were cut or grown by the step control is differentiated along the times it took; a
  finite difference must follow the same times: :func:`follow_times`);
- the contact barrier's stiffness and activation distance (the adapted numbers of each
  converged step are re-adopted before its tangent is assembled, never differentiated):
  exact for a fixed ``ContactOptions.stiffness``;
- the gels' ``mu`` in the per-cell parameters: it sets the immersed values, the initial
  state and the offsets between gels of different bath mu (``hydrofold.assembly.mixed``),
  not the energy of a step (the field replaces it), so the parameter gradients are partial
  derivatives at fixed ``mu``, and the derivative with respect to a uniform shift of every
  gel's ``mu`` is :attr:`KineticSensitivities.bath` (with one gel's ``mu`` that is the
  derivative with respect to it). A gel whose ``mu`` is derived (``mu = None``: stress free
  at T_ref, a function of ``lambda0`` and the chi law) chains the two: ``dJ/dlambda0 =
  partial + bath * dmu/dlambda0`` (``tests/test_kinetics_adjoint.py`` checks it). Per-gel
  shifts of several gels of different ``mu``, ``entropic`` and ``t_ref`` are left out.

Reference coordinates (``sensitivities(..., coordinates=True)``): ``sum_n lambda_n .
dR_n/dX`` ``(n_nodes, dim)``, for a design whose lengths move the mesh (chained with the
builder's ``dX/dv``, :mod:`hydrofold.design`). The gel's part is one more JAX gradient of the
same cell work with the geometry computed inside from the cell's nodes (``dN/dX`` of the u
and the mu interpolations and ``dV`` from the u element's Jacobian, the start's content and
mobility through them: :meth:`hydrofold.assembly.mixed.MixedGel.residual_work_coordinates`);
the passive polymers' and the contact barrier's are the equilibrium adjoint's
(:func:`hydrofold.solvers.adjoint.coordinate_work`). Gravity is not taken (ConfigError).
``tests/test_kinetics_adjoint.py`` checks a stretch, a thickening and a smooth distortion of
the bilayer's mesh against central differences of whole paths (relative errors 2e-10 to 9e-9,
with and without the floor).

Gel parameters returned: the energy's (``nv``, ``lambda0`` and the chi law's, ``a0 ... b1``
for Cai & Suo's) and ``diffusivity`` (through the mobility); passive: every parameter of the
material (NeoHookean: ``shear_modulus``, ``lame_lambda``; Young's modulus by the chain rule,
both linear in E). Per cell, as :class:`hydrofold.solvers.adjoint.Sensitivities`.

Cost (``tests/test_kinetics_adjoint.py``'s bilayer: 9 quad9 cells, 88 unknowns (84
displacements, 4 free mu), 8 fixed steps to t = 6, the objective reading steps 3, 5 and 7;
Newton to rtol 1e-13; medians of 4 runs after the kernels were compiled, 2 shared cores):
forward path 0.33 s (SuperLU) / 0.29 s (PARDISO), backward sweep 0.054 s / 0.060 s, a ratio of
0.16 / 0.21; on the contact floor 0.47 s against 0.075 s (0.16). The sweep is one tangent
assembly, one factorization and one JAX work gradient per step (the forward takes five to eight
Newton iterations per step at these tolerances, each an assembly and a factorization, and
factorizes the diffusion matrix once per step, which the sweep repeats in ``begin_step``), and
the steps after the objective's last cost nothing. The first sweep of a session compiles the
work kernel (about 3 s here; cached on disk with the other kernels, ``hydrofold._jax``).

Memory: a :class:`KineticPath` holds every state; a :class:`CheckpointedPath`
(``follow_times(..., segment=m)``) holds every m-th step's continuation state and recomputes
the others a segment at a time when the sweep first needs them (the resumed path takes the
same steps: the same states bit for bit), so that about ``N / m + 2 m`` states are held for
one more forward path (``docs/kinetics.md``, "Gradients through time").
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np

from ..assembly import ElasticEnergy, GravityPotential
from ..assembly.mixed import kinetic_regions
from ..assembly.sensitivity import ResidualSensitivity
from ..errors import ConfigError
from .factor import SymmetricFactorization
from .kinetics import KineticProblem, KineticResult, KineticStep, simulate_kinetics
from .adjoint import EquilibriumState, coordinate_work
from .continuation import ContinuationState
from .newton import NewtonOptions
from .potential import adopt_terms
from .schedules import TimeSchedule

log = logging.getLogger(__name__)

__all__ = ["CheckpointedPath", "KineticAdjoint", "KineticAdjointStats", "KineticPath",
           "KineticSensitivities", "follow_times", "trapezoid_weights"]

#: Gel parameters that are not differentiated (see the module docstring).
_HELD = ("mu", "entropic", "t_ref")


@dataclass(frozen=True)
class KineticPath:
    """The converged steps of a kinetic path: ``times`` ``(N + 1,)`` (``times[0]`` the
    schedule's start, the initial equilibrium), ``states`` (the monolithic ``x_n``
    ``(n_free,)`` of each), ``adapted`` (the numbers the energy terms adapted for each solve,
    re-adopted for its tangent), with the ``problem`` and ``schedule`` that made them and the
    forward path's wall time ``forward_s`` (s, the initial equilibrium included). Step
    ``n``'s data (the content and mobility at ``t_{n-1}``) is recomputed from ``states[n-1]``
    by ``problem.begin_step``, exactly as the forward path computed it."""

    problem: KineticProblem
    schedule: TimeSchedule
    times: np.ndarray
    states: tuple[np.ndarray, ...]
    adapted: tuple[Mapping[str, float], ...]
    forward_s: float = 0.0

    @classmethod
    def from_result(cls, result: KineticResult) -> KineticPath:
        """The path of :func:`~hydrofold.solvers.kinetics.simulate_kinetics`'s ``result``
        (every converged step, outputs or not); it must start at the initial equilibrium
        (not a resumed run)."""
        steps = result.steps
        if not steps or steps[0].record.index != 0 or \
                steps[0].time != result.schedule.start:
            raise ConfigError("adjoint", "the kinetic adjoint needs the whole path from the "
                              "initial equilibrium (not a resumed run)")
        return cls(result.problem, result.schedule,
                   np.array([st.time for st in steps], float),
                   tuple(np.array(st.continuation.x, float) for st in steps),
                   tuple(dict(st.continuation.adapted or {}) for st in steps),
                   result.wall_time_s)

    def __len__(self) -> int:
        return len(self.times)

    def state(self, n: int) -> np.ndarray:
        """The monolithic free unknowns ``x_n`` of step n."""
        return self.states[n]

    def fields(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(full displacement ``(n_dofs,)``, mu over all mu nodes ``(n_mu,)``) of step n."""
        gel = self.problem.gel
        return gel.split(self.state(n), gel.bath(self.schedule.bath_at(self.times[n])))

    def step(self, n: int) -> KineticStep:
        """The data of step ``n >= 1`` (from ``t_{n-1}`` to ``t_n``)."""
        return self.problem.begin_step(self.state(n - 1), self.times[n - 1], self.times[n],
                                       self.schedule)


class _SegmentDone(Exception):
    """Raised from a recomputation's step callback once its segment's last step is in."""


@dataclass(frozen=True)
class CheckpointedPath(KineticPath):
    """A kinetic path that keeps the continuation state of every ``segment``-th step (step 0
    included) and recomputes the others when they are asked for: the segment from the
    checkpoint before them, resumed as the uninterrupted path would have gone on (the same
    fixed times, predictor and adapted numbers: the same states, bit for bit), and held while
    the backward sweep needs it (the last two segments). ``states`` is empty; memory holds
    ``N / segment`` checkpoints and ``2 segment`` states instead of ``N``."""

    checkpoints: Mapping[int, ContinuationState] = field(default_factory=dict)
    segment: int = 1
    newton_options: NewtonOptions = NewtonOptions()
    _held: dict = field(default_factory=dict, compare=False, repr=False)
    recomputed: list = field(default_factory=list, compare=False, repr=False)

    def state(self, n: int) -> np.ndarray:
        if n in self.checkpoints:
            return self.checkpoints[n].x
        k = (n // self.segment) * self.segment
        if k not in self._held:
            self._held[k] = self._recompute(k)
            while len(self._held) > 2:
                self._held.pop(next(iter(self._held)))
        return self._held[k][n]

    def _recompute(self, k: int) -> dict[int, np.ndarray]:
        last = min(k + self.segment - 1, len(self.times) - 1)
        out: dict[int, np.ndarray] = {}

        def capture(st):
            i = st.record.index
            out[i] = np.array(st.continuation.x, float)
            if abs(st.time - self.times[i]) > 1e-12 * max(1.0, abs(self.times[-1])):
                raise ConfigError("adjoint", f"the recomputed step {i} ends at t = "
                                  f"{st.time:g}, not at {self.times[i]:g}")
            if i >= last:
                raise _SegmentDone

        try:
            simulate_kinetics(self.problem, self.schedule, self.newton_options,
                              on_step=capture, state=self.checkpoints[k],
                              keep=lambda i: False)
        except _SegmentDone:
            pass
        self.recomputed.append(k)
        return out


def follow_times(problem: KineticProblem, schedule: TimeSchedule, times: Sequence[float],
                 newton_options: NewtonOptions = NewtonOptions(),
                 segment: int | None = None) -> KineticPath:
    """The kinetic path of ``problem`` along ``schedule`` with its steps at exactly ``times``
    (after ``schedule.start``, up to ``schedule.stop``; the schedule's breakpoints are added,
    every step lands on them): :func:`~hydrofold.solvers.kinetics.simulate_kinetics` with
    every time an output and steps as long as the schedule. Raises ConvergenceError when a
    step does not converge (it is not cut: its times would not be the ones asked for), and
    ConfigError if the path took other steps all the same. The fixed list is what a finite
    difference of a whole path needs: the adjoint holds the times fixed. ``segment``: keep
    only every ``segment``-th state (a :class:`CheckpointedPath`; None: every state)."""
    span = schedule.stop - schedule.start
    wanted = sorted({float(t) for t in times} | set(schedule.breakpoints) | {schedule.stop})
    if wanted[0] <= schedule.start or wanted[-1] > schedule.stop:
        raise ConfigError("times", f"the times must lie in ({schedule.start:g}, "
                          f"{schedule.stop:g}]")
    # a step that fails is not cut (a cut leaves the fixed times): the cut factor takes it
    # below the least step, and the path stops there at once (ConvergenceError)
    least = float(np.min(np.diff([schedule.start] + wanted)))
    fixed = replace(schedule, outputs=tuple(wanted),
                    steps=replace(schedule.steps, initial_step=span, max_step=span, grow=1.0,
                                  min_step=0.5 * least, cut=1e-12))
    if segment is None:
        path = KineticPath.from_result(simulate_kinetics(problem, fixed, newton_options))
    else:
        path = _checkpointed(problem, fixed, newton_options, int(segment))
    if len(path.times) != len(wanted) + 1 or not np.allclose(path.times[1:], wanted,
                                                             rtol=0.0, atol=1e-12 * span):
        raise ConfigError("times", f"the path took {len(path.times) - 1} steps, not the "
                          f"{len(wanted)} asked for (a step was cut)")
    return path


def _checkpointed(problem: KineticProblem, schedule: TimeSchedule,
                  newton_options: NewtonOptions, segment: int) -> CheckpointedPath:
    if segment < 1:
        raise ConfigError("segment", f"{segment} is outside the allowed range: >= 1 (steps "
                          "between checkpoints)")
    times, adapted, checkpoints = [], [], {}

    def on_step(st):
        i = st.record.index
        times.append(float(st.time))
        adapted.append(dict(st.continuation.adapted or {}))
        if i % segment == 0:
            checkpoints[i] = st.continuation

    t0 = time.perf_counter()
    simulate_kinetics(problem, schedule, newton_options, on_step=on_step,
                      keep=lambda i: False)
    return CheckpointedPath(problem, schedule, np.array(times, float), (), tuple(adapted),
                            time.perf_counter() - t0, checkpoints, segment, newton_options)


def trapezoid_weights(times: np.ndarray) -> np.ndarray:
    """Weights ``w_n`` of the trapezoidal rule over the path's ``times``: a time-integrated
    objective ``int j(y(t)) dt ~ sum_n w_n j(y_n)`` is a sum of state terms (its gradient
    ``w_n dj/dy_n`` at every step)."""
    t = np.asarray(times, float)
    w = np.zeros(t.size)
    dt = np.diff(t)
    w[:-1] += 0.5 * dt
    w[1:] += 0.5 * dt
    return w


@dataclass(frozen=True)
class KineticSensitivities:
    """``sum_n lambda_n . dR_n/dp``: ``parameters`` ``{region: {parameter: (n_cells_region,)}}``
    (in the order of the region's cells) for the gel regions (the energy's parameters and
    ``diffusivity``) and the passive ones (their materials' parameters); ``bath``: with
    respect to a uniform shift of every gel's ``mu`` (each gel's bath chemical potential,
    the schedule's bath history on top of it: the immersed values at every step and the
    initial equilibrium move with it); ``multipliers`` the ``lambda_n`` ``(n_free,)`` of
    every step (zeros after the objective's last; step 0's over the displacements only;
    empty for a :class:`CheckpointedPath`, whose memory stays bounded); ``coordinates``:
    with respect to the reference coordinates of the nodes ``(n_nodes, dim)`` (None when
    not asked for)."""

    parameters: Mapping[str, Mapping[str, np.ndarray]]
    bath: float
    multipliers: tuple[np.ndarray, ...]
    coordinates: np.ndarray | None = None


@dataclass
class KineticAdjointStats:
    """Wall time (s) of the backward sweep: step data and tangent assembly, factorization
    and solve, the residual work gradients (gel by JAX, passive); ``steps``: adjoint solves
    done."""

    tangent_s: float = 0.0
    solve_s: float = 0.0
    sensitivity_s: float = 0.0
    steps: int = 0

    @property
    def total_s(self) -> float:
        return self.tangent_s + self.solve_s + self.sensitivity_s


class KineticAdjoint:
    """The backward sweep over a :class:`KineticPath` (see the module docstring)."""

    def __init__(self, path: KineticPath):
        self.path = path
        problem = path.problem
        self.problem = problem
        self.gel = problem.gel
        model = problem.model
        owner = model.material_of_cell()
        names = list(model.materials)
        # the gel cells of each gel region, in the order MixedGel concatenates them
        self._gel_regions: list[tuple[str, slice]] = []
        start = 0
        for region in kinetic_regions(model):
            n = int(np.sum(owner == names.index(region)))
            self._gel_regions.append((region, slice(start, start + n)))
            start += n
        passive = [t for t in problem.terms if isinstance(t, ElasticEnergy)]
        self._passive = ResidualSensitivity(passive[0].model) if passive else None
        self._factor = SymmetricFactorization("indefinite", problem.solver.name,
                                              inertia=False)
        self.stats = KineticAdjointStats()

    # ---------------------------------------------------------------- pieces
    def _free(self, du: np.ndarray | None, dmu: np.ndarray | None) -> np.ndarray:
        """A gradient over the full fields (u over all dofs, mu over all mu nodes) restricted
        to the monolithic free unknowns."""
        gel, dofs = self.gel, self.problem.dofs
        out = np.zeros(self.problem.n_free)
        if du is not None:
            out[:gel.n_free_u] = np.asarray(du, float)[dofs.free]
        if dmu is not None:
            out[gel.n_free_u:] = np.asarray(dmu, float)[gel.free_mu]
        return out

    def _solve(self, K, rhs: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        lam = self._factor.factor(K, self.problem.solver.storage).solve(
            rhs, rtol=1e-12, refinements=3)
        self.stats.solve_s += time.perf_counter() - t0
        self.stats.steps += 1
        return lam

    def _tangent(self, n: int):
        """Step n's exact tangent at its converged state (step 0: the static tangent over the
        free displacements at the initial temperature)."""
        path, problem = self.path, self.problem
        t0 = time.perf_counter()
        adopt_terms(problem.terms, path.adapted[n])
        if n == 0:
            u0, _ = path.fields(0)
            step = KineticStep(float(path.times[0]), 1.0, path.schedule.load(path.times[0]),
                               self.gel.start(u0), self.gel.bath(
                                   path.schedule.bath_at(path.times[0])), None, None)
        else:
            step = path.step(n)
        _, K = problem.gradient_and_tangent(path.state(n), step, projected=False)
        if n == 0:
            m = self.gel.n_free_u
            K = K[:m][:, :m]
        self.stats.tangent_s += time.perf_counter() - t0
        return step, K

    def _work(self, n: int, step: KineticStep, lam: np.ndarray, out: dict) -> np.ndarray:
        """Adds ``lambda_n . dR_n/dp`` to ``out``; returns ``d(lambda_n . R_n)/du_{n-1}`` over
        the free displacements (zeros for n = 0)."""
        t0 = time.perf_counter()
        path, gel = self.path, self.gel
        u, mu = path.fields(n)
        lam_u = np.zeros(self.problem.dofs.n_dofs)
        lam_u[self.problem.dofs.free] = lam[:gel.n_free_u]
        lam_mu = np.zeros(gel.n_mu)
        if n > 0:
            lam_mu[gel.free_mu] = lam[gel.n_free_u:]
        u_start = path.fields(n - 1)[0] if n > 0 else u
        T = step.load.temperature
        d_mu, d_un, d_p, d_D = gel.residual_work_gradients(u, mu, lam_u, lam_mu, u_start, T,
                                                           step.dt)
        # a shift of every gel's mu moves the immersed values of step n, and at step 0 the
        # uniform field the equilibrium stands in
        self._bath += float(np.sum(d_mu[gel.immersed] if n > 0 else d_mu))
        for region, cells in self._gel_regions:
            acc = out.setdefault(region, {})
            for k, v in d_p.items():
                if k not in _HELD:
                    acc[k] = acc.get(k, 0.0) + v[cells]
            acc["diffusivity"] = acc.get("diffusivity", 0.0) + d_D[cells]
        if self._passive is not None:
            for region, d in self._passive.parameters(u, T, lam_u).items():
                acc = out.setdefault(region, {})
                for k, v in d.items():
                    acc[k] = acc.get(k, 0.0) + v
        if self._coords is not None:
            # the gel's residual through dN/dX and dV of both interpolations (the start's
            # content and mobility too); the passive polymers' and the contact barrier's as
            # the equilibrium adjoint takes them (step 0 is an equilibrium of the same terms)
            self._coords += gel.residual_work_coordinates(u, mu, lam_u, lam_mu, u_start, T,
                                                          step.dt)
            state = EquilibriumState(u, step.load)
            for term in self.problem.terms:
                self._coords += coordinate_work(term, self._passive, state, lam_u)
        self.stats.sensitivity_s += time.perf_counter() - t0
        return d_un[self.problem.dofs.free] if n > 0 else np.zeros(gel.n_free_u)

    # ---------------------------------------------------------------- the sweep
    def sensitivities(self, dJ: Mapping[int, tuple[np.ndarray | None, np.ndarray | None]],
                      coordinates: bool = False) -> KineticSensitivities:
        """``sum_n lambda_n . dR_n/dp`` for the objective whose gradient at step ``n`` is
        ``dJ[n] = (dJ/du_n over all dofs (n_dofs,) or None, dJ/dmu_n over all mu nodes
        (n_mu,) or None)`` (steps not in ``dJ`` contribute nothing of their own; at the
        prescribed dofs and the immersed mu nodes the gradient is ignored: those values are
        data). ``dJ/dp = explicit + sum_n lambda_n . dR_n/dp``; the mu part of ``dJ[0]`` is
        ignored (mu_0 is the bath's). With ``coordinates``, also ``sum_n lambda_n .
        dR_n/dX`` over the reference coordinates of the nodes (what a design that moves the
        mesh chains with its ``dX/dv``; the objective's own ``dJ/dX`` is the caller's)."""
        path = self.path
        self._coords = None
        if coordinates:
            if any(isinstance(t, GravityPotential) for t in self.problem.terms):
                raise ConfigError("gravity", "the kinetic adjoint's derivative in the "
                                  "reference coordinates does not take gravity; switch "
                                  "gravity off for a design that moves the mesh in time")
            self._coords = np.zeros(self.problem.mesh.points.shape)
        N = len(path) - 1
        for n in dJ:
            if not 0 <= n <= N:
                raise ConfigError("adjoint", f"step {n} is not on the path (0 ... {N})")
        m = self.gel.n_free_u
        out: dict[str, dict[str, np.ndarray]] = {}
        # every step's multipliers for the record, unless the path keeps its states bounded
        keep = not isinstance(path, CheckpointedPath)
        lams = [np.zeros(self.problem.n_free) for _ in range(N + 1)] if keep else []
        cross = np.zeros(m)  # d(lambda_{n+1} . R_{n+1})/du_n over the free displacements
        self._bath = 0.0
        last = max(dJ) if dJ else -1
        for n in range(min(last, N), -1, -1):
            rhs = -self._free(*dJ.get(n, (None, None)))
            rhs[:m] -= cross
            if n == 0:
                rhs = rhs[:m]
            if not np.any(rhs):
                cross = np.zeros(m)
                continue
            step, K = self._tangent(n)
            lam = self._solve(K, rhs)
            cross = self._work(n, step, lam, out)
            if keep:
                lams[n][:lam.size] = lam
        return KineticSensitivities(self._complete(out), self._bath, tuple(lams),
                                    self._coords)

    def _complete(self, out: dict) -> dict:
        """Zeros for every region and parameter the sweep did not reach."""
        model = self.problem.model
        owner = model.material_of_cell()
        names = list(model.materials)
        full: dict[str, dict[str, np.ndarray]] = {}
        gel_regions = {r for r, _ in self._gel_regions}
        for region, material in model.materials.items():
            n = int(np.sum(owner == names.index(region)))
            if region in gel_regions:
                keys = [k for k in material.parameters() if k not in _HELD] + ["diffusivity"]
            elif self._passive is not None:
                keys = list(material.parameters())
            else:
                continue
            full[region] = {k: np.asarray(out.get(region, {}).get(k, np.zeros(n)), float)
                            for k in keys}
        return full
