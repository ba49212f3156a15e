"""Energy terms summed into the total potential, linear solvers, Newton with energy line
search, continuation with an explicit state."""

from .continuation import (ContinuationOptions, ContinuationState, ContinuationStep, StepRecord,
                           continuation)
from .driver import Schedule, SimulationResult, Solver, StepState, simulate, solve_static
from .linear import SOLVERS, NotPositiveDefinite, make_linear_solver, pardiso_available
from .newton import NewtonOptions, NewtonResult, newton
from .potential import EnergyTerm, TotalPotential, build_potential

__all__ = ["ContinuationOptions", "ContinuationState", "ContinuationStep", "EnergyTerm",
           "NewtonOptions", "NewtonResult", "NotPositiveDefinite", "SOLVERS", "Schedule",
           "SimulationResult", "Solver", "StepRecord", "StepState", "TotalPotential",
           "build_potential", "continuation", "make_linear_solver", "newton",
           "pardiso_available", "simulate", "solve_static"]
