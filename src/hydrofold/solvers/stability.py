"""Stability of a converged state: inertia and the lowest eigenvalues of the exact tangent.

A converged state of the total potential is stable when its exact tangent over the free dofs
(constraints applied by elimination, the contact barrier's Hessian included) is positive
definite. Two tools answer that, both from one symmetric *indefinite* factorization (beyond a
limit point or a bifurcation the tangent is indefinite, which the SPD solvers of
:mod:`hydrofold.solvers.linear` refuse):

- :class:`IndefiniteFactorization`: PARDISO's Bunch-Kaufman factorization (``mtype=-2``, as the
  kinetics saddle solver in :mod:`hydrofold.solvers.saddle` uses it, both through
  :mod:`hydrofold.solvers.factor`) where MKL loads, else scipy's SuperLU in symmetric mode
  (diagonal pivots, so that the signs of the pivots are the signs of an LDL^T
  factorization). Both give the *inertia*: the number of negative
  eigenvalues (Sylvester's law of inertia). One factorization serves several solves (the two
  right-hand sides of a bordered arc-length step, the Lanczos iterations).
- :func:`analyse`: the few eigenvalues nearest zero by shift-invert Lanczos (``scipy eigsh``
  with ``sigma`` below zero and the factorization as ``OPinv``), plus the inertia; ``stable``
  means no negative eigenvalue (relative tolerance ``1e-9`` of the tangent's scale, so that the
  rigid modes a model leaves free do not count as instabilities).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .factor import SymmetricFactorization, backend_for, full_symmetric, symmetric_matvec

log = logging.getLogger(__name__)

__all__ = ["IndefiniteFactorization", "Stability", "analyse", "lowest_of_positive_definite"]

#: below this many unknowns SuperLU's symmetric-mode factorization is as fast as PARDISO's
#: (no MKL handle to set up) and needs no upper-triangle storage
SMALL = 2000


class IndefiniteFactorization(SymmetricFactorization):
    """Factorize a symmetric (possibly indefinite) sparse matrix once, solve many times
    (:class:`~hydrofold.solvers.factor.SymmetricFactorization` of kind "indefinite").

    ``name``: "auto" (PARDISO where it loads and the matrix has at least :data:`SMALL` rows,
    else SuperLU), "pardiso" or "superlu". ``storage`` is what :meth:`factor` expects
    ("upper" for PARDISO, "full" for SuperLU): pass it to
    ``TotalPotential.gradient_and_tangent``.

    After :meth:`factor`, ``negative`` is the number of negative eigenvalues (None when the
    factorization cannot tell: SuperLU fell back to off-diagonal pivoting); a singular matrix
    raises :class:`~hydrofold.solvers.factor.FactorizationError` (a ConvergenceError)."""

    def __init__(self, n: int, name: str = "auto"):
        super().__init__("indefinite", backend_for(name, n, SMALL))

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``K^-1 b`` with the last factorization (one or several right-hand sides as
        columns), refined once against ``K`` when the residual is above 1e-10 of ``b``."""
        return super().solve(b, rtol=1e-10, refinements=1)


@dataclass(frozen=True)
class Stability:
    """The stability of one converged state.

    eigenvalues : the few eigenvalues of the exact tangent nearest zero, ascending (units of
        the tangent: energy per length squared of the dofs).
    negative : the number of negative eigenvalues (the inertia; None where unknown).
    stable : no negative eigenvalue (below ``-tol`` times the tangent's largest diagonal
        entry).
    """

    eigenvalues: tuple[float, ...]
    negative: int | None
    stable: bool

    def as_dict(self) -> dict:
        return {"stable": self.stable, "eigenvalues": [float(v) for v in self.eigenvalues],
                "negative_eigenvalues": self.negative}


def analyse(K: sp.spmatrix, storage: str = "full", k: int = 4, tol: float = 1e-9,
            factorization: IndefiniteFactorization | None = None,
            dense_below: int = 0) -> Stability:
    """The ``k`` eigenvalues of the symmetric ``K`` (CSR in ``storage``) nearest zero and its
    inertia.

    Shift-invert Lanczos (``eigsh(K, k, sigma, OPinv=...)``) around a shift ``sigma`` just
    below zero (``-tol`` times the largest diagonal entry, so that an exactly singular K at a
    turning point still factorizes), the shifted matrix factorized once; with ``dense_below``
    rows or fewer, the dense ``numpy.linalg.eigvalsh`` instead. ``factorization``: the
    factorization object to reuse (its handle; it is refactorized at the shift).
    """
    A = full_symmetric(K, storage)
    n = A.shape[0]
    scale = float(np.max(np.abs(A.diagonal()))) if n else 1.0
    scale = scale or 1.0
    k = max(1, min(k, n - 1))
    if n <= max(dense_below, k + 1):
        w = np.linalg.eigvalsh(A.toarray()) if n <= 3000 else sla.eigh(A.toarray(),
                                                                        eigvals_only=True)
        order = np.argsort(np.abs(w))[:k]
        eig = np.sort(w[order])
        negative = int(np.sum(w < -tol * scale))
        return Stability(tuple(float(v) for v in eig), negative, negative == 0)
    sigma = -tol * scale
    fac = factorization or IndefiniteFactorization(n)
    shifted = A - sigma * sp.identity(n, format="csr")
    fac.factor(shifted, "full")
    negative_shifted = fac.negative  # eigenvalues below sigma
    op = spla.LinearOperator((n, n), matvec=fac.solve, dtype=float)
    w = spla.eigsh(A, k=k, sigma=sigma, which="LM", OPinv=op, return_eigenvectors=False,
                   tol=1e-10)
    eig = np.sort(w)
    if negative_shifted is None:  # unknown inertia: judge by the eigenvalues found
        negative = int(np.sum(eig < sigma))
        stable = negative == 0 and bool(eig[0] >= sigma)
        return Stability(tuple(float(v) for v in eig), None, stable)
    return Stability(tuple(float(v) for v in eig), negative_shifted, negative_shifted == 0)


def lowest_of_positive_definite(K: sp.spmatrix, storage: str, solve, k: int = 1,
                                tol: float = 1e-6, ncv: int | None = None) -> Stability:
    """The stability of a positive definite ``K`` (CSR in ``storage``) whose factorization is
    at hand (``solve``: ``b -> K^-1 b``, e.g. the Cholesky factor that just solved with it):
    its ``k`` lowest eigenvalues by shift-invert Lanczos at zero on that factorization (a few
    back substitutions, no new factorization; relative tolerance ``tol``, a fixed start
    vector so that the same matrix gives the same numbers; ``ncv`` Lanczos vectors, default
    ``max(2k + 1, 8)``), no negative eigenvalue."""
    n = K.shape[0]
    if n <= k + 1:
        w = np.linalg.eigvalsh(full_symmetric(K, storage).toarray())
        return Stability(tuple(float(v) for v in np.sort(w)[:k]), 0, True)
    A = spla.LinearOperator((n, n), matvec=symmetric_matvec(sp.csr_matrix(K), storage),
                            dtype=float)
    op = spla.LinearOperator((n, n), matvec=solve, dtype=float)
    v0 = 1.0 + 0.1 * np.cos(np.arange(n, dtype=float))
    w = spla.eigsh(A, k=k, sigma=0.0, which="LM", OPinv=op, v0=v0, tol=tol,
                   ncv=min(n, ncv or max(2 * k + 1, 8)), return_eigenvectors=False)
    return Stability(tuple(float(v) for v in np.sort(w)), 0, True)
