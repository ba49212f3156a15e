"""Factorizations of sparse symmetric matrices: one module for every direct solve.

:class:`SymmetricFactorization` factorizes a sparse symmetric matrix, positive definite
(``kind="spd"``: Cholesky) or indefinite (``kind="indefinite"``: Bunch-Kaufman LDL^T), solves
with it (one or several right-hand sides), reports the inertia and, where the sparsity
pattern of the next matrix is the one before, redoes only the numerical factorization. Newton's
direct solvers (:mod:`hydrofold.solvers.linear`), the adjoint, the stability analysis, the
arc-length corrector and the saddle-point solver of swelling kinetics all factorize through it.

=========  ===========================================================  ========
backend    method                                                       storage
=========  ===========================================================  ========
pardiso    MKL PARDISO (``mtype`` 2 or -2), called through MKL's own C   upper
           interface ``pardiso`` (documented by Intel) from the ``mkl``
           wheel's ``mkl_rt`` library
superlu    scipy's SuperLU (always available: the fallback)              full
=========  ===========================================================  ========

PARDISO keeps one handle per object: the symbolic analysis (METIS ordering, phase 11) is done
when the pattern changes, otherwise only the numerical factorization (phase 22), which makes a
factorization of a 3D tangent 25-35 % cheaper (``docs/engine.md``, "Linear solvers"). MKL's
defaults are kept (``iparm(1) = 0``): nested dissection among them.

SuperLU runs in symmetric mode (a symmetric ordering, diagonal pivots), so that its pivots are
those of an LDL^T factorization and their signs give the inertia; a matrix for which diagonal
pivots fail (a zero pivot) is factorized with threshold pivoting instead, whose pivots no longer
tell the inertia (``inertia`` is then None, as where SuperLU took an off-diagonal pivot in
symmetric mode). ``inertia=False`` asks for threshold pivoting
straight away (a saddle point, whose inertia nobody reads from SuperLU).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import importlib.metadata
import logging
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import ConvergenceError

log = logging.getLogger(__name__)

__all__ = ["BACKENDS", "FactorizationError", "NotPositiveDefinite", "SymmetricFactorization",
           "backend_for", "full_symmetric", "pardiso_available", "symmetric_matvec"]

BACKENDS = ("pardiso", "superlu")


class NotPositiveDefinite(RuntimeError):
    """The matrix is not positive definite (a Cholesky factorization failed)."""


class FactorizationError(ConvergenceError):
    """A symmetric indefinite matrix could not be factorized (it is singular), or PARDISO
    failed."""


def full_symmetric(K: sp.spmatrix, storage: str) -> sp.csr_matrix:
    """The full symmetric matrix of ``K`` stored in ``storage`` (``"upper"``: its upper
    triangle; ``"full"``: as it is)."""
    K = sp.csr_matrix(K)
    return K if storage == "full" else sp.csr_matrix(K + sp.triu(K, 1).T)


def symmetric_matvec(K: sp.csr_matrix, storage: str) -> Callable[[np.ndarray], np.ndarray]:
    """x -> K x of the symmetric matrix stored as ``K`` (``"upper"``: its upper triangle),
    without forming the full matrix."""
    if storage != "upper":
        return lambda x: K @ x
    diagonal = K.diagonal()
    return lambda x: K @ x + K.T @ x - (diagonal * x.T).T


# ------------------------------------------------------------------------------- MKL PARDISO
def _mkl_rt_candidates() -> list[str]:
    """Where MKL's single dynamic library may be: the files of the ``mkl`` wheel (its own
    metadata names them, so no directory tree is searched), else the loader's search path
    (a conda or system MKL)."""
    paths = []
    try:
        dist = importlib.metadata.distribution("mkl")
        paths = sorted((str(dist.locate_file(f)) for f in (dist.files or [])
                        if f.name.startswith(("libmkl_rt.so", "mkl_rt", "libmkl_rt."))),
                       key=len)
    except importlib.metadata.PackageNotFoundError:
        pass
    found = ctypes.util.find_library("mkl_rt") if not paths else None
    return paths + ([found] if found else [])


@functools.lru_cache(maxsize=1)
def _mkl_pardiso():
    """MKL's ``pardiso`` routine (loaded once per process), or None where MKL is absent."""
    for path in _mkl_rt_candidates():
        try:
            lib = ctypes.CDLL(path)
            fn = lib.pardiso
        except (OSError, AttributeError):
            continue
        i32 = ctypes.POINTER(ctypes.c_int32)
        # void pardiso(void *pt, const MKL_INT *maxfct, *mnum, *mtype, *phase, *n,
        #              const void *a, const MKL_INT *ia, *ja, MKL_INT *perm, const *nrhs,
        #              MKL_INT *iparm, const *msglvl, void *b, void *x, MKL_INT *error)
        # with MKL_INT 32 bits: mkl_rt's default (LP64) interface layer
        fn.argtypes = [ctypes.c_void_p, i32, i32, i32, i32, i32, ctypes.c_void_p, i32, i32,
                       i32, i32, i32, i32, ctypes.c_void_p, ctypes.c_void_p, i32]
        fn.restype = None
        return fn
    return None


