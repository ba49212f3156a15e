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

from dataclasses import dataclass
from typing import Callable

from .._jax import jnp


def invariants(F):
    """(I1, I2, J) of the 3x3 deformation gradient ``F`` (JAX)."""
    C = F.T @ F
    I1 = jnp.trace(C)
    I2 = 0.5 * (I1 * I1 - jnp.sum(C * C))
    return I1, I2, jnp.linalg.det(F)


@dataclass(frozen=True)
class IsotropicEnergy:
    """W(F, T, params) = w(I1(F), I2(F), det F, T, params) for an isotropic energy ``w``.

    ``w(I1, I2, J, T, params) -> scalar`` is written with ``jax.numpy``; it must give a finite
    value (and finite derivatives) at every argument, also inadmissible ones (guard logs with
    ``jnp.where``): the admissibility test decides where the energy is used.

    Example
    -------
    >>> def mooney_rivlin(I1, I2, J, T, p):
    ...     return (p["c10"] * (I1 * J ** (-2 / 3) - 3) + p["c01"] * (I2 * J ** (-4 / 3) - 3)
    ...             + 0.5 * p["k"] * (J - 1) ** 2)
    >>> W = IsotropicEnergy(mooney_rivlin)   # W(F, T, params), as any material energy
    """

    w: Callable

    def __call__(self, F, T, params):
        I1, I2, J = invariants(F)
        return self.w(I1, I2, J, T, params)


@dataclass(frozen=True)
class IsotropicCondition:
    """ok(F, T, params) = condition(I1(F), I2(F), det F, T, params): an admissibility test
    written in the invariants (so that the fast path can evaluate it without F)."""

    condition: Callable

    def __call__(self, F, T, params):
        I1, I2, J = invariants(F)
        return self.condition(I1, I2, J, T, params)


def _positive_volume(I1, I2, J, T, params):
    """det F > 0."""
    return J > 0.0


#: The default admissibility of every material: det F > 0.
positive_volume = IsotropicCondition(_positive_volume)
