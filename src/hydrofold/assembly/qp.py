"""Quadrature-point kernels: energy density, stress and tangent of a material by JAX AD.

Differentiation happens at the quadrature point (DESIGN §2.1): P = dW/dF and A = d2W/dF2 of
the in-plane block (2x2 in plane strain, 3x3 in 3D) by ``jax.grad`` and ``jax.jacfwd`` of the
scalar density, vmapped over cells and quadrature points. Temperature and per-cell parameters
are traced arguments, so changing them never recompiles.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable

from .._jax import jax, jnp


def embed(Fd, dim: int):
    """The 3x3 deformation gradient of an in-plane ``dim`` x ``dim`` block (F33 = 1)."""
    if dim == 3:
        return Fd
    return jnp.zeros((3, 3), Fd.dtype).at[:2, :2].set(Fd).at[2, 2].set(1.0)


@lru_cache(maxsize=None)
def make_kernels(energy: Callable, admissible: Callable, dim: int):
    """Jitted kernels for one material kind.

    Returns a namespace of functions, each taking ``F`` ``(n_cells, n_qp, dim, dim)``, ``T``
    (scalar), ``params`` (dict of ``(n_cells,)`` arrays):

    - ``density(F, T, p)`` -> ``(n_cells, n_qp)`` energy density (0 where inadmissible),
    - ``ok(F, T, p)`` -> ``(n_cells, n_qp)`` bool admissibility,
    - ``stress(F, T, p)`` -> P ``(n_cells, n_qp, dim, dim)``,
    - ``stress_tangent(F, T, p)`` -> (P, A ``(n_cells, n_qp, dim, dim, dim, dim)``).

    The projection of A onto the positive semi-definite cone (for the safeguarded Newton
    tangent) happens in the contraction kernel (:func:`hydrofold.assembly.cpu.tangent_into`).
    """

    def W(Fd, T, p):
        return energy(embed(Fd, dim), T, p)

    def ok(Fd, T, p):
        return admissible(embed(Fd, dim), T, p)

    P_fn = jax.grad(W)
    A_fn = jax.jacfwd(P_fn)

    def over_cells(f):
        per_qp = jax.vmap(f, in_axes=(0, None, None))  # qp of one cell share its params
        return jax.vmap(per_qp, in_axes=(0, None, 0))

    v_W, v_ok, v_P, v_A = (over_cells(f) for f in (W, ok, P_fn, A_fn))

    @jax.jit
    def density(F, T, p):
        good = v_ok(F, T, p)
        return jnp.where(good, v_W(F, T, p), 0.0), good

    @jax.jit
    def stress(F, T, p):
        return v_P(F, T, p)

    @jax.jit
    def stress_tangent(F, T, p):
        return v_P(F, T, p), v_A(F, T, p)

    class Kernels:
        pass

    k = Kernels()
    k.density = density
    k.stress = stress
    k.stress_tangent = stress_tangent
    k.W = W
    return k
