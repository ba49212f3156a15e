"""CPU contraction and scatter kernels (numba).

The element tangent K_e = sum_q B^T A B dV and the residual sum_q P : grad N dV are
contracted from the quadrature-point stresses and tangents and scattered straight into the CSR
data array of the global matrix through a precomputed map, using the symmetry of A and K_e
(only local pairs r <= s are formed). Cells are processed in colour classes (no two cells of a
class share a node), each class in blocks of cells with the cell index innermost
(:func:`cell_blocks`), the blocks of a class split over threads without write conflicts. The
quadrature-point tangents come either packed from JAX (any energy W(F)) or are formed in the
kernel from F and the derivatives of an isotropic energy in its invariants (the chain rule).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

# numba's cache checks the file that defines a kernel only: after an edit of psd.py, touch this
# file too, or the kernels below keep the old code inlined
from .psd import project_isotropic_3d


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
def _embedded(F, c, q, dim, F3):
    """The 3x3 deformation gradient at (c, q) into ``F3`` (plane strain: F33 = 1)."""
    for i in range(3):
        for K in range(3):
            F3[i, K] = 1.0 if i == K else 0.0
    for i in range(dim):
        for K in range(dim):
            F3[i, K] = F[c, q, i, K]


@numba.njit(cache=True, inline="always")
def _invariant_gradients(F3, dI, with_I2, b):
    """dI1/dF = 2F, dJ/dF = cof F and (``with_I2``) dI2/dF = 2 (I1 F - F F^T F) into ``dI``
    (3, 3, 3), ``b`` (3, 3) a scratch; returns I1."""
    I1 = 0.0
    for i in range(3):
        for K in range(3):
            I1 += F3[i, K] * F3[i, K]
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for K in range(3):
            K1, K2 = (K + 1) % 3, (K + 2) % 3
            dI[0, i, K] = 2.0 * F3[i, K]
            dI[2, i, K] = F3[i1, K1] * F3[i2, K2] - F3[i1, K2] * F3[i2, K1]
    if with_I2:
        for i in range(3):
            for j in range(3):  # b = F F^T into the scratch
                b[i, j] = F3[i, 0] * F3[j, 0] + F3[i, 1] * F3[j, 1] + F3[i, 2] * F3[j, 2]
        for i in range(3):
            for K in range(3):
                bF = b[i, 0] * F3[0, K] + b[i, 1] * F3[1, K] + b[i, 2] * F3[2, K]
                dI[1, i, K] = 2.0 * (I1 * F3[i, K] - bF)
    else:
        for i in range(3):
            for K in range(3):
                dI[1, i, K] = 0.0
    return I1


@numba.njit(cache=True, inline="always")
def _isotropic_stress(F3, Dq, dI, b, P, c, q, dim):
    """P = w_1 dI1/dF + w_2 dI2/dF + w_J dJ/dF (the in-plane block) into P[c, q]; ``b``
    (3, 3) a scratch."""
    _invariant_gradients(F3, dI, Dq[1] != 0.0, b)
    for i in range(dim):
        for K in range(dim):
            P[c, q, i, K] = Dq[0] * dI[0, i, K] + Dq[1] * dI[1, i, K] + Dq[2] * dI[2, i, K]


@numba.njit(cache=True, inline="always")
def _isotropic_tangent(F3, Dq, dI, V, out, ln, w, dim):
    """w A into out[:, :, ln], A = d2W/dF2 (the in-plane block, dim^2 x dim^2) of
    W = w(I1, I2, J), by the chain rule through the invariants:

        A = sum_m w_m d2I_m/dF2 + sum_mn w_mn dI_m/dF (x) dI_n/dF,
        d2I1 = 2 d_ij d_KL,
        d2I2 = 4 F_iK F_jL + 2 I1 d_ij d_KL - 2 (d_ij C_KL + F_iL F_jK + b_ij d_KL),
        d2J = e_ijm e_KLN F_mN.

    ``Dq`` holds (w_1, w_2, w_J, w_11, w_12, w_1J, w_22, w_2J, w_JJ); the I2 terms are skipped
    where every derivative in I2 is zero (energies without I2)."""
    w1, w2, wJ = Dq[0], Dq[1], Dq[2]
    # the symmetric 3x3 Hessian of w in (I1, I2, J)
    H00, H01, H02, H11, H12, H22 = Dq[3], Dq[4], Dq[5], Dq[6], Dq[7], Dq[8]
    with_I2 = w2 != 0.0 or H01 != 0.0 or H11 != 0.0 or H12 != 0.0
    I1 = _invariant_gradients(F3, dI, with_I2, V[0])  # V is set below
    for i in range(dim):
        for K in range(dim):
            g0, g1, g2 = dI[0, i, K], dI[1, i, K], dI[2, i, K]
            V[0, i, K] = H00 * g0 + H01 * g1 + H02 * g2
            V[1, i, K] = H01 * g0 + H11 * g1 + H12 * g2
            V[2, i, K] = H02 * g0 + H12 * g1 + H22 * g2
    d2 = dim * dim
    # the upper triangle: rank-one terms and d2I1
    for r in range(d2):
        i, K = r // dim, r % dim
        g0, g1, g2 = dI[0, i, K], dI[1, i, K], dI[2, i, K]
        for s in range(r, d2):
            j, L = s // dim, s % dim
            out[r, s, ln] = g0 * V[0, j, L] + g1 * V[1, j, L] + g2 * V[2, j, L]
        out[r, r, ln] += 2.0 * w1
    # d2J: e_ijm e_KLN F_mN, nonzero for i != j and K != L (upper triangle: i < j)
    for i in range(dim):
        for j in range(i + 1, dim):
            m = 3 - i - j
            sij = 1.0 if j - i == 1 else -1.0  # e_ijm for i < j
            for K in range(dim):
                for L in range(dim):
                    if K != L:
                        sKL = 1.0 if (L - K) % 3 == 1 else -1.0
                        out[i * dim + K, j * dim + L, ln] += wJ * sij * sKL * F3[m, 3 - K - L]
    if with_I2 and w2 != 0.0:  # d2I2
        for r in range(d2):
            i, K = r // dim, r % dim
            for s in range(r, d2):
                j, L = s // dim, s % dim
                t = 4.0 * F3[i, K] * F3[j, L] - 2.0 * F3[i, L] * F3[j, K]
                if i == j:
                    t -= 2.0 * (F3[0, K] * F3[0, L] + F3[1, K] * F3[1, L] + F3[2, K] * F3[2, L])
                if K == L:
                    t -= 2.0 * (F3[i, 0] * F3[j, 0] + F3[i, 1] * F3[j, 1] + F3[i, 2] * F3[j, 2])
                    if i == j:
                        t += 2.0 * I1
                out[r, s, ln] += w2 * t
    for r in range(d2):
        out[r, r, ln] *= w
        for s in range(r + 1, d2):
            v = out[r, s, ln] * w
            out[r, s, ln] = v
            out[s, r, ln] = v


#: Floating-point licence of the contraction kernels: fused multiply-adds and reordered sums
#: (results change in the last bits only; no assumption about NaN or infinity).
FAST = {"contract", "reassoc"}

#: Cells per block in the tangent kernel: every operation of the contraction runs over the
#: cells of a block at once, the cell index innermost (independent work in flight, loops long
#: enough for LLVM to vectorise, loop overhead shared). A block holds up to this many cells,
#: fewer for large elements so that its element matrices stay within about 1 MiB (the L2
#: cache; :func:`block_size`), rounded up to a multiple of 8 so that the lane loops have no
#: remainder for the vector units. Measured against blocks of 8: hex8 (64 cells) 1.4x, hex27
#: 1.3x, quad9 (64) 1.3x faster; against cell by cell, hex8 2x. hex27 in blocks of 24 instead
#: of 19: 1.33x on the box example's tangent (benchmarks/README.md, "box").
MAX_BLOCK = 64


def block_size(n_dofs_per_cell: int) -> int:
    """Cells per block for elements with ``n_dofs_per_cell`` unknowns (8 to 64)."""
    return int(min(MAX_BLOCK, -(-max(8, 131072 // n_dofs_per_cell**2) // 8) * 8))


class CellBlocks(NamedTuple):
    """Cells of one colour grouped into blocks (built by :func:`cell_blocks`).

    cells (n_blocks, n_lanes): cell indices, -1 in the padding of a colour's last block;
    sources (n_blocks, n_lanes): the cell each lane reads its data from (the padding reads the
    block's first cell; it has zero weight and is never scattered);
    block_ptr (n_colours + 1,): blocks of colour k are block_ptr[k]:block_ptr[k + 1];
    dNdX (n_blocks, n_qp, npe, dim, n_lanes) and dV (n_blocks, n_qp, n_lanes): the geometry
    with the cell last (zero weight in padding lanes)."""

    cells: np.ndarray
    sources: np.ndarray
    block_ptr: np.ndarray
    dNdX: np.ndarray
    dV: np.ndarray


def cell_blocks(dNdX: np.ndarray, dV: np.ndarray, color_order: np.ndarray,
                color_ptr: np.ndarray, n_lanes: int | None = None) -> CellBlocks:
    """Blocks of ``n_lanes`` cells of equal colour (no two share a node; default
    :func:`block_size`) with their geometry rearranged cell-last."""
    if n_lanes is None:
        n_lanes = block_size(dNdX.shape[2] * dNdX.shape[3])
    rows, ptr = [], [0]
    for k in range(color_ptr.size - 1):
        cc = color_order[color_ptr[k]:color_ptr[k + 1]]
        cc = np.concatenate([cc, -np.ones((-cc.size) % n_lanes, dtype=cc.dtype)])
        rows.append(cc.reshape(-1, n_lanes))
        ptr.append(ptr[-1] + rows[-1].shape[0])
    cells = np.concatenate(rows).astype(np.int64)
    sources = np.ascontiguousarray(np.where(cells < 0, cells[:, :1], cells))
    dN = np.ascontiguousarray(np.moveaxis(dNdX[sources], 1, 4))
    w = np.ascontiguousarray(np.moveaxis(dV[sources], 1, 2)) * (cells >= 0)[:, None, :]
    return CellBlocks(cells, sources, np.asarray(ptr, dtype=np.int64), dN,
                      np.ascontiguousarray(w))


@numba.njit(cache=True, fastmath=FAST)
def _isotropic_gradients_lanes(blk, q, sources, F, D, dim, Fl, Dl, dIl, Vl, bl):
    """F, the invariant derivatives and the invariants' gradients (2F, cof F,
    2 (I1 F - F F^T F)) of the cells of block ``blk`` at quadrature point ``q`` into the lane
    arrays Fl, Dl, dIl (I1 into bl[0, 0] where needed); returns whether any cell's energy
    depends on I2."""
    nl = Fl.shape[2]
    for ln in range(nl):
        c = sources[blk, ln]
        for i in range(3):
            for K in range(3):
                Fl[i, K, ln] = 1.0 if i == K else 0.0
        for i in range(dim):
            for K in range(dim):
                Fl[i, K, ln] = F[c, q, i, K]
        for m in range(9):
            Dl[m, ln] = D[c, q, m]
    with_I2 = False
    for ln in range(nl):
        if Dl[1, ln] != 0.0 or Dl[4, ln] != 0.0 or Dl[6, ln] != 0.0 or Dl[7, ln] != 0.0:
            with_I2 = True
    # the invariants' gradients: 2F, cof F, 2 (I1 F - F F^T F)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for K in range(3):
            K1, K2 = (K + 1) % 3, (K + 2) % 3
            for ln in range(nl):
                dIl[0, i, K, ln] = 2.0 * Fl[i, K, ln]
                dIl[2, i, K, ln] = (Fl[i1, K1, ln] * Fl[i2, K2, ln]
                                    - Fl[i1, K2, ln] * Fl[i2, K1, ln])
                dIl[1, i, K, ln] = 0.0
    if with_I2:
        for i in range(3):
            for j in range(3):
                for ln in range(nl):
                    bl[i, j, ln] = (Fl[i, 0, ln] * Fl[j, 0, ln] + Fl[i, 1, ln] * Fl[j, 1, ln]
                                    + Fl[i, 2, ln] * Fl[j, 2, ln])
        for ln in range(nl):
            Vl[0, 0, 0, ln] = 0.0  # I1 into a scratch entry
            for i in range(3):
                for K in range(3):
                    Vl[0, 0, 0, ln] += Fl[i, K, ln] * Fl[i, K, ln]
        for i in range(3):
            for K in range(3):
                for ln in range(nl):
                    bF = (bl[i, 0, ln] * Fl[0, K, ln] + bl[i, 1, ln] * Fl[1, K, ln]
                          + bl[i, 2, ln] * Fl[2, K, ln])
                    dIl[1, i, K, ln] = 2.0 * (Vl[0, 0, 0, ln] * Fl[i, K, ln] - bF)
        for ln in range(nl):
            bl[0, 0, ln] = Vl[0, 0, 0, ln]  # keep I1 (b is no longer needed)
    return with_I2


@numba.njit(cache=True, fastmath=FAST)
def _isotropic_tangent_lanes(blk, q, dV, dim, Fl, Dl, dIl, Vl, bl, Al, with_I2):
    """:func:`_isotropic_tangent` for the cells of block ``blk`` at quadrature point ``q``
    from the lane arrays of :func:`_isotropic_gradients_lanes`, every operation over the
    cells at once: w A into Al (dim^2, dim^2, n_lanes)."""
    nl = Al.shape[2]
    for i in range(dim):
        for K in range(dim):
            for ln in range(nl):
                g0, g1, g2 = dIl[0, i, K, ln], dIl[1, i, K, ln], dIl[2, i, K, ln]
                Vl[0, i, K, ln] = Dl[3, ln] * g0 + Dl[4, ln] * g1 + Dl[5, ln] * g2
                Vl[1, i, K, ln] = Dl[4, ln] * g0 + Dl[6, ln] * g1 + Dl[7, ln] * g2
                Vl[2, i, K, ln] = Dl[5, ln] * g0 + Dl[7, ln] * g1 + Dl[8, ln] * g2
    d2 = dim * dim
    for r in range(d2):
        i, K = r // dim, r % dim
        for s in range(r, d2):
            j, L = s // dim, s % dim
            for ln in range(nl):
                Al[r, s, ln] = (dIl[0, i, K, ln] * Vl[0, j, L, ln]
                                + dIl[1, i, K, ln] * Vl[1, j, L, ln]
                                + dIl[2, i, K, ln] * Vl[2, j, L, ln])
        for ln in range(nl):
            Al[r, r, ln] += 2.0 * Dl[0, ln]
    for i in range(dim):
        for j in range(i + 1, dim):
            m = 3 - i - j
            sij = 1.0 if j - i == 1 else -1.0
            for K in range(dim):
                for L in range(dim):
                    if K != L:
                        sign = sij * (1.0 if (L - K) % 3 == 1 else -1.0)
                        N = 3 - K - L
                        for ln in range(nl):
                            Al[i * dim + K, j * dim + L, ln] += sign * Dl[2, ln] * Fl[m, N, ln]
    if with_I2:
        for r in range(d2):
            i, K = r // dim, r % dim
            for s in range(r, d2):
                j, L = s // dim, s % dim
                for ln in range(nl):
                    t = 4.0 * Fl[i, K, ln] * Fl[j, L, ln] - 2.0 * Fl[i, L, ln] * Fl[j, K, ln]
                    if i == j:
                        t -= 2.0 * (Fl[0, K, ln] * Fl[0, L, ln] + Fl[1, K, ln] * Fl[1, L, ln]
                                    + Fl[2, K, ln] * Fl[2, L, ln])
                    if K == L:
                        t -= 2.0 * (Fl[i, 0, ln] * Fl[j, 0, ln] + Fl[i, 1, ln] * Fl[j, 1, ln]
                                    + Fl[i, 2, ln] * Fl[j, 2, ln])
                        if i == j:
                            t += 2.0 * bl[0, 0, ln]
                    Al[r, s, ln] += Dl[1, ln] * t
    for r in range(d2):
        for ln in range(nl):
            Al[r, r, ln] *= dV[blk, q, ln]
        for s in range(r + 1, d2):
            for ln in range(nl):
                v = Al[r, s, ln] * dV[blk, q, ln]
                Al[r, s, ln] = v
                Al[s, r, ln] = v


@numba.njit(cache=True, fastmath=FAST)
def _stress_lanes_isotropic(dim, Dl, dIl, Pl):
    """P = w_1 dI1/dF + w_2 dI2/dF + w_J dJ/dF of the lanes into Pl (dim, dim, n_lanes)."""
    nl = Pl.shape[2]
    for i in range(dim):
        for K in range(dim):
            for ln in range(nl):
                Pl[i, K, ln] = (Dl[0, ln] * dIl[0, i, K, ln] + Dl[1, ln] * dIl[1, i, K, ln]
                                + Dl[2, ln] * dIl[2, i, K, ln])


@numba.njit(cache=True, fastmath=FAST)
def _gather_packed(blk, q, sources, dV, A, P, dim, project, Pl, Al):
    """P and (unless ``project``) w A of the cells of block ``blk`` at quadrature point ``q``
    from the arrays of the general path into the lane arrays."""
    nl = Pl.shape[2]
    d2 = dim * dim
    for ln in range(nl):
        c = sources[blk, ln]
        for i in range(dim):
            for K in range(dim):
                Pl[i, K, ln] = P[c, q, i, K]
    if project:
        return
    m = 0
    for row in range(d2):  # unpack the upper triangle (A is major-symmetric)
        for col in range(row, d2):
            for ln in range(nl):
                v = A[sources[blk, ln], q, m] * dV[blk, q, ln]
                Al[row, col, ln] = v
                Al[col, row, ln] = v
            m += 1


@numba.njit(cache=True)
def _projected_lanes(blk, q, sources, dV, A, F, D, dim, isotropic, Al, Aq, F3, dI, V, M):
    """w times the positive semi-definite projection of each cell's A into Al, cell by cell
    (A from F and D for an isotropic energy, else unpacked from the packed A). An isotropic
    energy without I2 in 3D is projected in closed form (:mod:`.psd`: on the box example
    80 % of the quadrature points are indefinite, and a 9 x 9 eigen-decomposition each made
    the projected assembly 2.5x the exact one); ``M`` (5, 3, 3) its scratch."""
    nl = Al.shape[2]
    d2 = dim * dim
    for ln in range(nl):
        c = sources[blk, ln]
        if isotropic:
            _embedded(F, c, q, dim, F3)
            if dim == 3 and project_isotropic_3d(F3, D[c, q], Al, ln, dV[blk, q, ln], M):
                continue
            _isotropic_tangent(F3, D[c, q], dI, V, Aq, 0, 1.0, dim)
        else:
            m = 0
            for row in range(d2):
                for col in range(row, d2):
                    Aq[row, col, 0] = A[c, q, m]
                    Aq[col, row, 0] = A[c, q, m]
                    m += 1
        _project_psd(Aq[:, :, 0])
        w = dV[blk, q, ln]
        for row in range(d2):
            for col in range(d2):
                Al[row, col, ln] = Aq[row, col, 0] * w


@numba.njit(cache=True, inline="always", fastmath=FAST)
def _contract_lanes(blk, q, dN, dV, dim, Pl, Al, G, Ke, Rl):
    """Add the quadrature point's share of the residual (sum P grad N dV) and of K_e (upper
    triangle) of the cells of block ``blk`` to Rl and Ke:
    G[b, i, J, k] = sum_L A[iJ, kL] dN_b,L;  K_e[(a, i), (b, k)] += sum_J dN_a,J G[b, i, J, k]."""
    npe = dN.shape[2]
    nl = dV.shape[2]
    for a in range(npe):
        for i in range(dim):
            for ln in range(nl):
                v = 0.0
                for J in range(dim):
                    v += Pl[i, J, ln] * dN[blk, q, a, J, ln]
                Rl[a * dim + i, ln] += v * dV[blk, q, ln]
    for b in range(npe):
        for i in range(dim):
            for J in range(dim):
                for k in range(dim):
                    for ln in range(nl):
                        v = 0.0
                        for L in range(dim):
                            v += Al[i * dim + J, k * dim + L, ln] * dN[blk, q, b, L, ln]
                        G[b, i, J, k, ln] = v
    for a in range(npe):
        for i in range(dim):
            r = a * dim + i
            for b in range(a, npe):
                for k in range(i if b == a else 0, dim):
                    for ln in range(nl):
                        v = 0.0
                        for J in range(dim):
                            v += dN[blk, q, a, J, ln] * G[b, i, J, k, ln]
                        Ke[r, b * dim + k, ln] += v


@numba.njit(cache=True, fastmath=FAST)
def _contract_lanes_2d(blk, q, dN, dV, Pl, Al, G, Ke, Rl):
    _contract_lanes(blk, q, dN, dV, 2, Pl, Al, G, Ke, Rl)


@numba.njit(cache=True, fastmath=FAST)
def _contract_lanes_3d(blk, q, dN, dV, Pl, Al, G, Ke, Rl):
    _contract_lanes(blk, q, dN, dV, 3, Pl, Al, G, Ke, Rl)


@numba.njit(cache=True)
def _scatter_lanes(blk, cells, cell_dofs, pair_upper, pair_lower, Ke, Rl, data, residual):
    """The block's element matrices (upper triangles) into the CSR data, its residuals into
    the global vector."""
    nl = Ke.shape[2]
    nde = Ke.shape[0]
    has_lower = pair_lower.shape[1] > 0  # full storage: the transposed entries too
    for ln in range(nl):
        c = cells[blk, ln]
        if c < 0:
            continue
        for r in range(nde):
            residual[cell_dofs[c, r]] += Rl[r, ln]
        p = 0
        for r in range(nde):
            for s in range(r, nde):
                v = Ke[r, s, ln]
                iu = pair_upper[c, p]
                if iu >= 0:
                    data[iu] += v
                if has_lower:
                    il = pair_lower[c, p]
                    if il >= 0:
                        data[il] += v
                p += 1


@numba.njit(cache=True, nogil=True)
def _tangent_chunk(lo, hi, cells, sources, dN, dV, A, P, F, D, cell_dofs, pair_upper,
                   pair_lower, data, residual, project, isotropic):
    """K_e and the residual of the cells of blocks lo..hi-1 (no two share a node). The
    quadrature-point stresses and tangents are the given ``P`` and packed ``A`` or, with
    ``isotropic``, come from F and the invariant derivatives ``D``."""
    n_qp, npe, dim, nl = dN.shape[1], dN.shape[2], dN.shape[3], dN.shape[4]
    d2 = dim * dim
    Ke = np.empty((npe * dim, npe * dim, nl))
    G = np.empty((npe, dim, dim, dim, nl))
    Al = np.empty((d2, d2, nl))
    Aq = np.empty((d2, d2, 1))
    F3 = np.empty((3, 3))
    dI = np.empty((3, 3, 3))
    V = np.empty((3, 3, 3))
    M = np.empty((5, 3, 3))
    Fl = np.empty((3, 3, nl))
    Dl = np.empty((9, nl))
    dIl = np.empty((3, 3, 3, nl))
    Vl = np.empty((3, 3, 3, nl))
    bl = np.empty((3, 3, nl))
    Pl = np.empty((dim, dim, nl))
    Rl = np.empty((npe * dim, nl))
    for blk in range(lo, hi):
        Ke[:] = 0.0
        Rl[:] = 0.0
        for q in range(n_qp):
            if isotropic:
                with_I2 = _isotropic_gradients_lanes(blk, q, sources, F, D, dim, Fl, Dl, dIl, Vl,
                                                     bl)
                _stress_lanes_isotropic(dim, Dl, dIl, Pl)
                if not project:
                    _isotropic_tangent_lanes(blk, q, dV, dim, Fl, Dl, dIl, Vl, bl, Al, with_I2)
            else:
                _gather_packed(blk, q, sources, dV, A, P, dim, project, Pl, Al)
            if project:  # (the eigen-decompositions dominate: dim left a runtime value)
                _projected_lanes(blk, q, sources, dV, A, F, D, dim, isotropic, Al, Aq, F3, dI, V,
                                 M)
            if dim == 3:
                _contract_lanes_3d(blk, q, dN, dV, Pl, Al, G, Ke, Rl)
            else:
                _contract_lanes_2d(blk, q, dN, dV, Pl, Al, G, Ke, Rl)
        _scatter_lanes(blk, cells, cell_dofs, pair_upper, pair_lower, Ke, Rl, data, residual)


@numba.njit(cache=True, parallel=True)
def _tangent_blocks(cells, sources, block_ptr, dN, dV, A, P, F, D, cell_dofs, pair_upper,
                    pair_lower, data, residual, project, isotropic, n_chunks):
    """K_e and the residual of every cell, colour by colour, each colour's blocks split into
    ``n_chunks`` chunks run in parallel. The work is split into small functions compiled once
    each, so that the kernel compiles faster than as one inlined kernel (25 s against 31 s)."""
    for k in range(block_ptr.size - 1):
        n_blocks = block_ptr[k + 1] - block_ptr[k]
        for t in numba.prange(n_chunks):
            _tangent_chunk(block_ptr[k] + (n_blocks * t) // n_chunks,
                           block_ptr[k] + (n_blocks * (t + 1)) // n_chunks, cells, sources, dN,
                           dV, A, P, F, D, cell_dofs, pair_upper, pair_lower, data, residual,
                           project, isotropic)


def tangent_into(blocks: CellBlocks, A, P, cell_dofs, pair_upper, pair_lower, data, residual,
                 project=False):
    """Add sum_q B^T A B dV of every cell to ``data`` and sum_q P : grad N dV to
    ``residual`` (n_dofs,).

    ``blocks`` from :func:`cell_blocks`; A (n_cells, n_qp, n_sym): the upper triangle,
    row-major, of each d2W/dF2 as a dim^2 x dim^2 matrix; P (n_cells, n_qp, dim, dim);
    cell_dofs (n_cells, n_dofs_per_cell); pair_upper/pair_lower (n_cells, n_pairs) data
    positions of local pair (r <= s) and of its transpose (-1: skip; pair_lower may have no
    columns: upper storage). ``project``: use the projection of each A (as a dim^2 x dim^2
    matrix) onto the positive semi-definite cone, so that the assembled matrix is PSD by
    construction.
    """
    none = np.zeros((1, 1, 1, 1))
    _tangent_blocks(blocks.cells, blocks.sources, blocks.block_ptr, blocks.dNdX, blocks.dV, A,
                    P, none, none[0], cell_dofs, pair_upper, pair_lower, data, residual,
                    bool(project), False, numba.get_num_threads())


def isotropic_tangent_into(blocks: CellBlocks, F, D, cell_dofs, pair_upper, pair_lower, data,
                           residual, project=False):
    """:func:`tangent_into` of an isotropic energy w(I1, I2, J): the quadrature-point
    stresses and tangents from F ``(n_cells, n_qp, dim, dim)`` and the invariant derivatives
    ``D`` ``(n_cells, n_qp, 9)`` (:func:`hydrofold.assembly.qp.make_invariant_kernels`),
    formed in the kernel (no stress or tangent array in memory)."""
    _tangent_blocks(blocks.cells, blocks.sources, blocks.block_ptr, blocks.dNdX, blocks.dV,
                    np.zeros((1, 1, 1)), np.zeros((1, 1, 1, 1)), F, D, cell_dofs, pair_upper,
                    pair_lower, data, residual, bool(project), True, numba.get_num_threads())


@numba.njit(cache=True, parallel=True)
def isotropic_stress(F, D, out):
    """P = dW/dF of W = w(I1, I2, J) at every quadrature point from F and the invariant
    derivatives ``D`` (only the first three, w_1, w_2, w_J, are used) into ``out``."""
    n_cells, n_qp, dim, _ = F.shape
    for c in numba.prange(n_cells):
        F3 = np.empty((3, 3))
        dI = np.empty((3, 3, 3))
        b = np.empty((3, 3))
        for q in range(n_qp):
            _embedded(F, c, q, dim, F3)
            _isotropic_stress(F3, D[c, q], dI, b, out, c, q, dim)


@numba.njit(cache=True, inline="always")
def _isotropic_tangent_stress(F, D, dF, out, dim):
    n_cells, n_qp = F.shape[0], F.shape[1]
    d2 = dim * dim
    for c in numba.prange(n_cells):
        F3 = np.empty((3, 3))
        dI = np.empty((3, 3, 3))
        V = np.empty((3, 3, 3))
        Aq = np.empty((d2, d2, 1))
        for q in range(n_qp):
            _embedded(F, c, q, dim, F3)
            _isotropic_tangent(F3, D[c, q], dI, V, Aq, 0, 1.0, dim)
            for i in range(dim):
                for K in range(dim):
                    s = 0.0
                    for j in range(dim):
                        for L in range(dim):
                            s += Aq[i * dim + K, j * dim + L, 0] * dF[c, q, j, L]
                    out[c, q, i, K] = s


@numba.njit(cache=True, parallel=True)
def _isotropic_tangent_stress_2d(F, D, dF, out):
    _isotropic_tangent_stress(F, D, dF, out, 2)


@numba.njit(cache=True, parallel=True)
def _isotropic_tangent_stress_3d(F, D, dF, out):
    _isotropic_tangent_stress(F, D, dF, out, 3)


def isotropic_tangent_stress(F, D, dF, out):
    """dP = A : dF at every quadrature point, A the tangent of W = w(I1, I2, J) formed from F
    and the invariant derivatives ``D``; dF and out ``(n_cells, n_qp, dim, dim)``."""
    kernel = _isotropic_tangent_stress_3d if F.shape[3] == 3 else _isotropic_tangent_stress_2d
    kernel(F, D, dF, out)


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
def deformation_invariants(u, cells, dNdX, F_out, I_out):
    """F = I + sum_a u_a (x) dN_a/dX into ``F_out`` (n_cells, n_qp, dim, dim) and its
    invariants (I1, I2, J) (of the 3x3 F, F33 = 1 in plane strain) into the first n_cells rows
    of ``I_out`` (n_cells_padded, n_qp, 3), in one pass."""
    n_cells, n_qp, npe, dim = dNdX.shape
    for c in numba.prange(n_cells):
        F3 = np.empty((3, 3))
        for q in range(n_qp):
            for i in range(3):
                for J in range(3):
                    F3[i, J] = 1.0 if i == J else 0.0
            for i in range(dim):
                for J in range(dim):
                    s = 1.0 if i == J else 0.0
                    for a in range(npe):
                        s += u[cells[c, a], i] * dNdX[c, q, a, J]
                    F_out[c, q, i, J] = s
                    F3[i, J] = s
            trC = 0.0
            trC2 = 0.0
            for K in range(3):
                for L in range(3):
                    CKL = F3[0, K] * F3[0, L] + F3[1, K] * F3[1, L] + F3[2, K] * F3[2, L]
                    trC2 += CKL * CKL
                    if K == L:
                        trC += CKL
            I_out[c, q, 0] = trC
            I_out[c, q, 1] = 0.5 * (trC * trC - trC2)
            I_out[c, q, 2] = (F3[0, 0] * (F3[1, 1] * F3[2, 2] - F3[1, 2] * F3[2, 1])
                              - F3[0, 1] * (F3[1, 0] * F3[2, 2] - F3[1, 2] * F3[2, 0])
                              + F3[0, 2] * (F3[1, 0] * F3[2, 1] - F3[1, 1] * F3[2, 0]))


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
    # a cell has at most npe * (largest node valence - 1) neighbours, so it never needs a
    # colour beyond that count: the table is sized by the mesh (a fixed size would be read
    # out of bounds, silently in numba, around a node shared by many cells)
    valence = 0
    for i in range(n_nodes):
        valence = max(valence, counts[i + 1] - counts[i])
    used = np.full(npe * valence + 1, -1, dtype=np.int64)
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
