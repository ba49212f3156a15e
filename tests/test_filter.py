"""The density filter of a per-cell design field: the sparse KD-tree filter against the dense
definition it replaced, its transpose (the adjoint's chain) against a dense transpose and
finite differences, and storage that grows with the cells, not their square."""

import numpy as np
import pytest
import scipy.sparse as sp

from hydrofold._jax import jax, jnp
from hydrofold.design import CellField, density_filter
from hydrofold.design.variables import cone_filter
from hydrofold.mesh.generators import box, grid


def dense_filter(centres, radius):
    """The definition the design problems used before (an n x n array)."""
    d = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=2)
    W = np.maximum(0.0, radius - d)
    return W / W.sum(axis=1, keepdims=True)


MESHES = {
    "3D hex box": lambda: box(3.0, 2.0, 1.0, 6, 4, 3),
    "2D graded quads": lambda: grid([[0.0, 1.0, 4.0], [0.0, 0.3, 1.0]], [[3, 5], [2, 3]],
                                    "quad9"),
}


@pytest.mark.parametrize("name", list(MESHES))
@pytest.mark.parametrize("radius", [0.5, 1.0, 1.7])
def test_sparse_filter_equals_the_dense_definition(name, radius):
    mesh = MESHES[name]()
    cells = np.arange(0, mesh.n_cells, 2) if name.startswith("3D") else np.arange(mesh.n_cells)
    W = density_filter(mesh, cells, radius)
    assert sp.issparse(W) and W.shape == (cells.size, cells.size)
    ref = dense_filter(mesh.cell_centroids()[cells], radius)
    assert np.max(np.abs(W.toarray() - ref)) <= 1e-14
    # only the pairs the cone weighs are stored (a grid spacing of 0.5 at r = 0.5 weighs 0)
    assert W.nnz == np.count_nonzero(ref)


def test_pairs_at_the_radius_and_coincident_centroids():
    rng = np.random.default_rng(3)
    pts = np.round(rng.uniform(0.0, 2.0, (300, 3)), 1)  # many distances equal to 0.5 or 0
    W = cone_filter(pts, 0.5)
    assert np.max(np.abs(W.toarray() - dense_filter(pts, 0.5))) <= 1e-14
    assert np.allclose(np.asarray(W.sum(axis=1)).ravel(), 1.0, rtol=0, atol=1e-15)


def test_no_filter_is_the_identity():
    mesh = box(1.0, 1.0, 1.0, 2, 2, 2)
    W = density_filter(mesh, np.arange(mesh.n_cells), 0.0)
    assert sp.issparse(W) and (W != sp.identity(mesh.n_cells)).nnz == 0


def test_the_transpose_product_is_the_adjoint_of_the_filter():
    """The gradient chain the design problem uses (JAX at the filtered densities, then
    ``W.T @ g``) against the dense transpose and against central differences."""
    mesh = box(2.0, 2.0, 1.0, 5, 5, 3)
    cells = np.arange(mesh.n_cells)
    W = density_filter(mesh, cells, 0.9)
    ref = dense_filter(mesh.cell_centroids()[cells], 0.9)
    rng = np.random.default_rng(0)
    g = rng.standard_normal(cells.size)
    assert np.max(np.abs(W.T @ g - ref.T @ g)) <= 1e-14
    v = CellField("rho", "all", 0.05, 3.0, "simp", 3.0, filter_radius=0.9)
    c = rng.standard_normal(cells.size)

    def objective(rho):
        return float(c @ np.asarray(v.interpolate(jnp.asarray(W @ rho))))

    rho = rng.uniform(0.2, 0.8, cells.size)
    _, vjp = jax.vjp(v.interpolate, jnp.asarray(W @ rho))
    grad = W.T @ np.asarray(vjp(jnp.asarray(c))[0])
    for k in range(5):
        d = rng.standard_normal(cells.size)
        h = 1e-5
        fd = (objective(rho + h * d) - objective(rho - h * d)) / (2 * h)
        assert grad @ d == pytest.approx(fd, rel=1e-8, abs=1e-10)


def test_storage_grows_with_the_cells():
    """Twice the cells, twice the entries: a bounded number of neighbours a row."""
    def centres(nx):
        x, y, z = np.meshgrid(np.arange(nx) + 0.5, np.arange(10) + 0.5, np.arange(4) + 0.5,
                              indexing="ij")
        return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    small, large = cone_filter(centres(40), 2.0), cone_filter(centres(80), 2.0)
    assert large.shape[0] == 2 * small.shape[0]
    assert large.nnz / large.shape[0] <= 27 and 1.9 < large.nnz / small.nnz < 2.1
