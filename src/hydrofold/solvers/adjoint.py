"""The adjoint of equilibrium states: gradients of an objective of the written states with
respect to material parameters and reference coordinates, one linear solve per state.

Every written step of a path is an equilibrium ``R(u_k, p, T_k) = 0`` of one total potential
(elastic energy + gravity + contact barrier; ``R`` its gradient over the free dofs), so an
objective ``J(u_1, ..., u_K, p)`` of the written states needs no time-stepping adjoint: the
path only selects the branch, each state depends on ``p`` through its own equilibrium. Per
state::

    K_k lambda_k = dJ/du_k              (free-free block of the exact tangent at u_k)
    dJ/dp = dJ/dp|explicit - sum_k lambda_k . dR_k/dp

``K_k`` is the exact tangent of the converged state, the contact barrier's exact Hessian
included (:meth:`TotalPotential.gradient_and_tangent` with ``projected=False``): symmetric and,
at a stable equilibrium, positive definite. Every state's stability comes with its gradient
(:attr:`Sensitivities.stability`): at a positive definite tangent its lowest eigenvalue, by a
few back substitutions with the factorization that solved for ``lambda_k``; where the
Cholesky factorization fails (an unstable state, or a singular one) the inertia and the
eigenvalues nearest zero from a symmetric indefinite factorization
(:func:`~hydrofold.solvers.stability.analyse`), and ``lambda_k`` by LU. A caller that
optimises must not use a gradient at such a state as if it were one of a stable equilibrium
(:class:`hydrofold.design.Optimization` makes it a failed evaluation). Newton's last
factorization is of the tangent at
the iterate *before* the converged one (the converged state's tangent is assembled for the
convergence test, and is reused here when that test used the exact tangent, but it is never
factorized), so the adjoint factorizes once per state; the cost is measured by
``benchmarks/adjoint.py``.

``lambda . dR/dp`` comes from :class:`~hydrofold.assembly.sensitivity.ResidualSensitivity`
(JAX at the quadrature point) for the material parameters of every cell, and, term by term,
for the reference coordinates: the elastic energy and gravity through ``dN/dX`` and the
Jacobian, the contact barrier, which depends on the positions ``x = X + u`` only, through its
exact Hessian (``d(lambda . grad B)/dX = H lambda``). A design maps its variables to those
(:mod:`hydrofold.design`). The barrier's stiffness and activation distance are taken as
fixed numbers (a design fixes them, so that the barrier is a function of the positions only).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from functools import singledispatch
from typing import Mapping, Sequence

import numpy as np

from ..assembly import ElasticEnergy, ExternalForce, GravityPotential
from ..assembly.sensitivity import ResidualSensitivity
from ..contact import ContactTerm
from ..errors import ConfigError, ConvergenceError
from ..model import LoadState
from .factor import SymmetricFactorization
from .linear import NotPositiveDefinite, make_linear_solver
from .potential import TotalPotential
from .stability import Stability, analyse, lowest_of_positive_definite

log = logging.getLogger(__name__)

__all__ = ["Adjoint", "AdjointStats", "EquilibriumState", "Sensitivities"]


@dataclass(frozen=True)
class EquilibriumState:
    """A converged state: the full displacement ``u`` ``(n_dofs,)`` at ``load``."""

    u: np.ndarray
    load: LoadState


@dataclass(frozen=True)
class Sensitivities:
    """``sum_k lambda_k . dR_k/d(...)``: with respect to every material parameter of every
    cell (``{region: {parameter: (n_cells_region,)}}``, in the order of the region's cells)
    and to the reference coordinates ``(n_nodes, dim)`` (None when not asked for); the
    stability of each state's exact tangent, in the order of the states (None for a state
    that does not enter the objective: no adjoint solve there)."""

    parameters: Mapping[str, Mapping[str, np.ndarray]]
    coordinates: np.ndarray | None
    stability: tuple[Stability | None, ...] = ()


@dataclass
class AdjointStats:
    """Wall time (s) of the adjoint's parts: tangent assembly, factorization and solve (the
    stability's lowest eigenvalues included), residual sensitivities; ``states``: adjoint
    solves done; ``indefinite``: of them at a tangent that is not positive definite."""

    tangent_s: float = 0.0
    solve_s: float = 0.0
    sensitivity_s: float = 0.0
    states: int = 0
    indefinite: int = 0
    history: list = field(default_factory=list)

    @property
    def total_s(self) -> float:
        return self.tangent_s + self.solve_s + self.sensitivity_s


class Adjoint:
    """Adjoint solves and residual sensitivities of one :class:`TotalPotential`.

    linear_solver : the linear solver's name (as for the forward solve); an indefinite exact
        tangent (an unstable state) falls back to scipy's LU, is counted in
        ``stats.indefinite`` and reported by its stability.
    """

    def __init__(self, potential: TotalPotential, linear_solver: str = "auto"):
        self.potential = potential
        self.linear = make_linear_solver(linear_solver, potential.mesh.points,
                                         potential.free_dofs, potential.dim)
        self.sensitivity = ResidualSensitivity(potential.model)
        self.stats = AdjointStats()

    def multiplier(self, state: EquilibriumState, dJdu: np.ndarray
                   ) -> tuple[np.ndarray, Stability | None]:
        """``lambda`` ``(n_dofs,)`` (zero at the prescribed dofs) with ``K lambda = dJ/du``
        over the free dofs, ``K`` the exact tangent at ``state``, and the stability of ``K``
        (None where it could not be computed); ``dJdu`` ``(n_dofs,)``."""
        pot = self.potential
        free = pot.free_dofs
        t0 = time.perf_counter()
        storage = self.linear.storage
        _, K = pot.gradient_and_tangent(state.u, state.load, projected=False, storage=storage)
        t1 = time.perf_counter()
        rhs = np.asarray(dJdu, dtype=float)[free]
        stability = None
        try:
            factorization = self.linear.factorize(K)
            lam_free = factorization.solve(rhs)
            try:
                stability = lowest_of_positive_definite(K, storage, factorization.solve)
            except (RuntimeError, ValueError) as exc:  # ARPACK did not converge
                log.warning("lowest tangent eigenvalue at %s not computed: %s", state.load,
                            exc)
        except NotPositiveDefinite:
            self.stats.indefinite += 1
            try:
                stability = analyse(K, storage, k=2)
            except (ConvergenceError, RuntimeError, ValueError) as exc:
                log.warning("stability at %s not computed: %s", state.load, exc)
                stability = Stability((), None, False)
            log.info("the exact tangent at %s is not positive definite (%s negative "
                     "eigenvalues); the adjoint uses an LU factorization", state.load,
                     stability.negative)
            lam_free = SymmetricFactorization("indefinite", "superlu", inertia=False).factor(
                K, storage).solve(rhs)
        t2 = time.perf_counter()
        self.stats.tangent_s += t1 - t0
        self.stats.solve_s += t2 - t1
        self.stats.states += 1
        lam = np.zeros(pot.n_dofs)
        lam[free] = lam_free
        return lam, stability

    def sensitivities(self, states: Sequence[EquilibriumState], dJdu: Sequence[np.ndarray],
                      coordinates: bool = False) -> Sensitivities:
        """``sum_k lambda_k . dR_k/dp`` over the ``states`` with objective gradients
        ``dJdu[k]`` ``(n_dofs,)``: for every cell parameter and, with ``coordinates``, for
        the reference coordinates."""
        params: dict[str, dict[str, np.ndarray]] | None = None
        coords = np.zeros(self.potential.mesh.points.shape) if coordinates else None
        stability: list[Stability | None] = []
        for state, g in zip(states, dJdu, strict=True):
            if not np.any(g):
                stability.append(None)
                continue
            lam, stab = self.multiplier(state, g)
            stability.append(stab)
            t0 = time.perf_counter()
            T = state.load.temperature
            p = self.sensitivity.parameters(state.u, T, lam)
            params = p if params is None else {
                r: {k: params[r][k] + v for k, v in d.items()} for r, d in p.items()}
            if coords is not None:
                for term in self.potential.terms:
                    coords += coordinate_work(term, self.sensitivity, state, lam)
            self.stats.sensitivity_s += time.perf_counter() - t0
        if params is None:  # no state enters the objective
            params = self.sensitivity.zero_parameters()
        return Sensitivities(params, coords, tuple(stability))


@singledispatch
def coordinate_work(term, sensitivity: ResidualSensitivity, state: EquilibriumState,
                    lam: np.ndarray) -> np.ndarray:
    """``d(lambda . grad E_term)/dX`` ``(n_nodes, dim)`` of one energy term at ``state``."""
    raise ConfigError("design", f"the energy term {term.name!r} does not say how it depends "
                      "on the reference coordinates; a design that moves the mesh cannot "
                      "use it")


@coordinate_work.register
def _(term: ElasticEnergy, sensitivity, state, lam):
    return sensitivity.elastic_coordinates(state.u, state.load.temperature, lam)


@coordinate_work.register
def _(term: GravityPotential, sensitivity, state, lam):
    return sensitivity.gravity_coordinates(lam, state.load.load_factor)


@coordinate_work.register
def _(term: ExternalForce, sensitivity, state, lam):
    return np.zeros(sensitivity.mesh.points.shape)  # fixed nodal forces


@coordinate_work.register
def _(term: ContactTerm, sensitivity, state, lam):
    # the barrier is a function of x = X + u: d/dX of its gradient is its Hessian
    H = term.barrier_hessian(state.u, project=False)
    return (H @ lam).reshape(-1, sensitivity.dim)
