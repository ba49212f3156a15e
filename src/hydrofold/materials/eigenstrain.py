"""Neo-Hookean solid with an isotropic eigenstrain (thermal-expansion-like free stretch).

The deformation gradient from the reference is split multiplicatively,

    F = Fe Fs,   Fs = (1 + e) I,

into an isotropic stress-free stretch ``Fs`` (the eigenstrain ``e``: what the material would do
if it were free) and an elastic part ``Fe = F / (1 + e)``. The elastic energy is the
neo-Hookean density of ``Fe`` per unit volume of the stress-free (intermediate) state, which
holds ``det Fs = (1 + e)^3`` times the reference volume, so per unit *reference* volume

    W(F, T) = (1 + e(T))^3 W_nh(F / (1 + e(T))),
    W_nh(Fe) = G/2 (I1e - 3 - 2 ln Je) + lambda/2 (ln Je)^2         (units kT/v),

stress free at ``F = (1 + e) I``. The eigenstrain depends on temperature as

    e(T) = eigenstrain + expansion (T - reference_temperature),

so a constant ``eigenstrain`` acts in full at every temperature (one static solve), and a
thermal coefficient ``expansion`` (1/K) lets temperature continuation drive it. In plane strain
(F33 = 1) the out-of-plane direction is held at the reference length, so a free plane-strain
block with eigenstrain ``e`` stretches in plane by about ``(1 + nu) e``, not ``e``
(``docs/timoshenko.md``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jax import jnp
from ..errors import ConfigError, check_range
from .neohookean import lame_from_young, neo_hookean_energy


def free_stretch(T, p):
    """The isotropic stress-free stretch ``1 + e(T)`` (dimensionless) of
    :func:`eigenstrain_energy`'s parameters ``p``."""
    return 1.0 + p["eigenstrain"] + p["expansion"] * (T - p["t_ref"])


def eigenstrain_energy(F, T, p):
    """``W = (1 + e)^3 W_nh(F / (1 + e))`` per reference volume (kT/v); see the module docstring.

    ``F`` 3x3 from the reference; ``T`` in K; ``p`` with keys ``shear_modulus`` (G) and
    ``lame_lambda`` (lambda) in kT/v, ``eigenstrain`` (dimensionless), ``expansion`` (1/K),
    ``t_ref`` (K). Where the free stretch is not positive the energy is evaluated at stretch 1
    (finite; rejected by :func:`eigenstrain_admissible`)."""
    stretch = free_stretch(T, p)
    stretch = jnp.where(stretch > 0.0, stretch, 1.0)
    return stretch**3 * neo_hookean_energy(F / stretch, T, p)


def eigenstrain_admissible(F, T, p):
    """``det F > 0`` and a positive free stretch ``1 + e(T)``."""
    return (jnp.linalg.det(F) > 0.0) & (free_stretch(T, p) > 0.0)


def _finite_array(field: str, value, low: float | None = None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    bad = ~np.isfinite(arr) if low is None else ~(np.isfinite(arr) & (arr > low))
    if arr.size == 0 or np.any(bad):
        lo = "-inf" if low is None else f"{low:g}"
        raise ConfigError(field, f"values must be finite and in the allowed range ({lo}, inf)")
    return arr


@dataclass(frozen=True)
class EigenstrainNeoHookean:
    """Compressible neo-Hookean solid whose stress-free state is the isotropic stretch
    ``1 + e(T)``, ``e(T) = eigenstrain + expansion (T - reference_temperature)``.

    Parameters
    ----------
    E : Young's modulus (kT/v, > 0); a float or one value per cell of its region.
    nu : Poisson's ratio in (-1, 0.5).
    eigenstrain : the eigenstrain at ``reference_temperature`` (> -1); float or per cell.
    expansion : thermal expansion coefficient (1/K, finite; may be negative); float or per cell.
    reference_temperature : K (> 0).
    name, density : label, and mass per reference volume for gravity.
    """

    E: Any
    nu: float = 0.3
    eigenstrain: Any = 0.0
    expansion: Any = 0.0
    reference_temperature: float = 300.0
    name: str = "eigenstrain-neo-hookean"
    density: float = 0.0
    kind = "polymer"

    def __post_init__(self):
        _finite_array(f"{self.name}.E", self.E, 0.0)
        _finite_array(f"{self.name}.eigenstrain", self.eigenstrain, -1.0)
        _finite_array(f"{self.name}.expansion", self.expansion)
        check_range(f"{self.name}.nu", self.nu, -1.0, 0.5)
        t_ref = check_range(f"{self.name}.reference_temperature", self.reference_temperature,
                            0.0, None)
        if not math.isfinite(t_ref):
            raise ConfigError(f"{self.name}.reference_temperature",
                              "must be finite; allowed range (0, inf)")
        check_range(f"{self.name}.density", self.density, 0.0, None, low_inclusive=True)

    def eigenstrain_at(self, T: float):
        """``e(T)`` (a float, or an array per cell)."""
        e = (np.asarray(self.eigenstrain, dtype=float)
             + np.asarray(self.expansion, dtype=float) * (float(T) - self.reference_temperature))
        return float(e) if e.ndim == 0 else e

    def parameters(self) -> Mapping[str, Any]:
        shear_modulus, lame_lambda = lame_from_young(self.E, float(self.nu))
        return {"shear_modulus": shear_modulus, "lame_lambda": lame_lambda,
                "eigenstrain": self.eigenstrain, "expansion": self.expansion,
                "t_ref": float(self.reference_temperature)}

    def energy_fn(self):
        return eigenstrain_energy

    def admissible_fn(self):
        return eigenstrain_admissible

    def volumetric_split(self):
        return None
