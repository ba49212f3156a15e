"""The runner behind ``hydrofold run``: one run file in, a folder of trustworthy results out.

:func:`run` validates the run file and builds the model before it touches the output folder,
then follows the schedule with :func:`hydrofold.solvers.simulate`. Every converged step is
on disk before the next one begins, in this order (each file written atomically):

1. ``checkpoint.npz``: the full displacement, the parameter value, the previous state (for the
   continuation predictor), the nominal step size and the summary up to this step;
2. at an output value: a step of the XDMF series ``result.xdmf`` (point data ``displacement``
   with 3 components, cell data ``material`` and the fields of
   :func:`hydrofold.io.fields.cell_fields`) and a frame ``frames/frame_###_T=xxx.png``;
3. ``summary.json`` (status ``running``; then ``completed``, ``failed`` or ``interrupted``).

A kill at any moment leaves valid files; ``resume=True`` continues from the checkpoint (it
rewrites an output step the kill kept out of the series) and ends where an uninterrupted run
ends. ``DIR/hydrofold.log`` records the run at INFO level.
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import __version__
from .errors import ConfigError, ConvergenceError
from .io.atomic import atomic_path, write_json_atomic
from .io.config import (RunConfig, build_model, config_hash, linear_solver, load_config,
                        newton_options, resolve_run_file, schedule)
from .materials import NeoHookean
from .model import Clamp, ContactOptions, Model

log = logging.getLogger(__name__)

SUMMARY = "summary.json"
CHECKPOINT = "checkpoint.npz"
LOG_FILE = "hydrofold.log"
SERIES = "result"
EXIT_CODES = {"completed": 0, "failed": 1, "interrupted": 130}
_OWN_FILES = (SUMMARY, CHECKPOINT, LOG_FILE, "folding.gif", "final.vtu")


# --------------------------------------------------------------------------- builtin builder
def bilayer(length: float = 20.0, gel_thickness: float = 0.5, passive_thickness: float = 0.5,
            passive_E: float = 0.05, nu: float = 0.3, n_length: int = 40, n_layer: int = 1,
            cell_type: str = "quad9", stop: float = 295.0, contact: bool = False,
            smoke: bool = False) -> Model:
    """A clamped plane-strain gel/polymer bilayer (the demo when no ``heart`` exists).

    Passive layer ``y0`` (neo-Hookean, ``passive_E`` kT/v) under the PNIPAM gel ``y1``;
    lengths in the units of the geometry; clamped on ``left``; cooled from 300 K to ``stop``
    (rolls up; without contact keep ``stop`` above ~293 K, where it meets itself).
    ``smoke``: 10 cells along, cooled by 1 K.
    """
    from .materials.gel import PNIPAMGel
    from .mesh import grid

    if smoke:
        n_length, stop = 10, 299.0
    mesh = grid([[0.0, length], [0.0, passive_thickness, passive_thickness + gel_thickness]],
                [[n_length], n_layer], cell_type)
    mesh = mesh.with_regions(cell_regions={"passive": mesh.cells_of("y0"),
                                           "gel": mesh.cells_of("y1")})
    span = 300.0 - stop
    outputs = [300.0 - span * k / 4 for k in (1, 2, 3)]
    meta = {"structure": "bilayer",
            "schedule": {"parameter": "temperature", "start": 300.0, "stop": float(stop),
                         "outputs": outputs, "initial_step": min(0.5, span / 4)},
            "material_names": {"passive": f"polymer E = {passive_E:g}", "gel": "PNIPAM gel"}}
    return Model(mesh, {"passive": NeoHookean(passive_E, nu, name="passive"),
                        "gel": PNIPAMGel.pnipam(name="gel")},
                 [Clamp("left")], contact=ContactOptions() if contact else None,
                 metadata=meta)


#: Builders that exist without :mod:`hydrofold.structures` (merged under its BUILDERS).
BUILTIN_BUILDERS = {"bilayer": bilayer}

#: The demo run when the ``heart`` example does not exist.
DEMO_FALLBACK = {"structure": {"builder": "bilayer"}, "solver": {"linear_solver": "auto"}}


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class RunSummary:
    """What :func:`run` returns: ``status`` (completed | failed | interrupted), a one-line
    ``message``, the output folder, converged steps and outputs, and ``data`` (the content
    of ``summary.json``)."""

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


class _StepSize:
    """Follows the continuation's nominal step size from its callbacks (the size it would try
    next), so that a resumed run continues with the same steps. Mirrors
    :func:`hydrofold.solvers.continuation.continuation`."""

    def __init__(self, steps, span: float, nominal: float | None = None):
        self.opts = steps
        self.dt_max = steps.max_step or span / 4.0
        self.dt_min = steps.min_step or span / 2000.0
        self.dt = min(nominal or steps.initial_step or span / 8.0, self.dt_max)
        self._attempt: float | None = None

    def attempt(self, size: float) -> None:
        if self._attempt is not None:  # the previous attempt failed: it was cut
            self.dt = self._attempt * self.opts.cut
        self._attempt = size

    def converged(self, iterations: int) -> None:
        if self._attempt is None:
            return  # the initial state: no step
        self._attempt = None
        if iterations <= self.opts.easy_iterations:
            self.dt = min(self.dt_max, self.dt * self.opts.grow)

    def options(self):
        """ContinuationOptions that start with the current nominal step, absolute sizes."""
        return dataclasses.replace(self.opts, initial_step=self.dt, min_step=self.dt_min,
                                   max_step=self.dt_max)


@contextlib.contextmanager
def _run_log(path: Path):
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
    from .materials import UserMaterial
    from .materials.gel import PNIPAMGel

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
        from .analysis.shapes import measure
    except ImportError:
        return None
    try:
        return dict(measure(model, displacement))
    except Exception as exc:  # noqa: BLE001 (a measure must never stop a run)
        log.warning("shape measures failed: %s", exc)
        return None


def _resolved_solver(name: str) -> str:
    from .solvers.linear import pardiso_available

    return ("pardiso" if pardiso_available() else "superlu") if name == "auto" else name


def _clear_outputs(out: Path) -> None:
    for name in _OWN_FILES + (f"{SERIES}.xdmf",):
        (out / name).unlink(missing_ok=True)
    for pattern in ("frames/frame_*.png", f"{SERIES}_h5/*.h5"):
        for p in out.glob(pattern):
            p.unlink()


# --------------------------------------------------------------------------- the run
def run(config_or_path: RunConfig | str | Path, out_dir: str | Path, resume: bool = False,
        progress=None, smoke: bool = False) -> RunSummary:
    """Run a run file (or a validated :class:`~hydrofold.io.config.RunConfig`) into
    ``out_dir``.

    resume : continue the run in ``out_dir`` from its checkpoint.
    progress : a :class:`hydrofold.progress.ProgressReporter` (or None).
    smoke : ask the builder for its smoke size.

    Returns a :class:`RunSummary`; a failed solve or an interrupt (Ctrl-C) is reported by its
    ``status`` (with every converged step kept), not raised. Raises
    :class:`~hydrofold.errors.ConfigError` for bad input, before anything is written.
    """
    cfg = config_or_path if isinstance(config_or_path, RunConfig) else \
        load_config(resolve_run_file(config_or_path))
    model = build_model(cfg, smoke=smoke)
    sched = schedule(cfg, model)
    newton = newton_options(cfg)
    solver_name = linear_solver(cfg)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", f"{str(out)!r} exists and is not a directory")
    state = _read_resume(out, cfg, model, smoke) if resume else None
    if state is not None and state["summary"].get("status") == "completed":
        data = state["summary"]
        return RunSummary("completed", "already completed; nothing to resume", out,
                          len(data["steps"]), len(data["outputs"]), data["wall_time_s"], data)
    out.mkdir(parents=True, exist_ok=True)
    if state is None:
        if (out / SUMMARY).is_file():
            log.warning("replacing the earlier run in %s (use --resume to continue it)", out)
        _clear_outputs(out)
    with _run_log(out / LOG_FILE):
        return _Run(cfg, model, sched, newton, solver_name, out, progress, smoke).go(state)


def _read_resume(out: Path, cfg: RunConfig, model: Model, smoke: bool) -> dict | None:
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


class _Run:
    """The state of one run while it is being followed (not part of the API)."""

    def __init__(self, cfg, model, sched, newton, solver_name, out, progress, smoke):
        self.cfg, self.model, self.schedule, self.newton = cfg, model, sched, newton
        self.solver_name, self.out, self.progress, self.smoke = solver_name, out, progress, smoke
        self.mesh = model.mesh
        self.material_ids = model.material_of_cell()
        self.labels = _material_labels(model)
        self.t0 = time.perf_counter()
        self.wall_before = 0.0
        self.writer = None
        self.last: tuple[float, np.ndarray] | None = None  # latest converged (value, u)
        self.step_size = _StepSize(sched.steps, abs(sched.stop - sched.start))

    # ------------------------------------------------------------- summary
    def _new_summary(self) -> dict[str, Any]:
        mesh, sched = self.mesh, self.schedule
        n_dofs = mesh.n_nodes * mesh.dim
        n_free = n_dofs - len(self.model.prescribed()[0])
        regions = {"cell": {k: int(len(v)) for k, v in mesh.cell_regions.items()},
                   "facet": {k: int(len(v)) for k, v in mesh.facet_regions.items()},
                   "node": {k: int(len(v)) for k, v in mesh.node_regions.items()}}
        materials = {str(i): {"name": label, "region": region, "type": material_type(mat),
                              "parameters": _jsonable_parameters(mat)}
                     for i, ((region, mat), label) in
                     enumerate(zip(self.model.materials.items(), self.labels))}
        return {"status": "running", "message": "", "hydrofold_version": __version__,
                "run_file": self.cfg.source, "structure": self.model.metadata.get("structure"),
                "smoke": self.smoke, "config": self.cfg.model_dump(mode="json",
                                                                   exclude_unset=True),
                "config_hash": config_hash(self.cfg),
                "schedule": {"parameter": sched.parameter, "start": sched.start,
                             "stop": sched.stop, "outputs": list(sched.outputs),
                             "temperature": sched.temperature,
                             "steps": dataclasses.asdict(sched.steps)},
                "wall_time_s": 0.0, "dim": mesh.dim, "cell_type": mesh.cell_type,
                "n_nodes": mesh.n_nodes, "n_cells": mesh.n_cells, "n_dofs": n_dofs,
                "n_free_dofs": n_free, "materials": materials, "regions": regions,
                "linear_solver": _resolved_solver(self.solver_name),
                "steps": [], "outputs": [], "frames": [], "measures": [],
                "final_measures": None, "files": {}, "warnings": [], "resumed": 0}

    def _write_summary(self) -> None:
        self.summary["wall_time_s"] = self.wall_before + time.perf_counter() - self.t0
        write_json_atomic(self.out / SUMMARY, self.summary)

    # ------------------------------------------------------------- per step
    def _label(self, value: float) -> str:
        return (f"T={value:.3f}" if self.schedule.parameter == "temperature"
                else f"load={value:.4f}")

    def _where(self, value: float) -> str:
        return (f"T = {value:g} K" if self.schedule.parameter == "temperature"
                else f"load factor {value:g}")

    def _checkpoint(self, st) -> None:
        prev_v, prev_u = self.last if self.last is not None else (math.nan, None)
        with atomic_path(self.out / CHECKPOINT) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, displacement=st.displacement, value=st.record.value,
                         temperature=st.temperature, load_factor=st.load_factor,
                         index=self.summary["steps"][-1]["index"],
                         previous_value=prev_v,
                         previous_displacement=(np.zeros_like(st.displacement)
                                                if prev_u is None else prev_u),
                         next_step=self.step_size.dt,
                         summary_json=json.dumps(self.summary))

    def _write_series_step(self, st, index: int) -> None:
        from .io.fields import cell_fields

        mesh = self.mesh
        u3 = np.zeros((mesh.n_nodes, 3))
        u3[:, :mesh.dim] = st.displacement
        try:
            fields = cell_fields(self.system, st.displacement, st.temperature)
        except Exception as exc:  # noqa: BLE001 (derived fields must not stop a run)
            self._warn(f"derived cell fields at step {index} failed: {exc}")
            fields = {}
        self.writer.write_step(self._time(st.record.value), {"displacement": u3}, fields,
                               {"temperature": st.temperature, "load_factor": st.load_factor,
                                "index": index})

    def _record_output(self, st, index: int) -> None:
        """Frame, measures and the summary entry of an output step in the series."""
        value = st.record.value
        entry = {"index": index, "value": value, "time": self._time(value)}
        if self.cfg.output.frames:
            try:
                entry["frame"] = self._frame(st, len(self.summary["outputs"]))
                self.summary["frames"].append(entry["frame"])
            except Exception as exc:  # noqa: BLE001 (a picture must not stop a run)
                self._warn(f"frame of step {index} failed: {type(exc).__name__}: {exc}")
        self.summary["outputs"].append(entry)
        measures = _measures(self.model, st.displacement)
        if measures is not None:
            self.summary["measures"].append({"index": index, "value": value, **measures})

    def _warn(self, text: str) -> None:
        log.warning("%s", text)
        self.summary.setdefault("warnings", []).append(text)

    def _time(self, value: float) -> float:
        """The series time of a parameter value: its distance from the start (increasing)."""
        return abs(value - self.schedule.start)

    def _frame(self, st, k: int) -> str:
        name = f"frames/frame_{k:03d}_{self._label(st.record.value)}.png"
        title = f"{self.model.metadata.get('structure', '')}  {self._where(st.record.value)}"
        path = self.out / name
        path.parent.mkdir(exist_ok=True)
        if self.mesh.dim == 2:
            from .viz import plot_deformed_2d
            plot_deformed_2d(self.mesh, st.displacement, self.material_ids, self.labels, path,
                             title)
        else:
            from .viz import plot_deformed_3d
            plot_deformed_3d(self.mesh, st.displacement, self.material_ids, self.labels, path,
                             title, view=tuple(self.cfg.output.view))
        return name

    def on_step(self, st) -> None:
        index = st.record.index + self.index_offset  # continuation counts from a resume
        self.step_size.converged(st.record.iterations)
        self.summary["steps"].append({
            "index": index, "temperature": st.temperature, "load_factor": st.load_factor,
            "value": st.record.value, "newton_iterations": st.record.iterations,
            "energy": st.record.energy, "residual_norm": st.record.residual_norm,
            "cuts": st.record.cuts, "output": bool(st.record.output)})
        self._checkpoint(st)
        self.last = (st.record.value, np.array(st.displacement))
        if st.record.output:
            self._write_series_step(st, index)
            self._record_output(st, index)
        self._write_summary()
        if self.progress is not None:
            self.progress.on_step(st, index)

    def on_attempt(self, value: float, size: float) -> None:
        self.step_size.attempt(size)
        if self.progress is not None:
            self.progress.on_attempt(value, size)

    # ------------------------------------------------------------- driving
    def _resume(self, state: dict):
        """Restore the run from its checkpoint; returns (initial, previous) StepStates."""
        from .io.xdmf import XdmfSeriesWriter
        from .solvers import StepRecord, StepState

        sched = self.schedule
        self.summary = state["summary"]
        self.summary["resumed"] = int(self.summary.get("resumed", 0)) + 1
        self.summary["config"] = self.cfg.model_dump(mode="json", exclude_unset=True)
        self.wall_before = float(self.summary.get("wall_time_s", 0.0))
        self.writer = XdmfSeriesWriter.resume(self.out, self.mesh, SERIES)
        value, index = float(state["value"]), int(state["index"])
        initial = StepState(StepRecord(index, value, 0, math.nan, math.nan, False),
                            float(state["temperature"]), float(state["load_factor"]),
                            np.array(state["displacement"]))
        self.index_offset = index
        self.last = (value, initial.displacement)
        self.step_size = _StepSize(sched.steps, abs(sched.stop - sched.start),
                                   float(state["next_step"]))
        previous = None
        if not math.isnan(float(state["previous_value"])):
            v = float(state["previous_value"])
            T, s = sched.state(v)
            previous = StepState(StepRecord(index - 1, v, 0, math.nan, math.nan, False), T, s,
                                 np.array(state["previous_displacement"]))
        last = self.summary["steps"][-1]
        if last["output"] and not any(o["index"] == index for o in self.summary["outputs"]):
            # a kill came between the checkpoint and the summary of an output step
            if not any(abs(t - self._time(value)) <= 1e-12 * (1.0 + abs(value))
                       for t in self.writer.times):
                self._write_series_step(initial, index)
            self._record_output(initial, index)
        log.info("resuming %s from step %d (%s)", self.cfg.source, index, self._where(value))
        return initial, previous

    def go(self, state: dict | None) -> RunSummary:
        from .assembly import build_system
        from .io.xdmf import XdmfSeriesWriter
        from .solvers import simulate

        sched = self.schedule
        initial = previous = None
        self.index_offset = 0
        status, message = "completed", ""
        self.summary = self._new_summary() if state is None else state["summary"]
        try:
            self.system = build_system(self.model)
            if state is None:
                self.writer = XdmfSeriesWriter(self.out, self.mesh, SERIES,
                                               {"material": self.material_ids})
            else:
                initial, previous = self._resume(state)
                # absolute step sizes, starting from the nominal step at the checkpoint
                sched = dataclasses.replace(sched, steps=self.step_size.options())
            self.summary.update(status="running", message="")
            self._write_summary()
            kwargs = {}
            if previous is not None and "previous" in inspect.signature(simulate).parameters:
                kwargs["previous"] = previous
            if self.progress is not None:
                self.progress.begin(sched, None if initial is None else initial.record.value,
                                    self.index_offset)
            log.info("run %s: %d cells, %d dofs, %s from %g to %g", self.cfg.source,
                     self.mesh.n_cells, self.system.n_dofs, sched.parameter,
                     sched.start if initial is None else initial.record.value, sched.stop)
            result = simulate(self.system, sched, self.newton, self.solver_name,
                              on_step=self.on_step,
                              on_iteration=None if self.progress is None else
                              self.progress.on_iteration,
                              on_attempt=self.on_attempt, initial=initial, **kwargs)
            self.summary["linear_solver"] = result.linear_solver
            self._finish(gif=self.cfg.output.gif)
            message = f"completed {len(self.summary['steps'])} steps"
        except ConvergenceError as exc:
            status = "failed"
            where = [f"step {exc.step + self.index_offset}"] if exc.step is not None else []
            if exc.value is not None:
                where.append(self._where(exc.value))
            message = f"solve failed at {', '.join(where) or 'an unknown step'}: {exc.reason}"
            self._finish(gif=self.cfg.output.gif, vtu=False)
        except KeyboardInterrupt:
            status = "interrupted"
            message = f"interrupted after {self._last()}; continue with --resume"
        except ConfigError:
            raise
        except Exception as exc:  # noqa: BLE001 (keep the record; the log has the traceback)
            log.exception("run failed")
            status = "failed"
            message = f"{type(exc).__name__} after {self._last()}: {exc}".splitlines()[0]
        finally:
            self.writer = None
        self.summary.update(status=status, message=message)
        self._write_summary()
        (log.info if status == "completed" else log.error)("%s: %s", status, message)
        if self.progress is not None:
            self.progress.end(status, message)
        data = self.summary
        return RunSummary(status, message, self.out, len(data["steps"]), len(data["outputs"]),
                          data["wall_time_s"], data)

    def _last(self) -> str:
        steps = self.summary["steps"]
        if not steps:
            return "no converged step"
        return f"step {steps[-1]['index']} ({self._where(steps[-1]['value'])})"

    def _finish(self, gif: bool = True, vtu: bool = True) -> None:
        out = self.out
        files = {"summary": SUMMARY, "series": f"{SERIES}.xdmf", "log": LOG_FILE,
                 "checkpoint": CHECKPOINT}
        frames = [out / f for f in self.summary["frames"]]
        if gif and frames:
            from .viz import make_gif
            make_gif(frames, out / "folding.gif")
            files["gif"] = "folding.gif"
        last = self.last
        if last is not None:
            self.summary["final_measures"] = _measures(self.model, last[1])
            if vtu and self.cfg.output.vtu:
                from .io.fields import cell_fields
                from .io.xdmf import write_vtu
                T, _ = self.schedule.state(last[0])
                write_vtu(out / "final.vtu", self.mesh, {"displacement": last[1]},
                          {"material": self.material_ids,
                           **cell_fields(self.system, last[1], T)})
                files["vtu"] = "final.vtu"
        if self.summary["frames"]:
            files["frames"] = "frames/"
        self.summary["files"] = files


__all__ = ["BUILTIN_BUILDERS", "RunSummary", "bilayer", "material_type", "run"]
