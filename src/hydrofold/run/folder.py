"""The results folder of a run: what :func:`hydrofold.run.runner.run` writes, and reads back
to resume.

``summary.json`` (:data:`SUMMARY`), ``checkpoint.npz`` (:data:`CHECKPOINT`), ``hydrofold.log``
(:data:`LOG_FILE`), the XDMF series ``result.xdmf`` with its ``result_h5/`` steps
(:data:`SERIES`), ``frames/frame_###_T=xxx.png`` (``t=xxx`` for a time schedule),
``folding.gif``, ``animation.npz`` (:data:`PATH_FILE`: the converged steps between outputs
that the GIF interpolates, when ``[output] interpolate`` is on), ``final.vtu`` and, for a time
schedule, ``measures.png`` (:data:`MEASURES_PLOT`); the runner's docstring gives the order in
which a step writes them. :class:`RunFolder` writes them while a run is followed,
:func:`read_resume` reads back what a run left (its summary and the
:class:`~hydrofold.solvers.ContinuationState` of the last converged step, which is all the
checkpoint holds besides the summary), and :class:`RunSummary` is what a run returns.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..analysis.shapes import measure
from ..assembly import cell_fields
from ..errors import ConfigError
from ..io.atomic import atomic_path, write_json_atomic
from ..io.xdmf import XdmfSeriesWriter, read_xdmf_series, write_vtu
from ..materials import NeoHookean, UserMaterial
from ..materials.chi_laws import ChiLaw
from ..materials.gel import PNIPAMGel
from ..model import Clamp
from ..solvers import (ContinuationState, KineticProblem, KineticStepState, Schedule, StepState,
                       TimeSchedule, pardiso_available)
from ..structures import Structure
from ..viz import (RESULT_FILES, FrameStyle, Scene, draw_frame, extent, frame_geometry,
                   make_gif, plot_measures, plottable_measures, value_range,
                   write_animation)
from .config import RunConfig
from .fingerprint import check_resume, config_hash, fingerprint
from .report import summary_report, units_entry

__all__ = ["CHECKPOINT", "CHECK_FAILED", "EXIT_CODES", "LOG_FILE", "MEASURES_PLOT",
           "PATH_FILE", "SERIES", "SUMMARY", "RunFolder", "RunSummary", "clear_outputs",
           "material_type", "read_resume", "run_log"]

# the run's records, wherever they are written from, come from the runner's logger
log = logging.getLogger("hydrofold.run.runner")

SUMMARY = "summary.json"
CHECKPOINT = "checkpoint.npz"
LOG_FILE = "hydrofold.log"
SERIES = "result"
PATH_FILE = "animation.npz"
MEASURES_PLOT = "measures.png"
EXIT_CODES = {"completed": 0, "failed": 1, "interrupted": 130}
#: exit status of a run that completed while one of its self-checks failed or could not be
#: made (an intersection with contact on, a stability not computed, a reference not solved):
#: its results are written, but they are not what the run promised
CHECK_FAILED = 3
_OWN_FILES = (SUMMARY, CHECKPOINT, LOG_FILE, PATH_FILE, "folding.gif", "final.vtu",
              MEASURES_PLOT)
#: hydrofold.viz redraws a run folder from these files (its RESULT_FILES names them too)
PICTURE_FILES = RESULT_FILES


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


def read_resume(out: Path, cfg: RunConfig, n_free: int, smoke: bool
                ) -> tuple[dict, ContinuationState | None]:
    """(summary, continuation state) of the run in ``out``; the state is None when nothing
    converged yet (start over) or the run has completed."""
    summary = check_resume(out, cfg, smoke)
    if summary.get("status") == "completed" or not (out / CHECKPOINT).is_file():
        return summary, None
    with np.load(out / CHECKPOINT, allow_pickle=False) as ck:
        arrays = {k: ck[k] for k in ck.files}
    summary = json.loads(str(arrays.pop("summary_json")))
    state = ContinuationState.from_arrays(arrays)
    if state.x.shape != (n_free,):
        raise ConfigError("resume", f"the checkpoint in {str(out)!r} does not fit the model")
    return summary, state


# --------------------------------------------------------------------------- summary pieces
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


def _measures(structure: Structure, displacement: np.ndarray) -> dict | None:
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


def _equilibrium_at_times(entries, equilibrium) -> list[dict] | None:
    """The equilibrium measures at each kinetic output's temperature, with its time: the
    reference path of the measures plot (None without an equilibrium path)."""
    if not equilibrium:
        return None
    by_temperature = {round(float(e["temperature"]), 9): e for e in equilibrium}
    out = []
    for e in entries:
        ref = by_temperature.get(round(float(e["temperature"]), 9))
        if ref is not None:
            out.append({**ref, "time": e["time"]})
    return out


def _resolved_solver(name: str) -> str:
    return ("pardiso" if pardiso_available() else "superlu") if name == "auto" else name


def _length_unit(cfg: RunConfig) -> str:
    """The axis unit of the pictures: ``[output] length_unit``, else the model's length of
    ``[units]`` (``"1 mm"`` -> ``mm``; ``"50 um"`` stays: lengths are in units of 50 um), else
    ``h``, the layer thickness the builders measure lengths in (docs/structures.md)."""
    if cfg.output.length_unit is not None:
        return cfg.output.length_unit
    text = cfg.unit_system.length_text
    if text:
        number, _, unit = text.strip().partition(" ")
        return unit.strip() if unit and number in ("1", "1.0") else text.strip()
    return "h"


# --------------------------------------------------------------------------- writing
class _Path:
    """Converged steps kept for the GIF: step index, series time, parameter value,
    displacement ``(n_nodes, dim)`` and the frame field ``(n_cells,)`` (or None)."""

    def __init__(self):
        self.indices, self.times, self.values = [], [], []
        self.displacements, self.fields = [], []

    def add(self, index, time_, value, displacement, field) -> None:
        self.indices.append(int(index))
        self.times.append(float(time_))
        self.values.append(float(value))
        self.displacements.append(np.array(displacement, dtype=float))
        self.fields.append(None if field is None else np.array(field, dtype=float))

    def save(self, path: Path) -> None:
        arrays = {"index": np.array(self.indices), "time": np.array(self.times),
                  "value": np.array(self.values),
                  "displacement": np.array(self.displacements)}
        if self.fields and self.fields[0] is not None:
            arrays["field"] = np.array(self.fields)
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, **arrays)

    @classmethod
    def load(cls, path: Path, last_index: int) -> _Path:
        """The steps saved in ``path`` up to step ``last_index`` (empty if none)."""
        out = cls()
        if not path.is_file():
            return out
        with np.load(path, allow_pickle=False) as f:
            field = f["field"] if "field" in f.files else None
            for k, index in enumerate(f["index"]):
                if index <= last_index:
                    out.add(index, f["time"][k], f["value"][k], f["displacement"][k],
                            None if field is None else field[k])
        return out


class RunFolder:
    """The files of one run in ``out`` while it is followed (not part of the API):
    ``summary`` (the content of ``summary.json``), the XDMF series ``writer``, the
    checkpoint, frames and the final files."""

    def __init__(self, out: Path, cfg: RunConfig, structure: Structure,
                 schedule: Schedule | TimeSchedule, kinetics: KineticProblem | None = None):
        self.out, self.cfg, self.structure, self.schedule = out, cfg, structure, schedule
        self.kinetics = kinetics  # the kinetic problem of a time schedule (output fields)
        self.model = structure.model
        self.mesh = self.model.mesh
        self.material_ids = self.model.material_of_cell()
        self.labels = [structure.label(region) for region in self.model.materials]
        self.kinds = [m.kind for m in self.model.materials.values()]
        out_cfg = cfg.output
        self.scene = Scene(self.mesh, self.material_ids, tuple(self.labels), tuple(self.kinds),
                           structure.name, schedule.parameter, self._floor(),
                           self._clamped_nodes(), tuple(out_cfg.view), _length_unit(cfg),
                           tuple(schedule.temperature.points)
                           if isinstance(schedule, TimeSchedule) else ())
        self.style = FrameStyle(field=out_cfg.field, cmap=out_cfg.colormap, dpi=out_cfg.dpi)
        self._fields: dict[int, dict] = {}  # cell fields of the output steps being written
        self._shown: list = []  # displacements and field values of the frames drawn so far
        self.path = _Path()  # the converged steps the GIF interpolates between
        self.t0 = time.perf_counter()
        self.wall_before = 0.0
        self.writer: XdmfSeriesWriter | None = None
        self.summary: dict[str, Any] = {}

    # ------------------------------------------------------------- summary
    def new_summary(self, solver_name: str, smoke: bool) -> dict[str, Any]:
        """The summary of a run before its first step."""
        mesh, sched = self.mesh, self.schedule
        dofs = self.model.dofs
        regions = {"cell": {k: len(v) for k, v in mesh.cell_regions.items()},
                   "facet": {k: len(v) for k, v in mesh.facet_regions.items()},
                   "node": {k: len(v) for k, v in mesh.node_regions.items()}}
        materials = {str(i): {"name": label, "region": region, "type": material_type(mat),
                              "kind": mat.kind, "parameters": _jsonable_parameters(mat)}
                     for i, ((region, mat), label) in
                     enumerate(zip(self.model.materials.items(), self.labels))}
        return {"status": "running", "message": "", "checks_failed": [],
                "hydrofold_version": __version__,
                "run_file": self.cfg.source, "structure": self.structure.name,
                "smoke": smoke, "config": self.cfg.model_dump(mode="json",
                                                              exclude_unset=True),
                "config_hash": config_hash(self.cfg), "fingerprint": fingerprint(self.cfg),
                "overrides": self.cfg.overrides,
                "units": units_entry(self.cfg, sched, mesh.dim),
                "schedule": _schedule_summary(sched),
                "wall_time_s": 0.0, "dim": mesh.dim, "cell_type": mesh.cell_type,
                "n_nodes": mesh.n_nodes, "n_cells": mesh.n_cells, "n_dofs": dofs.n_dofs,
                "n_free_dofs": dofs.n_free, "materials": materials, "regions": regions,
                "linear_solver": _resolved_solver(solver_name),
                "steps": [], "outputs": [], "frames": [], "measures": [],
                "limit_points": [], "bifurcations": [], "final_measures": None, "files": {},
                "warnings": [], "resumed": 0}

    def write_summary(self) -> None:
        self.summary["wall_time_s"] = self.wall_before + time.perf_counter() - self.t0
        write_json_atomic(self.out / SUMMARY, self.summary)

    def warn(self, text: str) -> None:
        log.warning("%s", text)
        self.summary.setdefault("warnings", []).append(text)

    def fail_check(self, check: str, where: str, reason: str) -> None:
        """A self-check of the run failed or could not be made: a warning now, an entry of
        ``checks_failed`` in the summary and exit status :data:`CHECK_FAILED` at the end."""
        self.warn(f"{check} check failed at {where}: {reason}")
        self.summary.setdefault("checks_failed", []).append(
            {"check": check, "where": where, "reason": reason})

    # ------------------------------------------------------------- series
    def open_series(self) -> None:
        """A new series ``result.xdmf`` (cell data ``material``)."""
        self.writer = XdmfSeriesWriter(self.out, self.mesh, SERIES,
                                       {"material": self.material_ids})

    def resume(self, summary: dict[str, Any], last_index: int = -1) -> None:
        """Go on with the summary, the series and the GIF's steps of the run in the folder
        (up to step ``last_index``, the checkpoint's)."""
        self.path = _Path.load(self.out / PATH_FILE, last_index)
        self.summary = summary
        self.summary["resumed"] = int(self.summary.get("resumed", 0)) + 1
        self.summary["config"] = self.cfg.model_dump(mode="json", exclude_unset=True)
        self.summary["overrides"] = self.cfg.overrides
        self.wall_before = float(self.summary.get("wall_time_s", 0.0))
        self.writer = XdmfSeriesWriter.resume(self.out, self.mesh, SERIES)

    def time(self, value: float) -> float:
        """The series time of a parameter value: its distance from the start (increasing).
        On a path that has turned back (arc length through a limit point) the distance
        travelled along the parameter instead, summed over the converged steps up to the
        latest (``value`` is the latest step's), so that the series and the GIF's steps stay
        in path order."""
        steps = self.summary.get("steps") or ()
        values = [s["value"] for s in steps]
        if len(values) >= 3 and values[-1] == value:
            diffs = np.diff(values)
            if np.any(diffs > 0) and np.any(diffs < 0):
                return float(np.sum(np.abs(diffs)) + abs(values[0] - self.schedule.start))
        return abs(value - self.schedule.start)

    # ------------------------------------------------------------- per step
    def checkpoint(self, state: ContinuationState) -> None:
        """``checkpoint.npz``: the continuation state after the last converged step and the
        summary up to it."""
        with atomic_path(self.out / CHECKPOINT) as tmp, open(tmp, "wb") as f:
            np.savez(f, summary_json=json.dumps(self.summary), **state.to_arrays())

    def write_series_step(self, geometry, st: StepState) -> None:
        """The output step ``st`` in the series, with its cell fields."""
        mesh = self.mesh
        index = st.record.index
        u3 = np.zeros((mesh.n_nodes, 3))
        u3[:, :mesh.dim] = st.displacement
        point = {"displacement": u3}
        if isinstance(st, KineticStepState) and self.kinetics is not None:
            point.update(mu=st.chemical_potential, solvent_concentration=st.concentration)
        try:
            fields = self._cell_fields(geometry, st)
        except Exception as exc:  # noqa: BLE001 (derived fields must not stop a run)
            self.warn(f"derived cell fields at step {index} failed: {exc}")
            fields = {}
        self._fields[index] = fields
        self.writer.write_step(self.time(st.record.value), point, fields,
                               {"temperature": st.temperature, "load_factor": st.load_factor,
                                "index": index})

    def _cell_fields(self, geometry, st: StepState) -> dict[str, np.ndarray]:
        """The cell fields of ``st`` (of a time schedule's step: with the gel's own mu in
        the stress, and ``mu`` and ``solvent_concentration``)."""
        if isinstance(st, KineticStepState) and self.kinetics is not None:
            return self.kinetics.cell_fields(st)
        return cell_fields(self.model, st.displacement, st.temperature, geometry)

    def record_output(self, st: StepState) -> None:
        """Frame, measures and the summary entry of an output step in the series."""
        value, index = st.record.value, st.record.index
        entry = {"index": index, "value": value, "time": self.time(value)}
        if self.cfg.output.frames:
            try:
                entry["frame"] = self._frame(st, len(self.summary["outputs"]))
                self.summary["frames"].append(entry["frame"])
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                self.warn(f"frame of step {index} failed: {type(exc).__name__}: {exc}")
        self.summary["outputs"].append(entry)
        measures = _measures(self.structure, st.displacement)
        if measures is not None:
            extra = ({"time": st.time, "temperature": st.temperature,
                      "gel_volume_ratio": st.gel_volume_ratio}
                     if isinstance(st, KineticStepState) else {})
            self.summary["measures"].append({"index": index, "value": value, **extra,
                                             **measures})
            if measures.get("intersecting"):
                contact = self.model.contact is not None and self.model.contact.enabled
                if contact:  # the barrier exists to prevent exactly this
                    self.fail_check("intersection", self.schedule.where(value),
                                    "surfaces pass through each other with contact on")
                else:
                    self.warn(f"surfaces pass through each other at "
                              f"{self.schedule.where(value)}; turn contact on "
                              f"([contact] enabled = true)")

    def record_event(self, kind: str, value: float, step: int,
                     displacement: np.ndarray,
                     between: tuple[float, float] | None = None) -> None:
        """A limit point or bifurcation the path found (``summary.json`` ``limit_points`` /
        ``bifurcations``): the parameter there, the step after it, and the structure's
        measures at the interpolated displacement ``(n_nodes, dim)`` (its first number as
        ``measure``); a limit point plain continuation snapped over also the parameters of
        the two converged steps around it (``between``: the shape after the snap is the
        step's)."""
        entry: dict[str, Any] = {"value": float(value), "step": int(step),
                                 "where": self.schedule.where(float(value))}
        if between is not None:
            entry["between"] = [float(v) for v in between]
            entry["snapped"] = True
        measures = _measures(self.structure, displacement)
        if measures:
            numbers = {k: v for k, v in measures.items() if isinstance(v, (int, float))
                       and not isinstance(v, bool)}
            if numbers:
                name = next(iter(numbers))
                entry["measure"] = {"name": name, "value": float(numbers[name])}
            entry["measures"] = measures
        key = "limit_points" if kind == "limit point" else "bifurcations"
        self.summary.setdefault(key, []).append(entry)
        log.info("%s at %s", kind, entry["where"])

    def record_step(self, geometry, st: StepState) -> None:
        """Keep a converged step for the GIF's frames between outputs (``[output]
        interpolate``): steps closer than 1/4 of a GIF frame to the last kept one are
        skipped, so the memory held stays about 4 x ``fps * gif_duration`` steps."""
        out = self.cfg.output
        if not (out.frames and out.gif and out.interpolate):
            return
        t = self.time(st.record.value)
        span = abs(self.schedule.stop - self.schedule.start)
        gap = span / max(1.0, 4.0 * out.fps * out.gif_duration)
        if self.path.times and t - self.path.times[-1] < gap and not st.record.output:
            return
        values = None
        if self.style.field != "material":
            try:
                values = self._cell_fields(geometry, st)[self.style.field]
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                log.info("cell fields of step %d failed: %s", st.record.index, exc)
                return
        self.path.add(st.record.index, t, st.record.value, st.displacement, values)
        if st.record.output:  # persisted with each output, so that a resumed run has it
            self.path.save(self.out / PATH_FILE)

    def recover_output(self, geometry, st: StepState) -> None:
        """Write the output step ``st`` again if a kill came between the checkpoint and the
        summary of that step (the checkpoint has it, the summary's outputs do not)."""
        value = st.record.value
        last = self.summary["steps"][-1]
        if last["output"] and not any(o["index"] == st.record.index
                                      for o in self.summary["outputs"]):
            if not any(abs(t - self.time(value)) <= 1e-12 * (1.0 + abs(value))
                       for t in self.writer.times):
                self.write_series_step(geometry, st)
            self.record_output(st)

    def _floor(self):
        contact = self.model.contact
        return contact.floor if contact is not None and contact.enabled else None

    def _clamped_nodes(self):
        """Nodes with every component fixed (drawn as supports)."""
        regions = [c.region for c in self.model.constraints
                   if isinstance(c, Clamp) and c.components is None]
        if not regions:
            return None
        return np.unique(np.concatenate([self.mesh.nodes_of(r) for r in regions]))

    def _frame(self, st: StepState, k: int) -> str:
        """Draw the frame of output ``k`` on the view box and colour scale of the frames so
        far (:meth:`finish` redraws them all on those of the whole run)."""
        value = st.record.value
        label = {"temperature": f"T={value:.3f}", "time": f"t={value:.4g}"}.get(
            self.schedule.parameter, f"load={value:.4f}")
        name = f"frames/frame_{k:03d}_{label}.png"
        path = self.out / name
        path.parent.mkdir(exist_ok=True)
        values = self._values(st.record.index)
        self._shown.append((st.displacement, values))
        draw_frame(self.scene, st.displacement, path, self.scene.title(value), values,
                   self._style([u for u, _ in self._shown], [v for _, v in self._shown]))
        return name

    def _values(self, index: int):
        """The frame field of output step ``index`` (None when coloured by material)."""
        if self.style.field == "material":
            return None
        fields = self._fields.pop(index, {})
        if self.style.field not in fields:
            raise ConfigError("output.field", f"no {self.style.field} at step {index}")
        return fields[self.style.field]

    def _style(self, displacements, values) -> FrameStyle:
        """The frame style on the box of ``displacements`` and the scale of ``values``."""
        scale = None if self.style.field == "material" else value_range(values)
        return self.style.with_box(extent(self.scene, displacements), scale)

    def redraw_frames(self) -> FrameStyle | None:
        """Draw every frame again on the view box and the colour scale of all the written
        steps, read back from the series (and of the GIF's steps between them), so that the
        frames on disk and the GIF share one set of axes and one scale. Returns that style
        (None when there is no frame)."""
        frames = self.summary["frames"]
        if not frames:
            return None
        _, _, _, steps = read_xdmf_series(self.out / f"{SERIES}.xdmf")
        dim = self.mesh.dim
        shown = [np.asarray(p["displacement"])[:, :dim] for _, p, _ in steps]
        colour = self.style.field != "material"
        values = [np.asarray(c[self.style.field]).reshape(-1) if colour else None
                  for _, _, c in steps]
        by_index = {int(o["index"]): k for k, o in enumerate(self.summary["outputs"])}
        style = self._style(shown + list(self.path.displacements), values)
        entries = [o for o in self.summary["outputs"] if "frame" in o]
        fig = None
        for entry in entries:
            k = by_index[int(entry["index"])]
            if k >= len(shown):
                continue
            fig = draw_frame(self.scene, shown[k], self.out / entry["frame"],
                             self.scene.title(entry["value"]), values[k], style)
        self.summary["picture"] = {
            "scene": self.scene.to_json(), "field": style.field, "colormap": style.cmap,
            "limits": [list(r) for r in style.limits], "dpi": style.dpi,
            "value_range": None if style.value_range is None else list(style.value_range),
            **(frame_geometry(fig) if fig is not None else {})}
        return style

    def _gif(self, path: Path, frames: list[Path], style: FrameStyle | None) -> None:
        """``folding.gif``: ``[output] gif_duration`` seconds of frames interpolated between
        the converged steps (``interpolate``), or the frames on disk shown in turn."""
        out = self.cfg.output
        p = self.path
        if out.interpolate and style is not None and len(p.times) >= 2:
            write_animation(self.scene, np.array(p.times), np.array(p.values),
                            p.displacements, path, style,
                            None if style.field == "material" else p.fields,
                            out.gif_duration, out.fps, interpolate=True)
        else:
            make_gif(frames, path, duration_s=out.gif_duration / len(frames))

    # ------------------------------------------------------------- the end
    def finish(self, geometry, last: StepState | None, gif: bool = True,
               vtu: bool = True) -> None:
        """``folding.gif``, the final measures of ``last`` (the latest converged step),
        ``final.vtu`` and the summary's list of files."""
        out = self.out
        files = {"summary": SUMMARY, "series": f"{SERIES}.xdmf", "log": LOG_FILE,
                 "checkpoint": CHECKPOINT}
        style = None
        if self.summary["frames"]:
            try:
                style = self.redraw_frames()
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                self.warn(f"redrawing the frames failed: {type(exc).__name__}: {exc}")
        frames = [out / f for f in self.summary["frames"]]
        if gif and frames:
            try:
                self._gif(out / "folding.gif", frames, style)
                files["gif"] = "folding.gif"
            except Exception as exc:  # noqa: BLE001
                self.warn(f"the GIF failed: {type(exc).__name__}: {exc}")
        if last is not None:
            self.summary["final_measures"] = _measures(self.structure, last.displacement)
            if vtu and self.cfg.output.vtu:
                write_vtu(out / "final.vtu", self.mesh, {"displacement": last.displacement},
                          {"material": self.material_ids, **self._cell_fields(geometry, last)})
                files["vtu"] = "final.vtu"
        if self.summary["frames"]:
            files["frames"] = "frames/"
        if isinstance(self.schedule, TimeSchedule) and self.summary["measures"]:
            try:
                self._measures_plot()
                files["measures"] = MEASURES_PLOT
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                self.warn(f"{MEASURES_PLOT} failed: {type(exc).__name__}: {exc}")
        self.summary["files"] = files
        self.summary["units"] = units_entry(self.cfg, self.schedule, self.mesh.dim,
                                            self.summary.get("final_measures"))
        report = summary_report(self.cfg, self.summary, self.model.materials)
        if report is not None:
            self.summary["report"] = report

    def _measures_plot(self) -> None:
        """``measures.png``: the chosen measures (``[output] measures``, default all that are
        numbers, the gel's volume ratio first) against time, the equilibrium path dashed."""
        entries = self.summary["measures"]
        names = self.cfg.output.measures or plottable_measures(entries)
        unknown = [n for n in names if n not in plottable_measures(entries)]
        if unknown:
            self.warn(f"output.measures: {', '.join(map(repr, unknown))} not among the "
                      f"measures of this structure: {', '.join(plottable_measures(entries))}")
            names = [n for n in names if n not in unknown]
        reference = _equilibrium_at_times(entries, self.summary.get("equilibrium_measures"))
        plot_measures(entries, names, self.out / MEASURES_PLOT,
                      f"{self.structure.name}: measures against time", reference)
