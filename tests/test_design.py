"""``hydrofold design``: the bundled design examples converge to their targets (smoke size
here, full size in the slow suite), the folder it writes, resume after an interrupt, bad
input."""

import dataclasses
import json
import math
import textwrap
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import tomli_w

import hydrofold.design.optimize as optimize
from hydrofold.cli import FLAGS, build_parser, main
from hydrofold.run import build_structure, examples, load_config
from hydrofold.analysis.objectives import FoldAngles
from hydrofold.design import (NEAR_SINGULAR, DesignFailure, DesignProblem, Optimization,
                              StructureVariable)
from hydrofold.errors import ConfigError
from hydrofold.run.runner import _Run
from hydrofold.run.design import (CHECKPOINT, EXIT_CODES, design, design_problem,
                                  design_section)
from hydrofold.solvers.stability import Stability
from hydrofold.structures import BUILDERS

DESIGNS = ["design-field", "design-heart", "design-hinges", "design-robust", "design-sequence"]


def check_folder(out, status=("completed", "max_iterations", "stopped")):
    data = json.loads((out / "design.json").read_text())
    assert list(data) == ["status", "iterations", "objective", "variables", "gradient_check",
                          "evaluations", "failed_evaluations", "stability", "reproduced"]
    assert data["status"] in status
    # the best design's run reproduces its objective; every differentiated state is stable
    reproduced = data["reproduced"]
    print("reproduced:", {k: reproduced[k] for k in ("objective", "design_objective",
                                                     "difference", "tolerance")})
    assert reproduced["agrees"], reproduced
    assert data["stability"] and all(s["stable"] and s["eigenvalues"][0] > 0
                                     for s in data["stability"].values())
    assert len(data["objective"]) == data["iterations"] + 1
    for name in ("best.toml", "history.png", "checkpoint.npz", "design.log"):
        assert (out / name).is_file(), name
    best = json.loads((out / "best" / "summary.json").read_text())
    assert best["status"] == "completed"
    assert (out / "best" / "result.xdmf").is_file() and (out / "best" / "folding.gif").is_file()
    return data, best


def test_design_examples_are_bundled():
    names = examples()
    for name in DESIGNS:
        assert name in names
        cfg = load_config(names[name])
        section = design_section(cfg)
        assert section.variables and section.objective
        build_structure(cfg, smoke=True)  # hydrofold run runs the starting design


def test_design_heart_smoke_recovers_the_moduli_with_a_gradient_check(tmp_path):
    out = tmp_path / "heart"
    summary = design(examples()["design-heart"], out, smoke=True, check_gradient=True)
    data, best = check_folder(out)
    assert summary.exit_code == 0
    assert data["iterations"] <= 60
    values = data["variables"]
    # within 2 % of the heart's moduli in log
    assert abs(math.log(values["E_centre"] / 3.0)) < 0.02
    assert abs(math.log(values["E_ends"] / 0.05)) < 0.02
    check = data["gradient_check"]
    assert check["passed"] and check["max_relative_error"] <= 1e-6
    assert len(check["relative_errors"]) == 10
    # best.toml is a plain run file: it reproduces the best design's shape
    assert best["final_measures"]["end_rotation_deg"] == pytest.approx(272.8, abs=2.0)
    assert data["objective"][-1] < 1e-3 * data["objective"][0]


def test_design_field_smoke_follows_the_spiral(tmp_path):
    out = tmp_path / "field"
    cfg = load_config(examples()["design-field"])
    design(cfg, out, smoke=True)
    data, _ = check_folder(out)
    problem = design_problem(cfg, design_section(cfg), smoke=True)
    z = np.asarray(data["variables"]["stiffness"])
    assert z.size == 16 and np.ptp(z) > 0.2  # a pattern, not a uniform strip
    ev = problem.evaluate(z, gradient=False)
    structure = problem.structure(problem.values(z))
    u = structure.model.dofs.full(ev.states[288.0]).reshape(-1, 2)
    curve = problem.objective[0]
    assert curve.max_distance(structure, structure.mesh.points + u) <= 0.01 * 16.0
    assert structure.model.contact is not None and structure.model.contact.enabled


