"""The factorization module (``solvers/factor.py``): solves against scipy's spsolve, the
inertia of known indefinite matrices against their eigenvalues, the reuse of the symbolic
pattern after a change of values, the SuperLU fallback and the failures it reports."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from hydrofold.errors import ConvergenceError
from hydrofold.solvers import factor
from hydrofold.solvers.factor import (FactorizationError, NotPositiveDefinite,
                                      SymmetricFactorization, backend_for, full_symmetric,
                                      pardiso_available, symmetric_matvec)

BACKENDS = ["superlu", pytest.param("pardiso", marks=pytest.mark.skipif(
    not pardiso_available(), reason="MKL is not installed"))]


def _laplacian_2d(m: int, shift: float = 0.0) -> sp.csr_matrix:
    """The 5-point Laplacian on an m x m grid minus ``shift`` I (indefinite for a shift above
    its smallest eigenvalue): a sparse matrix with a known spectrum."""
    T = sp.diags([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], [-1, 0, 1])
    I = sp.identity(m)
    return sp.csr_matrix(sp.kron(T, I) + sp.kron(I, T) - shift * sp.identity(m * m))


def _laplacian_eigenvalues(m: int, shift: float = 0.0) -> np.ndarray:
    lam = 2 - 2 * np.cos(np.pi * np.arange(1, m + 1) / (m + 1))
    return (lam[:, None] + lam[None, :]).ravel() - shift


def _stored(fac, A):
    return sp.triu(A, format="csr") if fac.storage == "upper" else A


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind,shift", [("spd", 0.0), ("indefinite", 1.3)])
def test_solves_agree_with_spsolve(backend, kind, shift):
    A = _laplacian_2d(12, shift)
    rng = np.random.default_rng(1)
    b = rng.normal(size=A.shape[0])
    fac = SymmetricFactorization(kind, backend)
    fac.factor(_stored(fac, A))
    assert fac.name == backend and fac.storage == ("upper" if backend == "pardiso" else "full")
    ref = spla.spsolve(sp.csc_matrix(A), b)
    assert np.linalg.norm(fac.solve(b) - ref) <= 1e-10 * np.linalg.norm(ref)
    B = np.column_stack([b, rng.normal(size=A.shape[0]), -b])  # several right-hand sides
    X = fac.solve(B)
    assert X.shape == B.shape
    assert np.linalg.norm(X - spla.spsolve(sp.csc_matrix(A), B)) <= 1e-10 * np.linalg.norm(X)
    assert np.allclose(fac.matvec(X), A @ X, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("shift", [0.5, 1.3, 3.7])
def test_inertia_is_the_count_of_negative_eigenvalues(backend, shift):
    m = 10
    A = _laplacian_2d(m, shift)
    w = _laplacian_eigenvalues(m, shift)
    assert np.min(np.abs(w)) > 1e-3  # not singular: the inertia is well defined
    fac = SymmetricFactorization("indefinite", backend)
    fac.factor(_stored(fac, A))
    negative = int(np.sum(w < 0))
    assert 0 < negative < A.shape[0]
    assert fac.negative == negative
    assert fac.inertia == (A.shape[0] - negative, negative)
    assert negative == int(np.sum(np.linalg.eigvalsh(A.toarray()) < 0))


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_new_pattern_or_new_values_give_the_factorization_of_the_new_matrix(backend):
    """The second matrix has the first one's pattern (PARDISO redoes only the numerical
    factorization), the third a new pattern: each solve is that matrix's."""
    A = _laplacian_2d(9, 0.3)
    fac = SymmetricFactorization("indefinite", backend)
    b = np.linspace(-1.0, 2.0, A.shape[0])
    fac.factor(_stored(fac, A))
    first = fac.generation
    A2 = A.copy()
    A2.data = A2.data * 1.7 + 0.1 * (A2.data != 0)  # new values, the same pattern
    A2 = sp.csr_matrix((A2 + A2.T) / 2)
    fresh = SymmetricFactorization("indefinite", backend).factor(_stored(fac, A2))
    fac.factor(_stored(fac, A2))
    assert fac.generation == first + 1
    assert np.array_equal(fac.solve(b), fresh.solve(b))  # reuse == analysis from scratch
    assert np.linalg.norm(A2 @ fac.solve(b) - b) <= 1e-10 * np.linalg.norm(b)
    assert fac.negative == int(np.sum(np.linalg.eigvalsh(A2.toarray()) < 0))
    A3 = sp.csr_matrix(A2 + sp.diags(np.full(A.shape[0] - 3, 0.05), 3)
                       + sp.diags(np.full(A.shape[0] - 3, 0.05), -3))  # a new pattern
    fac.factor(_stored(fac, A3))
    assert np.linalg.norm(A3 @ fac.solve(b) - b) <= 1e-10 * np.linalg.norm(b)
    fac.factor(_stored(fac, A))  # back to the first pattern
    ref = spla.spsolve(sp.csc_matrix(A), b)
    assert np.linalg.norm(fac.solve(b) - ref) <= 1e-10 * np.linalg.norm(ref)


