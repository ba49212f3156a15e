"""Compressible neo-Hookean solid for the passive polymers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .._jax import jnp
from ..errors import ConfigError
from .base import positive_jacobian


def lame_from_young(E, nu):
    """(shear modulus mu, Lame lambda) from Young's modulus and Poisson's ratio."""
    E = np.asarray(E, dtype=float)
    mu = E / (2.0 * (1.0 + nu))
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return mu, lam


def neo_hookean_isochoric_energy(F, T, p):
    """The shear part mu/2 (I1 - 3 - 2 ln J) of :func:`neo_hookean_energy`."""
    J = jnp.linalg.det(F)
    J = jnp.where(J > 0.0, J, 1.0)
    return 0.5 * p["mu"] * (jnp.sum(F * F) - 3.0 - 2.0 * jnp.log(J))


def neo_hookean_volumetric_energy(F, T, p):
    """The volumetric part lambda/2 (ln J)^2 of :func:`neo_hookean_energy`."""
    J = jnp.linalg.det(F)
    J = jnp.where(J > 0.0, J, 1.0)
    return 0.5 * p["lmbda"] * jnp.log(J) ** 2


def neo_hookean_energy(F, T, p):
    """W = mu/2 (I1 - 3 - 2 ln J) + lambda/2 (ln J)^2 per reference volume.

    ``F`` 3x3; ``p["mu"]`` and ``p["lmbda"]`` in kT/v. Temperature does not enter (the
    passive polymers are inert). Defined for J > 0 (guarded so that an inadmissible state
    gives a finite number; the assembly rejects such states before using it).
    """
    J = jnp.linalg.det(F)
    J = jnp.where(J > 0.0, J, 1.0)
    logJ = jnp.log(J)
    I1 = jnp.sum(F * F)
    return 0.5 * p["mu"] * (I1 - 3.0 - 2.0 * logJ) + 0.5 * p["lmbda"] * logJ**2


@dataclass(frozen=True)
class NeoHookean:
    """Compressible neo-Hookean solid given by Young's modulus ``E`` (kT/v; a float or one
    value per cell of its region) and Poisson's ratio ``nu`` in (-1, 0.5)."""

    E: Any
    nu: float = 0.3
    name: str = "neo-hookean"
    density: float = 0.0

    def __post_init__(self):
        E = np.asarray(self.E, dtype=float)
        if E.size == 0 or np.any(~np.isfinite(E)) or np.any(E <= 0):
            raise ConfigError(f"{self.name}.E", "Young's modulus must be > 0")
        if not (-1.0 < float(self.nu) < 0.5):
            raise ConfigError(f"{self.name}.nu", f"{self.nu} is outside the allowed range "
                              "(-1, 0.5)")

    def parameters(self) -> Mapping[str, Any]:
        mu, lam = lame_from_young(self.E, float(self.nu))
        return {"mu": mu, "lmbda": lam}

    def energy_fn(self):
        return neo_hookean_energy

    def admissible_fn(self):
        return positive_jacobian

    def volumetric_split(self):
        """(shear part, volumetric part) of the energy, for selective reduced integration."""
        return neo_hookean_isochoric_energy, neo_hookean_volumetric_energy
