"""Materials: energy densities W(F, T, params) as pure JAX functions."""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "base": ["MATERIAL_KINDS", "Material", "UserMaterial", "broadcast_parameters",
                "positive_jacobian"],
    "eigenstrain": ["EigenstrainNeoHookean"],
    "gel": ["PNIPAMGel"],
    "invariants": ["IsotropicCondition", "IsotropicEnergy", "invariants"],
    "neohookean": ["NeoHookean", "lame_from_young", "neo_hookean_energy"],
})
