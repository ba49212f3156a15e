"""Assembly: JAX quadrature-point kernels, sparse pattern, energy/residual/tangent."""

from .system import EnergyTerm, System, build_system

__all__ = ["EnergyTerm", "System", "build_system"]
