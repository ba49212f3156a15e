"""Sparsity pattern and scatter map, computed once per mesh and constraint set."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class SparsePattern:
    """CSR pattern of the free-free block with the map from element pairs to data positions.

    Attributes
    ----------
    indptr, indices : CSR structure ``(n_free + 1,)``, ``(nnz,)``.
    pos_a, pos_b : ``(n_cells, n_pairs)`` data positions (int32 where they fit) of local dof
        pair (r <= s) and of its transpose (-1 where skipped: a constrained dof, the transpose
        of a diagonal pair); in upper storage ``pos_b`` is empty ``(n_cells, 0)``: every pair
        lands once, in the upper triangle.
    storage : "upper" (upper triangle, for symmetric solvers) or "full".
    """

    indptr: np.ndarray
    indices: np.ndarray
    pos_a: np.ndarray
    pos_b: np.ndarray
    n_free: int
    storage: str

    @property
    def nnz(self) -> int:
        return int(self.indices.size)

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_free, self.n_free))


def local_pairs(nde: int) -> tuple[np.ndarray, np.ndarray]:
    """Local (r, s) pairs with r <= s in row-major order (matches the numba kernel)."""
    r, s = np.triu_indices(nde)
    return r, s


def build_pattern(cell_dofs: np.ndarray, free_index: np.ndarray, n_free: int,
                  storage: str = "upper") -> SparsePattern:
    """Pattern of the matrix over free dofs; ``free_index[dof]`` is the free number or -1."""
    if storage not in ("upper", "full"):
        raise ValueError(f"storage must be 'upper' or 'full', got {storage!r}")
    n_cells, nde = cell_dofs.shape
    r, s = local_pairs(nde)
    gr = free_index[cell_dofs[:, r]]  # (n_cells, n_pairs)
    gs = free_index[cell_dofs[:, s]]
    valid = (gr >= 0) & (gs >= 0)
    n = np.int64(n_free)
    if storage == "upper":
        row = np.minimum(gr, gs)
        col = np.maximum(gr, gs)
        keys_a = np.where(valid, row * n + col, -1)
        keys = keys_a[valid]
        keys_b = None
    else:
        keys_a = np.where(valid, gr * n + gs, -1)
        offdiag = valid & (r != s)[None, :]
        keys_b = np.where(offdiag, gs * n + gr, -1)
        keys = np.concatenate([keys_a[valid], keys_b[offdiag]])
    uniq = np.unique(keys)
    rows = uniq // n
    cols = uniq % n
    indptr = np.zeros(n_free + 1, dtype=np.int64)
    np.add.at(indptr, rows + 1, 1)
    indptr = np.cumsum(indptr)
    # int32 positions when they fit: the tangent kernel streams these maps at every assembly
    index = np.int32 if uniq.size < np.iinfo(np.int32).max else np.int64
    pos_a = np.where(keys_a >= 0, np.searchsorted(uniq, keys_a), -1).astype(index)
    if keys_b is None:  # upper storage: no transposed entries (an empty map, never read)
        pos_b = np.empty((n_cells, 0), dtype=index)
    else:
        pos_b = np.where(keys_b >= 0, np.searchsorted(uniq, keys_b), -1).astype(index)
    return SparsePattern(indptr, cols.astype(np.int32), np.ascontiguousarray(pos_a),
                         np.ascontiguousarray(pos_b), int(n_free), storage)
