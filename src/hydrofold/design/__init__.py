"""Inverse design by adjoint gradients, the Python API (``docs/design.md``): the design problem
(variables -> structure -> equilibria at the objective's temperatures -> objective and its
gradient by the adjoint, and the finite-difference check), the design variables with their
density filter, SIMP/RAMP interpolation, total variation and volume fraction, and the
optimiser drivers (L-BFGS-B, MMA). Reads and writes no files: ``hydrofold design``
(:mod:`hydrofold.run.design`) builds a :class:`DesignProblem` from a run file's ``[design]``
table and writes the design's folder.

::

    from hydrofold.design import DesignProblem, MaterialVariable, Optimization
    problem = DesignProblem(build, params, [MaterialVariable("E", "passive", "E", 0.01, 1.0,
                                                             log=True)], objective)
    evaluation = problem.evaluate(problem.z0)          # objective, gradient, warm start
    optimization = Optimization(problem)
    status, message = optimization.run("lbfgsb", max_iterations=30)
"""

from .check import TIGHT_NEWTON, GradientCheck, GradientCheckError
from .optimize import FEASIBLE, NEAR_SINGULAR, OPTIMIZERS, DesignFailure, Optimization
from .kinetic import KineticDesignProblem
from .problem import DesignProblem, Evaluation, WarmStart
from .variables import (CellField, DesignVariable, MaterialVariable, StructureVariable,
                        TotalVariation, VolumeFraction, density_filter, get_path,
                        neighbour_pairs, set_path)

__all__ = ["CellField", "DesignFailure", "DesignProblem", "DesignVariable", "Evaluation",
           "FEASIBLE", "GradientCheck", "GradientCheckError", "KineticDesignProblem",
           "MaterialVariable",
           "NEAR_SINGULAR", "OPTIMIZERS", "Optimization", "StructureVariable", "TIGHT_NEWTON",
           "TotalVariation", "VolumeFraction", "WarmStart", "density_filter", "get_path",
           "neighbour_pairs", "set_path"]
