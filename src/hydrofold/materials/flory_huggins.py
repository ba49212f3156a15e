"""The PNIPAM gel's free energy, written once (Hong et al. 2008; Cai & Suo 2011).

Per unit *dry* volume, in units of kT/v (v the volume of a solvent molecule), with ``Fd`` the
deformation gradient from the dry network, ``Jd = det Fd``, ``I1d = tr(Fd^T Fd)`` and the
polymer volume fraction ``phi = 1/Jd``, after the Legendre transform that makes the solvent's
chemical potential ``mu`` (units kT) the control variable::

    Wd = 1/2 Nv (I1d - 3 - 2 ln Jd)                       network       (network_free_energy)
       + (Jd - 1) ln(1 - 1/Jd) + chi(T, phi) (1 - 1/Jd)   mixing        (mixing_free_energy)
       - mu (Jd - 1)                                      reservoir
    chi(T, phi) = A0 + B0 T + (A1 + B1 T) phi                           (chi)

Both users take it from here: the finite-element energy (:mod:`hydrofold.materials.gel`, which
evaluates Wd at ``Fd = lambda0 F``) and the homogeneous swelling analysis
(:mod:`hydrofold.materials.swelling`, which differentiates it by JAX). The mixing term is the
Flory-Huggins form; the paper's printed equation (2), taken literally, differs from it by
``+chi`` (``docs/gel.md``, "Two corrections").

The five numbers ``Nv, A0, B0, A1, B1`` travel together as one :class:`GelCoefficients`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from .._jax import jax, jnp
from ..errors import ConfigError, check_range

_FIELDS = ("nv", "a0", "b0", "a1", "b1")


@dataclass(frozen=True)
class GelCoefficients:
    """The material constants of the gel's free energy.

    Attributes
    ----------
    nv : Nv, the dry network's shear modulus N kT in units of kT/v (> 0).
    a0, b0, a1, b1 : chi(T, phi) = a0 + b0 T + (a1 + b1 T) phi; a0, a1 dimensionless, b0, b1
        in 1/K (finite).

    Defaults are Cai & Suo (2011) PNIPAM with the paper's Nv = 0.01 (:data:`CAI_SUO_2011`).
    Values are stored as floats. Change one with ``dataclasses.replace`` (which validates
    again).

    A JAX pytree with the five numbers as leaves: a jitted function that takes a
    ``GelCoefficients`` traces them, so other values reuse the compiled code.
    """

    nv: float = 0.01
    a0: float = -12.947
    # Cai & Suo's 0.04496 /K; the paper (Guo et al. 2013) prints 0.0449, which moves the
    # stress-free mu at 300 K from -0.0343 to -0.0359 (docs/gel.md, "Two corrections").
    b0: float = 0.04496
    a1: float = 17.92
    b1: float = -0.0569

    def __post_init__(self):
        for f in fields(self):
            low = 0.0 if f.name == "nv" else None
            v = check_range(f.name, getattr(self, f.name), low, None)
            if not math.isfinite(v):
                lo = "-inf" if low is None else f"{low:g}"
                raise ConfigError(f.name, f"{v} is not finite; allowed range ({lo}, inf)")
            object.__setattr__(self, f.name, v)

    @classmethod
    def from_parameters(cls, p: Mapping[str, Any]) -> GelCoefficients:
        """The coefficients held by a gel parameter dict (keys ``nv, a0, b0, a1, b1``), as the
        finite-element energy receives it: per-cell values, traced inside a JAX kernel.
        Not validated (a tracer has no value to check); the dict comes from a validated
        :class:`~hydrofold.materials.gel.PNIPAMGel`."""
        return _unchecked(*(p[k] for k in _FIELDS))


def _unchecked(nv, a0, b0, a1, b1) -> GelCoefficients:
    """A GelCoefficients around any five leaves (tracers, arrays, JAX's placeholders while
    it rebuilds a pytree), bypassing the validation of ``__init__``."""
    c = object.__new__(GelCoefficients)
    for name, value in zip(_FIELDS, (nv, a0, b0, a1, b1)):
        object.__setattr__(c, name, value)
    return c


jax.tree_util.register_pytree_node(
    GelCoefficients,
    lambda c: (tuple(getattr(c, k) for k in _FIELDS), None),
    lambda _, leaves: _unchecked(*leaves))

#: Cai & Suo (2011) PNIPAM (A0 = -12.947, B0 = 0.04496 /K, A1 = 17.92, B1 = -0.0569 /K) with
#: Nv = 0.01, as used by Guo et al. (2013): the default of every function that takes
#: coefficients.
CAI_SUO_2011 = GelCoefficients()


def chi(T, phi, coefficients: GelCoefficients):
    """The Flory-Huggins interaction parameter ``chi = a0 + b0 T + (a1 + b1 T) phi``
    (dimensionless). ``T`` in K and the polymer fraction ``phi`` broadcast (numpy or JAX
    arrays, or floats: plain arithmetic)."""
    c = coefficients
    return c.a0 + c.b0 * T + (c.a1 + c.b1 * T) * phi


def network_free_energy(I1d, Jd, nv):
    """``1/2 Nv (I1d - 3 - 2 ln Jd)`` (kT/v per dry volume): the network's share of Wd,
    ``I1d = tr(Fd^T Fd)``, ``Jd = det Fd`` from the dry state, ``nv`` in kT/v (JAX)."""
    return 0.5 * nv * (I1d - 3.0 - 2.0 * jnp.log(Jd))


def mixing_free_energy(Jd, T, coefficients: GelCoefficients):
    """``(Jd - 1) ln(1 - phi) + chi(T, phi) (1 - phi)``, ``phi = 1/Jd`` (kT/v per dry volume):
    the mixing (Flory-Huggins) share of Wd, defined for ``Jd > 1`` (JAX). ``ln(1 - phi)`` is
    taken as ``log1p(-phi)``, exact to rounding as phi -> 0 (the swollen limit)."""
    phi = 1.0 / Jd
    return (Jd - 1.0) * jnp.log1p(-phi) + chi(T, phi, coefficients) * (1.0 - phi)


def dry_free_energy(I1d, Jd, T, mu, coefficients: GelCoefficients):
    """Wd (kT/v per dry volume) at fixed chemical potential ``mu`` (kT); see the module
    docstring. ``I1d``, ``Jd`` (> 1), ``T`` (K), ``mu`` broadcast (JAX). Not guarded: the
    caller keeps ``Jd > 1``."""
    return (network_free_energy(I1d, Jd, coefficients.nv)
            + mixing_free_energy(Jd, T, coefficients)
            - mu * (Jd - 1.0))
