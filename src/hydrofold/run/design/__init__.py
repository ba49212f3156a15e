"""``hydrofold design``: the ``[design]`` table of a run file (:mod:`.config`), the
:class:`~hydrofold.design.DesignProblem` it describes and the run file of a design
(:mod:`.build`), and the runner that optimises it into a design folder (:mod:`.runner`). The
design itself (problem, variables, optimisers) is :mod:`hydrofold.design`."""

from ..._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy): the [design] table
# is validated (config) before JAX and the solvers (build, runner) are imported
__getattr__, __dir__, __all__ = attach(__name__, {
    "build": ["best_run_file", "design_problem", "run_data"],
    "config": ["DesignSection", "design_section"],
    "runner": ["CHECKPOINT", "DESIGN_JSON", "EXIT_CODES", "LOG_FILE", "DesignProgress",
               "DesignSummary", "design"],
})