@pytest.mark.slow
def test_design_hinges_smoke_closes_at_290(tmp_path):
    out = tmp_path / "hinges"
    design(examples()["design-hinges"], out, smoke=True)
    _, best = check_folder(out)
    m = best["final_measures"]
    np.testing.assert_allclose(m["hinge_angles_deg"], 90.0, atol=1.0)
    assert m["end_gap_relative"] < 0.01 and not m["intersecting"]


def test_an_interrupted_design_resumes_where_it_stopped(tmp_path, monkeypatch):
    cfg = load_config(examples()["design-heart"])
    data = cfg.model_dump(mode="json", exclude_unset=True)
    data["design"]["max_iterations"] = 3
    path = tmp_path / "short.toml"
    path.write_text(tomli_w.dumps(data))
    calls = []
    original = DesignProblem.evaluate

    def counted(self, z, *args, **kwargs):
        calls.append(np.array(z))
        if len(calls) == 3:  # Ctrl-C in the third evaluation
            raise KeyboardInterrupt
        return original(self, z, *args, **kwargs)

    monkeypatch.setattr(DesignProblem, "evaluate", counted)
    out = tmp_path / "run"
    first = design(path, out, smoke=True)
    assert first.status == "interrupted" and (out / CHECKPOINT).is_file()
    assert not (out / "best.toml").exists()
    done = len(calls)
    second = design(path, out, smoke=True, resume=True)
    assert second.status in ("completed", "max_iterations", "stopped")
    # the evaluations of the first part came from the checkpoint
    assert not any(np.array_equal(c, calls[0]) for c in calls[done:])
    monkeypatch.setattr(DesignProblem, "evaluate", original)
    fresh = design(path, tmp_path / "fresh", smoke=True)
    np.testing.assert_allclose(second.data["objective"], fresh.data["objective"], rtol=1e-6)


