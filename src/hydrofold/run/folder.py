"""The results folder of a run: what :func:`hydrofold.run.runner.run` writes, and reads back
to resume.

``summary.json`` (:data:`~.summary.SUMMARY`, :mod:`.summary`), ``checkpoint.npz``
(:data:`~.resume.CHECKPOINT`, :mod:`.resume`), ``hydrofold.log`` (:data:`LOG_FILE`), the XDMF
series ``result.xdmf`` with its ``result_h5/`` steps (:data:`SERIES`), ``frames/`` with the
frame of each output, ``folding.gif``, ``animation.npz`` (the converged steps between outputs
that the GIF interpolates, when ``[output] interpolate`` is on), ``final.vtu`` and, for a time
schedule, ``measures.png`` (the pictures: :mod:`.pictures`); the runner's docstring gives the
order in which a step writes them. :class:`RunFolder` writes them while a run is followed,
:func:`~.resume.read_resume` reads back what a run left (its summary and the
:class:`~hydrofold.solvers.ContinuationState` of the last converged step, which is all the
checkpoint holds besides the summary), and :class:`~.summary.RunSummary` is what a run returns.
"""

from __future__ import annotations

import contextlib
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..assembly import cell_fields
from ..io.atomic import write_json_atomic
from ..io.xdmf import XdmfSeriesWriter, write_vtu
from ..solvers import (ContinuationState, KineticProblem, KineticStepState, Schedule, StepState,
                       TimeSchedule)
from ..structures import Structure
from .config import RunConfig
from .pictures import MEASURES_PLOT, PATH_FILE, AnimationSteps, RunPictures
from .report import summary_report, units_entry
from .resume import CHECKPOINT, resumed_summary, write_checkpoint
from .summary import SUMMARY, new_summary, shape_measures

__all__ = ["LOG_FILE", "SERIES", "RunFolder", "clear_outputs", "run_log"]

# the run's records, wherever they are written from, come from the runner's logger
log = logging.getLogger("hydrofold.run.runner")

LOG_FILE = "hydrofold.log"
SERIES = "result"
_OWN_FILES = (SUMMARY, CHECKPOINT, LOG_FILE, PATH_FILE, "folding.gif", "final.vtu",
              MEASURES_PLOT)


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
        self.pictures = RunPictures(out, cfg, structure, schedule)
        self.t0 = time.perf_counter()
        self.wall_before = 0.0
        self.writer: XdmfSeriesWriter | None = None
        self.summary: dict[str, Any] = {}

    # ------------------------------------------------------------- summary
    def new_summary(self, solver_name: str, smoke: bool) -> dict[str, Any]:
        """The summary of a run before its first step (:func:`.summary.new_summary`)."""
        return new_summary(self.cfg, self.structure, self.schedule, self.labels, solver_name,
                           smoke)

    def write_summary(self) -> None:
        self.summary["wall_time_s"] = self.wall_before + time.perf_counter() - self.t0
        write_json_atomic(self.out / SUMMARY, self.summary)

    def warn(self, text: str) -> None:
        log.warning("%s", text)
        self.summary.setdefault("warnings", []).append(text)

    def fail_check(self, check: str, where: str, reason: str) -> None:
        """A self-check of the run failed or could not be made: a warning now, an entry of
        ``checks_failed`` in the summary and exit status :data:`~.summary.CHECK_FAILED` at the
        end."""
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
        self.pictures.steps = AnimationSteps.load(self.out / PATH_FILE, last_index)
        self.summary = resumed_summary(summary, self.cfg)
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
        write_checkpoint(self.out, self.summary, state)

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
        self.pictures.fields[index] = fields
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
                entry["frame"] = self.pictures.frame(st, len(self.summary["outputs"]))
                self.summary["frames"].append(entry["frame"])
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                self.warn(f"frame of step {index} failed: {type(exc).__name__}: {exc}")
        self.summary["outputs"].append(entry)
        measures = shape_measures(self.structure, st.displacement)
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
        measures = shape_measures(self.structure, displacement)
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
        steps, field = self.pictures.steps, self.pictures.style.field
        if steps.times and t - steps.times[-1] < gap and not st.record.output:
            return
        values = None
        if field != "material":
            try:
                values = self._cell_fields(geometry, st)[field]
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                log.info("cell fields of step %d failed: %s", st.record.index, exc)
                return
        steps.add(st.record.index, t, st.record.value, st.displacement, values)
        if st.record.output:  # persisted with each output, so that a resumed run has it
            steps.save(self.out / PATH_FILE)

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
                style = self.pictures.redraw_frames(self.summary, out / f"{SERIES}.xdmf")
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                self.warn(f"redrawing the frames failed: {type(exc).__name__}: {exc}")
        frames = [out / f for f in self.summary["frames"]]
        if gif and frames:
            try:
                self.pictures.gif(out / "folding.gif", frames, style)
                files["gif"] = "folding.gif"
            except Exception as exc:  # noqa: BLE001
                self.warn(f"the GIF failed: {type(exc).__name__}: {exc}")
        if last is not None:
            self.summary["final_measures"] = shape_measures(self.structure, last.displacement)
            if vtu and self.cfg.output.vtu:
                write_vtu(out / "final.vtu", self.mesh, {"displacement": last.displacement},
                          {"material": self.material_ids, **self._cell_fields(geometry, last)})
                files["vtu"] = "final.vtu"
        if self.summary["frames"]:
            files["frames"] = "frames/"
        if isinstance(self.schedule, TimeSchedule) and self.summary["measures"]:
            try:
                self.pictures.measures_plot(self.summary, self.warn)
                files["measures"] = MEASURES_PLOT
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                self.warn(f"{MEASURES_PLOT} failed: {type(exc).__name__}: {exc}")
        self.summary["files"] = files
        self.summary["units"] = units_entry(self.cfg, self.schedule, self.mesh.dim,
                                            self.summary.get("final_measures"))
        report = summary_report(self.cfg, self.summary, self.model.materials)
        if report is not None:
            self.summary["report"] = report
