"""Energy terms summed into the total potential, factorizations (``factor``) and linear
solvers, Newton with energy line search, continuation with an explicit state; the schedules
followed (``schedules``: load or temperature, and time); swelling kinetics in time
(``kinetics``, ``saddle``) and its discrete adjoint (``kinetics_adjoint``)."""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "continuation": ["ContinuationOptions", "ContinuationState", "ContinuationStep",
                "StepRecord", "continuation"],
    "driver": ["EquilibriumSolver", "SimulationResult", "StepState", "simulate", "solve_static"],
    "factor": ["FactorizationError", "SymmetricFactorization"],
    "linear": ["SOLVERS", "NotPositiveDefinite", "make_linear_solver", "pardiso_available"],
    "newton": ["NewtonOptions", "NewtonResult", "newton"],
    "potential": ["EnergyTerm", "TotalPotential", "build_potential"],
    "kinetics": ["KineticProblem", "KineticResult", "KineticStepState", "simulate_kinetics"],
    "kinetics_adjoint": ["KineticAdjoint", "KineticPath", "KineticSensitivities",
                         "follow_times"],
    "schedules": ["History", "Schedule", "TimeSchedule"],
})
