"""The design runner behind ``hydrofold design FILE.toml --out DIR``.

:func:`design` validates the run file and its ``[design]`` table
(:mod:`hydrofold.run.design.config`), builds the :class:`~hydrofold.design.DesignProblem`
(:mod:`hydrofold.run.design.build`) before it touches the output folder, then optimises it
with :class:`~hydrofold.design.Optimization` (L-BFGS-B or, for constrained problems, MMA on
the scaled variables ``z`` in [0, 1], every objective and gradient from one forward solve,
warm-started from the previous design where that stays on its branch, and one adjoint). It
writes:

- ``checkpoint.npz`` after every evaluation (atomically): every evaluated design with its
  objective, gradient and constraints, the iterations so far, the gradient check and the
  warm-start states. ``resume=True`` runs the (deterministic) optimiser again from the start,
  answering the evaluations it has already made from the checkpoint, so an interrupted design
  goes on where it stopped;
- ``design.json``: ``{"status", "iterations", "objective" (one value per iteration, the
  start first), "variables" (the best design; a cell field as a list), "gradient_check"
  (``--check-gradient``'s result, or null)}``; status ``completed`` (the optimiser's
  tolerance met), ``max_iterations`` (the cap reached), ``stopped`` (the optimiser gave up
  first, e.g. its line search found no decrease), ``failed``, ``check_failed`` (the gradient
  check failed or could not be made: no optimisation; exit status 3) or ``interrupted``;
- ``best.toml``: a plain run file of the best design (``hydrofold run`` reproduces it; a
  smoke-size design with ``--smoke``), ``best/``: its run folder (frames, GIF, XDMF),
  ``history.png`` (objective and gradient norm per iteration) and ``target.png`` (2D: the
  target beside the best design);
- ``design.log``: the design's log at INFO level.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, TextIO

import numpy as np
import tomli_w

from ..._threads import set_threads
from ...analysis.objectives import CurveDistance, NodeDistance
from ...design import (DesignFailure, DesignProblem, Evaluation, GradientCheckError,
                       KineticDesignProblem, Optimization, WarmStart)
from ...design.robust import RobustProblem
from ...errors import ConfigError, HydrofoldError
from ...solvers.stability import Stability
from ...io.atomic import atomic_path, write_json_atomic, write_text_atomic
from ...viz.design_plots import plot_design_history, plot_target_and_result
from ...viz.result import read_run_folder
from ..bundled import resolve_run_file
from ..config import RunConfig, config_from_dict, config_hash, load_config
from ..folder import clear_outputs, run_log
from ..summary import SUMMARY
from ..progress import ProgressReporter
from ..runner import QUIET
from ..runner import run as run_file
from ..scatter_spec import summary_line
from ..sweep import sweep
from .build import best_run_file, design_problem
from .config import design_section
from .robust import robust_problem

log = logging.getLogger(__name__)

__all__ = ["DESIGN_JSON", "DesignProgress", "DesignSummary", "design"]

DESIGN_JSON = "design.json"
CHECKPOINT = "checkpoint.npz"
LOG_FILE = "design.log"
#: the best design's run folder (of the run file ``best.toml``)
BEST = "best"
#: a robust design's yield measurements (``hydrofold sweep`` of the design's run file)
YIELDS = {"start": "start-yield", "best": "best-yield"}
#: the exit status of ``hydrofold design`` per status of ``design.json``: 3 where
#: ``--check-gradient`` failed or could not be made (the design stops before optimising), and
#: where ``best/`` does not reproduce the objective (``reproduced.agrees`` false)
EXIT_CODES = {"completed": 0, "max_iterations": 0, "stopped": 0, "failed": 1,
              "check_failed": 3, "interrupted": 130}
#: ``reproduced`` agrees when the objective of ``best/``'s run is within this fraction of the
#: design's (or of the starting objective times 1e-6, for an objective that went to zero)
REPRODUCED_RTOL = 1e-3


@dataclass(frozen=True)
class DesignSummary:
    """What :func:`design` returns: the status, a one-line message, the folder and the
    content of ``design.json``."""

    status: str
    message: str
    out_dir: Path
    data: Mapping[str, Any]

    @property
    def exit_code(self) -> int:
        code = EXIT_CODES.get(self.status, 1)
        reproduced = self.data.get("reproduced")
        if code == 0 and (self.data.get("yield") or {}).get("error"):
            return EXIT_CODES["check_failed"]  # a robust design's yields were not measured
        if code == 0 and reproduced is not None and not reproduced.get("agrees"):
            # best/ did not give the optimiser's objective back (or its run failed): the
            # design is written but not the one it claims, a failed self-check
            return EXIT_CODES["check_failed"]
        return code


class DesignProgress:
    """One line per iteration (iteration, objective, gradient norm, wall time) and per failed
    evaluation on ``stream`` (default stderr), the best design's run as a run's progress
    (:meth:`run_progress`); nothing when ``quiet``."""

    def __init__(self, stream: TextIO | None = None, quiet: bool = False):
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet

    def on_iteration(self, iteration: int, objective: float, gradient_norm: float,
                     wall_s: float, forward: str) -> None:
        if not self.quiet:
            self.stream.write(f"iteration {iteration:3d}  objective {objective:.6e}  "
                              f"|gradient| {gradient_norm:.3e}  wall {wall_s:7.1f} s  "
                              f"({forward})\n")
            self.stream.flush()

    def on_failure(self, evaluation: int, reason: str, wall_s: float) -> None:
        """A failed evaluation (the optimiser is told and steps back)."""
        self.message(f"evaluation {evaluation:3d}  failed: {reason}  wall {wall_s:7.1f} s  "
                     "(the optimiser steps back)")

    def run_progress(self) -> ProgressReporter:
        """The progress of the best design's run (one line per step off a terminal)."""
        return ProgressReporter(self.stream, quiet=self.quiet)

    def message(self, text: str) -> None:
        if not self.quiet:
            self.stream.write(text + "\n")
            self.stream.flush()