def pardiso_available() -> bool:
    """Whether MKL PARDISO (the ``mkl`` wheel: x86-64) can be loaded here."""
    return _mkl_pardiso() is not None


def backend_for(name: str, n: int | None = None, pardiso_from: int = 0) -> str:
    """The backend that ``name`` ("auto", "pardiso", "superlu", or a solver name without a
    direct factorization, such as "amg") gives here: PARDISO where it loads (``"auto"``: from
    ``pardiso_from`` rows on, when ``n`` is given), else SuperLU, the fallback."""
    if name == "superlu" or not pardiso_available():
        return "superlu"
    if name == "pardiso":
        return "pardiso"
    return "pardiso" if name == "auto" and (n is None or n >= pardiso_from) else "superlu"


class _Pardiso:
    """One MKL PARDISO handle (``pt``) of one matrix type; phases as MKL documents them."""

    def __init__(self, mtype: int):
        self._fn = _mkl_pardiso()
        if self._fn is None:
            raise RuntimeError("MKL PARDISO is not available here (the mkl package, x86-64)")
        self.mtype = mtype
        self.pt = np.zeros(64, dtype=np.int64)  # MKL's opaque handle: zero before phase 11
        # iparm(1) = 0: MKL's defaults (nested-dissection METIS ordering among them; a user
        # iparm set without iparm(2) would mean AMD, 2-3x slower factorizations of 3D meshes)
        self.iparm = np.zeros(64, dtype=np.int32)
        self._perm = np.zeros(1, dtype=np.int32)
        self.active = False  # whether MKL holds memory behind pt

    def call(self, phase: int, n: int, a: np.ndarray, ia: np.ndarray, ja: np.ndarray,
             b: np.ndarray | None = None, nrhs: int = 1) -> tuple[int, np.ndarray | None]:
        """(MKL's error code, x) of one call; ``b`` Fortran-ordered ``(n, nrhs)``."""
        i32 = ctypes.c_int32
        x = None if b is None else np.zeros_like(b)
        error = i32(0)
        self._fn(self.pt.ctypes.data, ctypes.byref(i32(1)), ctypes.byref(i32(1)),
                 ctypes.byref(i32(self.mtype)), ctypes.byref(i32(phase)), ctypes.byref(i32(n)),
                 a.ctypes.data, ia.ctypes.data_as(ctypes.POINTER(i32)),
                 ja.ctypes.data_as(ctypes.POINTER(i32)),
                 self._perm.ctypes.data_as(ctypes.POINTER(i32)), ctypes.byref(i32(nrhs)),
                 self.iparm.ctypes.data_as(ctypes.POINTER(i32)), ctypes.byref(i32(0)),
                 None if b is None else b.ctypes.data, None if x is None else x.ctypes.data,
                 ctypes.byref(error))
        self.active = True
        return int(error.value), x

    def release(self):
        """Phase -1: free all of MKL's memory of this handle."""
        if self.active and self._fn is not None:
            empty = np.zeros(1, dtype=np.int32)
            self.call(-1, 0, np.zeros(1), empty, empty)
            self.active = False


