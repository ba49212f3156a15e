"""Energy terms summed into the total potential, linear solvers, Newton with energy line
search, continuation with an explicit state; swelling kinetics in time (``kinetics``,
``timeline``, ``saddle``)."""

from .continuation import (ContinuationOptions, ContinuationState, ContinuationStep, StepRecord,
                           continuation)
from .driver import Schedule, SimulationResult, Solver, StepState, simulate, solve_static
from .linear import SOLVERS, NotPositiveDefinite, make_linear_solver, pardiso_available
from .newton import NewtonOptions, NewtonResult, newton
from .potential import EnergyTerm, TotalPotential, build_potential
from .kinetics import KineticProblem, KineticResult, KineticStepState, simulate_kinetics
from .timeline import History, TimeSchedule

__all__ = ["ContinuationOptions", "ContinuationState", "ContinuationStep", "EnergyTerm",
           "History", "KineticProblem", "KineticResult", "KineticStepState", "NewtonOptions",
           "NewtonResult", "NotPositiveDefinite", "SOLVERS", "Schedule",
           "SimulationResult", "Solver", "StepRecord", "StepState", "TimeSchedule",
           "TotalPotential", "build_potential", "continuation", "make_linear_solver", "newton",
           "pardiso_available", "simulate", "simulate_kinetics", "solve_static"]