class _Record:
    """The checkpoint of one design run: its :class:`Optimization` (evaluations, iterations,
    failures, warm start), the gradient check and the wall time."""

    def __init__(self, out: Path, problem: DesignProblem, fingerprint: dict):
        self.out, self.problem, self.fingerprint = out, problem, fingerprint
        self.optimization = Optimization(problem)
        self.gradient_check: dict | None = None
        self.t0 = time.perf_counter()
        self.wall_before = 0.0

    @property
    def evaluations(self) -> list[Evaluation]:
        return self.optimization.evaluations

    @property
    def iterations(self) -> list[int]:
        return self.optimization.iterations

    @property
    def wall_s(self) -> float:
        return self.wall_before + time.perf_counter() - self.t0

    def checkpoint(self) -> None:
        opt = self.optimization
        evs = opt.evaluations
        n, m = self.problem.n, len(self.problem.constraints)
        warm = opt.warm
        state = {"fingerprint": self.fingerprint, "iterations": opt.iterations,
                 "gradient_check": self.gradient_check, "wall_s": self.wall_s,
                 "forward": [e.forward for e in evs], "terms": [e.terms for e in evs],
                 "failure": [e.failure for e in evs],
                 "stability": [stability_json(e.stability) for e in evs],
                 "warm_temperatures": sorted(warm.states) if warm else [],
                 "warm_force_scale": None if warm is None else warm.force_scale,
                 "warm_reference": warm is not None and warm.reference is not None,
                 "failures": opt.failures}
        arrays = {"z": np.array([e.z for e in evs]).reshape(len(evs), n),
                  "objective": np.array([e.objective for e in evs], dtype=float),
                  "gradient": np.array([e.gradient for e in evs]).reshape(len(evs), n),
                  "constraints": np.array([e.constraints for e in evs]).reshape(len(evs), m),
                  "constraint_gradients": np.array([e.constraint_gradients for e in evs]
                                                   ).reshape(len(evs), m, n)}
        if warm is not None:
            for k, T in enumerate(sorted(warm.states)):
                arrays[f"warm_{k}"] = warm.states[T]
                if warm.reference is not None:
                    arrays[f"warm_reference_{k}"] = warm.reference[T]
        with atomic_path(self.out / CHECKPOINT) as tmp, open(tmp, "wb") as f:
            np.savez(f, state_json=json.dumps(state), **arrays)

    def restore(self) -> None:
        """Load the checkpoint in the folder (its evaluations answer the replay)."""
        path = self.out / CHECKPOINT
        with np.load(path, allow_pickle=False) as ck:
            arrays = {k: ck[k] for k in ck.files}
        state = json.loads(str(arrays.pop("state_json")))
        if state["fingerprint"] != self.fingerprint:
            raise ConfigError("resume", f"{str(self.out)!r} holds a design of different "
                              "settings; use a new output folder")
        opt = self.optimization
        for k in range(arrays["z"].shape[0]):
            ev = Evaluation(arrays["z"][k], float(arrays["objective"][k]),
                            arrays["gradient"][k], state["terms"][k],
                            arrays["constraints"][k], arrays["constraint_gradients"][k],
                            state["forward"][k], {},
                            stability=stability_from_json(state["stability"][k]),
                            failure=state["failure"][k])
            opt.add(ev)
        self.gradient_check = state["gradient_check"]
        self.wall_before = float(state["wall_s"])
        opt.failures = int(state.get("failures", 0))
        temps = state["warm_temperatures"]
        if temps:
            states = {float(T): arrays[f"warm_{k}"] for k, T in enumerate(temps)}
            reference = ({float(T): arrays[f"warm_reference_{k}"] for k, T in enumerate(temps)}
                         if state["warm_reference"] else None)
            opt.warm = WarmStart(next(iter(states.values())).size, states,
                                 state["warm_force_scale"], reference)
        log.info("resuming: %d evaluations in the checkpoint", len(opt.evaluations))


