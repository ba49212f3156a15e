"""Linear solvers for the (symmetric) Newton systems.

=========  =============================================================  ==========
name       method                                                         storage
=========  =============================================================  ==========
pardiso    MKL PARDISO via pypardiso, SPD Cholesky (mtype=2)              upper
superlu    scipy SuperLU (always available; slow beyond ~50k 3D dofs)     full
amg        pyamg smoothed aggregation (rigid-body modes) + CG             full
=========  =============================================================  ==========

``"auto"`` picks pardiso where pypardiso imports (x86-64), else superlu. Every solver raises
:class:`NotPositiveDefinite` when the matrix is detected to be indefinite, so that Newton can
fall back to a projected tangent.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ConfigError

log = logging.getLogger(__name__)

SOLVERS = ("auto", "pardiso", "superlu", "amg")


class NotPositiveDefinite(RuntimeError):
    """The matrix is not positive definite (a Cholesky factorization failed)."""


@dataclass
class SolveStats:
    factorizations: int = 0
    factorization_s: list = field(default_factory=list)
    solve_s: list = field(default_factory=list)
    iterations: list = field(default_factory=list)


def pardiso_available() -> bool:
    """Whether pypardiso (MKL PARDISO; x86-64 only) can be loaded here."""
    try:
        import pypardiso  # noqa: F401, PLC0415 (optional: absent on other platforms)
    except Exception:  # noqa: BLE001  (MKL load errors are not ImportError)
        return False
    return True


class PardisoSolver:
    """MKL PARDISO Cholesky of a symmetric positive definite matrix (upper triangle CSR).

    One PARDISO handle is kept for the solver's lifetime (creating one locates the MKL library,
    which costs most of a second); the symbolic analysis (METIS ordering) is redone only when
    the sparsity pattern changes, otherwise only the numerical factorization (phase 22)."""

    name = "pardiso"
    storage = "upper"

    def __init__(self):
        import pypardiso  # noqa: PLC0415 (optional: absent on other platforms)

        self._errors = pypardiso.pardiso_wrapper.PyPardisoError
        self._ps = pypardiso.PyPardisoSolver(mtype=2)
        # iparm(1) = 0 keeps MKL's defaults, nested-dissection (METIS) ordering among them
        # (pypardiso's set_iparm(1, 2) would mean "user values" and leave iparm(2) = 0: AMD,
        # a worse ordering: 2-3x slower factorizations of 3D meshes)
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self.stats = SolveStats()

    def _same_pattern(self, K) -> bool:
        if self._pattern is None:
            return False
        indptr, indices = self._pattern
        return (indptr.shape == K.indptr.shape and indices.shape == K.indices.shape
                and np.array_equal(indptr, K.indptr) and np.array_equal(indices, K.indices))

    def solve(self, K: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
        ps = self._ps
        K = sp.csr_matrix(K)
        K.sort_indices()
        ps._check_A(K)
        rhs = ps._check_b(K, np.asarray(b, dtype=float))
        t0 = time.perf_counter()
        try:
            ps.set_phase(22 if self._same_pattern(K) else 12)
            ps._call_pardiso(K, np.zeros_like(rhs))
        except self._errors as exc:
            self._pattern = None
            ps.free_memory(everything=True)
            if "-4" in str(exc) or "zero pivot" in str(exc).lower():
                raise NotPositiveDefinite(str(exc)) from None
            raise
        self._pattern = (K.indptr.copy(), K.indices.copy())
        t1 = time.perf_counter()
        ps.set_phase(33)
        x = ps._call_pardiso(K, rhs)
        t2 = time.perf_counter()
        self.stats.factorizations += 1
        self.stats.factorization_s.append(t1 - t0)
        self.stats.solve_s.append(t2 - t0)
        if not np.all(np.isfinite(x)):
            raise NotPositiveDefinite("PARDISO returned a non-finite solution")
        return x

    def __del__(self):
        try:
            self._ps.free_memory(everything=True)
        except Exception:  # noqa: BLE001  (interpreter shutdown)
            pass


class SuperLUSolver:
    """scipy's SuperLU on the full matrix, in symmetric mode (symmetric ordering, diagonal
    pivots), so that the signs of the pivots give the inertia: a non-positive pivot means the
    matrix is not positive definite."""

    name = "superlu"
    storage = "full"

    def __init__(self):
        self.stats = SolveStats()

    def solve(self, K: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        try:
            lu = spla.splu(sp.csc_matrix(K), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError as exc:  # exactly singular
            raise NotPositiveDefinite(str(exc)) from None
        t1 = time.perf_counter()
        pivots = lu.U.diagonal()
        if np.any(pivots <= 0.0) or not np.all(np.isfinite(pivots)):
            raise NotPositiveDefinite(f"{int(np.sum(pivots <= 0))} non-positive pivots")
        x = lu.solve(b)
        t2 = time.perf_counter()
        self.stats.factorizations += 1
        self.stats.factorization_s.append(t1 - t0)
        self.stats.solve_s.append(t2 - t0)
        return x


class AMGSolver:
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

    def solve(self, K: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
        import pyamg  # noqa: PLC0415 (loaded on first use: most runs never need it)

        K = sp.csr_matrix(K)
        t0 = time.perf_counter()
        B = self._near_null(K.shape[0])
        ml = pyamg.smoothed_aggregation_solver(K, B=B, symmetry="symmetric",
                                               strength="symmetric", max_coarse=500)
        t1 = time.perf_counter()
        residuals: list[float] = []
        x = ml.solve(b, tol=self.rtol, accel="cg", maxiter=self.maxiter, residuals=residuals)
        t2 = time.perf_counter()
        self.stats.factorizations += 1
        self.stats.factorization_s.append(t1 - t0)
        self.stats.solve_s.append(t2 - t0)
        self.stats.iterations.append(len(residuals))
        if not np.all(np.isfinite(x)) or float(x @ (K @ x)) <= 0.0:
            raise NotPositiveDefinite("CG found non-positive curvature")
        if residuals and residuals[-1] > 1e3 * self.rtol * max(residuals[0], 1e-300):
            log.warning("AMG-CG stopped at relative residual %.2e", residuals[-1] / residuals[0])
        return x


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


def make_linear_solver(name="auto", coordinates=None, free_dofs=None, dim: int = 3):
    """A linear solver by name (see the module table); a solver object made before is
    returned as it is (reused: a new PARDISO handle locates MKL, 1-2 s)."""
    if not isinstance(name, str):
        return name
    if name not in SOLVERS:
        raise ConfigError("solver.linear_solver", f"unknown solver {name!r}; allowed: "
                          f"{', '.join(SOLVERS)}")
    if name == "auto":
        name = "pardiso" if pardiso_available() else "superlu"
    if name == "pardiso":
        if not pardiso_available():
            raise ConfigError("solver.linear_solver", "pardiso needs pypardiso (x86-64 only); "
                              "use 'superlu' or 'amg'")
        return PardisoSolver()
    if name == "superlu":
        return SuperLUSolver()
    return AMGSolver(coordinates, free_dofs, dim)
