"""Materials: energy densities W(F, T, params) as pure JAX functions."""

from .base import MATERIAL_KINDS, Material, UserMaterial, broadcast_parameters, positive_jacobian
from .eigenstrain import EigenstrainNeoHookean
from .gel import PNIPAMGel
from .invariants import IsotropicCondition, IsotropicEnergy, invariants
from .neohookean import NeoHookean, lame_from_young, neo_hookean_energy

__all__ = ["MATERIAL_KINDS", "EigenstrainNeoHookean", "IsotropicCondition", "IsotropicEnergy",
           "Material", "NeoHookean", "PNIPAMGel", "UserMaterial", "broadcast_parameters",
           "invariants", "lame_from_young", "neo_hookean_energy", "positive_jacobian"]