# ---------------------------------------------------------------------------- factorization
class SymmetricFactorization:
    """Factorize a sparse symmetric matrix, solve with it, read its inertia.

    kind : "spd" (a Cholesky factorization; an indefinite matrix raises
        :class:`NotPositiveDefinite`) or "indefinite" (LDL^T; a singular matrix raises
        :class:`FactorizationError`).
    backend : "pardiso" (where MKL loads; else SuperLU), "superlu", or "auto" (PARDISO where it
        loads).
    inertia : for SuperLU and kind "indefinite", whether diagonal pivots are tried first (the
        inertia known) or threshold pivoting is used straight away.

    ``storage`` is what :meth:`factor` takes by default ("upper" for PARDISO, "full" for
    SuperLU): pass it to ``TotalPotential.gradient_and_tangent``. After :meth:`factor`:
    ``inertia`` ``(positive, negative)`` eigenvalue counts (None where the factorization cannot
    tell), ``negative``, ``perturbed_pivots`` (PARDISO's count of pivots it perturbed: an
    almost singular matrix), ``matrix`` (the matrix factorized, in ``storage``). One
    factorization is held at a time; ``generation`` counts them."""

    def __init__(self, kind: str = "indefinite", backend: str = "auto", inertia: bool = True):
        if kind not in ("spd", "indefinite"):
            raise ValueError(f"kind must be 'spd' or 'indefinite', not {kind!r}")
        if backend not in ("auto", *BACKENDS):
            raise ValueError(f"backend must be one of auto, {', '.join(BACKENDS)}; "
                             f"not {backend!r}")
        self.kind = kind
        self.name = backend_for(backend)
        self.storage = "upper" if self.name == "pardiso" else "full"
        self.want_inertia = inertia
        self.inertia: tuple[int, int] | None = None
        self.perturbed_pivots = 0
        self.matrix: sp.csr_matrix | None = None
        self.factorizations = 0
        self.generation = 0
        self._lu = None
        self._pattern: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._pardiso = _Pardiso(2 if kind == "spd" else -2) if self.name == "pardiso" \
            else None

    @property
    def negative(self) -> int | None:
        """The number of negative eigenvalues of the last matrix (None: unknown)."""
        return None if self.inertia is None else self.inertia[1]

    @property
    def ordering(self) -> int | None:
        """PARDISO's fill-in reducing ordering (``iparm(2)`` as MKL writes it back: 0 AMD,
        2 METIS, 3 parallel METIS); None for SuperLU."""
        return None if self._pardiso is None else int(self._pardiso.iparm[1])

    def factor(self, K: sp.spmatrix, storage: str | None = None) -> SymmetricFactorization:
        """Factorize ``K``, stored in ``storage`` (default: this object's ``storage``; the
        other form is converted)."""
        storage = storage or self.storage
        if storage not in ("upper", "full"):
            raise ValueError(f"storage must be 'upper' or 'full', not {storage!r}")
        if self.storage == "upper":
            K = sp.csr_matrix(K) if storage == "upper" else sp.triu(K, format="csr")
        else:
            K = full_symmetric(K, storage)
        if K.dtype != np.float64:
            K = K.astype(np.float64)
        K.sort_indices()
        self.generation += 1  # the held factor is replaced, whatever the outcome
        self.matrix = None
        self.inertia = None
        self.perturbed_pivots = 0
        if self._pardiso is not None:
            self._factor_pardiso(K)
        else:
            self._factor_superlu(K)
        self.matrix = K
        self.factorizations += 1
        return self

    def _failure(self, message: str) -> Exception:
        return NotPositiveDefinite(message) if self.kind == "spd" else \
            FactorizationError(message)

    def _factor_pardiso(self, K: sp.csr_matrix):
        ps = self._pardiso
        n = K.shape[0]
        if K.shape[0] != K.shape[1]:
            raise ValueError(f"the matrix is not square: {K.shape}")
        if not np.all(np.diff(K.indptr)):  # an empty row: singular, and MKL would crash
            raise self._failure("the matrix has an empty row (singular)")
        same = self._pattern is not None and self._pattern[0].shape == K.indptr.shape \
            and self._pattern[1].shape == K.indices.shape \
            and np.array_equal(self._pattern[0], K.indptr) \
            and np.array_equal(self._pattern[1], K.indices)
        if not same:
            # MKL's arrays are 1-based (iparm(35) = 0 with the defaults): made once a pattern
            self._pattern = (K.indptr.copy(), K.indices.copy(),
                             (K.indptr + 1).astype(np.int32), (K.indices + 1).astype(np.int32))
        ia, ja = self._pattern[2], self._pattern[3]
        error, _ = ps.call(22 if same else 12, n, K.data, ia, ja)
        if error != 0:
            self._pattern = None
            ps.release()
            if self.kind == "spd" and error == -4:
                raise NotPositiveDefinite(f"PARDISO: zero or negative pivot (error {error})")
            raise self._failure(f"PARDISO failed to factorize the matrix (error {error})")
        self.perturbed_pivots = int(ps.iparm[13])
        self.inertia = (n, 0) if self.kind == "spd" else (int(ps.iparm[21]),
                                                          int(ps.iparm[22]))

    def _factor_superlu(self, K: sp.csr_matrix):
        A = sp.csc_matrix(K)
        n = A.shape[0]
        self._lu = None
        if self.kind == "indefinite" and not self.want_inertia:
            try:
                self._lu = spla.splu(A)
            except RuntimeError as exc:
                raise FactorizationError(f"the matrix is singular: {exc}") from None
            return
        try:
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
            pivots = lu.U.diagonal()
            if not np.all(np.isfinite(pivots)) or np.any(pivots == 0.0):
                raise RuntimeError("zero pivot")
        except RuntimeError as exc:  # exactly singular under diagonal pivots
            if self.kind == "spd":
                raise NotPositiveDefinite(str(exc)) from None
            try:  # threshold pivoting: stable, but the pivots no longer tell the inertia
                self._lu = spla.splu(A)
            except RuntimeError as exc2:
                raise FactorizationError(f"the matrix is singular: {exc2}") from None
            return
        negative = int(np.sum(pivots < 0.0))
        # a zero diagonal entry met during elimination makes SuperLU take an off-diagonal pivot
        # even in symmetric mode: the row permutation then differs from the column one, and
        # the pivots are no longer those of an LDL^T factorization (their signs say nothing)
        symmetric = np.array_equal(lu.perm_r, lu.perm_c)
        if self.kind == "spd" and (negative or not symmetric):
            raise NotPositiveDefinite(f"{negative} non-positive pivots" if negative else
                                      "an off-diagonal pivot (a zero diagonal entry)")
        self._lu = lu
        self.inertia = (n - negative, negative) if symmetric else None

    def solve(self, b: np.ndarray, rtol: float | None = None, refinements: int = 0
              ) -> np.ndarray:
        """``K^-1 b`` with the last factorization (one or several right-hand sides as
        columns); with ``refinements``, up to that many steps of iterative refinement against
        ``K`` while the residual exceeds ``rtol`` times ``|b|``. A non-finite answer raises
        :class:`NotPositiveDefinite` (kind "spd") or :class:`FactorizationError`."""
        if self.matrix is None:
            raise RuntimeError("nothing factorized (the last factorization failed)")
        b = np.asarray(b, dtype=float)
        x = self._solve(b)
        if refinements:
            matvec = self.matvec
            b_norm = max(float(np.linalg.norm(b)), 1e-300)
            for _ in range(refinements):
                if not np.all(np.isfinite(x)):
                    break
                r = b - matvec(x)
                if np.linalg.norm(r) <= (rtol or 0.0) * b_norm:
                    break
                x = x + self._solve(r)
        if not np.all(np.isfinite(x)):
            raise self._failure("the solve gave a non-finite solution (singular matrix)")
        return x

    def _solve(self, b: np.ndarray) -> np.ndarray:
        if self._pardiso is None:
            return self._lu.solve(b)
        K = self.matrix
        rhs = np.asfortranarray(b)  # MKL: column-major right-hand sides
        error, x = self._pardiso.call(33, K.shape[0], K.data, self._pattern[2],
                                      self._pattern[3], rhs, 1 if b.ndim == 1 else b.shape[1])
        if error != 0:
            raise self._failure(f"PARDISO failed to solve (error {error})")
        return np.ascontiguousarray(x)

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """``K x`` with the matrix last factorized (its full symmetric form)."""
        return symmetric_matvec(self.matrix, self.storage)(x)

    def release(self):
        """Free the factorization (MKL's memory of the handle)."""
        self._lu = None
        self.matrix = None
        self._pattern = None
        if self._pardiso is not None:
            self._pardiso.release()

    def __del__(self):
        try:
            self.release()
        except Exception:  # noqa: BLE001  (interpreter shutdown)
            pass
