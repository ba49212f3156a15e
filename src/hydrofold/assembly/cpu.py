"""CPU contraction and scatter kernels (numba).

The element tangent K_e = sum_q B^T A B dV is contracted from the quadrature-point tangents A
and scattered straight into the CSR data array of the global matrix through a precomputed map,
using the symmetry of A and K_e (only local pairs r <= s are formed). Cells are processed in
colour classes (no two cells of a class share a node), so the classes run in parallel without
write conflicts.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _project_psd(M):
    """Clamp the negative eigenvalues of the symmetric matrix ``M`` (in place), after a cheap
    Cholesky test: most quadrature points are already positive definite."""
    n = M.shape[0]
    L = np.zeros((n, n))
    definite = True
    for j in range(n):
        d = M[j, j]
        for m in range(j):
            d -= L[j, m] * L[j, m]
        if d <= 0.0:
            definite = False
            break
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            v = M[i, j]
            for m in range(j):
                v -= L[i, m] * L[j, m]
            L[i, j] = v / L[j, j]
    if definite:
        return
    S = 0.5 * (M + M.T)
    w, V = np.linalg.eigh(S)
    for i in range(n):
        for j in range(n):
            v = 0.0
            for m in range(n):
                if w[m] > 0.0:
                    v += V[i, m] * w[m] * V[j, m]
            M[i, j] = v


@numba.njit(cache=True, inline="always")
def _cell_tangent(c, dNdX, dV, A, pair_upper, pair_lower, data, project, dim):
    """K_e of cell ``c`` scattered into ``data`` (``dim`` a compile-time constant at the
    call sites below, so that the short loops are unrolled)."""
    n_qp = dNdX.shape[1]
    npe = dNdX.shape[2]
    nde = npe * dim
    d2 = dim * dim
    Ke = np.zeros((nde, nde))
    G = np.empty((npe, dim, dim, dim))
    Aq = np.empty((d2, d2))
    for q in range(n_qp):
        w = dV[c, q]
        m = 0
        for row in range(d2):  # unpack the upper triangle (A is major-symmetric)
            for col in range(row, d2):
                Aq[row, col] = A[c, q, m]
                Aq[col, row] = A[c, q, m]
                m += 1
        if project:
            _project_psd(Aq)
        for b in range(npe):
            for i in range(dim):
                for J in range(dim):
                    for kk in range(dim):
                        s = 0.0
                        for L in range(dim):
                            s += Aq[i * dim + J, kk * dim + L] * dNdX[c, q, b, L]
                        G[b, i, J, kk] = s * w
        for a in range(npe):
            for i in range(dim):
                r = a * dim + i
                for b in range(a, npe):
                    k0 = i if b == a else 0
                    for kk in range(k0, dim):
                        s = 0.0
                        for J in range(dim):
                            s += dNdX[c, q, a, J] * G[b, i, J, kk]
                        Ke[r, b * dim + kk] += s
    p = 0
    for r in range(nde):
        for s2 in range(r, nde):
            v = Ke[r, s2]
            iu = pair_upper[c, p]
            if iu >= 0:
                data[iu] += v
            il = pair_lower[c, p]
            if il >= 0:
                data[il] += v
            p += 1


@numba.njit(cache=True, parallel=True)
def _tangent_into_2d(dNdX, dV, A, pair_upper, pair_lower, color_cells, color_ptr, data,
                     project):
    for k in range(color_ptr.size - 1):
        for ii in numba.prange(color_ptr[k], color_ptr[k + 1]):
            _cell_tangent(color_cells[ii], dNdX, dV, A, pair_upper, pair_lower, data,
                          project, 2)


@numba.njit(cache=True, parallel=True)
def _tangent_into_3d(dNdX, dV, A, pair_upper, pair_lower, color_cells, color_ptr, data,
                     project):
    for k in range(color_ptr.size - 1):
        for ii in numba.prange(color_ptr[k], color_ptr[k + 1]):
            _cell_tangent(color_cells[ii], dNdX, dV, A, pair_upper, pair_lower, data,
                          project, 3)


def tangent_into(dNdX, dV, A, pair_upper, pair_lower, color_cells, color_ptr, data,
                 project=False):
    """Add sum_q B^T A B dV of every cell to ``data``.

    dNdX (n_cells, n_qp, npe, dim); dV (n_cells, n_qp); A (n_cells, n_qp, n_sym): the upper
    triangle, row-major, of each d2W/dF2 as a dim^2 x dim^2 matrix;
    pair_upper/pair_lower (n_cells, n_pairs) int64 data positions of local pair (r <= s) and of
    its transpose (-1: skip); colours: cells color_cells[color_ptr[k]:color_ptr[k+1]].
    ``project``: use the projection of each A (as a dim^2 x dim^2 matrix) onto the positive
    semi-definite cone, so that the assembled matrix is PSD by construction.
    """
    kernel = _tangent_into_3d if dNdX.shape[3] == 3 else _tangent_into_2d
    kernel(dNdX, dV, A, pair_upper, pair_lower, color_cells, color_ptr, data, bool(project))


@numba.njit(cache=True, parallel=True)
def _residual_colored(dNdX, dV, P, cell_dofs, color_cells, color_ptr, out):
    n_cells, n_qp, npe, dim = dNdX.shape
    for k in range(color_ptr.size - 1):
        for ii in numba.prange(color_ptr[k], color_ptr[k + 1]):
            c = color_cells[ii]
            for q in range(n_qp):
                w = dV[c, q]
                for a in range(npe):
                    for i in range(dim):
                        s = 0.0
                        for J in range(dim):
                            s += P[c, q, i, J] * dNdX[c, q, a, J]
                        out[cell_dofs[c, a * dim + i]] += s * w


def residual_into(dNdX, dV, P, cell_dofs, out, color_cells=None, color_ptr=None):
    """Add sum_q P : grad N dV of every cell to the global vector ``out`` (n_dofs,); with a
    colouring (see :func:`greedy_coloring`) the colour classes run in parallel."""
    if color_cells is None:
        color_cells = np.arange(dNdX.shape[0])
        color_ptr = np.array([0, dNdX.shape[0]])
    _residual_colored(dNdX, dV, np.ascontiguousarray(P), cell_dofs, color_cells, color_ptr,
                      out)


@numba.njit(cache=True, parallel=True)
def tangent_stress(dF, A, out):
    """dP = A : dF at every quadrature point from the packed tangent ``A``
    (n_cells, n_qp, n_sym); dF and out (n_cells, n_qp, dim, dim)."""
    n_cells, n_qp, dim, _ = dF.shape
    d2 = dim * dim
    for c in numba.prange(n_cells):
        for q in range(n_qp):
            m = 0
            for i in range(dim):
                for J in range(dim):
                    out[c, q, i, J] = 0.0
            for row in range(d2):
                for col in range(row, d2):
                    a = A[c, q, m]
                    out[c, q, row // dim, row % dim] += a * dF[c, q, col // dim, col % dim]
                    if col != row:
                        out[c, q, col // dim, col % dim] += a * dF[c, q, row // dim, row % dim]
                    m += 1


@numba.njit(cache=True, parallel=True)
def deformation_gradient(u, cells, dNdX, out):
    """F = I + sum_a u_a (x) dN_a/dX into ``out`` (n_cells, n_qp, dim, dim); u (n_nodes, dim)."""
    n_cells, n_qp, npe, dim = dNdX.shape
    for c in numba.prange(n_cells):
        for q in range(n_qp):
            for i in range(dim):
                for J in range(dim):
                    s = 1.0 if i == J else 0.0
                    for a in range(npe):
                        s += u[cells[c, a], i] * dNdX[c, q, a, J]
                    out[c, q, i, J] = s


def greedy_coloring(cells: np.ndarray, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Colour cells so that no two cells of a colour share a node.

    Returns ``(order, ptr)``: cell indices sorted by colour and colour offsets."""
    return _greedy_coloring(np.ascontiguousarray(cells, dtype=np.int64), n_nodes)


