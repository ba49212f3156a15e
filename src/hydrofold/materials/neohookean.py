"""Compressible neo-Hookean solid for the passive polymers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .._jax import jnp
from ..errors import ConfigError
from .base import positive_jacobian
from .invariants import IsotropicEnergy


def lame_from_young(E, nu):
    """(shear modulus mu, Lame lambda) from Young's modulus and Poisson's ratio."""
    E = np.asarray(E, dtype=float)
    mu = E / (2.0 * (1.0 + nu))
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return mu, lam


def _safe_log(J):
    """ln J, with J <= 0 (inadmissible, rejected by the assembly) mapped to ln 1 so that the
    value and its derivatives stay finite."""
    return jnp.log(jnp.where(J > 0.0, J, 1.0))


def _neo_hookean_isochoric(I1, I2, J, T, p):
    """mu/2 (I1 - 3 - 2 ln J)."""
    return 0.5 * p["mu"] * (I1 - 3.0 - 2.0 * _safe_log(J))


def _neo_hookean_volumetric(I1, I2, J, T, p):
    """lambda/2 (ln J)^2."""
    return 0.5 * p["lmbda"] * _safe_log(J) ** 2


def _neo_hookean(I1, I2, J, T, p):
    """mu/2 (I1 - 3 - 2 ln J) + lambda/2 (ln J)^2."""
    return _neo_hookean_isochoric(I1, I2, J, T, p) + _neo_hookean_volumetric(I1, I2, J, T, p)


#: W = mu/2 (I1 - 3 - 2 ln J) + lambda/2 (ln J)^2 per reference volume, I1 = tr(F^T F),
#: J = det F; ``p["mu"]`` and ``p["lmbda"]`` in kT/v. Temperature does not enter (the passive
#: polymers are inert). Defined for J > 0 (guarded so that an inadmissible state gives a finite
#: number; the assembly rejects such states before using it). Called as ``W(F, T, p)``.
neo_hookean_energy = IsotropicEnergy(_neo_hookean)
#: The shear part mu/2 (I1 - 3 - 2 ln J) of :data:`neo_hookean_energy`.
neo_hookean_isochoric_energy = IsotropicEnergy(_neo_hookean_isochoric)
#: The volumetric part lambda/2 (ln J)^2 of :data:`neo_hookean_energy`.
neo_hookean_volumetric_energy = IsotropicEnergy(_neo_hookean_volumetric)


@dataclass(frozen=True)
class NeoHookean:
    """Compressible neo-Hookean solid given by Young's modulus ``E`` (kT/v; a float or one
    value per cell of its region) and Poisson's ratio ``nu`` in (-1, 0.5)."""

    E: Any
    nu: float = 0.3
    name: str = "neo-hookean"
    density: float = 0.0
    kind = "polymer"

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
