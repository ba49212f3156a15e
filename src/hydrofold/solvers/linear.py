"""Linear solvers for the (symmetric) Newton systems.

=========  =============================================================  ==========
name       method                                                         storage
=========  =============================================================  ==========
pardiso    MKL PARDISO, SPD Cholesky (mtype=2)                            upper
superlu    scipy SuperLU (always available; slow beyond ~50k 3D dofs)     full
amg        pyamg smoothed aggregation (rigid-body modes) + CG             full
=========  =============================================================  ==========

The two direct solvers factorize through :mod:`hydrofold.solvers.factor` (which loads MKL
from the ``mkl`` package). ``"auto"`` picks pardiso where MKL loads (x86-64), else superlu.
Every solver raises :class:`NotPositiveDefinite` when the matrix is detected to be
indefinite, so that Newton can fall back to a projected tangent.

Every solver also hands out its factorization (:meth:`factorize` returns a
:class:`Factorization`, the last one is kept as ``last``) so that further right-hand sides cost
one back substitution (PARDISO phase 33 alone, SuperLU's ``lu.solve``, one AMG V-cycle as a
preconditioner). :class:`KrylovSolver` wraps a solver so that a Newton system is solved by
preconditioned CG with the last factorization of an earlier tangent, refactorizing only when CG
needs more than ``max_iterations`` iterations or finds non-positive curvature
(docs/engine.md, "Linear solvers").
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp

from ..errors import ConfigError
from .factor import (NotPositiveDefinite, SymmetricFactorization, pardiso_available,
                     symmetric_matvec)

log = logging.getLogger(__name__)

SOLVERS = ("auto", "pardiso", "superlu", "amg")
METHODS = ("auto", "direct", "krylov")


@dataclass
class SolveStats:
    """What a linear solver did.

    factorizations : numerical factorizations (an AMG hierarchy set-up counts as one).
    back_substitutions : solves with an existing factorization (phase 33, ``lu.solve``, one
        AMG V-cycle or CG solve), preconditioner applications of :class:`KrylovSolver`
        included.
    krylov_solves : Newton systems solved by preconditioned CG without a new factorization.
    krylov_iterations : CG iterations of every Krylov attempt (also the failed ones).
    refactorizations : attempts that gave up on CG and factorized, by reason.
    factorization_s, solve_s : seconds of every factorization and of every direct solve
        (factorization + back substitution); iterations: AMG-CG iterations per solve.
    """

    factorizations: int = 0
    back_substitutions: int = 0
    krylov_solves: int = 0
    krylov_iterations: list = field(default_factory=list)
    refactorizations: dict = field(default_factory=dict)
    factorization_s: list = field(default_factory=list)
    solve_s: list = field(default_factory=list)
    iterations: list = field(default_factory=list)


class Factorization:
    """A factorization of ``matrix`` (in its solver's storage) that solves further right-hand
    sides: ``solve(b)`` (exact up to round-off; AMG: CG to its tolerance) and
    ``precondition(b)`` (an approximate inverse for a Krylov method: the same back
    substitution for the direct solvers, one V-cycle for AMG). A solver keeping one handle
    (PARDISO) holds one factorization at a time: an older object is then ``stale``."""

    def __init__(self, solver, matrix: sp.csr_matrix, solve_fn: Callable,
                 precondition_fn: Callable | None = None):
        self.solver = solver
        self.matrix = matrix
        self.shape = matrix.shape
        self._solve = solve_fn
        self._precondition = precondition_fn or solve_fn
        self.generation = solver._generation

    @property
    def stale(self) -> bool:
        return self.generation != self.solver._generation

    def _check(self):
        if self.stale:
            raise RuntimeError("this factorization was replaced by a newer one of its solver")

    def solve(self, b: np.ndarray) -> np.ndarray:
        self._check()
        self.solver.stats.back_substitutions += 1
        return self._solve(b)

    def precondition(self, b: np.ndarray) -> np.ndarray:
        self._check()
        self.solver.stats.back_substitutions += 1
        return self._precondition(b)


class _FactorizingSolver:
    """What the direct solvers share: a solve is a new factorization and one back
    substitution (``factorize`` is each solver's own)."""

    stats: SolveStats

    def solve(self, K: sp.csr_matrix, b: np.ndarray, rtol: float | None = None
              ) -> np.ndarray:
        """K x = b by a new factorization (``rtol`` is for the Krylov solvers' protocol)."""
        t0 = time.perf_counter()
        x = self.factorize(K).solve(b)
        self.stats.solve_s.append(time.perf_counter() - t0)
        return x


class _DirectSolver(_FactorizingSolver):
    """A Cholesky factorization of :mod:`hydrofold.solvers.factor` (``kind="spd"``): an
    indefinite matrix raises :class:`NotPositiveDefinite`. ``factorization``: the
    :class:`~hydrofold.solvers.factor.SymmetricFactorization` that made the last one."""

    name = "superlu"

    def __init__(self):
        self.stats = SolveStats()
        self.last: Factorization | None = None
        self._generation = 0
        self.factorization = SymmetricFactorization("spd", self.name)
        self.storage = self.factorization.storage

    def _handle(self) -> SymmetricFactorization:
        return self.factorization

    def factorize(self, K: sp.csr_matrix) -> Factorization:
        """Factorize ``K`` (in ``storage``)."""
        fac = self._handle()
        t0 = time.perf_counter()
        self.last = None
        fac.factor(K)
        self.stats.factorizations += 1
        self.stats.factorization_s.append(time.perf_counter() - t0)
        self.last = Factorization(self, fac.matrix, fac.solve)
        return self.last


class PardisoSolver(_DirectSolver):
    """MKL PARDISO Cholesky of a symmetric positive definite matrix (upper triangle CSR).

    One PARDISO handle is kept for the solver's lifetime; the symbolic analysis (METIS
    ordering) is redone only when the sparsity pattern changes, otherwise only the numerical
    factorization (phase 22). The handle holds one factor: an older :class:`Factorization`
    is then ``stale``."""

    name = "pardiso"

    def factorize(self, K: sp.csr_matrix) -> Factorization:
        self._generation += 1  # the handle's factor is overwritten, whatever the outcome
        return super().factorize(K)


class SuperLUSolver(_DirectSolver):
    """scipy's SuperLU on the full matrix, in symmetric mode (symmetric ordering, diagonal
    pivots), so that the signs of the pivots give the inertia: a non-positive pivot means the
    matrix is not positive definite. Each factorization is an object of its own (never
    stale)."""

    name = "superlu"

    def _handle(self) -> SymmetricFactorization:
        self.factorization = SymmetricFactorization("spd", "superlu")
        return self.factorization


class AMGSolver(_FactorizingSolver):
    """Conjugate gradients preconditioned by pyamg smoothed aggregation with the rigid-body
    modes of the current free-node coordinates as near-null space."""

    name = "amg"
    storage = "full"

    def __init__(self, coordinates: np.ndarray | None = None, free_dofs: np.ndarray | None = None,
                 dim: int = 3, rtol: float = 1e-10, maxiter: int = 2000):
        self.coordinates = coordinates
        self.free_dofs = free_dofs
        self.dim = dim
        self.rtol = rtol
        self.maxiter = maxiter
        self.stats = SolveStats()
        self.last: Factorization | None = None
        self._generation = 0  # each hierarchy is its own object: never stale

    def _near_null(self, n: int) -> np.ndarray | None:
        if self.coordinates is None or self.free_dofs is None:
            return None
        dim = self.dim
        X = np.asarray(self.coordinates)
        if dim == 3:
            modes = rigid_body_modes_3d(X)
        else:
            modes = rigid_body_modes_2d(X)
        return modes[self.free_dofs]

    def factorize(self, K: sp.csr_matrix) -> Factorization:
        """The smoothed-aggregation hierarchy of ``K``: ``solve`` runs CG to ``rtol`` with it,
        ``precondition`` applies one V-cycle."""
        import pyamg  # noqa: PLC0415 (loaded on first use: most runs never need it)

        K = sp.csr_matrix(K)
        t0 = time.perf_counter()
        ml = pyamg.smoothed_aggregation_solver(K, B=self._near_null(K.shape[0]),
                                               symmetry="symmetric", strength="symmetric",
                                               max_coarse=500)
        self.stats.factorizations += 1
        self.stats.factorization_s.append(time.perf_counter() - t0)
        cycle = ml.aspreconditioner(cycle="V")

        def cg(b):
            residuals: list[float] = []
            x = ml.solve(b, tol=self.rtol, accel="cg", maxiter=self.maxiter,
                         residuals=residuals)
            self.stats.iterations.append(len(residuals))
            if not np.all(np.isfinite(x)) or float(x @ (K @ x)) <= 0.0:
                raise NotPositiveDefinite("CG found non-positive curvature")
            if residuals and residuals[-1] > 1e3 * self.rtol * max(residuals[0], 1e-300):
                log.warning("AMG-CG stopped at relative residual %.2e",
                            residuals[-1] / residuals[0])
            return x

        self.last = Factorization(self, K, cg, lambda b: cycle @ np.asarray(b, float))
        return self.last


def rigid_body_modes_3d(X: np.ndarray) -> np.ndarray:
    """(n_nodes * 3, 6) translations and rotations about the centroid."""
    n = X.shape[0]
    Xc = X - X.mean(axis=0)
    B = np.zeros((n, 3, 6))
    for k in range(3):
        B[:, k, k] = 1.0
    x, y, z = Xc.T
    B[:, 0, 3], B[:, 1, 3] = -y, x
    B[:, 1, 4], B[:, 2, 4] = -z, y
    B[:, 0, 5], B[:, 2, 5] = z, -x
    return B.reshape(n * 3, 6)


def rigid_body_modes_2d(X: np.ndarray) -> np.ndarray:
    n = X.shape[0]
    Xc = X - X.mean(axis=0)
    B = np.zeros((n, 2, 3))
    B[:, 0, 0] = 1.0
    B[:, 1, 1] = 1.0
    B[:, 0, 2], B[:, 1, 2] = -Xc[:, 1], Xc[:, 0]
    return B.reshape(n * 2, 3)


def preconditioned_cg(matvec: Callable, b: np.ndarray, precondition: Callable, rtol: float,
                      max_iterations: int) -> tuple[np.ndarray | None, int, str]:
    """Preconditioned conjugate gradients from x = 0 until ``||b - K x|| <= rtol ||b||``.

    Returns (x, iterations, "") on success, else (None, iterations, reason) with reason
    ``"curvature"`` (p.K p <= 0: K is not positive definite along a search direction, so CG's
    answer would not be a Newton step on a convex model) or ``"iterations"``. The residual is
    the recursively updated one; its drift from ``b - K x`` is far below the tolerances used
    here (a few tens of iterations)."""
    b = np.asarray(b, dtype=float)
    b_norm = float(np.linalg.norm(b))
    x = np.zeros_like(b)
    if b_norm == 0.0:
        return x, 0, ""
    r = b.copy()
    z = precondition(r)
    p = z.copy()
    rz = float(r @ z)
    for it in range(1, max_iterations + 1):
        Kp = matvec(p)
        curvature = float(p @ Kp)
        if not curvature > 0.0 or not np.isfinite(curvature):
            return None, it, "curvature"
        alpha = rz / curvature
        x += alpha * p
        r -= alpha * Kp
        if float(np.linalg.norm(r)) <= rtol * b_norm:
            return x, it, ""
        z = precondition(r)
        rz_new = float(r @ z)
        p = z + (rz_new / rz) * p
        rz = rz_new
    return None, max_iterations, "iterations"


class KrylovSolver:
    """Newton-Krylov: solve K x = b by conjugate gradients preconditioned with the last
    factorization the wrapped solver made (of an earlier tangent), and factorize K itself only
    when CG needs more than ``max_iterations`` iterations or meets non-positive curvature (an
    indefinite exact tangent: the factorization then raises :class:`NotPositiveDefinite`, as
    the direct solve would, and Newton falls back to the projected tangent).

    A preconditioned iteration costs one back substitution and one product with K, so CG wins
    while ``max_iterations`` such iterations cost less than one factorization; the default
    thresholds come from the measurements in docs/engine.md ("Linear solvers"). CG stops at
    ``||b - K x|| <= rtol ||b||``: an inexact Newton step whose error (1e-6 of the step by
    default) is far below what the next Newton iteration removes, so the converged states
    equal the direct ones to the Newton tolerance."""

    def __init__(self, inner, rtol: float = 1e-6, max_iterations: int = 10):
        self.inner = inner
        self.name = f"{inner.name}+krylov"
        self.storage = inner.storage
        self.stats = inner.stats
        self.rtol = rtol
        self.max_iterations = max_iterations

    @property
    def last(self) -> Factorization | None:
        return self.inner.last

    def factorize(self, K: sp.csr_matrix) -> Factorization:
        return self.inner.factorize(K)

    def solve(self, K: sp.csr_matrix, b: np.ndarray, rtol: float | None = None
              ) -> np.ndarray:
        """K x = b to the relative residual ``rtol`` (None: the solver's own) by CG, or by a
        new factorization (then exactly)."""
        t0 = time.perf_counter()
        fact = self.inner.last
        reason = "first"
        if fact is not None and not fact.stale and fact.shape == K.shape:
            x, its, reason = preconditioned_cg(symmetric_matvec(sp.csr_matrix(K), self.storage),
                                               b, fact.precondition,
                                               self.rtol if rtol is None else rtol,
                                               self.max_iterations)
            self.stats.krylov_iterations.append(its)
            if x is not None:
                self.stats.krylov_solves += 1
                return x
            log.debug("Krylov solve gave up after %d iterations (%s): refactorizing", its,
                      reason)
        self.stats.refactorizations[reason] = self.stats.refactorizations.get(reason, 0) + 1
        x = self.inner.factorize(K).solve(b)
        self.stats.solve_s.append(time.perf_counter() - t0)
        return x


#: "auto" uses Newton-Krylov from this many free unknowns on (docs/engine.md: where the
#: factorization costs several back substitutions)
#: Free unknowns from which ``linear_method = "auto"`` uses Newton-Krylov (docs/engine.md):
#: above the box example's 32k, where the direct solves were 2.9x faster (inexact
#: solves held its steps short), below the cube at n = 30 (86k), where Krylov wins 3x.
KRYLOV_FROM_UNKNOWNS = 50_000


def make_linear_solver(name="auto", coordinates=None, free_dofs=None, dim: int = 3,
                       method: str = "direct", n_unknowns: int | None = None):
    """A linear solver by name (see the module table), direct or wrapped in
    :class:`KrylovSolver` (``method``: "direct", "krylov", or "auto": Krylov from
    :data:`KRYLOV_FROM_UNKNOWNS` free unknowns on). A solver object made before is returned
    as it is (reused: its PARDISO handle keeps the analysis of the last pattern)."""
    if not isinstance(name, str):
        return name
    if name not in SOLVERS:
        raise ConfigError("solver.linear_solver", f"unknown solver {name!r}; allowed: "
                          f"{', '.join(SOLVERS)}")
    if method not in METHODS:
        raise ConfigError("solver.linear_method", f"unknown method {method!r}; allowed: "
                          f"{', '.join(METHODS)}")
    if name == "auto":
        name = "pardiso" if pardiso_available() else "superlu"
    if name == "pardiso":
        if not pardiso_available():
            raise ConfigError("solver.linear_solver", "pardiso needs MKL (the mkl package, x86-64 "
                              "only); use 'superlu' or 'amg'")
        solver = PardisoSolver()
    elif name == "superlu":
        solver = SuperLUSolver()
    else:
        solver = AMGSolver(coordinates, free_dofs, dim)
    if method == "auto":
        n = n_unknowns if n_unknowns is not None else (
            len(free_dofs) if free_dofs is not None else 0)
        method = "krylov" if n >= KRYLOV_FROM_UNKNOWNS else "direct"
    if method == "krylov":
        return KrylovSolver(solver, max_iterations=40 if name == "amg" else 10)
    return solver
