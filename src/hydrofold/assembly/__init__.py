"""Assembly: quadrature-point kernels (JAX derivatives, numba contraction), the sparse pattern,
the elastic energy and gravity as energy terms, and the output fields per cell."""

from .elastic import ElasticEnergy
from .fields import (FIELD_NAMES, FIELD_UNITS, KINETIC_FIELDS, SCALAR_FIELDS, cell_fields,
                     von_mises)
from .gravity import ExternalForce, GravityPotential, nodal_body_force

__all__ = ["FIELD_NAMES", "FIELD_UNITS", "KINETIC_FIELDS", "SCALAR_FIELDS", "ElasticEnergy",
           "ExternalForce", "GravityPotential", "cell_fields", "nodal_body_force", "von_mises"]
