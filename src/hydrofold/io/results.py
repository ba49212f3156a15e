"""The results folder of a run: what :func:`hydrofold.runner.run` writes, and reads back to
resume.

``summary.json`` (:data:`SUMMARY`), ``checkpoint.npz`` (:data:`CHECKPOINT`), ``hydrofold.log``
(:data:`LOG_FILE`), the XDMF series ``result.xdmf`` with its ``result_h5/`` steps
(:data:`SERIES`), ``frames/frame_###_T=xxx.png``, ``folding.gif`` and ``final.vtu``; the
runner's docstring gives the order in which a step writes them. :class:`RunFolder` writes
them while a run is followed, :func:`read_resume` reads back what a run left, and
:class:`RunSummary` is what a run returns.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import __version__
from ..errors import ConfigError
from .atomic import atomic_path, write_json_atomic
from .config import RunConfig, config_hash

if TYPE_CHECKING:
    from ..model import Model

__all__ = ["CHECKPOINT", "EXIT_CODES", "LOG_FILE", "SERIES", "SUMMARY", "RunFolder",
           "RunSummary", "clear_outputs", "material_type", "read_resume", "run_log", "where"]

# the run's records, wherever they are written from, come from the runner's logger
log = logging.getLogger("hydrofold.runner")

SUMMARY = "summary.json"
CHECKPOINT = "checkpoint.npz"
LOG_FILE = "hydrofold.log"
SERIES = "result"
EXIT_CODES = {"completed": 0, "failed": 1, "interrupted": 130}
_OWN_FILES = (SUMMARY, CHECKPOINT, LOG_FILE, "folding.gif", "final.vtu")


@dataclass(frozen=True)
class RunSummary:
    """What :func:`hydrofold.runner.run` returns: ``status`` (completed | failed |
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
    def exit_code(self) -> int:
        return EXIT_CODES.get(self.status, 1)

    @classmethod
    def of(cls, status: str, message: str, out_dir: Path,
           data: Mapping[str, Any]) -> RunSummary:
        """The summary of a run whose ``summary.json`` holds ``data``."""
        return cls(status, message, out_dir, len(data["steps"]), len(data["outputs"]),
                   data["wall_time_s"], data)


# --------------------------------------------------------------------------- the folder
@contextlib.contextmanager
def run_log(path: Path):
    """INFO records of ``hydrofold.*`` go to ``path`` during the run; records at or above
    the root logger's level still reach the root handlers (the CLI's stderr)."""
    logger = logging.getLogger("hydrofold")
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setLevel(logging.INFO)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()

    class _Forward(logging.Handler):
        def emit(self, record):
            if record.levelno >= root.getEffectiveLevel():
                root.handle(record)

    forward = _Forward()
    saved = logger.level, logger.propagate
    logger.setLevel(min(logging.INFO, logger.getEffectiveLevel()))
    logger.propagate = False
    logger.addHandler(handler)
    logger.addHandler(forward)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.removeHandler(forward)
        logger.setLevel(saved[0])
        logger.propagate = saved[1]
        handler.close()


def clear_outputs(out: Path) -> None:
    """Remove the files an earlier run left in ``out`` (and nothing else)."""
    for name in _OWN_FILES + (f"{SERIES}.xdmf",):
        (out / name).unlink(missing_ok=True)
    for pattern in ("frames/frame_*.png", f"{SERIES}_h5/*.h5"):
        for p in out.glob(pattern):
            p.unlink()


def read_resume(out: Path, cfg: RunConfig, model: Model, smoke: bool) -> dict | None:
    """The saved state of the run in ``out`` (None: nothing converged yet, start over)."""
    if not (out / SUMMARY).is_file():
        raise ConfigError("--resume", f"nothing to resume in {str(out)!r}: no {SUMMARY}")
    try:
        summary = json.loads((out / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError("--resume", f"cannot read {out / SUMMARY}: {exc}") from None
    if summary.get("config_hash") != config_hash(cfg) or \
            bool(summary.get("smoke")) != bool(smoke):
        raise ConfigError("--resume", f"{str(out)!r} holds a run of different settings "
                          f"({summary.get('run_file')}); use a new --out folder")
    if summary.get("status") == "completed":
        return {"summary": summary}
    if not (out / CHECKPOINT).is_file():
        return None
    with np.load(out / CHECKPOINT, allow_pickle=False) as ck:
        state = {k: ck[k] for k in ck.files}
    state["summary"] = json.loads(str(state.pop("summary_json")))
    if state["displacement"].shape != (model.mesh.n_nodes, model.mesh.dim):
        raise ConfigError("--resume", f"the checkpoint in {str(out)!r} does not fit the model")
    return state


# --------------------------------------------------------------------------- summary pieces
def _jsonable_parameters(material) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if dataclasses.is_dataclass(material):
        for f in dataclasses.fields(material):
            value = getattr(material, f.name)
            if f.name == "name":
                continue
            if callable(value):
                value = getattr(value, "__qualname__", repr(value))
            elif isinstance(value, Mapping):
                value = {k: _array_summary(v) for k, v in value.items()}
            else:
                value = _array_summary(value)
            out[f.name] = value
    if hasattr(material, "chemical_potential"):
        out["mu_used"] = float(material.chemical_potential)
    return out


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
    from ..materials import NeoHookean, UserMaterial
    from ..materials.gel import PNIPAMGel

    for cls, name in ((PNIPAMGel, "gel"), (NeoHookean, "neo-hookean"), (UserMaterial, "user")):
        if isinstance(material, cls):
            return name
    return type(material).__name__


def _material_labels(model: Model) -> list[str]:
    names = model.metadata.get("material_names")
    names = names if isinstance(names, Mapping) else {}
    return [str(names.get(region, region)) for region in model.materials]


def _measures(model: Model, displacement: np.ndarray) -> dict | None:
    try:
        from ..analysis.shapes import measure
    except ImportError:
        return None
    try:
        return dict(measure(model, displacement))
    except Exception as exc:  # noqa: BLE001 (a measure must never stop a run)
        log.warning("shape measures failed: %s", exc)
        return None


def _resolved_solver(name: str) -> str:
    from ..solvers.linear import pardiso_available

    return ("pardiso" if pardiso_available() else "superlu") if name == "auto" else name


def where(schedule, value: float) -> str:
    """A parameter value of ``schedule`` in words: ``T = 299.5 K`` or ``load factor 0.5``."""
    return (f"T = {value:g} K" if schedule.parameter == "temperature"
            else f"load factor {value:g}")


# --------------------------------------------------------------------------- writing
class RunFolder:
    """The files of one run in ``out`` while it is followed (not part of the API):
    ``summary`` (the content of ``summary.json``), the XDMF series ``writer``, the
    checkpoint, frames and the final files."""

    def __init__(self, out: Path, cfg: RunConfig, model: Model, schedule):
        self.out, self.cfg, self.model, self.schedule = out, cfg, model, schedule
        self.mesh = model.mesh
        self.material_ids = model.material_of_cell()
        self.labels = _material_labels(model)
        self.t0 = time.perf_counter()
        self.wall_before = 0.0
        self.writer = None
        self.summary: dict[str, Any] = {}

    # ------------------------------------------------------------- summary
    def new_summary(self, solver_name: str, smoke: bool) -> dict[str, Any]:
        """The summary of a run before its first step."""
        mesh, sched = self.mesh, self.schedule
        n_dofs = mesh.n_nodes * mesh.dim
        n_free = n_dofs - len(self.model.prescribed()[0])
        regions = {"cell": {k: len(v) for k, v in mesh.cell_regions.items()},
                   "facet": {k: len(v) for k, v in mesh.facet_regions.items()},
                   "node": {k: len(v) for k, v in mesh.node_regions.items()}}
        materials = {str(i): {"name": label, "region": region, "type": material_type(mat),
                              "parameters": _jsonable_parameters(mat)}
                     for i, ((region, mat), label) in
                     enumerate(zip(self.model.materials.items(), self.labels))}
        return {"status": "running", "message": "", "hydrofold_version": __version__,
                "run_file": self.cfg.source, "structure": self.model.metadata.get("structure"),
                "smoke": smoke, "config": self.cfg.model_dump(mode="json",
                                                              exclude_unset=True),
                "config_hash": config_hash(self.cfg),
                "schedule": {"parameter": sched.parameter, "start": sched.start,
                             "stop": sched.stop, "outputs": list(sched.outputs),
                             "temperature": sched.temperature,
                             "steps": dataclasses.asdict(sched.steps)},
                "wall_time_s": 0.0, "dim": mesh.dim, "cell_type": mesh.cell_type,
                "n_nodes": mesh.n_nodes, "n_cells": mesh.n_cells, "n_dofs": n_dofs,
                "n_free_dofs": n_free, "materials": materials, "regions": regions,
                "linear_solver": _resolved_solver(solver_name),
                "steps": [], "outputs": [], "frames": [], "measures": [],
                "final_measures": None, "files": {}, "warnings": [], "resumed": 0}

    def write_summary(self) -> None:
        self.summary["wall_time_s"] = self.wall_before + time.perf_counter() - self.t0
        write_json_atomic(self.out / SUMMARY, self.summary)

    def warn(self, text: str) -> None:
        log.warning("%s", text)
        self.summary.setdefault("warnings", []).append(text)

    # ------------------------------------------------------------- series
    def open_series(self) -> None:
        """A new series ``result.xdmf`` (cell data ``material``)."""
        from .xdmf import XdmfSeriesWriter

        self.writer = XdmfSeriesWriter(self.out, self.mesh, SERIES,
                                       {"material": self.material_ids})

    def resume(self, summary: dict[str, Any]) -> None:
        """Go on with the summary and the series of the run in the folder."""
        from .xdmf import XdmfSeriesWriter

        self.summary = summary
        self.summary["resumed"] = int(self.summary.get("resumed", 0)) + 1
        self.summary["config"] = self.cfg.model_dump(mode="json", exclude_unset=True)
        self.wall_before = float(self.summary.get("wall_time_s", 0.0))
        self.writer = XdmfSeriesWriter.resume(self.out, self.mesh, SERIES)

    def time(self, value: float) -> float:
        """The series time of a parameter value: its distance from the start (increasing)."""
        return abs(value - self.schedule.start)

    # ------------------------------------------------------------- per step
    def checkpoint(self, st, previous: tuple[float, np.ndarray] | None,
                   next_step: float) -> None:
        """``checkpoint.npz``: the state ``st``, the ``previous`` converged (value, u), the
        nominal size of the next step and the summary."""
        prev_v, prev_u = previous if previous is not None else (math.nan, None)
        with atomic_path(self.out / CHECKPOINT) as tmp, open(tmp, "wb") as f:
            np.savez(f, displacement=st.displacement, value=st.record.value,
                     temperature=st.temperature, load_factor=st.load_factor,
                     index=self.summary["steps"][-1]["index"], previous_value=prev_v,
                     previous_displacement=(np.zeros_like(st.displacement)
                                            if prev_u is None else prev_u),
                     next_step=next_step, summary_json=json.dumps(self.summary),
                     residual_reference=(math.nan if st.residual_reference is None
                                         else st.residual_reference))

    def write_series_step(self, system, st, index: int) -> None:
        from .fields import cell_fields

        mesh = self.mesh
        u3 = np.zeros((mesh.n_nodes, 3))
        u3[:, :mesh.dim] = st.displacement
        try:
            fields = cell_fields(system, st.displacement, st.temperature)
        except Exception as exc:  # noqa: BLE001 (derived fields must not stop a run)
            self.warn(f"derived cell fields at step {index} failed: {exc}")
            fields = {}
        self.writer.write_step(self.time(st.record.value), {"displacement": u3}, fields,
                               {"temperature": st.temperature, "load_factor": st.load_factor,
                                "index": index})

    def record_output(self, st, index: int) -> None:
        """Frame, measures and the summary entry of an output step in the series."""
        value = st.record.value
        entry = {"index": index, "value": value, "time": self.time(value)}
        if self.cfg.output.frames:
            try:
                entry["frame"] = self._frame(st, len(self.summary["outputs"]))
                self.summary["frames"].append(entry["frame"])
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                self.warn(f"frame of step {index} failed: {type(exc).__name__}: {exc}")
        self.summary["outputs"].append(entry)
        measures = _measures(self.model, st.displacement)
        if measures is not None:
            self.summary["measures"].append({"index": index, "value": value, **measures})
            if measures.get("intersecting"):
                contact = self.model.contact is not None and self.model.contact.enabled
                self.warn(f"surfaces pass through each other at {where(self.schedule, value)}"
                          + ("" if contact else
                             "; turn contact on ([contact] enabled = true)"))

    def recover_output(self, system, st, index: int) -> None:
        """Write the output step ``st`` again if a kill came between the checkpoint and the
        summary of that step (the checkpoint has it, the summary's outputs do not)."""
        value = st.record.value
        last = self.summary["steps"][-1]
        if last["output"] and not any(o["index"] == index for o in self.summary["outputs"]):
            if not any(abs(t - self.time(value)) <= 1e-12 * (1.0 + abs(value))
                       for t in self.writer.times):
                self.write_series_step(system, st, index)
            self.record_output(st, index)

    def _floor(self):
        contact = self.model.contact
        return contact.floor if contact is not None and contact.enabled else None

    def _clamped_nodes(self):
        """Nodes with every component fixed (drawn as supports)."""
        from ..model import Clamp

        regions = [c.region for c in self.model.constraints
                   if isinstance(c, Clamp) and c.components is None]
        if not regions:
            return None
        return np.unique(np.concatenate([self.mesh.nodes_of(r) for r in regions]))

    def _frame(self, st, k: int) -> str:
        value = st.record.value
        label = (f"T={value:.3f}" if self.schedule.parameter == "temperature"
                 else f"load={value:.4f}")
        name = f"frames/frame_{k:03d}_{label}.png"
        title = f"{self.model.metadata.get('structure', '')}  {where(self.schedule, value)}"
        path = self.out / name
        path.parent.mkdir(exist_ok=True)
        if self.mesh.dim == 2:
            from ..viz import plot_deformed_2d
            # one frame size for the whole run: the animation does not jump between frames
            plot_deformed_2d(self.mesh, st.displacement, self.material_ids, self.labels, path,
                             title, figsize=(8.0, 5.0), floor=self._floor(),
                             clamped_nodes=self._clamped_nodes())
        else:
            from ..viz import plot_deformed_3d
            plot_deformed_3d(self.mesh, st.displacement, self.material_ids, self.labels, path,
                             title, view=tuple(self.cfg.output.view))
        return name

    # ------------------------------------------------------------- the end
    def finish(self, system, last: tuple[float, np.ndarray] | None, gif: bool = True,
               vtu: bool = True) -> None:
        """``folding.gif``, the final measures of ``last`` (the latest converged (value, u)),
        ``final.vtu`` and the summary's list of files."""
        out = self.out
        files = {"summary": SUMMARY, "series": f"{SERIES}.xdmf", "log": LOG_FILE,
                 "checkpoint": CHECKPOINT}
        frames = [out / f for f in self.summary["frames"]]
        if gif and frames:
            from ..viz import make_gif
            make_gif(frames, out / "folding.gif")
            files["gif"] = "folding.gif"
        if last is not None:
            self.summary["final_measures"] = _measures(self.model, last[1])
            if vtu and self.cfg.output.vtu:
                from .fields import cell_fields
                from .xdmf import write_vtu
                T, _ = self.schedule.state(last[0])
                write_vtu(out / "final.vtu", self.mesh, {"displacement": last[1]},
                          {"material": self.material_ids,
                           **cell_fields(system, last[1], T)})
                files["vtu"] = "final.vtu"
        if self.summary["frames"]:
            files["frames"] = "frames/"
        self.summary["files"] = files
