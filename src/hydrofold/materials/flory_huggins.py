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
(:mod:`hydrofold.materials.swelling_equilibria`, which differentiates it by JAX). The mixing
term is the Flory-Huggins form; the paper's printed equation (2), taken literally, differs
from it by ``+chi`` (``docs/gel.md``, "Two corrections").

The five numbers ``Nv, A0, B0, A1, B1`` travel together as one :class:`GelCoefficients`; a gel
with another mixing law (:mod:`~hydrofold.materials.chi_laws`) carries ``Nv``, the law and its
parameters as one :class:`LawCoefficients`. Both answer ``.nv``, ``.law``, ``.chi(T, phi)`` and
``.chi_parameters``, so every function below takes either.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from .._jax import jax, jnp
from ..errors import ConfigError, check_range
from .chi_laws import CAI_SUO, ChiLaw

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

    #: The mixing law (:data:`~hydrofold.materials.chi_laws.CAI_SUO`).
    law = CAI_SUO

    @property
    def chi_parameters(self) -> dict[str, float]:
        """``{"a0", "b0", "a1", "b1"}`` -> values."""
        return {k: getattr(self, k) for k in _FIELDS[1:]}

    def chi(self, T, phi):
        """``a0 + b0 T + (a1 + b1 T) phi`` (broadcasts; JAX or floats)."""
        return self.a0 + self.b0 * T + (self.a1 + self.b1 * T) * phi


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


@dataclass(frozen=True)
class LawCoefficients:
    """The material constants of a gel with any mixing law: ``nv`` (Nv in kT/v, > 0), the
    law (:class:`~hydrofold.materials.chi_laws.ChiLaw`) and its parameter values in the order
    of ``law.parameters``. A JAX pytree (leaves ``nv`` and the values; the law is static), as
    :class:`GelCoefficients` is. Build one with :func:`make_coefficients` (which validates)."""

    law: ChiLaw
    nv: float
    values: tuple

    @property
    def chi_parameters(self) -> dict[str, Any]:
        return dict(zip(self.law.parameters, self.values))

    def chi(self, T, phi):
        return self.law(T, phi, self.chi_parameters)


jax.tree_util.register_pytree_node(
    LawCoefficients,
    lambda c: ((c.nv, *c.values), c.law),
    lambda law, leaves: LawCoefficients(law, leaves[0], tuple(leaves[1:])))

#: Either kind of gel coefficients.
Coefficients = GelCoefficients | LawCoefficients


def make_coefficients(law: ChiLaw, nv: float, chi_parameters: Mapping[str, float] | None = None,
                 owner: str = "gel") -> Coefficients:
    """Validated coefficients of ``law`` with ``nv`` (> 0) and the law's parameters (given
    over its defaults): a :class:`GelCoefficients` for Cai & Suo's law (so that it computes
    exactly as before), else a :class:`LawCoefficients`. Errors name ``owner.<field>``."""
    nv = check_range(f"{owner}.nv", nv, 0.0, None)
    if not math.isfinite(nv):
        raise ConfigError(f"{owner}.nv", f"{nv} is not finite; allowed range (0, inf)")
    values = law.values(chi_parameters, owner)
    if law is CAI_SUO:
        return GelCoefficients(nv, *values)
    return LawCoefficients(law, float(nv), values)


def coefficients_from_parameters(law: ChiLaw, p: Mapping[str, Any]) -> Coefficients:
    """The coefficients held by a gel parameter dict (``nv`` and the law's names), as the
    finite-element energy receives it (tracers: not validated)."""
    if law is CAI_SUO:
        return GelCoefficients.from_parameters(p)
    return LawCoefficients(law, p["nv"], tuple(p[k] for k in law.parameters))


def chi(T, phi, coefficients: Coefficients):
    """The Flory-Huggins interaction parameter (dimensionless) of the coefficients' law:
    ``a0 + b0 T + (a1 + b1 T) phi`` for Cai & Suo's. ``T`` in K and the polymer fraction
    ``phi`` broadcast (numpy or JAX arrays, or floats)."""
    return coefficients.chi(T, phi)


def network_free_energy(I1d, Jd, nv):
    """``1/2 Nv (I1d - 3 - 2 ln Jd)`` (kT/v per dry volume): the network's share of Wd,
    ``I1d = tr(Fd^T Fd)``, ``Jd = det Fd`` from the dry state, ``nv`` in kT/v (JAX)."""
    return 0.5 * nv * (I1d - 3.0 - 2.0 * jnp.log(Jd))


def mixing_free_energy(Jd, T, coefficients: Coefficients):
    """``(Jd - 1) ln(1 - phi) + chi(T, phi) (1 - phi)``, ``phi = 1/Jd`` (kT/v per dry volume):
    the mixing (Flory-Huggins) share of Wd, defined for ``Jd > 1`` (JAX). ``ln(1 - phi)`` is
    taken as ``log1p(-phi)``, exact to rounding as phi -> 0 (the swollen limit)."""
    phi = 1.0 / Jd
    return (Jd - 1.0) * jnp.log1p(-phi) + chi(T, phi, coefficients) * (1.0 - phi)


def dry_free_energy(I1d, Jd, T, mu, coefficients: Coefficients):
    """Wd (kT/v per dry volume) at fixed chemical potential ``mu`` (kT); see the module
    docstring. ``I1d``, ``Jd`` (> 1), ``T`` (K), ``mu`` broadcast (JAX). Not guarded: the
    caller keeps ``Jd > 1``."""
    return (network_free_energy(I1d, Jd, coefficients.nv)
            + mixing_free_energy(Jd, T, coefficients)
            - mu * (Jd - 1.0))