def test_cli_design_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(examples()["design-heart"].read_text().replace(
        'parameter = "materials.ends.E"', 'parameter = "materials.tips.E"'))
    assert main(["design", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tips" in err[0] and "design.variables" in err[0]
    nodesign = tmp_path / "plain.toml"
    nodesign.write_text(examples()["heart"].read_text())
    assert main(["design", str(nodesign), "--out", str(tmp_path / "p")]) == 2
    assert "[design]" in capsys.readouterr().err
    assert main(["design", "design-heart", "--out", str(tmp_path / "q"), "--resume"]) == 2
    assert "--resume" in capsys.readouterr().err


def _hinge_design(tmp_path, lower: float, initial: float) -> str:
    """A run file designing the width of the smoke-size hinge (at smoke size it has
    round(8 + width) cells along: 10 at width 2.5, 11 just above)."""
    data = {"structure": {"builder": "hinge", "hinge_width": initial},
            "schedule": {"start": 300.0, "stop": 296.0},
            "design": {"max_iterations": 2,
                       "variables": [{"name": "width", "parameter": "structure.hinge_width",
                                      "lower": lower, "upper": 3.0}],
                       "objective": [{"type": "fold_angles", "temperature": 296.0,
                                      "target": 40.0}]}}
    path = tmp_path / f"hinge-{lower:g}.toml"
    path.write_text(tomli_w.dumps(data))
    return str(path)


def test_check_gradient_that_cannot_difference_fails_the_command(tmp_path, capsys):
    """The width at its lower bound 2.5, where every step up changes the mesh's cell count
    and every step down leaves the bounds: no difference can be made. The command says why
    on one line and exits 3 before optimising; design.json says so, with no NaN in it."""
    out = tmp_path / "cannot"
    code = main(["design", _hinge_design(tmp_path, 2.5, 2.5), "--out", str(out), "--smoke",
                 "--check-gradient", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 == EXIT_CODES["check_failed"]
    assert len(err) == 1 and "gradient check cannot be made" in err[0], err
    assert "changes the mesh" in err[0] and "outside the bounds" in err[0]
    text = (out / "design.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(text)
    assert data["status"] == "check_failed" and data["iterations"] == 0
    assert data["gradient_check"]["passed"] is False
    assert not (out / "best.toml").exists()


def test_a_failed_gradient_check_stops_the_design_with_exit_3(tmp_path, capsys, monkeypatch):
    """A gradient 1 % off (as a wrong sensitivity would make it) fails the check: exit 3, the
    errors in design.json, no optimisation."""
    original = DesignProblem._gradient

    def off(self, *args, **kwargs):
        grad, stats, stability = original(self, *args, **kwargs)
        return 1.01 * grad, stats, stability
    monkeypatch.setattr(DesignProblem, "_gradient", off)
    out = tmp_path / "off"
    code = main(["design", _hinge_design(tmp_path, 2.0, 2.3), "--out", str(out), "--smoke",
                 "--check-gradient", "--quiet"])
    err = capsys.readouterr().err
    assert code == 3 and "gradient check failed: max relative error 9.90e-03" in err, err
    check = json.loads((out / "design.json").read_text())["gradient_check"]
    assert check["passed"] is False
    assert min(check["relative_errors"]) == pytest.approx(0.01 / 1.01, rel=1e-3)


def test_cli_design_help_lists_check_gradient(capsys):
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(["design", "--help"])
    assert exit_info.value.code == 0
    assert "--check-gradient" in capsys.readouterr().out
    assert FLAGS["check_gradient"] == "--check-gradient"


def test_mma_keeps_a_volume_fraction_constraint(tmp_path):
    """A constrained design (nlopt's MMA): a stiffness field whose stiff fraction is capped;
    the tip's target asks for a stiffer strip than the cap allows, so the constraint is
    active at the end."""
    from hydrofold.run import config_from_dict
    data = {
        "structure": {"builder": "layered_beam", "length": 8.0, "clamp": "left",
                      "layers": [["gel", 0.5, "gel"], ["polymer", 0.5, 0.3]]},
        "schedule": {"start": 300.0, "stop": 296.0, "outputs": [298.0]},
        "design": {"optimizer": "mma", "max_iterations": 8,
                   "variables": [{"name": "rho", "parameter": "materials.polymer.E",
                                  "per_cell": True, "between": [0.05, 3.0], "initial": 0.3}],
                   "objective": [{"type": "tip_rotation", "temperature": 296.0,
                                  "target": 5.0}],
                   "constraints": [{"type": "volume_fraction", "variable": "rho",
                                    "max": 0.4}]}}
    cfg = config_from_dict(data, "mma.toml", tmp_path)
    summary = design(cfg, tmp_path / "mma", smoke=True)
    rho = np.asarray(summary.data["variables"]["rho"])
    assert summary.data["iterations"] >= 3
    assert summary.data["objective"][-1] < summary.data["objective"][0]
    assert np.mean(rho) <= 0.4 + 1e-6 and np.mean(rho) > 0.35  # the cap binds
    bad = {**data, "design": {**data["design"], "optimizer": "lbfgsb"}}
    with pytest.raises(Exception, match="mma"):
        design(config_from_dict(bad, "bad.toml", tmp_path), tmp_path / "bad", smoke=True)


# --------------------------------------------------------------------------- trust
def _hinge_problem(build=None, target=40.0, **kw):
    """The smoke-size hinge's width in [2, 3], its fold at 296 K asked to be ``target`` deg
    (it folds 34 deg at width 2.3, 42 deg at 3)."""
    build = build or (lambda p: BUILDERS["hinge"](smoke=True, **p))
    schedule = replace(BUILDERS["hinge"](smoke=True).schedule, stop=296.0, outputs=())
    return DesignProblem(build, dict(hinge_width=2.3),
                         [StructureVariable("width", "hinge_width", 2.0, 3.0)],
                         [FoldAngles(target, 296.0)], schedule=schedule,
                         linear_solver="superlu", **kw)


def test_an_error_inside_an_evaluation_is_a_failed_evaluation():
    """A builder that refuses in-bounds widths (here: between 2.6 and 3, where the best
    width lies) fails the evaluations that ask for them: the optimiser steps back and ends
    outside that band, with a better design than the start, not as bad input."""
    def build(p):
        if 2.6 < p["hinge_width"] < 2.999:
            raise ConfigError("hinge_width", f"{p['hinge_width']:g} is too wide here")
        return BUILDERS["hinge"](smoke=True, **p)
    opt = Optimization(_hinge_problem(build))
    status, _ = opt.run("lbfgsb", max_iterations=6)
    failed = [e for e in opt.evaluations if e.forward == "failed"]
    assert failed and all("too wide" in e.failure for e in failed)
    assert all(e.objective > opt.start.objective for e in failed)
    best = opt.best()
    assert not 2.6 < opt.problem.values(best.z)["width"] < 2.999
    assert best.objective < opt.start.objective and status in ("completed", "stopped",
                                                                "max_iterations")


def test_a_gradient_at_an_unstable_or_near_singular_state_is_a_failed_evaluation(
        monkeypatch):
    """The optimiser is never handed the gradient of a state whose exact tangent has a
    negative eigenvalue, or whose lowest eigenvalue fell below NEAR_SINGULAR of the
    start's: such an evaluation is failed (objective above every other, the last good
    gradient), and its stability stays in the record."""
    problem = _hinge_problem()
    opt = Optimization(problem)
    start = opt.evaluate(problem.z0)
    lowest = start.stability[296.0].eigenvalues[0]
    assert start.stability[296.0].stable and lowest > 0
    original = DesignProblem.evaluate
    cases = {0.4: Stability((-1e-3 * lowest, lowest), 1, False),
             0.5: Stability((0.5 * NEAR_SINGULAR * lowest,), 0, True),
             0.6: Stability((0.5 * lowest,), 0, True)}

    def with_stability(self, z, *args, **kwargs):
        ev = original(self, z, *args, **kwargs)
        return dataclasses.replace(ev, stability={296.0: cases[round(float(z[0]), 6)]})
    monkeypatch.setattr(DesignProblem, "evaluate", with_stability)
    unstable, singular, fine = (opt.evaluate(np.array([z])) for z in (0.4, 0.5, 0.6))
    assert unstable.forward == "failed" and "unstable (1 negative" in unstable.failure
    assert singular.forward == "failed" and "near-singular" in singular.failure
    assert fine.forward != "failed" and not fine.failure  # a softer state is no failure
    for ev in (unstable, singular):
        assert ev.objective > start.objective
        np.testing.assert_array_equal(ev.gradient, start.gradient)
        assert ev.stability[296.0] is cases[round(float(ev.z[0]), 6)]
    assert opt.failures == 2


def test_bounds_and_initial_are_checked_before_any_solve(tmp_path, capsys):
    """A gel's lambda0 bound at 1 (the gel needs lambda0 > 1) and an initial value outside
    the bounds are bad input, one line, exit 2, before a solve or a file."""
    base = {"structure": {"builder": "layered_beam", "length": 8.0, "clamp": "left",
                          "layers": [["gel", 0.5, "gel"], ["polymer", 0.5, 0.3]]},
            "schedule": {"start": 300.0, "stop": 296.0},
            "design": {"variables": [{"name": "l0", "parameter": "materials.gel.lambda0",
                                      "lower": 1.0, "upper": 1.7}],
                       "objective": [{"type": "tip_rotation", "temperature": 296.0,
                                      "target": 5.0}]}}
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(base))
    assert main(["design", str(path), "--out", str(tmp_path / "o"), "--smoke"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "design.variables.l0.lower" in err[0] and "lambda0" in err[0]
    base["design"]["variables"][0].update(lower=1.3, initial=1.8)
    path.write_text(tomli_w.dumps(base))
    assert main(["design", str(path), "--out", str(tmp_path / "o"), "--smoke"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "design.variables.l0.initial" in err[0] and "1.8" in err[0]
    assert not (tmp_path / "o").exists()


def test_a_user_module_is_loaded_once_per_design(tmp_path):
    """A design whose builder runs at every evaluation (a width that moves the mesh) with a
    user material: the module is executed when the run file is read and when best.toml is,
    not once per evaluation (each new copy of its functions would be compiled again)."""
    log_file = tmp_path / "loads.txt"
    (tmp_path / "polymer.py").write_text(textwrap.dedent("""\
        import jax.numpy as jnp
        with open(LOG, "a") as f:
            f.write("loaded\\n")

        def W(F, T, p):
            J = jnp.linalg.det(F)
            return 0.5 * p["mu"] * (jnp.sum(F * F) - 3 - 2 * jnp.log(J)) \\
                + 0.5 * p["lam"] * jnp.log(J) ** 2
        """).replace("LOG", repr(str(log_file))))
    data = {"structure": {"builder": "hinge", "hinge_width": 2.3},
            "materials": {"polymer": {"type": "user", "module": "polymer.py",
                                      "function": "W",
                                      "params": {"mu": 0.38, "lam": 0.58}}},
            "schedule": {"start": 300.0, "stop": 296.0},
            "design": {"max_iterations": 3,
                       "variables": [{"name": "width", "parameter": "structure.hinge_width",
                                      "lower": 2.0, "upper": 3.0}],
                       "objective": [{"type": "fold_angles", "temperature": 296.0,
                                      "target": 40.0}]}}
    path = tmp_path / "user.toml"
    path.write_text(tomli_w.dumps(data))
    summary = design(path, tmp_path / "out", smoke=True)
    assert summary.data["evaluations"] >= 3
    assert len(log_file.read_text().splitlines()) <= 2


# --------------------------------------------------------------------------- interrupts, smoke
def test_ctrl_c_in_the_best_design_run_exits_130_and_resume_completes_it(tmp_path, capsys,
                                                                           monkeypatch):
    """Ctrl-C during the run of best.toml: exit 130, design.json and the message say
    "interrupted" after the same iteration count; --resume continues best/ (no "replacing")
    and completes the design. best.toml of the smoke design is smoke size by itself: `hydrofold
    run best.toml` (no --smoke) folds as best/ did."""
    data = {"structure": {"builder": "hinge", "hinge_width": 2.3},
            "schedule": {"start": 300.0, "stop": 296.0},
            "design": {"max_iterations": 1,
                       "variables": [{"name": "width", "parameter": "structure.hinge_width",
                                      "lower": 2.0, "upper": 3.0}],
                       "objective": [{"type": "fold_angles", "temperature": 296.0,
                                      "target": 40.0}]}}
    path = tmp_path / "hinge.toml"
    path.write_text(tomli_w.dumps(data))
    out = tmp_path / "out"
    original = _Run.on_step
    interrupted = []

    def ctrl_c(self, st):
        original(self, st)
        if self.out.name == "best" and st.record.index == 2 and not interrupted:
            interrupted.append(st.record.value)
            raise KeyboardInterrupt

    monkeypatch.setattr(_Run, "on_step", ctrl_c)
    assert main(["design", str(path), "--out", str(out), "--smoke"]) == 130
    err = capsys.readouterr().err
    record = json.loads((out / "design.json").read_text())
    assert interrupted and record["status"] == "interrupted"
    assert f"after {record['iterations']} iterations" in err and "--resume" in err
    assert "running the best design" in err and "step    2" in err  # its progress lines
    assert json.loads((out / "best" / "summary.json").read_text())["status"] == "interrupted"

    assert main(["design", str(path), "--out", str(out), "--smoke", "--resume"]) == 0
    err = capsys.readouterr().err
    assert "continuing the best design's run" in err and "replacing" not in err
    assert "resuming" in (out / "best" / "hydrofold.log").read_text()
    record, best = check_folder(out)
    assert record["iterations"] == 1

    first = (out / "best.toml").read_text().splitlines()[0]
    assert "smoke size" in first and "--smoke" in first
    assert load_config(out / "best.toml").structure.smoke
    assert main(["run", str(out / "best.toml"), "--out", str(tmp_path / "again"),
                 "--quiet"]) == 0
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert again["final_measures"]["fold_angle_deg"] == pytest.approx(
        best["final_measures"]["fold_angle_deg"], rel=1e-8)


def test_any_error_of_one_evaluation_fails_it_alone(monkeypatch):
    """An error that is not the package's (a solver library's, a user function's) fails that
    evaluation with its type in the reason; at the starting design it is a DesignFailure (the
    design's status "failed", not bad input)."""
    problem = _hinge_problem()
    original = DesignProblem.evaluate

    def flaky(self, z, *args, **kwargs):
        if z[0] > 0.8:
            raise RuntimeError("factor is exactly singular")
        return original(self, z, *args, **kwargs)
    monkeypatch.setattr(DesignProblem, "evaluate", flaky)
    opt = Optimization(problem)
    start = opt.evaluate(problem.z0)
    bad = opt.evaluate(np.array([0.9]))
    assert bad.forward == "failed" and bad.failure == "RuntimeError: factor is exactly singular"
    assert bad.objective > start.objective
    with pytest.raises(DesignFailure, match="starting design cannot be evaluated: "
                       "RuntimeError"):
        Optimization(problem).evaluate(np.array([0.9]))  # a first evaluation that raises


def test_a_best_run_that_does_not_reproduce_the_objective_is_a_failed_check():
    """design.json's ``reproduced`` is a self-check: a best/ that disagrees (or whose run
    failed) turns a completed design's exit status into 3; one that agrees leaves it 0."""
    from pathlib import Path

    from hydrofold.run.design.runner import DesignSummary

    def summary(status, reproduced):
        return DesignSummary(status, "", Path("."), {"reproduced": reproduced})

    agrees = {"objective": 1e-3, "design_objective": 1e-3, "agrees": True}
    differs = {**agrees, "objective": 2e-3, "agrees": False}
    assert summary("completed", agrees).exit_code == 0
    assert summary("max_iterations", agrees).exit_code == 0
    assert summary("completed", differs).exit_code == 3
    assert summary("max_iterations", differs).exit_code == 3
    assert summary("completed", None).exit_code == 0  # no best run (nothing to compare)
    assert summary("failed", differs).exit_code == 1
    assert summary("interrupted", differs).exit_code == 130


def test_lbfgsb_restarts_from_the_best_design_after_a_failed_line_search(monkeypatch):
    """Where L-BFGS-B's line search fails (ABNORMAL: a piecewise-smooth objective, its
    curvature pairs from another piece), the optimisation starts again from the best design so
    far with a fresh memory, within the iteration budget, at most LBFGSB_RESTARTS times."""
    class Quadratic(Optimization):
        def evaluate(self, z):
            z = np.asarray(z, dtype=float).copy()
            if z.tobytes() in self._cache:
                return self._cache[z.tobytes()]
            self.scale = 1.0
            f = float(np.sum((z - 0.3) ** 2))
            ev = optimize.Evaluation(z, f, 2.0 * (z - 0.3), {"f": f}, np.zeros(0),
                                     np.zeros((0, z.size)), "path", {})
            self.add(ev)
            return ev

    starts = []
    real = optimize.scipy.optimize.minimize

    def minimize(fun, z, **kwargs):
        starts.append((np.array(z), kwargs["options"]["maxiter"]))
        if len(starts) == 1:  # the first run wanders to 0.5 and its line search fails there
            fun(np.array([0.6]))
            kwargs["callback"](np.array([0.5]))
            fun(np.array([0.5]))
            return SimpleNamespace(success=False, message="ABNORMAL: ")
        return real(fun, z, **kwargs)

    monkeypatch.setattr(optimize.scipy.optimize, "minimize", minimize)
    opt = Quadratic(SimpleNamespace(z0=np.array([0.9]), n=1))
    status, _ = opt.run("lbfgsb", max_iterations=10)
    assert status == "completed"
    assert starts[1][0] == pytest.approx([0.5])  # the best design so far, not z0 or the last
    assert starts[1][1] == 9  # the iterations left
    assert opt.best().z == pytest.approx([0.3], abs=1e-6)
    # without restarts the same run stops where the line search failed
    starts.clear()
    monkeypatch.setattr(optimize, "LBFGSB_RESTARTS", 0)
    opt = Quadratic(SimpleNamespace(z0=np.array([0.9]), n=1))
    assert opt.run("lbfgsb", max_iterations=10)[0] == "stopped" and len(starts) == 1
