"""The positive semi-definite projection of an isotropic energy's tangent in closed form (3D).

For ``W = w(I1, J)`` (I1 = |F|^2, J = det F) the tangent A = d2W/dF2 (9 x 9) is block
diagonal in the basis that the singular value decomposition F = U diag(s) V^T gives: with
u_a, v_a the columns of U and V and (i, j, k) a permutation of (0, 1, 2),

- the twist (u_i v_j^T - u_j v_i^T) / sqrt 2, eigenvalue 2 w_1 + w_J s_k,
- the flip (u_i v_j^T + u_j v_i^T) / sqrt 2, eigenvalue 2 w_1 - w_J s_k,
- the three scalings sum_a z_a u_a v_a^T, z an eigenvector of the symmetric 3 x 3 matrix
  S_ab = 2 w_1 d_ab + w_11 g_a g_b + w_1J (g_a c_b + c_a g_b) + w_JJ c_a c_b
  + w_J (1 - d_ab) s_(3-a-b), with g_a = dI1/ds_a = 2 s_a and c_a = dJ/ds_a = J / s_a,

because d2I1/dF2 = 2 Id, d2J/dF2 has eigenvalue +s_k on the twists, -s_k on the flips and
the entries of d2J/ds2 on the scalings, and dI1/dF, dJ/dF are diagonal in that frame
(Smith, de Goes and Kim, "Analytic eigensystems for isotropic distortion energies", ACM
Trans. Graph. 38 (2019), the same decomposition). Clamping the nine eigenvalues at zero is
the projection that :func:`hydrofold.assembly.cpu._project_psd` forms from a 9 x 9
eigen-decomposition (to round-off), at a fraction of its cost: two 3 x 3 Jacobi
eigen-solves (C = F^T F for V and s; S) instead of a 9 x 9 LAPACK call per quadrature point.
Energies that depend on I2 keep the general path.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _jacobi3(S, V):
    """Eigen-decomposition of the symmetric 3 x 3 ``S`` by cyclic Jacobi rotations, in place:
    on return the diagonal of S holds the eigenvalues and the columns of ``V`` the
    eigenvectors (orthonormal to round-off)."""
    for a in range(3):
        for b in range(3):
            V[a, b] = 1.0 if a == b else 0.0
    scale = 0.0
    for a in range(3):
        for b in range(3):
            scale += S[a, b] * S[a, b]
    for _ in range(30):
        off = S[0, 1] * S[0, 1] + S[0, 2] * S[0, 2] + S[1, 2] * S[1, 2]
        if off <= 1e-36 * scale:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            if S[p, q] == 0.0:
                continue
            theta = (S[q, q] - S[p, p]) / (2.0 * S[p, q])
            t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
            if theta < 0.0:
                t = -t
            c = 1.0 / np.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):  # S P (columns p, q)
                skp, skq = S[k, p], S[k, q]
                S[k, p] = c * skp - s * skq
                S[k, q] = s * skp + c * skq
            for k in range(3):  # P^T (S P) (rows p, q)
                spk, sqk = S[p, k], S[q, k]
                S[p, k] = c * spk - s * sqk
                S[q, k] = s * spk + c * sqk
            for k in range(3):
                vkp, vkq = V[k, p], V[k, q]
                V[k, p] = c * vkp - s * vkq
                V[k, q] = s * vkp + c * vkq


@numba.njit(cache=True, inline="always")
def _add_outer(out, ln, lam, Q):
    """out[:, :, ln] += lam vec(Q) vec(Q)^T, vec row-major (index i * 3 + K of Q[i, K])."""
    for r in range(9):
        qr = lam * Q[r // 3, r % 3]
        if qr == 0.0:
            continue
        for s in range(9):
            out[r, s, ln] += qr * Q[s // 3, s % 3]


@numba.njit(cache=True)
def project_isotropic_3d(F3, Dq, out, ln, w, M):
    """w times the positive semi-definite projection of A = d2W/dF2 of W = w(I1, I2, J) at
    the 3 x 3 ``F3`` into out[:, :, ln] (9, 9, n_lanes), from the invariant derivatives
    ``Dq`` (order of :data:`hydrofold.assembly.qp.INVARIANT_DERIVATIVES`); ``M`` (5, 3, 3) a
    scratch. Returns False, leaving ``out`` alone, where the closed form does not apply (an
    energy that depends on I2, or det F <= 0): the caller projects the explicit A then."""
    if Dq[1] != 0.0 or Dq[4] != 0.0 or Dq[6] != 0.0 or Dq[7] != 0.0:
        return False
    w1, wJ, w11, w1J, wJJ = Dq[0], Dq[2], Dq[3], Dq[5], Dq[8]
    C, V, U, S, Q = M[0], M[1], M[2], M[3], M[4]
    for a in range(3):
        for b in range(3):
            C[a, b] = F3[0, a] * F3[0, b] + F3[1, a] * F3[1, b] + F3[2, a] * F3[2, b]
    _jacobi3(C, V)
    detV = (V[0, 0] * (V[1, 1] * V[2, 2] - V[1, 2] * V[2, 1])
            - V[0, 1] * (V[1, 0] * V[2, 2] - V[1, 2] * V[2, 0])
            + V[0, 2] * (V[1, 0] * V[2, 1] - V[1, 1] * V[2, 0]))
    if detV < 0.0:  # a rotation, so that U = F V / s is one too where det F > 0
        for a in range(3):
            V[a, 2] = -V[a, 2]
    J = (F3[0, 0] * (F3[1, 1] * F3[2, 2] - F3[1, 2] * F3[2, 1])
         - F3[0, 1] * (F3[1, 0] * F3[2, 2] - F3[1, 2] * F3[2, 0])
         + F3[0, 2] * (F3[1, 0] * F3[2, 1] - F3[1, 1] * F3[2, 0]))
    if not J > 0.0:
        return False
    s0, s1, s2 = np.sqrt(max(C[0, 0], 0.0)), np.sqrt(max(C[1, 1], 0.0)), np.sqrt(max(C[2, 2],
                                                                                      0.0))
    if not min(s0, s1, s2) > 1e-8 * max(s0, s1, s2):
        return False
    sig = (s0, s1, s2)
    for a in range(3):
        for b in range(3):
            U[a, b] = (F3[a, 0] * V[0, b] + F3[a, 1] * V[1, b] + F3[a, 2] * V[2, b]) / sig[b]
    for r in range(9):
        for s in range(9):
            out[r, s, ln] = 0.0
    r2 = 1.0 / np.sqrt(2.0)
    for i, j, k in ((1, 2, 0), (0, 2, 1), (0, 1, 2)):
        for sign in (-1.0, 1.0):  # the twist, then the flip
            lam = 2.0 * w1 - sign * wJ * sig[k]
            if lam > 0.0:
                for a in range(3):
                    for b in range(3):
                        Q[a, b] = r2 * (U[a, i] * V[b, j] + sign * U[a, j] * V[b, i])
                _add_outer(out, ln, lam * w, Q)
    g = (2.0 * s0, 2.0 * s1, 2.0 * s2)
    c = (s1 * s2, s0 * s2, s0 * s1)
    for a in range(3):
        for b in range(3):
            v = w11 * g[a] * g[b] + w1J * (g[a] * c[b] + c[a] * g[b]) + wJJ * c[a] * c[b]
            S[a, b] = v + (2.0 * w1 if a == b else wJ * sig[3 - a - b])
    _jacobi3(S, C)  # C now holds the eigenvectors z (columns)
    for m in range(3):
        lam = S[m, m]
        if lam > 0.0:
            for a in range(3):
                for b in range(3):
                    Q[a, b] = (U[a, 0] * C[0, m] * V[b, 0] + U[a, 1] * C[1, m] * V[b, 1]
                               + U[a, 2] * C[2, m] * V[b, 2])
            _add_outer(out, ln, lam * w, Q)
    return True
