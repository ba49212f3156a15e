"""Linear solvers, Newton with energy line search, continuation."""

from .continuation import ContinuationOptions, StepRecord, continuation
from .driver import Schedule, SimulationResult, Solver, StepState, simulate, solve_static
from .linear import SOLVERS, NotPositiveDefinite, make_linear_solver
from .newton import NewtonOptions, NewtonResult, newton

__all__ = ["ContinuationOptions", "NewtonOptions", "NewtonResult", "NotPositiveDefinite",
           "SOLVERS", "Schedule", "SimulationResult", "Solver", "StepRecord", "StepState",
           "continuation", "make_linear_solver", "newton", "simulate", "solve_static"]
