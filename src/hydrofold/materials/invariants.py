"""Isotropic energies written in the invariants of F: the fast assembly path.

An isotropic strain energy depends on F only through the invariants

    I1 = tr C,  I2 = (I1^2 - tr C^2) / 2,  J = det F          (C = F^T F),

so it can be written ``w(I1, I2, J, T, params)`` (ABAQUS UHYPER asks for the same three
numbers, with I1 and I2 made isochoric; form ``I1 J^(-2/3)`` inside ``w`` for those).
:class:`IsotropicEnergy` wraps such a ``w`` into the usual ``W(F, T, params)``, so that every
part of hydrofold that takes a material energy takes it unchanged. The assembly recognises it and
differentiates ``w`` by JAX in its three arguments only (three first and six second
derivatives per quadrature point, instead of the 9x9 Hessian in F), then applies the chain rule
through the invariants' derivatives in the numba kernel (:mod:`hydrofold.assembly.cpu`). The
chain rule is kinematics, the same for every material; nothing specific to a material is
differentiated by hand.

The neo-Hookean solid and the PNIPAM gel are written this way.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Callable

from .._jax import jnp
from ..errors import ConfigError


def invariants(F):
    """(I1, I2, J) of the 3x3 deformation gradient ``F`` (JAX)."""
    C = F.T @ F
    I1 = jnp.trace(C)
    I2 = 0.5 * (I1 * I1 - jnp.sum(C * C))
    return I1, I2, jnp.linalg.det(F)


@dataclass(frozen=True)
class IsotropicEnergy:
    """W(F, T, params) = w(I1(F), I2(F), det F, T, params) for an isotropic energy ``w``.

    ``w(I1, I2, J, T, params) -> scalar`` is written with ``jax.numpy``. I1 and I2 are the
    plain invariants of C (not the isochoric ones of UHYPER: form ``I1 * J**(-2/3)`` and
    ``I2 * J**(-4/3)`` inside ``w`` where needed). The material's admissibility test (default
    ``J > 0``) decides where ``w`` is used: inadmissible states are rejected before ``w`` or its
    derivatives are taken there, so a NaN outside the admissible set does no harm.
    For the fast path pair it with an :class:`IsotropicCondition` (the default ``J > 0`` is
    one); with an admissibility test written in F the material takes the general path.

    Example
    -------
    >>> def mooney_rivlin(I1, I2, J, T, p):
    ...     return (p["c10"] * (I1 * J ** (-2 / 3) - 3) + p["c01"] * (I2 * J ** (-4 / 3) - 3)
    ...             + 0.5 * p["k"] * (J - 1) ** 2)
    >>> W = IsotropicEnergy(mooney_rivlin)   # W(F, T, params), as any material energy
    """

    w: Callable

    def __post_init__(self):
        _check_signature(self.w, "energy", "w(I1, I2, J, T, params)")

    def __call__(self, F, T, params):
        I1, I2, J = invariants(F)
        return self.w(I1, I2, J, T, params)


def _check_signature(fn, field: str, expected: str):
    """A one-line ConfigError unless ``fn`` can be called with five positional arguments."""
    if not callable(fn):
        raise ConfigError(field, f"needs a function {expected}, got {type(fn).__name__}")
    try:
        inspect.signature(fn).bind(1.0, 2.0, 3.0, 300.0, {})
    except TypeError:
        raise ConfigError(field, f"{getattr(fn, '__name__', fn)!s} must take five "
                          f"arguments: {expected}") from None
    except ValueError:  # no signature to inspect (a builtin): let the first call decide
        pass


@dataclass(frozen=True)
class IsotropicCondition:
    """ok(F, T, params) = condition(I1(F), I2(F), det F, T, params): an admissibility test
    written in the invariants (so that the fast path can evaluate it without F)."""

    condition: Callable

    def __post_init__(self):
        _check_signature(self.condition, "admissible", "ok(I1, I2, J, T, params)")

    def __call__(self, F, T, params):
        I1, I2, J = invariants(F)
        return self.condition(I1, I2, J, T, params)


def _positive_volume(I1, I2, J, T, params):
    """det F > 0."""
    return J > 0.0


#: The default admissibility of every material: det F > 0.
positive_volume = IsotropicCondition(_positive_volume)
