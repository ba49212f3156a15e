"""``hydrofold design``: the ``[design]`` table of a run file (:mod:`.config`), the
:class:`~hydrofold.design.DesignProblem` it describes and the run file of a design
(:mod:`.build`), and the runner that optimises it into a design folder (:mod:`.runner`). The
design itself (problem, variables, optimisers) is :mod:`hydrofold.design`."""

from .build import best_run_file, design_problem, run_data
from .config import DesignSection, design_section
from .runner import (CHECKPOINT, DESIGN_JSON, EXIT_CODES, LOG_FILE, DesignProgress,
                     DesignSummary, design)

__all__ = ["CHECKPOINT", "DESIGN_JSON", "DesignProgress", "DesignSection", "DesignSummary",
           "EXIT_CODES", "LOG_FILE", "best_run_file", "design", "design_problem",
           "design_section", "run_data"]
