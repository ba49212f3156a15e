"""The runner behind ``hydrofold run``: one run file in, a folder of trustworthy results out.

:func:`run` validates the run file and builds the structure before it touches the output
folder, then follows the schedule with :func:`hydrofold.solvers.simulate`. Every converged
step is on disk before the next one begins, in this order (each file written atomically):

1. ``checkpoint.npz``: the :class:`~hydrofold.solvers.ContinuationState` after the step (the
   parameter, solution, previous solution, nominal step size, outputs still to reach, index,
   cuts and force scale) and the summary up to this step;
2. at an output value: a step of the XDMF series ``result.xdmf`` (point data ``displacement``
   with 3 components, cell data ``material`` and the fields of
   :func:`hydrofold.assembly.cell_fields`) and a frame ``frames/frame_###_T=xxx.png``;
3. ``summary.json`` (status ``running``; then ``completed``, ``failed`` or ``interrupted``).

A time schedule (swelling kinetics, ``docs/kinetics.md``) runs the same way on the monolithic
(u, mu) unknowns of a :class:`~hydrofold.solvers.KineticProblem`: its checkpoint holds that
state, its series adds ``mu`` and ``solvent_concentration``, and the run ends with
``measures.png`` (after the equilibrium reference path, when ``[kinetics]`` asks for it).

A kill at any moment leaves valid files; ``resume=True`` hands the checkpointed state back to
the continuation (and rewrites an output step the kill kept out of the series), so a resumed
run ends where an uninterrupted run ends, step for step. ``DIR/hydrofold.log`` records the run
at INFO level. The files are written by :class:`hydrofold.run.folder.RunFolder`; this module
follows the schedule.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._threads import set_threads
from ..assembly.kernel_cache import kernels_cached, mark_kernels_cached
from ..errors import ConfigError, ConvergenceError
from ..solvers import (ContinuationState, KineticProblem, KineticStepState, NewtonOptions,
                       Schedule, StepRecord, StepState, TimeSchedule, build_potential, simulate,
                       simulate_kinetics)
from ..structures import Structure
from .build import build_structure, linear_solver, newton_options, schedule
from .config import RunConfig, load_config
from .bundled import resolve_run_file
from .fingerprint import check_resume
from .folder import LOG_FILE, RunFolder, clear_outputs, run_log
from .progress import ProgressReporter
from .resume import read_resume
from .summary import SUMMARY, RunSummary
from .kinetics_file import equilibrium_reference, solvent_boundary

log = logging.getLogger(__name__)

__all__ = ["COMPILING", "run"]

#: said before the first run compiles the numba kernels into their on-disk cache
COMPILING = "compiling kernels (first run only, about 30 s)"
#: a record the command line reports itself (with a hint) is kept off the console
QUIET = {"console": False}


def run(config_or_path: RunConfig | str | Path, out_dir: str | Path, resume: bool = False,
        progress: ProgressReporter | None = None, smoke: bool = False,
        overrides: Mapping[str, Any] | None = None) -> RunSummary:
    """Run a run file (or a validated :class:`~hydrofold.run.config.RunConfig`, or the name
    of a bundled example) into ``out_dir``.

    resume : continue the run in ``out_dir`` from its checkpoint.
    progress : a :class:`~hydrofold.run.progress.ProgressReporter` (or None).
    smoke : ask the builder for its smoke size.
    overrides : run-file keys to set (dotted key -> value, as ``hydrofold run --set``; see
        :mod:`hydrofold.run.overrides`), validated as the file is and recorded in the
        summary; a resume with other overrides of keys that define the results is refused.
        Only with a path or an example name (a RunConfig carries its own).

    Returns a :class:`~hydrofold.run.summary.RunSummary`; a failed solve or an interrupt
    (Ctrl-C) is reported by its ``status`` (with every converged step kept), not raised.
    Raises :class:`~hydrofold.errors.ConfigError` for bad input, before anything is written
    (fields ``out_dir`` and ``resume`` for the folder and the resume request).
    """
    if isinstance(config_or_path, RunConfig):
        if overrides:
            raise ConfigError("overrides", "a validated RunConfig carries its own overrides: "
                              "give them to load_config")
        cfg = config_or_path
    else:
        cfg = load_config(resolve_run_file(config_or_path), overrides)
    if cfg.solver.threads is not None:  # before the first factorization and kernel launch
        set_threads(cfg.solver.threads)
    if resume:  # the fingerprint first: a refused resume executes no user code
        earlier = check_resume(out_dir, cfg, smoke)
        if earlier.get("status") == "completed":
            return RunSummary.of("completed", "already completed; nothing to resume",
                                 Path(out_dir), earlier)
    structure = build_structure(cfg, smoke=smoke)
    sched = schedule(cfg, structure)
    newton = newton_options(cfg)
    solver_name = linear_solver(cfg)
    problem, n_free = None, structure.model.dofs.n_free
    if isinstance(sched, TimeSchedule):  # swelling kinetics: (u, mu) unknowns
        try:
            problem = KineticProblem(structure.model, solvent_boundary(cfg), solver_name)
        except ConfigError as exc:
            raise cfg.error(exc.field, exc.message) from None
        n_free = problem.n_free
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError("out_dir", f"{str(out)!r} exists and is not a directory")
    summary = state = None
    if resume:
        summary, state = read_resume(out, cfg, n_free, smoke)
        if summary.get("status") == "completed":
            return RunSummary.of("completed", "already completed; nothing to resume", out,
                                 summary)
        if state is None:  # nothing converged: start over
            summary = None
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("out_dir", f"cannot create the output folder {str(out)!r}: "
                          f"{exc.strerror or exc}") from None
    if state is None:
        if (out / SUMMARY).is_file():
            log.warning("replacing the earlier run in %s (resume to continue it)", out)
        clear_outputs(out)
    if not kernels_cached():
        log.info(COMPILING)
        if progress is not None:
            progress.note(COMPILING)
    with run_log(out / LOG_FILE):
        return _Run(cfg, structure, sched, newton, solver_name, out, progress, smoke,
                    problem).go(summary, state)


class _Run:
    """One run while it is followed (not part of the API); its files are written by a
    :class:`~hydrofold.run.folder.RunFolder`."""

    def __init__(self, cfg: RunConfig, structure: Structure, sched: Schedule | TimeSchedule,
                 newton: NewtonOptions, solver_name: str, out: Path,
                 progress: ProgressReporter | None, smoke: bool,
                 problem: KineticProblem | None = None):
        self.cfg, self.structure, self.schedule, self.newton = cfg, structure, sched, newton
        self.solver_name, self.out, self.progress, self.smoke = solver_name, out, progress, smoke
        self.mesh = structure.model.mesh
        self.problem = problem  # the kinetic problem of a time schedule
        self.folder = RunFolder(out, cfg, structure, sched, problem)
        self.potential = None
        self.geometry = None if problem is None else problem.geometry
        self.last: StepState | None = None  # the latest converged step

    @property
    def summary(self) -> dict:
        return self.folder.summary

    def on_step(self, st: StepState) -> None:
        rec = st.record
        entry = {"index": rec.index, "temperature": st.temperature, "load_factor": st.load_factor,
                 "value": rec.value, "newton_iterations": rec.iterations, "energy": rec.energy,
                 "residual_norm": rec.residual_norm, "cuts": rec.cuts, "output": bool(rec.output)}
        if isinstance(st, KineticStepState):
            entry.update(time=st.time, gel_volume_ratio=st.gel_volume_ratio,
                         solvent_volume=st.solvent_volume)
        if st.stability is not None:
            entry.update(st.stability.as_dict())
        elif rec.output and getattr(self.schedule, "stability", False):
            # asked for at every output, and the eigen solver gave no answer (logged)
            self.folder.fail_check("stability", self.schedule.where(rec.value),
                                   "the lowest eigenvalues of the tangent were not computed")
        if st.continuation.path != "plain":
            entry["path"] = st.continuation.path
        self.summary["steps"].append(entry)
        for event in st.events:
            s = self.schedule.load(event.value).load_factor
            u = self.potential.full_vector(event.x, s).reshape(-1, self.mesh.dim)
            self.folder.record_event(event.kind, event.value, event.step, u, event.between)
        self.folder.checkpoint(st.continuation)
        self.last = st
        self.folder.record_step(self.geometry, st)
        if rec.output:
            self.folder.write_series_step(self.geometry, st)
            self.folder.record_output(st)
        self.folder.write_summary()
        if self.progress is not None:
            self.progress.on_step(st)

    def _restored(self, state: ContinuationState) -> StepState:
        """The converged step a checkpointed state stands for (no iterations, energy
        unknown)."""
        nan = float("nan")
        record = StepRecord(state.index, state.value, 0, nan, nan, False)
        if self.problem is not None:
            return self.problem.step_state(record, state, self.schedule)
        load = self.schedule.load(state.value)
        u = self.potential.full_vector(state.x, load.load_factor).reshape(-1, self.mesh.dim)
        return StepState(record, load.temperature, load.load_factor, u, state)

    def go(self, summary: dict | None, state: ContinuationState | None) -> RunSummary:
        sched = self.schedule
        status, message = "completed", ""
        self.folder.summary = (self.folder.new_summary(self.solver_name, self.smoke)
                               if summary is None else summary)
        try:
            if self.problem is None:
                self.potential = build_potential(self.structure.model)
                self.geometry = self.potential.geometry
            if state is None:
                self.folder.open_series()
            else:
                self.folder.resume(summary, state.index)
                self.last = self._restored(state)
                self.folder.recover_output(self.geometry, self.last)
                log.info("resuming %s from step %d (%s)", self.cfg.source, state.index,
                         sched.where(state.value))
            self.summary.update(status="running", message="")
            self.folder.write_summary()
            if self.progress is not None:
                self.progress.begin(sched, None if state is None else state.value,
                                    0 if state is None else state.index)
            log.info("run %s: %d cells, %d unknowns, %s from %g to %g", self.cfg.source,
                     self.mesh.n_cells, self.structure.model.dofs.n_free if self.problem is None
                     else self.problem.n_free, sched.parameter,
                     sched.start if state is None else state.value, sched.stop)
            follow = simulate if self.problem is None else simulate_kinetics
            result = follow(self.potential or self.problem, sched, self.newton,
                            self.solver_name, on_step=self.on_step,
                            on_iteration=None if self.progress is None else
                            self.progress.on_iteration,
                            on_attempt=None if self.progress is None else
                            self.progress.on_attempt, state=state)
            self.summary["linear_solver"] = result.linear_solver
            if self.problem is not None and self.cfg.kinetics is not None and \
                    self.cfg.kinetics.equilibrium_reference:
                self._equilibrium_reference()
            self.folder.finish(self.geometry, self.last, gif=self.cfg.output.gif)
            message = f"completed {len(self.summary['steps'])} steps"
            failed = self.summary.get("checks_failed", [])
            if failed:
                names = sorted({c["check"] for c in failed})
                message += (f"; {len(failed)} self-check{'s' if len(failed) > 1 else ''} "
                            f"failed ({', '.join(names)}; summary.json checks_failed)")
        except ConvergenceError as exc:
            status = "failed"
            place = [f"step {exc.step}"] if exc.step is not None else []
            if exc.value is not None:
                place.append(sched.where(exc.value))
            message = f"solve failed at {', '.join(place) or 'an unknown step'}: {exc.reason}"
            self.folder.finish(self.geometry, self.last, gif=self.cfg.output.gif, vtu=False)
        except KeyboardInterrupt:
            status = "interrupted"
            message = f"interrupted after {self._last()}"
        except ConfigError:
            raise
        except Exception as exc:  # noqa: BLE001 (keep the record; the log has the traceback)
            log.exception("run failed", extra=QUIET)
            status = "failed"
            message = f"{type(exc).__name__} after {self._last()}: {exc}".splitlines()[0]
        finally:
            self.folder.writer = None
        self.summary.update(status=status, message=message)
        self.folder.write_summary()
        (log.info if status == "completed" else log.error)("%s: %s", status, message,
                                                           extra=QUIET)
        if self.summary["steps"]:
            mark_kernels_cached()
        if self.progress is not None:
            self.progress.end(status, message)
        return RunSummary.of(status, message, self.out, self.summary)

    def _equilibrium_reference(self) -> None:
        """The equilibrium path through the output temperatures of the kinetic run, its
        measures in the summary (``equilibrium_measures``) for the lag the plot shows."""
        try:
            entries = equilibrium_reference(self.structure, self.schedule, self.summary,
                                            self.newton, self.solver_name)
        except (ConfigError, ConvergenceError) as exc:
            self.folder.fail_check("equilibrium reference", "the output temperatures",
                                   str(exc))
            return
        self.summary["equilibrium_measures"] = entries
        self.folder.write_summary()

    def _last(self) -> str:
        steps = self.summary["steps"]
        if not steps:
            return "no converged step"
        return f"step {steps[-1]['index']} ({self.schedule.where(steps[-1]['value'])})"