@pytest.mark.parametrize("backend", BACKENDS)
def test_either_storage_is_accepted(backend):
    A = _laplacian_2d(8, 0.9)
    b = np.ones(A.shape[0])
    ref = spla.spsolve(sp.csc_matrix(A), b)
    for storage, K in (("full", A), ("upper", sp.triu(A, format="csr"))):
        fac = SymmetricFactorization("indefinite", backend).factor(K, storage)
        assert np.linalg.norm(fac.solve(b) - ref) <= 1e-10 * np.linalg.norm(ref)


@pytest.mark.parametrize("backend", BACKENDS)
def test_spd_refuses_an_indefinite_matrix_and_recovers(backend):
    fac = SymmetricFactorization("spd", backend)
    with pytest.raises(NotPositiveDefinite):
        fac.factor(_stored(fac, _laplacian_2d(8, 1.3)))
    with pytest.raises(RuntimeError, match="nothing factorized"):
        fac.solve(np.ones(64))
    A = _laplacian_2d(8)
    fac.factor(_stored(fac, A))
    assert fac.inertia == (64, 0)
    assert np.allclose(A @ fac.solve(np.ones(64)), 1.0, atol=1e-12)


def test_superlu_reports_unknown_inertia_where_diagonal_pivots_fail():
    """[[0, 1], [1, 0]] has a zero diagonal: symmetric-mode SuperLU cannot pivot on it, the
    threshold-pivoting fallback solves it without telling the inertia."""
    A = sp.csr_matrix(np.array([[0.0, 1.0], [1.0, 0.0]]))
    fac = SymmetricFactorization("indefinite", "superlu").factor(A)
    assert fac.inertia is None and fac.negative is None
    assert np.allclose(fac.solve(np.array([1.0, 2.0])), [2.0, 1.0])


def test_a_singular_matrix_is_reported():
    """SuperLU refuses an exactly singular matrix (a ConvergenceError); PARDISO perturbs the
    zero pivot and counts it (what the saddle-point solver's refinement rule reads)."""
    A = sp.csr_matrix(np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 2.0]]))
    for inertia in (False, True):
        with pytest.raises(FactorizationError) as err:
            SymmetricFactorization("indefinite", "superlu", inertia=inertia).factor(A)
        assert isinstance(err.value, ConvergenceError)
    with pytest.raises(NotPositiveDefinite):
        SymmetricFactorization("spd", "superlu").factor(A)
    if pardiso_available():
        fac = SymmetricFactorization("indefinite", "pardiso").factor(sp.triu(A, format="csr"))
        assert fac.perturbed_pivots >= 1
        fine = SymmetricFactorization("indefinite", "pardiso").factor(
            sp.triu(_laplacian_2d(4, 0.5), format="csr"))
        assert fine.perturbed_pivots == 0


def test_superlu_is_the_fallback_where_mkl_does_not_load(monkeypatch):
    monkeypatch.setattr(factor, "_mkl_pardiso", lambda: None)
    assert not pardiso_available()
    assert backend_for("auto") == backend_for("pardiso") == "superlu"
    fac = SymmetricFactorization("indefinite", "pardiso")
    assert fac.name == "superlu" and fac.storage == "full"
    A = _laplacian_2d(6, 1.0)
    fac.factor(A)
    assert fac.negative == int(np.sum(_laplacian_eigenvalues(6, 1.0) < 0))


def test_backend_rules():
    if pardiso_available():
        assert backend_for("auto") == "pardiso" and backend_for("pardiso", 10) == "pardiso"
        assert backend_for("auto", 10, pardiso_from=2000) == "superlu"
        assert backend_for("auto", 5000, pardiso_from=2000) == "pardiso"
    assert backend_for("superlu") == backend_for("amg") == "superlu"
    with pytest.raises(ValueError, match="kind"):
        SymmetricFactorization("cholesky")
    with pytest.raises(ValueError, match="backend"):
        SymmetricFactorization("spd", "mumps")


def test_full_form_and_product_of_the_upper_triangle():
    A = _laplacian_2d(5, 0.4) + sp.diags(np.full(22, 0.3), 3) + sp.diags(np.full(22, 0.3), -3)
    U = sp.triu(A, format="csr")
    assert abs(full_symmetric(U, "upper") - A).max() == 0.0
    assert full_symmetric(A, "full") is not None and abs(full_symmetric(A, "full") - A).max() == 0
    x = np.arange(25.0)
    assert np.allclose(symmetric_matvec(U, "upper")(x), A @ x, rtol=1e-14)
    X = np.column_stack([x, -2 * x])
    assert np.allclose(symmetric_matvec(U, "upper")(X), A @ X, rtol=1e-14)