def stability_json(stability: Mapping[float, Stability | None]) -> dict[str, Any]:
    """``{temperature: {"stable", "eigenvalues", "negative_eigenvalues"} or None}``."""
    return {f"{T:g}": None if st is None else st.as_dict() for T, st in stability.items()}


def stability_from_json(data: Mapping[str, Any]) -> dict[float, Stability | None]:
    return {float(T): None if d is None else Stability(tuple(d["eigenvalues"]),
                                                       d["negative_eigenvalues"], d["stable"])
            for T, d in data.items()}


def _fingerprint(cfg: RunConfig, smoke: bool) -> dict:
    return {"config_hash": config_hash(cfg), "smoke": bool(smoke)}


def design(config_or_path: RunConfig | str | Path, out_dir: str | Path, resume: bool = False,
           check_gradient: bool = False, progress: DesignProgress | None = None,
           smoke: bool = False) -> DesignSummary:
    """Optimise the design of a run file (or a validated RunConfig, or a bundled example's
    name) into ``out_dir`` (see the module docstring).

    resume : go on with the design in ``out_dir`` from its checkpoint.
    check_gradient : compare the adjoint gradient at the starting design with finite
        differences first (:meth:`DesignProblem.check_gradient`); the result goes to
        ``design.json``'s ``gradient_check``.
    smoke : the builder's smoke size.

    Raises ConfigError for bad input before anything is written; a failed solve or an
    interrupt is reported by the returned status.
    """
    cfg = config_or_path if isinstance(config_or_path, RunConfig) else \
        load_config(resolve_run_file(config_or_path))
    section = design_section(cfg)
    if cfg.solver.threads is not None:  # before the first factorization and kernel launch
        set_threads(cfg.solver.threads)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError("out_dir", f"{str(out)!r} exists and is not a directory")
    if resume and not (out / CHECKPOINT).is_file():
        raise ConfigError("resume", f"nothing to resume in {str(out)!r}: no {CHECKPOINT}")
    progress = progress or DesignProgress(quiet=True)
    problem = design_problem(cfg, section, smoke)
    with ExitStack() as stack:
        if section.robust is not None:
            # the samples' problems (on Dask workers where there are several), built and
            # checked before the output folder is touched; the cluster closes with the design
            problem = stack.enter_context(robust_problem(cfg, section, problem, smoke))
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError("out_dir", f"cannot create the output folder {str(out)!r}: "
                              f"{exc.strerror or exc}") from None
        record = _Record(out, problem, _fingerprint(cfg, smoke))
        if resume:
            record.restore()
        else:
            for name in (DESIGN_JSON, CHECKPOINT, "best.toml", "start.toml", "history.png",
                         "target.png"):
                (out / name).unlink(missing_ok=True)
            # an earlier design's best run (a resume continues it); a yield folder's sweep
            # redoes the cases of another design itself
            clear_outputs(out / BEST)
        with run_log(out / LOG_FILE):
            return _Design(cfg, section, problem, record, progress, smoke, resume).go(
                check_gradient)


