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
ends. ``DIR/hydrofold.log`` records the run at INFO level. The files are written by
:class:`hydrofold.io.results.RunFolder`; this module follows the schedule.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import ConfigError, ConvergenceError
from .io.config import (RunConfig, build_model, linear_solver, load_config, newton_options,
                        resolve_run_file, schedule)
# the results folder; the names that lived here before stay importable from here
from .io.results import (CHECKPOINT, EXIT_CODES, LOG_FILE, SERIES, SUMMARY,  # noqa: F401
                         RunFolder, RunSummary, clear_outputs, material_type, read_resume,
                         run_log, where)
from .materials import NeoHookean
from .model import Clamp, ContactOptions, Model

if TYPE_CHECKING:
    from .solvers import StepState

log = logging.getLogger(__name__)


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


# --------------------------------------------------------------------------- the run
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
    state = read_resume(out, cfg, model, smoke) if resume else None
    if state is not None and state["summary"].get("status") == "completed":
        return RunSummary.of("completed", "already completed; nothing to resume", out,
                             state["summary"])
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("--out", f"cannot create the output folder {str(out)!r}: "
                          f"{exc.strerror or exc}") from None
    if state is None:
        if (out / SUMMARY).is_file():
            log.warning("replacing the earlier run in %s (use --resume to continue it)", out)
        clear_outputs(out)
    with run_log(out / LOG_FILE):
        return _Run(cfg, model, sched, newton, solver_name, out, progress, smoke).go(state)


def _restored(index: int, value: float, temperature: float, load_factor: float,
              displacement) -> StepState:
    """A converged StepState read back from a checkpoint (no iterations, energy unknown)."""
    from .solvers import StepRecord, StepState

    return StepState(StepRecord(index, value, 0, math.nan, math.nan, False), temperature,
                     load_factor, np.array(displacement))


class _Run:
    """The state of one run while it is being followed (not part of the API); its files are
    written by a :class:`~hydrofold.io.results.RunFolder`."""

    def __init__(self, cfg, model, sched, newton, solver_name, out, progress, smoke):
        self.cfg, self.model, self.schedule, self.newton = cfg, model, sched, newton
        self.solver_name, self.out, self.progress, self.smoke = solver_name, out, progress, smoke
        self.mesh = model.mesh
        self.folder = RunFolder(out, cfg, model, sched)
        self.system = None
        self.last: tuple[float, np.ndarray] | None = None  # latest converged (value, u)
        self.step_size = _StepSize(sched.steps, abs(sched.stop - sched.start))

    @property
    def summary(self) -> dict:
        return self.folder.summary

    # ------------------------------------------------------------- per step
    def on_step(self, st) -> None:
        index = st.record.index + self.index_offset  # continuation counts from a resume
        self.step_size.converged(st.record.iterations)
        self.summary["steps"].append({
            "index": index, "temperature": st.temperature, "load_factor": st.load_factor,
            "value": st.record.value, "newton_iterations": st.record.iterations,
            "energy": st.record.energy, "residual_norm": st.record.residual_norm,
            "cuts": st.record.cuts, "output": bool(st.record.output)})
        self.folder.checkpoint(st, self.last, self.step_size.dt)
        self.last = (st.record.value, np.array(st.displacement))
        if st.record.output:
            self.folder.write_series_step(self.system, st, index)
            self.folder.record_output(st, index)
        self.folder.write_summary()
        if self.progress is not None:
            self.progress.on_step(st, index)

    def on_attempt(self, value: float, size: float) -> None:
        self.step_size.attempt(size)
        if self.progress is not None:
            self.progress.on_attempt(value, size)

    # ------------------------------------------------------------- driving
    def _resume(self, state: dict):
        """Restore the run from its checkpoint; returns (initial, previous) StepStates."""
        sched = self.schedule
        self.folder.resume(state["summary"])
        value, index = float(state["value"]), int(state["index"])
        initial = _restored(index, value, float(state["temperature"]),
                            float(state["load_factor"]), state["displacement"])
        self.index_offset = index
        self.last = (value, initial.displacement)
        self.step_size = _StepSize(sched.steps, abs(sched.stop - sched.start),
                                   float(state["next_step"]))
        previous = None
        if not math.isnan(float(state["previous_value"])):
            v = float(state["previous_value"])
            T, s = sched.state(v)
            previous = _restored(index - 1, v, T, s, state["previous_displacement"])
        self.folder.recover_output(self.system, initial, index)
        log.info("resuming %s from step %d (%s)", self.cfg.source, index, where(sched, value))
        return initial, previous

    def go(self, state: dict | None) -> RunSummary:
        from .assembly import build_system
        from .solvers import simulate

        sched = self.schedule
        initial = previous = None
        self.index_offset = 0
        status, message = "completed", ""
        self.folder.summary = (self.folder.new_summary(self.solver_name, self.smoke)
                               if state is None else state["summary"])
        try:
            self.system = build_system(self.model)
            if state is None:
                self.folder.open_series()
            else:
                initial, previous = self._resume(state)
                # absolute step sizes, starting from the nominal step at the checkpoint
                sched = dataclasses.replace(sched, steps=self.step_size.options())
            self.summary.update(status="running", message="")
            self.folder.write_summary()
            kwargs = {}
            if previous is not None:
                kwargs["previous"] = previous
            if state is not None and "residual_reference" in state:
                ref = float(state["residual_reference"])
                kwargs["residual_reference"] = None if math.isnan(ref) else ref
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
            self.folder.finish(self.system, self.last, gif=self.cfg.output.gif)
            message = f"completed {len(self.summary['steps'])} steps"
        except ConvergenceError as exc:
            status = "failed"
            place = [f"step {exc.step + self.index_offset}"] if exc.step is not None else []
            if exc.value is not None:
                place.append(where(self.schedule, exc.value))
            message = f"solve failed at {', '.join(place) or 'an unknown step'}: {exc.reason}"
            self.folder.finish(self.system, self.last, gif=self.cfg.output.gif, vtu=False)
        except KeyboardInterrupt:
            status = "interrupted"
            message = f"interrupted after {self._last()}"
        except ConfigError:
            raise
        except Exception as exc:  # noqa: BLE001 (keep the record; the log has the traceback)
            log.exception("run failed")
            status = "failed"
            message = f"{type(exc).__name__} after {self._last()}: {exc}".splitlines()[0]
        finally:
            self.folder.writer = None
        self.summary.update(status=status, message=message)
        self.folder.write_summary()
        (log.info if status == "completed" else log.error)("%s: %s", status, message)
        if self.progress is not None:
            self.progress.end(status, message)
        return RunSummary.of(status, message, self.out, self.summary)

    def _last(self) -> str:
        steps = self.summary["steps"]
        if not steps:
            return "no converged step"
        return f"step {steps[-1]['index']} ({where(self.schedule, steps[-1]['value'])})"


__all__ = ["BUILTIN_BUILDERS", "RunSummary", "bilayer", "material_type", "run"]
