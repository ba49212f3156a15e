"""Assembly: quadrature-point kernels (JAX derivatives, numba contraction), the sparse pattern,
the elastic energy and gravity as energy terms, and the output fields per cell."""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "elastic": ["ElasticEnergy"],
    "field_names": ["FIELD_NAMES", "FIELD_UNITS", "KINETIC_FIELDS", "SCALAR_FIELDS"],
    "fields": ["cell_fields", "von_mises"],
    "gravity": ["ExternalForce", "GravityPotential", "nodal_body_force"],
})