@numba.njit(cache=True)
def _greedy_coloring(cells, n_nodes):
    n_cells, npe = cells.shape
    color = -np.ones(n_cells, dtype=np.int64)
    # node -> cells adjacency (CSR)
    counts = np.zeros(n_nodes + 1, dtype=np.int64)
    for c in range(n_cells):
        for a in range(npe):
            counts[cells[c, a] + 1] += 1
    for i in range(n_nodes):
        counts[i + 1] += counts[i]
    fill = counts[:-1].copy()
    adj = np.empty(counts[-1], dtype=np.int64)
    for c in range(n_cells):
        for a in range(npe):
            n = cells[c, a]
            adj[fill[n]] = c
            fill[n] += 1
    used = np.full(256, -1, dtype=np.int64)
    n_colors = 0
    for c in range(n_cells):
        for a in range(npe):
            n = cells[c, a]
            for j in range(counts[n], counts[n + 1]):
                o = adj[j]
                if color[o] >= 0:
                    used[color[o]] = c
        k = 0
        while used[k] == c:
            k += 1
        color[c] = k
        if k + 1 > n_colors:
            n_colors = k + 1
    order = np.argsort(color, kind="mergesort")
    ptr = np.zeros(n_colors + 1, dtype=np.int64)
    for c in range(n_cells):
        ptr[color[c] + 1] += 1
    for k in range(n_colors):
        ptr[k + 1] += ptr[k]
    return order, ptr