class _Design:
    """One design while it runs (not part of the API)."""

    def __init__(self, cfg, section, problem: DesignProblem, record: _Record,
                 progress: DesignProgress, smoke: bool, resume: bool = False):
        self.cfg, self.section, self.problem, self.record = cfg, section, problem, record
        self.progress, self.smoke, self.resume = progress, smoke, resume
        # the design as drawn: a robust design's objective averages over samples of it,
        # best.toml and best/ are of the design itself
        self.robust = isinstance(problem, RobustProblem)
        self.nominal = problem.nominal if self.robust else problem
        self._drawn: dict[bytes, Evaluation] = {}

    # ------------------------------------------------------------- the run
    def on_evaluation(self, ev: Evaluation) -> None:
        self.record.checkpoint()
        if ev.forward == "failed":
            self.progress.on_failure(len(self.record.evaluations) - 1, ev.failure,
                                     self.record.wall_s)

    def on_iteration(self, k: int, ev: Evaluation) -> None:
        self.record.checkpoint()
        self.progress.on_iteration(k, ev.objective, float(np.linalg.norm(ev.gradient)),
                                   self.record.wall_s, ev.forward)

    def go(self, check_gradient: bool) -> DesignSummary:
        rec, p = self.record, self.problem
        opt = rec.optimization
        opt.on_evaluation = self.on_evaluation
        opt.on_iteration = self.on_iteration
        status, message = "completed", ""
        cfg = self.cfg
        log.info("design %s: %d variables (%d unknowns), %d objective terms, %s", cfg.source,
                 len(p.variables), p.n, len(p.objective), self.section.optimizer)
        if self.robust:
            robust = self.section.robust
            text = (f"design for yield: mean + {p.k:g} std over {len(p.samples)} samples of "
                    f"the [scatter] (seed {robust.seed}) on {p.workers} "
                    f"{'worker processes' if p.workers > 1 else 'process (no Dask)'}")
            log.info("%s", text, extra=QUIET)
            self.progress.message(text)
        try:
            failed_check = check_gradient and self.check_gradient()
            if failed_check:
                status, message = "check_failed", failed_check
            else:
                status, message = opt.run(self.section.optimizer,
                                          self.section.max_iterations, self.section.tolerance)
        except KeyboardInterrupt:
            # the count design.json gives: iterations after the starting design
            status, message = "interrupted", f"interrupted after " \
                f"{max(0, len(rec.iterations) - 1)} iterations"
        except DesignFailure as exc:
            status, message = "failed", str(exc)
        summary = self.finish(status, message)
        # in the log file; the command prints the message itself (once, with its hint)
        (log.info if EXIT_CODES.get(status) == 0 else log.error)(
            "%s: %s", status, message, extra=QUIET)
        return summary

    def check_gradient(self) -> str:
        """``--check-gradient`` at the starting design (once: a resumed design reports the
        checkpoint's result); returns why it failed ("" where it passed)."""
        rec, opt = self.record, self.record.optimization
        if rec.gradient_check is None:
            self.progress.message("checking the gradient against finite differences ...")
            try:
                check = self.problem.check_gradient(warm=opt.warm)
            except GradientCheckError as exc:
                rec.gradient_check = {"passed": False, "reason": f"cannot be made: {exc}"}
            except Exception as exc:  # noqa: BLE001 (as the optimiser's first evaluation)
                raise DesignFailure(f"the starting design cannot be evaluated: {exc}") \
                    from exc
            else:
                opt.warm = check.base.warm
                rec.gradient_check = {**check.to_json(), "reason": "" if check.passed else
                                      f"failed: max relative error "
                                      f"{check.max_relative_error:.2e} above the tolerance "
                                      f"{check.tolerance:.0e} (step {check.step:g})"}
            rec.checkpoint()
        check = rec.gradient_check
        if check["passed"]:
            self.progress.message(f"gradient check passed: max relative error "
                                  f"{check['max_relative_error']:.2e} (tolerance "
                                  f"{check['tolerance']:.0e}) over {check['directions']} "
                                  "directions")
            return ""
        return f"gradient check {check['reason']}"

    def best(self) -> Evaluation | None:
        return self.record.optimization.best()

    def finish(self, status: str, message: str) -> DesignSummary:
        rec, p, out = self.record, self.problem, self.record.out
        best = self.best()
        values = {} if best is None else p.values(best.z)
        objective = [rec.evaluations[i].objective for i in rec.iterations]
        data = {"status": status, "iterations": max(0, len(rec.iterations) - 1),
                "objective": objective,
                "variables": {k: (v.tolist() if isinstance(v, np.ndarray) else float(v))
                              for k, v in values.items()},
                "gradient_check": rec.gradient_check,
                "evaluations": len(rec.evaluations),
                "failed_evaluations": [{"evaluation": i, "reason": e.failure}
                                       for i, e in enumerate(rec.evaluations)
                                       if e.forward == "failed"],
                "stability": None if best is None else stability_json(best.stability),
                "reproduced": None}
        runs_best = best is not None and status not in ("interrupted", "check_failed")
        # until the best design's run is done the design is not: a kill during it leaves a
        # design.json that says so (a resume runs, or continues, best/)
        write_json_atomic(out / DESIGN_JSON, {**data, "status": "interrupted"} if runs_best
                          else data)
        try:
            if objective:
                try:
                    grads = [float(np.linalg.norm(rec.evaluations[i].gradient))
                             for i in rec.iterations]
                    plot_design_history(objective, grads, out / "history.png",
                                        f"{Path(self.cfg.source).stem}: {status}")
                except Exception as exc:  # noqa: BLE001 (a picture must not lose the design)
                    log.warning("history.png failed: %s", exc)
            if runs_best:
                data["reproduced"] = reproduced = self.write_best(best, values)
                if self.robust:
                    data["robust"] = self.robust_record(best)
                    write_json_atomic(out / DESIGN_JSON, {**data, "status": "interrupted"})
                    try:
                        data["yield"] = self.yields(best)
                        message = f"{message}; {self.yield_line(data['yield'])}".lstrip("; ")
                    except HydrofoldError as exc:
                        # the design stays written; what it was for was not measured
                        text = f"the yields could not be measured: {exc}"
                        log.warning("%s", text)
                        data["yield"] = {"error": text}
                        message = f"{message}; warning: {text}".lstrip("; ")
                if reproduced["agrees"]:
                    message = (f"{message}; best/ reproduces the objective "
                               f"({reproduced['objective']:.6g})").lstrip("; ")
                else:
                    message = f"{message}; warning: {reproduced['warning']}".lstrip("; ")
        except KeyboardInterrupt:
            status = data["status"] = "interrupted"
            message = (f"interrupted during the best design's run ({BEST}/) after "
                       f"{data['iterations']} iterations")
        except (HydrofoldError, OSError) as exc:
            # the design's results stay (design.json, the checkpoint): its best run failed
            text = f"the best design's run failed: {exc}"
            log.warning("%s", text)
            data["reproduced"] = {"objective": None, "design_objective": best.objective,
                                  "difference": None, "tolerance": None, "agrees": False,
                                  "terms": {}, "warning": text}
            message = f"{message}; warning: {text}".lstrip("; ")
        write_json_atomic(out / DESIGN_JSON, data)
        return DesignSummary(status, message, out, data)

    def write_best(self, best: Evaluation, values: Mapping[str, Any]) -> dict[str, Any]:
        """``best.toml`` and its run ``best/``; returns ``design.json``'s ``reproduced``."""
        out = self.record.out
        table = best_run_file(self.cfg, self.nominal, values)
        name = Path(self.cfg.source).name
        if self.smoke and "structure" in table:
            # what makes the design smoke size travels in the file, so that `hydrofold run
            # best.toml` (no --smoke) folds as the design did
            table["structure"] = {**table["structure"], "smoke": True}
            header = (f"# best design of {name} at smoke size (hydrofold design --smoke): "
                      f"objective {best.objective:.6g}; [structure] smoke = true asks the "
                      "builder for its smoke size, as the design did\n")
        elif self.robust:
            header = (f"# best design of {name} (hydrofold design, for yield): sample-average "
                      f"objective {best.objective:.6g} over {len(self.problem.samples)} "
                      "samples of the scatter; this file is the design as drawn\n")
        else:
            header = f"# best design of {name} (hydrofold design): objective " \
                f"{best.objective:.6g}\n"
        write_text_atomic(out / "best.toml", header + tomli_w.dumps(_toml_ready(table)))
        best_cfg = config_from_dict(table, str(out / "best.toml"), out)
        folder = out / BEST
        # best.toml carries the smoke size itself ([structure] smoke = true), so best/ is the
        # run of `hydrofold run best.toml`; a resumed design continues an interrupted best/
        summary = self.run_best(best_cfg, folder)
        if summary.status == "interrupted":
            raise KeyboardInterrupt  # the design is interrupted with it (a resume goes on)
        self.progress.message(f"best design's run ({BEST}/): {summary.status}: "
                              f"{summary.message}")
        if summary.status != "completed":
            log.warning("the best design's run: %s", summary.message)
        reproduced = self.reproduce(best, summary)
        if not reproduced["agrees"]:
            log.warning("%s", reproduced["warning"])
        try:
            self.picture(best_cfg, summary)
        except Exception as exc:  # noqa: BLE001 (a picture must not lose the design)
            log.warning("target.png failed: %s", exc)
        return reproduced

    def run_best(self, best_cfg: RunConfig, folder: Path):
        """The run of ``best.toml`` into ``folder``: a resumed design continues the run there
        where it is of the same design (an interrupted one; a completed one is kept), and
        replaces it where it is of another (the resumed optimiser went further)."""
        progress = self.progress.run_progress()
        if self.resume and (folder / SUMMARY).is_file():
            self.progress.message(f"continuing the best design's run in {folder} ...")
            try:
                return run_file(best_cfg, folder, resume=True, progress=progress)
            except ConfigError as exc:
                log.info("%s/ is not the run of this best design (%s)", BEST, exc.message)
                self.progress.message(f"{folder} holds the run of another design")
        clear_outputs(folder)
        self.progress.message(f"running the best design (best.toml) into {folder} ...")
        return run_file(best_cfg, folder, progress=progress)

    def reproduce(self, best: Evaluation, summary) -> dict[str, Any]:
        """The best design's objective recomputed from ``best/``'s written states (its own
        forward path, from the run file ``best.toml``) beside the optimiser's; they agree
        within :data:`REPRODUCED_RTOL` of the design's objective (or of 1e-6 of the starting
        objective, for one that went to zero)."""
        p = self.nominal
        start = self.record.evaluations[self.record.iterations[0]].objective \
            if self.record.iterations else best.objective
        expected = best.objective
        if self.robust:
            # best/ is the design as drawn: its objective is the nominal problem's at the
            # best design (by its path, as best/ follows it), not the sample average (which
            # stays the scale of the start's objective above: a floor of the tolerance only)
            expected = self.drawn(best.z).objective
        tolerance = REPRODUCED_RTOL * max(abs(expected), 1e-6 * abs(start))
        out = {"objective": None, "design_objective": expected, "difference": None,
               "tolerance": tolerance, "agrees": False, "terms": {}, "warning": ""}
        try:
            if summary.status != "completed":
                raise ConfigError("best", f"the best design's run {summary.status}: "
                                  f"{summary.message}")
            frames = read_run_folder(self.record.out / "best")
            structure = p.structure(p.values(best.z))
            if frames.displacements[0].shape != structure.mesh.points.shape:
                raise ConfigError("best", "best/ has another mesh than the design")
            states = {}
            for T in p.temperatures:
                near = np.flatnonzero(np.abs(frames.values - T) <= 1e-6)
                if not near.size:
                    raise ConfigError("best", f"best/ wrote no state at {T:g}")
                states[T] = frames.displacements[near[-1]]
            value, terms = p.objective_of(best.z, structure, states)
        except ConfigError as exc:
            out["warning"] = f"the best design's objective was not recomputed: {exc.message}"
            return out
        diff = value - expected
        out.update(objective=value, difference=diff, terms=terms,
                   agrees=bool(abs(diff) <= tolerance))
        if not out["agrees"]:
            out["warning"] = (f"best/ does not reproduce the design's objective: "
                              f"{value:.6g} from its run against {expected:.6g} "
                              f"(tolerance {tolerance:.2g}; another branch of the path?)")
        return out

    def drawn(self, z: np.ndarray) -> Evaluation:
        """The drawn (nominal) problem's evaluation at ``z`` by its path, as ``best/`` and the
        pictures need it (once per design)."""
        key = np.asarray(z, dtype=float).tobytes()
        if key not in self._drawn:
            self._drawn[key] = self.nominal.evaluate(z, gradient=False)
        return self._drawn[key]

    def robust_record(self, best: Evaluation) -> dict[str, Any]:
        """``design.json``'s ``robust``: the sample, ``k`` and the best design's sample
        objectives, mean and standard deviation (and the starting design's)."""
        p, robust = self.problem, self.section.robust
        start = self.record.evaluations[self.record.iterations[0]]

        def objectives(ev: Evaluation) -> dict[str, Any]:
            return {"objective": ev.objective, "mean": ev.terms.get("mean"),
                    "std": ev.terms.get("std"),
                    "samples": [ev.terms.get(f"sample {i}") for i in range(len(p.samples))]}

        return {"samples": len(p.samples), "seed": robust.seed, "method": robust.method,
                "k": p.k, "inputs": p.inputs, "start": objectives(start),
                "best": objectives(best)}

    def yields(self, best: Evaluation) -> dict[str, Any]:
        """The yield of the starting and of the best design on the ``[scatter]`` table's own
        sample (``hydrofold sweep`` of ``start.toml`` and ``best.toml``), which the design
        did not see."""
        out, p = self.record.out, self.nominal
        start_table = best_run_file(self.cfg, p, p.values(p.z0))
        if self.smoke and "structure" in start_table:
            start_table["structure"] = {**start_table["structure"], "smoke": True}
        write_text_atomic(out / "start.toml", f"# the starting design of "
                          f"{Path(self.cfg.source).name} (hydrofold design), for its yield\n"
                          + tomli_w.dumps(_toml_ready(start_table)))
        report: dict[str, Any] = {}
        for which, folder in YIELDS.items():
            self.progress.message(f"measuring the {which} design's yield ({which}.toml "
                                  f"into {out / folder}) ...")
            result = sweep(out / f"{which}.toml", out / folder,
                           workers=self.section.robust.workers, smoke=self.smoke)
            if result.interrupted:
                raise KeyboardInterrupt
            y = result.yield_report
            report[which] = {"yield": y["yield"], "successes": y["successes"],
                             "n_samples": y["n_samples"], "interval": y["interval"],
                             "confidence": y["confidence"], "criteria": y["criteria"],
                             "leading_parameters": y["leading_parameters"],
                             "summary": summary_line(y)}
            self.progress.message(f"{which} design: {summary_line(y)}")
        return report

    @staticmethod
    def yield_line(report: Mapping[str, Any]) -> str:
        s, b = report["start"], report["best"]
        return (f"yield on a fresh sample: start {s['successes']}/{s['n_samples']}, best "
                f"{b['successes']}/{b['n_samples']}")

    def picture(self, best_cfg: RunConfig, summary) -> None:
        """``target.png`` (2D): the target beside the best design at the first term's
        temperature; for a node or curve target the target itself, for other objectives
        (fold angles, tips, gaps) the starting design."""
        p = self.nominal
        best = self.best()
        if best is None or p.base.mesh.dim != 2:
            return
        term = next((t for t in p.objective if isinstance(t, (NodeDistance, CurveDistance))),
                    p.objective[0])
        T = term.temperature

        def state(z):
            structure = p.structure(p.values(z))
            ev = self.drawn(z) if self.robust else \
                p.evaluate(z, gradient=False, warm=self.record.optimization.warm)
            return structure, structure.model.dofs.full(ev.states[T]).reshape(-1, 2)

        structure, u = state(best.z)
        model = structure.model
        ids = model.material_of_cell()
        names = [structure.label(r) for r in model.materials]
        kinds = [m.kind for m in model.materials.values()]
        contact = model.contact
        floor = contact.floor if contact is not None and contact.enabled else None
        at = f"t = {T:g}" if isinstance(p, KineticDesignProblem) else f"{T:g} K"
        common = dict(floor=floor, result_title=f"design at {at}")
        path = self.record.out / "target.png"
        if isinstance(term, NodeDistance) and term.nodes is None:
            plot_target_and_result(structure.mesh, u, ids, names, kinds, path,
                                   target_displacement=np.asarray(term.target)
                                   - structure.mesh.points, target_title=f"target at {T:g} K",
                                   **common)
        elif isinstance(term, CurveDistance):
            plot_target_and_result(structure.mesh, u, ids, names, kinds, path,
                                   target_points=np.asarray(term.target, float),
                                   target_title=f"target at {T:g} K", **common)
        else:
            start, u0 = state(p.z0)
            plot_target_and_result(structure.mesh, u, ids, names, kinds, path,
                                   target_displacement=u0, target_mesh=start.mesh,
                                   target_material_ids=start.model.material_of_cell(),
                                   target_title=f"start at {at}", overlay=False, **common)


def _toml_ready(value):
    """Tuples as lists, numpy numbers as floats (what tomli_w writes)."""
    if isinstance(value, Mapping):
        return {k: _toml_ready(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_toml_ready(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError("design", f"cannot write {value} to a run file")
    return value
