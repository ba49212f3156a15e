"""The run layer: run files (schema and validation), building a structure from one, the run
folder (summary, series, frames, log, checkpoint) and the runner behind ``hydrofold run``; the
only layer that knows files and the command line's needs."""

from .build import build_structure, linear_solver, newton_options, schedule
from .config import RunConfig, RunFileError, config_from_dict, config_hash, load_config
from .bundled import copy_examples, example_description, examples, resolve_run_file
from .folder import EXIT_CODES, RunSummary
from .overrides import apply_overrides, parse_override
from .progress import ProgressReporter
from .runner import run

__all__ = ["EXIT_CODES", "ProgressReporter", "RunConfig", "RunFileError", "RunSummary",
           "build_structure", "config_from_dict", "config_hash", "copy_examples",
           "example_description", "examples", "linear_solver", "load_config",
           "newton_options", "apply_overrides", "parse_override", "resolve_run_file", "run",
           "schedule"]
