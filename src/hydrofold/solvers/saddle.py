"""Newton on a saddle point ``min_u max_mu Pi(u, mu)`` whose inner maximum is a linear solve, and
the symmetric-indefinite linear solver it needs.

The incremental functional of a swelling-kinetics step (``docs/kinetics.md``) is quadratic and
concave in mu for fixed u, so its maximiser ``mu*(u)`` is one solve with a matrix that is fixed
for the whole step (factorized once), and

    Phi(u) = Pi(u, mu*(u))          (the Legendre transform of the dissipation, undone)

is a function of u alone whose minimiser is the backward-Euler step. Newton on the monolithic
symmetric indefinite system ``[[A, B^T], [B, -H]] (du, dmu) = -(g, 0)`` at ``mu = mu*(u)`` is
exactly Newton on Phi (its Hessian is the Schur complement ``A + B^T H^-1 B``), so the energy
line search of :mod:`hydrofold.solvers.newton` applies unchanged to Phi: backtracking (Armijo)
from the largest admissible, collision-free step, mu re-solved at every trial point; the
projected tangent (the displacement block made positive semi-definite per quadrature point)
far from convergence and as the fallback when a direction does not descend.

Where some piece of the gel has no immersed surface, H is singular (its solvent is conserved)
and Phi is finite only on the constraint; there the merit is the residual norm of the whole
system instead (the exact Newton direction descends it).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError
from .factor import SymmetricFactorization
from .linear import SolveStats
from .newton import NewtonOptions, NewtonResult

log = logging.getLogger(__name__)

__all__ = ["SaddleFunctions", "SymmetricIndefiniteSolver", "saddle_newton"]


class SymmetricIndefiniteSolver:
    """Direct solves of a symmetric indefinite matrix: MKL PARDISO's Bunch-Kaufman
    factorization (``mtype=-2``, the upper triangle) where MKL loads, else scipy's SuperLU
    on the full matrix (:mod:`hydrofold.solvers.factor`).

    ``name``: ``"auto"`` or ``"pardiso"`` (PARDISO where it loads), ``"superlu"``; the SPD-only
    ``"amg"`` (CG) cannot solve a saddle point and falls back to SuperLU.

    ``inertia`` is ``(positive, negative)`` eigenvalue counts of the last factorization
    (PARDISO only; None otherwise). A solve whose residual exceeds 1e-8 of the right-hand side
    is refined by up to three steps against the matrix (PARDISO's only where it perturbed a
    pivot)."""

    def __init__(self, name: str = "auto"):
        if name == "amg":
            log.warning("the saddle point of swelling kinetics is indefinite: AMG-CG does not "
                        "apply; using SuperLU")
        # SuperLU's threshold pivoting (inertia=False): its inertia is not read here
        self._factor = SymmetricFactorization(
            "indefinite", "pardiso" if name in ("auto", "pardiso") else "superlu",
            inertia=False)
        self.name = self._factor.name
        self.storage = self._factor.storage
        self.stats = SolveStats()

    @property
    def inertia(self) -> tuple[int, int] | None:
        return self._factor.inertia if self.name == "pardiso" else None

    def solve(self, K: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        fac = self._factor.factor(K)
        # PARDISO perturbs tiny pivots of an (almost) singular matrix and reports how many;
        # SuperLU pivots: check those solves, and PARDISO's only when it perturbed a pivot
        check = self.name != "pardiso" or fac.perturbed_pivots > 0
        try:
            x = fac.solve(b, rtol=1e-8, refinements=3 if check else 0)
        finally:
            self.stats.factorizations += 1
            self.stats.solve_s.append(time.perf_counter() - t0)
        return x


@dataclass(frozen=True)
class SaddleFunctions:
    """What :func:`saddle_newton` needs of a saddle problem, on the monolithic unknowns
    ``x = (u, mu)`` (``n_u`` displacement unknowns first).

    inner : u -> mu*(u), the exact maximiser in mu (None: no inner solve; the residual merit).
    energy : x -> Phi (inf where inadmissible).
    gradient_and_tangent : (x, projected) -> (gradient ``(n,)``, Hessian in the solver's
        storage); the gradient's mu part is zero at ``mu = mu*(u)``.
    max_step : (x, dx) -> the largest admissible fraction of dx (the CCD bound), or None.
    """

    n_u: int
    inner: Callable[[np.ndarray], np.ndarray] | None
    energy: Callable[[np.ndarray], float]
    gradient_and_tangent: Callable[[np.ndarray, bool], tuple]
    max_step: Callable[[np.ndarray, np.ndarray], float] | None = None


def saddle_newton(x0: np.ndarray, f: SaddleFunctions, solver: SymmetricIndefiniteSolver,
                  options: NewtonOptions = NewtonOptions(),
                  residual_reference: float | None = None,
                  on_iteration: Callable[[int, float], None] | None = None) -> NewtonResult:
    """Solve the stationarity of the saddle problem ``f`` from ``x0`` (see the module
    docstring); converged on the norm of the residual (with an inner solve its mu part
    vanishes at every iterate) as :func:`hydrofold.solvers.newton.newton` is. Raises
    ConvergenceError on an inadmissible start, a failed line search or too many
    iterations."""
    n_u = f.n_u
    x = np.array(x0, dtype=float, copy=True)
    energy_merit = f.inner is not None
    if energy_merit:
        x[n_u:] = f.inner(x[:n_u])
    E = f.energy(x)
    if not np.isfinite(E):
        raise ConvergenceError("the starting state is inadmissible (J <= 0 or a gel at its "
                               "dry state somewhere)")
    history: list[float] = []
    ref = residual_reference
    energy_scale = max(abs(E), 1e-300)
    last_update = np.inf
    for it in range(options.max_iterations + 1):
        # "auto": the projected tangent until the residual has fallen below
        # exact_tangent_below of this solve's first (the path's force scale sets only the
        # tolerance: a slow ramp's first step is small, and every later step would count as
        # far from convergence against it)
        rel = history[-1] / history[0] if history and history[0] > 0 else np.inf
        projected = energy_merit and (options.tangent == "projected" or (
            options.tangent == "auto" and rel > options.exact_tangent_below))
        g, K = f.gradient_and_tangent(x, projected)
        gnorm = float(np.linalg.norm(g))
        history.append(gnorm)
        if ref is None:
            ref = max(gnorm, 1e-300)
        if on_iteration is not None:
            on_iteration(it, gnorm)
        tol = options.atol + options.rtol * ref
        small_step = it > 0 and last_update <= options.xtol * max(1.0, np.max(np.abs(x)))
        if gnorm <= tol or (small_step and gnorm <= 1e3 * tol):
            return NewtonResult(x, True, it, gnorm, E if energy_merit else f.energy(x), history)
        if it == options.max_iterations:
            break
        x, E, last_update = _line_search(x, E, g, K, gnorm, projected, energy_scale, f,
                                         solver, options)
        if energy_merit:
            energy_scale = max(energy_scale, abs(E))
    raise ConvergenceError(f"no convergence in {options.max_iterations} iterations "
                           f"(residual {history[-1]:.3e}, tolerance {tol:.3e})")


def _line_search(x, E, g, K, gnorm, projected, energy_scale, f: SaddleFunctions, solver,
                 options: NewtonOptions):
    """One damped Newton iteration: (x, merit, largest update of u). With an inner solve the
    merit is Phi (Armijo from the largest admissible, collision-free step, mu re-solved at
    every trial point); without, half the squared residual norm."""
    n_u = f.n_u
    energy_merit = f.inner is not None
    if energy_merit:
        d = _descent(g, K, projected, x, f, solver)
        slope = float(g[:n_u] @ d[:n_u])
    else:
        d = solver.solve(K, -g)
        E = 0.5 * gnorm**2
        slope = -gnorm**2
    alpha = 1.0
    if f.max_step is not None:
        alpha = min(1.0, f.max_step(x, d))
        if not alpha > 0.0:
            raise ConvergenceError("the collision-free step is zero (surfaces touch)")
    for _ in range(options.max_backtracks):
        x_try = x + alpha * d
        if energy_merit:
            x_try[n_u:] = f.inner(x_try[:n_u])
            E_try = f.energy(x_try)
        else:
            E_try = f.energy(x_try)
            if np.isfinite(E_try):
                E_try = 0.5 * float(np.linalg.norm(f.gradient_and_tangent(x_try, False)[0])) ** 2
        if np.isfinite(E_try):
            if E_try <= E + options.armijo * alpha * slope:
                break
            # near convergence the decrease falls below the rounding error of the energy:
            # the full step is taken when it reduces the residual (as in newton())
            if energy_merit and alpha == 1.0 and -slope <= 1e-6 * energy_scale:
                if np.linalg.norm(f.gradient_and_tangent(x_try, False)[0]) < gnorm:
                    break
        alpha *= 0.5
    else:
        raise ConvergenceError(f"line search failed after {options.max_backtracks} "
                               f"halvings (residual {gnorm:.3e})")
    log.debug("saddle Newton: |g| %.3e, step %.3g, slope %.3e, dE %.3e", gnorm, alpha, slope,
              E_try - E)
    return x_try, E_try, float(np.max(np.abs(x_try[:n_u] - x[:n_u])))


def _descent(g, K, projected, x, f: SaddleFunctions, solver) -> np.ndarray:
    """A direction that descends Phi: Newton on K; else on the projected tangent; else on
    the projected tangent with a shift of the displacement block (a mechanism); else the
    steepest descent in u."""
    n_u = f.n_u
    rhs = np.concatenate([-g[:n_u], np.zeros(g.size - n_u)])

    def descent(M):
        try:
            d = solver.solve(M, rhs)
        except ConvergenceError:
            return None
        return d if float(g[:n_u] @ d[:n_u]) < 0.0 else None

    d = descent(K)
    if d is not None:
        return d
    Kp = K if projected else f.gradient_and_tangent(x, True)[1]
    if not projected:
        d = descent(Kp)
        if d is not None:
            return d
    diag = Kp.diagonal()[:n_u]
    scale = float(np.max(np.abs(diag))) or 1.0
    shift = np.concatenate([np.ones(n_u), np.zeros(g.size - n_u)])
    for tau in scale * 10.0 ** np.arange(-8, 3):
        d = descent(sp.csr_matrix(Kp + sp.diags(tau * shift)))
        if d is not None:
            return d
    d = np.zeros_like(g)
    d[:n_u] = -g[:n_u] / max(1.0, float(np.linalg.norm(g[:n_u])))
    return d
