"""The run layer: run files (schema and validation), building a structure from one, the run
folder (summary, series, frames, log, checkpoint) and the runner behind ``hydrofold run``; the
only layer that knows files and the command line's needs."""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "build": ["build_structure", "linear_solver", "newton_options", "schedule"],
    "config": ["RunConfig", "config_from_dict", "config_hash", "load_config"],
    "schema": ["RunFileError"],
    "bundled": ["copy_examples", "example_description", "examples", "resolve_run_file"],
    "summary": ["EXIT_CODES", "RunSummary"],
    "overrides": ["apply_overrides", "parse_override"],
    "progress": ["ProgressReporter"],
    "runner": ["run"],
})
