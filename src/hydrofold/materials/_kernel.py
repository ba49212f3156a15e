"""Scalar JAX functions called from numpy code (the root finding of
:mod:`hydrofold.materials.swelling_equilibria`).

scipy's brentq calls a function with one float at a time and the grid searches call it with
arrays; both want numpy numbers back, and neither should recompile the function for new
parameter values or for every new array length.
"""

from __future__ import annotations

from collections.abc import Callable
from numbers import Real

import numpy as np

from .._jax import jax


class NumpyKernel:
    """A scalar JAX function ``fn(*arrays, *rest)`` with numpy in and out.

    The first ``n_arrays`` arguments broadcast against each other: floats give a float, arrays
    an array of their broadcast shape (evaluated by ``jax.vmap``). ``rest`` are numbers or
    pytrees (e.g. a :class:`~hydrofold.materials.flory_huggins.GelCoefficients`) shared by every
    element; they are traced, so new values reuse the compiled code. Compiled once for scalars
    and once per array length, padded to a power of two (at least 16) so that few lengths are
    ever compiled; the padding repeats the first element, so it is as valid as the input.
    """

    def __init__(self, fn: Callable, n_arrays: int = 2):
        self._n = n_arrays
        self._scalar = jax.jit(fn)
        self._array = jax.jit(jax.vmap(lambda *a: fn(*a[:-1], *a[-1]),
                                       in_axes=(0,) * n_arrays + (None,)))

    def __call__(self, *args):
        arrays = [np.asarray(a, dtype=float) for a in args[:self._n]]
        # Python floats, not numpy scalars: both trace to float64, but jit caches them apart.
        rest = tuple(float(r) if isinstance(r, Real) else r for r in args[self._n:])
        if all(a.ndim == 0 for a in arrays):
            return float(self._scalar(*(float(a) for a in arrays), *rest))
        arrays = np.broadcast_arrays(*arrays)
        shape, n = arrays[0].shape, arrays[0].size
        if n == 0:
            return np.empty(shape)
        size = max(16, 1 << (n - 1).bit_length())
        padded = [np.concatenate([a.ravel(), np.full(size - n, a.flat[0])]) for a in arrays]
        return np.asarray(self._array(*padded, rest))[:n].reshape(shape)
