"""Stability analysis (``solvers/stability.py``): shift-invert Lanczos eigenvalues and the
inertia of the exact tangent against dense ``numpy.linalg.eigvalsh``."""

import numpy as np
import pytest
import scipy.sparse as sp

from hydrofold.materials import NeoHookean, PNIPAMGel
from hydrofold.mesh import rectangle
from hydrofold.model import Clamp, LoadState, Model
from hydrofold.solvers import NewtonOptions, pardiso_available, solve_static
from hydrofold.solvers.potential import build_potential
from hydrofold.solvers.driver import DIRECT_SOLVERS, EquilibriumSolver
from hydrofold.solvers.stability import IndefiniteFactorization, analyse


def _nearest_zero(w, k):
    return np.sort(w[np.argsort(np.abs(w))[:k]])


def _random_indefinite(n=60, negative=3, seed=0):
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    w = np.concatenate([-rng.uniform(0.5, 2.0, negative), rng.uniform(0.01, 3.0, n - negative)])
    return sp.csr_matrix((Q * w) @ Q.T), np.sort(w)


@pytest.mark.parametrize("name", ["superlu", "pardiso"])
def test_inertia_and_solves_of_an_indefinite_matrix(name):
    if name == "pardiso" and not pardiso_available():
        pytest.skip("pypardiso not available")
    A, w = _random_indefinite()
    fac = IndefiniteFactorization(A.shape[0], name)
    fac.factor(A if fac.storage == "full" else sp.triu(A, format="csr"))
    assert fac.negative == 3
    b = np.arange(A.shape[0], dtype=float)
    assert np.allclose(A @ fac.solve(b), b, atol=1e-9)
    two = fac.solve(np.column_stack([b, -2.0 * b]))
    assert np.allclose(A @ two, np.column_stack([b, -2.0 * b]), atol=1e-9)


def test_lanczos_eigenvalues_of_an_indefinite_matrix():
    A, w = _random_indefinite()
    st = analyse(A, "full", k=5)
    assert st.eigenvalues == pytest.approx(_nearest_zero(w, 5), rel=1e-8)
    assert st.negative == 3 and not st.stable


def _prestressed_block():
    """A plane-strain gel block on a passive layer, clamped at one end and cooled: a
    prestressed state whose exact tangent is not the linear one."""
    mesh = rectangle(4.0, 1.0, 8, 2, "quad9")
    mesh = mesh.with_cell_region("gel", lambda c: c[:, 1] > 0.5)
    mesh = mesh.with_cell_region("passive", lambda c: c[:, 1] < 0.5)
    model = Model(mesh, {"gel": PNIPAMGel.pnipam(), "passive": NeoHookean(0.05, 0.3)},
                  [Clamp("left")])
    return model


@pytest.mark.parametrize("storage", ["full", "upper"])
def test_stability_of_a_prestressed_state_matches_dense_eigenvalues(storage):
    model = _prestressed_block()
    pot = build_potential(model)
    u, res = solve_static(pot, 296.0, newton_options=NewtonOptions(rtol=1e-10))
    assert res.converged
    load = LoadState(296.0, 1.0)
    _, K = pot.gradient_and_tangent(u.ravel(), load, False, storage)
    full = K.toarray() if storage == "full" else (K + sp.triu(K, 1).T).toarray()
    assert np.allclose(full, full.T)
    w = np.linalg.eigvalsh(full)
    st = analyse(K, storage, k=4)
    assert pot.n_free > 50  # the Lanczos path, not the dense fallback
    assert st.eigenvalues == pytest.approx(_nearest_zero(w, 4), rel=1e-7)
    assert st.stable and st.negative == 0 and w[0] > 0
    # the same state under a compressive shift is unstable with the right count
    shift = 0.5 * (w[1] + w[2])
    shifted = sp.csr_matrix(K - shift * sp.identity(K.shape[0], format="csr"))
    st2 = analyse(shifted, storage, k=3)
    assert st2.negative == 2 and not st2.stable
    assert st2.eigenvalues == pytest.approx(_nearest_zero(w - shift, 3), rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("name", ["superlu", "pardiso"])
def test_solver_stability_from_its_cholesky_matches_the_indefinite_analysis(name):
    """EquilibriumSolver.stability takes a positive definite tangent's eigenvalues from the
    linear solver's own Cholesky factorization (one factorization, no indefinite one): the
    same eigenvalues as analyse() and the dense ones; an indefinite tangent still gets its
    inertia from analyse()."""
    if name == "pardiso" and not pardiso_available():
        pytest.skip("MKL PARDISO not available")
    model = _prestressed_block()
    pot = build_potential(model)
    u, res = solve_static(pot, 296.0, newton_options=NewtonOptions(rtol=1e-10))
    assert res.converged
    solver = EquilibriumSolver(pot, linear_solver=name)
    assert isinstance(solver.linear, DIRECT_SOLVERS)
    storage = solver.linear.storage
    _, K = pot.gradient_and_tangent(u.ravel(), LoadState(296.0, 1.0), False, storage)
    full = K.toarray() if storage == "full" else (K + sp.triu(K, 1).T).toarray()
    w = np.linalg.eigvalsh(full)
    before = solver.linear.stats.factorizations
    st = solver.stability(None, 296.0, None, K=K, storage=storage)
    assert solver.linear.stats.factorizations == before + 1  # the Cholesky, nothing else
    assert st.stable and st.negative == 0
    assert st.eigenvalues == pytest.approx(np.sort(w)[:4], rel=1e-8)
    assert st.eigenvalues == pytest.approx(analyse(K, storage, k=4).eigenvalues, rel=1e-8)
    shift = 0.5 * (w[1] + w[2])
    shifted = sp.csr_matrix(K - shift * sp.identity(K.shape[0], format="csr"))
    st2 = solver.stability(None, 296.0, None, K=shifted, storage=storage)
    assert st2.negative == 2 and not st2.stable
    assert st2.eigenvalues == pytest.approx(_nearest_zero(w - shift, 4), rel=1e-7, abs=1e-12)
