"""Quadrature-point kernels: energy density, stress and tangent of a material by JAX AD.

Differentiation happens at the quadrature point (docs/engine.md): P = dW/dF and A = d2W/dF2 of
the in-plane block (2x2 in plane strain, 3x3 in 3D) by ``jax.grad`` and ``jax.jacfwd`` of the
scalar density, vmapped over cells and quadrature points. Temperature and per-cell parameters
are traced arguments, so changing them never recompiles.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np

from .._jax import jax, jnp


def embed(Fd, dim: int):
    """The 3x3 deformation gradient of an in-plane ``dim`` x ``dim`` block (F33 = 1)."""
    if dim == 3:
        return Fd
    return jnp.zeros((3, 3), Fd.dtype).at[:2, :2].set(Fd).at[2, 2].set(1.0)


@dataclass(frozen=True)
class QpKernels:
    """The jitted kernels of one material kind (:func:`make_kernels`); a plain value, not a
    JAX pytree, so that it is never traced."""

    density: Callable
    stress: Callable
    stress_tangent: Callable
    W: Callable  # noqa: N815 (the energy density, as in the docs)


@dataclass(frozen=True)
class InvariantKernels:
    """The jitted kernels of an isotropic energy in the invariants
    (:func:`make_invariant_kernels`)."""

    density: Callable
    derivatives: Callable


def _over_cells(f):
    """f(x, T, params) vmapped over cells and their quadrature points (the points of one cell
    share its parameters)."""
    per_qp = jax.vmap(f, in_axes=(0, None, None))
    return jax.vmap(per_qp, in_axes=(0, None, 0))


@lru_cache(maxsize=None)
def make_kernels(energy: Callable, admissible: Callable, dim: int):
    """Jitted kernels for one material kind.

    Returns a :class:`QpKernels` of functions, each taking ``F`` ``(n_cells, n_qp, dim,
    dim)``, ``T`` (scalar), ``params`` (dict of ``(n_cells,)`` arrays):

    - ``density(F, T, p)`` -> (``(n_cells, n_qp)`` energy density, 0 where inadmissible;
      admissibility, bool),
    - ``stress(F, T, p)`` -> P ``(n_cells, n_qp, dim, dim)``,
    - ``stress_tangent(F, T, p)`` -> (P, A packed ``(n_cells, n_qp, n_sym)``): the upper
      triangle (row-major) of A = d2W/dF2 as a ``dim^2 x dim^2`` matrix, n_sym =
      dim^2 (dim^2 + 1) / 2.

    The projection of A onto the positive semi-definite cone (for the safeguarded Newton
    tangent) happens in the contraction kernel (:func:`hydrofold.assembly.cpu.tangent_into`).
    """

    def W(Fd, T, p):  # noqa: N802 (the energy density, as in the docs)
        return energy(embed(Fd, dim), T, p)

    def ok(Fd, T, p):
        return admissible(embed(Fd, dim), T, p)

    P_fn = jax.grad(W)
    A_fn = jax.jacfwd(P_fn)

    v_W, v_ok, v_P = (_over_cells(f) for f in (W, ok, P_fn))

    @jax.jit
    def density(F, T, p):
        good = v_ok(F, T, p)
        return jnp.where(good, v_W(F, T, p), 0.0), good

    @jax.jit
    def stress(F, T, p):
        return v_P(F, T, p)

    n2 = dim * dim
    upper = np.triu_indices(n2)
    packed = jnp.asarray(upper[0] * n2 + upper[1])

    def P_A_packed(Fd, T, p):  # noqa: N802 (P and A, as in the docs)
        # A is major-symmetric (a Hessian): only its upper triangle leaves the kernel
        return P_fn(Fd, T, p), A_fn(Fd, T, p).reshape(n2 * n2)[packed]

    v_PA = _over_cells(P_A_packed)

    @jax.jit
    def stress_tangent(F, T, p):
        return v_PA(F, T, p)

    return QpKernels(density, stress, stress_tangent, W)


#: Order of the invariant derivatives per quadrature point in :func:`make_invariant_kernels`:
#: the gradient (w_1, w_2, w_J), then the upper triangle of the Hessian, row-major.
INVARIANT_DERIVATIVES = ("w_1", "w_2", "w_J", "w_11", "w_12", "w_1J", "w_22", "w_2J", "w_JJ")


@lru_cache(maxsize=None)
def make_invariant_kernels(w: Callable, condition: Callable):
    """Jitted kernels of an isotropic energy ``w(I1, I2, J, T, params)`` and its admissibility
    ``condition(I1, I2, J, T, params)`` (see :mod:`hydrofold.materials.invariants`).

    Each takes ``I`` ``(n_cells, n_qp, 3)`` (the invariants of the 3x3 F at every quadrature
    point, plane strain included), ``T`` and ``params`` (dict of ``(n_cells,)`` arrays):

    - ``density(I, T, p)`` -> (energy density ``(n_cells, n_qp)``, 0 where inadmissible;
      admissibility, bool),
    - ``derivatives(I, T, p)`` -> ``(n_cells, n_qp, 9)``: the first and second derivatives of
      ``w`` in the invariants, in the order :data:`INVARIANT_DERIVATIVES`.

    The stress and tangent in F follow by the chain rule in the numba kernels
    (:mod:`hydrofold.assembly.cpu`).
    """

    def w3(x, T, p):
        return w(x[0], x[1], x[2], T, p)

    def ok3(x, T, p):
        return condition(x[0], x[1], x[2], T, p)

    grad = jax.grad(w3)
    hess = jax.hessian(w3)
    upper = np.triu_indices(3)

    def derivs(x, T, p):
        return jnp.concatenate([grad(x, T, p), hess(x, T, p)[upper]])

    v_w, v_ok, v_d = (_over_cells(f) for f in (w3, ok3, derivs))

    @jax.jit
    def density(invs, T, p):
        good = v_ok(invs, T, p)
        return jnp.where(good, v_w(invs, T, p), 0.0), good

    @jax.jit
    def derivatives(invs, T, p):
        return v_d(invs, T, p)

    return InvariantKernels(density, derivatives)
