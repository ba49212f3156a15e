"""Compressible neo-Hookean solid for the passive polymers."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jax import jax, jnp
from ..errors import ConfigError
from .base import positive_jacobian
from .invariants import IsotropicEnergy


def lame_from_young(E, nu):
    """``(shear_modulus, lame_lambda)`` (units of ``E``) from Young's modulus ``E`` (a float or
    an array) and Poisson's ratio ``nu``: ``G = E / (2 (1 + nu))``,
    ``lambda = E nu / ((1 + nu)(1 - 2 nu))``. A JAX array (a tracer too) stays one, so that
    the adjoint differentiates a design's moduli through this map."""
    if not isinstance(E, jax.Array):
        E = np.asarray(E, dtype=float)
    shear_modulus = E / (2.0 * (1.0 + nu))
    lame_lambda = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return shear_modulus, lame_lambda


def _safe_log(J):
    """ln J, with J <= 0 (inadmissible, rejected by the assembly) mapped to ln 1 so that the
    value and its derivatives stay finite."""
    return jnp.log(jnp.where(J > 0.0, J, 1.0))


def _neo_hookean_isochoric(I1, I2, J, T, p):
    """G/2 (I1 - 3 - 2 ln J), G = p["shear_modulus"]."""
    return 0.5 * p["shear_modulus"] * (I1 - 3.0 - 2.0 * _safe_log(J))


def _neo_hookean_volumetric(I1, I2, J, T, p):
    """lambda/2 (ln J)^2, lambda = p["lame_lambda"]."""
    return 0.5 * p["lame_lambda"] * _safe_log(J) ** 2


def _neo_hookean(I1, I2, J, T, p):
    """G/2 (I1 - 3 - 2 ln J) + lambda/2 (ln J)^2."""
    return _neo_hookean_isochoric(I1, I2, J, T, p) + _neo_hookean_volumetric(I1, I2, J, T, p)


#: W = G/2 (I1 - 3 - 2 ln J) + lambda/2 (ln J)^2 per reference volume, I1 = tr(F^T F),
#: J = det F; the shear modulus G = ``p["shear_modulus"]`` and the Lame constant
#: lambda = ``p["lame_lambda"]`` in kT/v (floats, or per cell). Temperature does not enter (the
#: passive polymers are inert). Defined for J > 0 (guarded so that an inadmissible state gives
#: a finite number; the assembly rejects such states before using it). Called as
#: ``W(F, T, p)``.
neo_hookean_energy = IsotropicEnergy(_neo_hookean)
#: The shear part G/2 (I1 - 3 - 2 ln J) of :data:`neo_hookean_energy`.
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
        """``{"shear_modulus", "lame_lambda"}`` (kT/v) from ``E`` and ``nu``."""
        shear_modulus, lame_lambda = lame_from_young(self.E, float(self.nu))
        return {"shear_modulus": shear_modulus, "lame_lambda": lame_lambda}

    def energy_fn(self):
        return neo_hookean_energy

    def admissible_fn(self):
        return positive_jacobian

    def volumetric_split(self):
        """(shear part, volumetric part) of the energy, for selective reduced integration."""
        return neo_hookean_isochoric_energy, neo_hookean_volumetric_energy
