"""The summary of a run (``summary.json``): what it holds before the first step
(:func:`new_summary`: the run file, the model, its materials and the schedule, as JSON) and
:class:`RunSummary`, what :func:`hydrofold.run.runner.run` returns. The steps, outputs,
measures and events are added by :class:`~hydrofold.run.folder.RunFolder` as the run goes.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..analysis.shapes import measure
from ..materials import NeoHookean, UserMaterial
from ..materials.chi_laws import ChiLaw
from ..materials.gel import PNIPAMGel
from ..solvers import Schedule, TimeSchedule, pardiso_available
from ..structures import Structure
from .config import RunConfig
from .fingerprint import config_hash, fingerprint
from .report import units_entry

__all__ = ["CHECK_FAILED", "EXIT_CODES", "SUMMARY", "RunSummary", "material_type",
           "new_summary", "shape_measures"]

# the run's records, wherever they are written from, come from the runner's logger
log = logging.getLogger("hydrofold.run.runner")

SUMMARY = "summary.json"
EXIT_CODES = {"completed": 0, "failed": 1, "interrupted": 130}
#: exit status of a run that completed while one of its self-checks failed or could not be
#: made (an intersection with contact on, a stability not computed, a reference not solved):
#: its results are written, but they are not what the run promised
CHECK_FAILED = 3


@dataclass(frozen=True)
class RunSummary:
    """What :func:`hydrofold.run.runner.run` returns: ``status`` (completed | failed |
    interrupted), a one-line ``message``, the output folder, converged steps and outputs,
    and ``data`` (the content of ``summary.json``)."""

    status: str
    message: str
    out_dir: Path
    n_steps: int
    n_outputs: int
    wall_time_s: float
    data: Mapping[str, Any]

    @property
    def checks_failed(self) -> list:
        """The self-checks that failed (``summary.json`` ``checks_failed``): each a dict
        of ``check``, ``where`` and ``reason``."""
        return list(self.data.get("checks_failed", []))

    @property
    def exit_code(self) -> int:
        if self.status == "completed" and self.checks_failed:
            return CHECK_FAILED
        return EXIT_CODES.get(self.status, 1)

    @classmethod
    def of(cls, status: str, message: str, out_dir: Path,
           data: Mapping[str, Any]) -> RunSummary:
        """The summary of a run whose ``summary.json`` holds ``data``."""
        return cls(status, message, out_dir, len(data["steps"]), len(data["outputs"]),
                   data["wall_time_s"], data)


def new_summary(cfg: RunConfig, structure: Structure, schedule: Schedule | TimeSchedule,
                labels: list[str], solver_name: str, smoke: bool) -> dict[str, Any]:
    """The summary of a run before its first step: the run file, the model's size, its
    materials (``labels``: one a region, as the structure names them) and the schedule."""
    model = structure.model
    mesh, sched = model.mesh, schedule
    dofs = model.dofs
    regions = {"cell": {k: len(v) for k, v in mesh.cell_regions.items()},
               "facet": {k: len(v) for k, v in mesh.facet_regions.items()},
               "node": {k: len(v) for k, v in mesh.node_regions.items()}}
    materials = {str(i): {"name": label, "region": region, "type": material_type(mat),
                          "kind": mat.kind, "parameters": _jsonable_parameters(mat)}
                 for i, ((region, mat), label) in
                 enumerate(zip(model.materials.items(), labels))}
    return {"status": "running", "message": "", "checks_failed": [],
            "hydrofold_version": __version__,
            "run_file": cfg.source, "structure": structure.name,
            "smoke": smoke, "config": cfg.model_dump(mode="json",
                                                          exclude_unset=True),
            "config_hash": config_hash(cfg), "fingerprint": fingerprint(cfg),
            "overrides": cfg.overrides,
            "units": units_entry(cfg, sched, mesh.dim),
            "schedule": _schedule_summary(sched),
            "wall_time_s": 0.0, "dim": mesh.dim, "cell_type": mesh.cell_type,
            "n_nodes": mesh.n_nodes, "n_cells": mesh.n_cells, "n_dofs": dofs.n_dofs,
            "n_free_dofs": dofs.n_free, "materials": materials, "regions": regions,
            "linear_solver": _resolved_solver(solver_name),
            "steps": [], "outputs": [], "frames": [], "measures": [],
            "limit_points": [], "bifurcations": [], "final_measures": None, "files": {},
            "warnings": [], "resumed": 0}


def _jsonable_parameters(material) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if dataclasses.is_dataclass(material):
        for f in dataclasses.fields(material):
            value = getattr(material, f.name)
            if f.name == "name":
                continue
            if isinstance(value, ChiLaw):
                value = value.name
            elif callable(value):
                value = _function_name(value)
            elif isinstance(value, tuple) and value and all(callable(v) for v in value):
                value = [_function_name(v) for v in value]
            elif isinstance(value, Mapping):
                value = {k: _array_summary(v) for k, v in value.items()}
            else:
                value = _array_summary(value)
            out[f.name] = value
    if isinstance(material, PNIPAMGel):
        out["mu_used"] = float(material.chemical_potential)
    return out


def _function_name(fn) -> str:
    name = getattr(fn, "__qualname__", None)  # a user's function, or a callable object
    return name if isinstance(name, str) else type(fn).__name__


def _array_summary(value):
    arr = np.asarray(value) if not isinstance(value, (str, bool, type(None))) else None
    if arr is None or arr.ndim == 0:
        return value.item() if isinstance(value, np.generic) else value
    if arr.size <= 100:
        return arr.tolist()
    return {"per_cell": True, "min": float(arr.min()), "max": float(arr.max()),
            "mean": float(arr.mean())}


def material_type(material) -> str:
    """``gel``, ``neo-hookean``, ``user`` or the class name."""
    for cls, name in ((PNIPAMGel, "gel"), (NeoHookean, "neo-hookean"), (UserMaterial, "user")):
        if isinstance(material, cls):
            return name
    return type(material).__name__


def shape_measures(structure: Structure, displacement: np.ndarray) -> dict | None:
    """The structure's shape measures at ``displacement``; None (and a warning) where they
    fail: a measure never stops a run."""
    try:
        return dict(measure(structure, displacement))
    except Exception as exc:  # noqa: BLE001 (a measure must never stop a run)
        log.warning("shape measures failed: %s", exc)
        return None


def _schedule_summary(sched: Schedule | TimeSchedule) -> dict[str, Any]:
    """The schedule as JSON: its parameter, range, outputs and step control; a time schedule
    with its temperature and bath histories as (time, value) pairs."""
    out = {"parameter": sched.parameter, "start": sched.start, "stop": sched.stop,
           "outputs": list(sched.outputs), "steps": dataclasses.asdict(sched.steps)}
    if isinstance(sched, TimeSchedule):
        out.update(temperature_history=[list(p) for p in sched.temperature.points],
                   bath_mu_history=[list(p) for p in sched.bath.points],
                   time_unit="l^2/D (l: the length unit, D: a gel diffusivity of 1)")
    else:
        out["temperature"] = sched.temperature
    return out


def _resolved_solver(name: str) -> str:
    return ("pardiso" if pardiso_available() else "superlu") if name == "auto" else name
