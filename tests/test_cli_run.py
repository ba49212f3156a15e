"""``hydrofold run``: a full small run and its files, the failure path, Ctrl-C + ``--resume``
(same final state as an uninterrupted run), a kill in the middle of a write, the progress
reporter and the other commands.

The model is a clamped plane-strain bilayer of 20 x 2 linear quads cooled 300 -> 299 K
(5 converged steps, 3 outputs); every run shares one compilation of the kernels.
"""

import io
import json
import textwrap

import meshio
import numpy as np
import pytest

from hydrofold.cli import main
from hydrofold.io import xdmf
from hydrofold.run import build_structure, load_config, progress
from hydrofold.solvers import ContinuationState

RUN = """\
# 20 x 2 bilayer cooled by one kelvin
[structure]
builder = "bilayer"
n_length = 20
cell_type = "quad"

[schedule]
start = 300.0
stop = 299.0
outputs = [299.5]
initial_step = 0.25

[solver]
linear_solver = "superlu"
rtol = 1e-10
atol = 1e-13
"""
SUMMARY_KEYS = {"status", "message", "wall_time_s", "n_cells", "n_dofs", "materials",
                "regions", "steps", "measures", "linear_solver", "hydrofold_version"}
STEP_KEYS = {"temperature", "load_factor", "newton_iterations", "energy", "output"}


def write(tmp_path, text=RUN, name="run.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def summary(out):
    return json.loads((out / "summary.json").read_text())


def series(out):
    """(times, [displacement (n_nodes, 3)], [cell data dict]) read back with meshio."""
    with meshio.xdmf.TimeSeriesReader(str(out / "result.xdmf")) as reader:
        reader.read_points_cells()
        steps = [reader.read_data(k) for k in range(reader.num_steps)]
    return ([t for t, _, _ in steps], [p["displacement"] for _, p, _ in steps],
            [{k: v[0] for k, v in c.items()} for _, _, c in steps])


def final_state(out):
    """The continuation state in the run's checkpoint."""
    with np.load(out / "checkpoint.npz") as ck:
        return ContinuationState.from_arrays(ck)


def final_displacement(out, run_file):
    """The checkpoint's displacement ``(n_nodes, dim)``."""
    model = build_structure(load_config(run_file)).model
    state = final_state(out)
    return model.dofs.full(state.x).reshape(-1, model.mesh.dim)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """One uninterrupted run: (output folder, run file)."""
    tmp = tmp_path_factory.mktemp("reference")
    path = write(tmp)
    assert main(["run", str(path), "--out", str(tmp / "out"), "--quiet"]) == 0
    return tmp / "out", path


# ------------------------------------------------------------------------- a full run
def test_full_run_writes_every_result(reference):
    out, path = reference
    data = summary(out)
    assert SUMMARY_KEYS <= set(data)
    assert data["status"] == "completed" and data["n_cells"] == 40 and data["n_dofs"] == 126
    assert data["linear_solver"] == "superlu"
    assert {m["region"]: m["type"] for m in data["materials"].values()} == \
        {"passive": "neo-hookean", "gel": "gel"}
    assert data["materials"]["1"]["parameters"]["mu_used"] == pytest.approx(-0.0343, abs=5e-5)
    assert data["regions"]["cell"]["gel"] == 20 and "left" in data["regions"]["facet"]
    steps = data["steps"]
    assert all(STEP_KEYS <= set(s) for s in steps)
    temps = [s["temperature"] for s in steps]
    assert temps[0] == 300.0 and temps[-1] == 299.0 and np.all(np.diff(temps) < 0)
    assert [s["temperature"] for s in steps if s["output"]] == [300.0, 299.5, 299.0]
    assert [s["index"] for s in steps] == list(range(len(steps)))
    # the XDMF series: one step per output temperature, readable by meshio
    times, disp, cells = series(out)
    assert times == [0.0, 0.5, 1.0]
    assert all(d.shape == (63, 3) and np.all(d[:, 2] == 0) for d in disp)
    assert {"material", "volume_ratio", "cauchy_stress"} <= set(cells[-1])
    assert np.bincount(cells[0]["material"].ravel()).tolist() == [20, 20]
    np.testing.assert_allclose(disp[-1][:, :2], final_displacement(out, path), atol=0)
    state = final_state(out)  # the checkpoint is the continuation's state after the last step
    assert state.value == 299.0 and state.outputs == () and state.index == len(steps) - 1
    assert state.previous_value == steps[-2]["temperature"] and state.force_scale > 0
    # cooling makes the gel on top swell: the clamped strip bends down
    assert disp[-1][:, 1].min() < -1.0 and disp[1][:, 1].min() > disp[-1][:, 1].min()
    frames = sorted(p.name for p in (out / "frames").glob("*.png"))
    assert frames == ["frame_000_T=300.000.png", "frame_001_T=299.500.png",
                      "frame_002_T=299.000.png"]
    from PIL import Image

    with Image.open(out / "folding.gif") as gif:
        assert gif.n_frames == 3
    assert "completed" in (out / "hydrofold.log").read_text()
    assert len(data["measures"]) == 3 or data["measures"] == []


def test_failed_solve_keeps_converged_steps(capsys, tmp_path):
    text = RUN.replace("rtol = 1e-10", "rtol = 1e-10\nmax_iterations = 2").replace(
        "initial_step = 0.25", "initial_step = 0.25\nmin_step = 0.2")
    out = tmp_path / "out"
    rc = main(["run", str(write(tmp_path, text)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "Traceback" not in err[0]
    assert "solve failed at step 1, T = 299.75 K" in err[0]
    data = summary(out)
    assert data["status"] == "failed" and "T = 299.75 K" in data["message"]
    assert "minimum" in data["message"]  # why: the step size fell below min_step
    assert [s["temperature"] for s in data["steps"]] == [300.0]
    times, _, _ = series(out)
    assert times == [0.0]
    # the researcher relaxes the solver options (not the physics) and goes on
    relaxed = write(tmp_path, RUN.replace("initial_step = 0.25", "initial_step = 0.25\n"
                                          "min_step = 0.01"))
    assert main(["run", str(relaxed), "--out", str(out), "--quiet", "--resume"]) == 0
    assert summary(out)["status"] == "completed" and series(out)[0] == [0.0, 0.5, 1.0]


# ------------------------------------------------------------------ interrupt + resume
def interrupt_at(monkeypatch, index):
    original = progress.ProgressReporter.on_step

    def on_step(self, state):
        original(self, state)
        if state.record.index == index:
            raise KeyboardInterrupt

    monkeypatch.setattr(progress.ProgressReporter, "on_step", on_step)


def test_interrupt_and_resume_end_like_an_uninterrupted_run(capsys, tmp_path, monkeypatch,
                                                           reference):
    ref_out, _ = reference
    path, out = write(tmp_path), tmp_path / "out"
    with monkeypatch.context() as m:
        interrupt_at(m, 1)  # after a step that is not an output: the predictor matters
        assert main(["run", str(path), "--out", str(out), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert "interrupted after step 1 (T = 299.75 K)" in err and "--resume" in err
    data = summary(out)
    assert data["status"] == "interrupted" and len(data["steps"]) == 2
    assert series(out)[0] == [0.0]

    with monkeypatch.context() as m:  # a second interrupt, after the resumed part began
        interrupt_at(m, 3)
        assert main(["run", str(path), "--out", str(out), "--quiet", "--resume"]) == 130
    assert summary(out)["status"] == "interrupted" and len(summary(out)["steps"]) == 4
    assert main(["run", str(path), "--out", str(out), "--quiet", "--resume"]) == 0
    data, ref = summary(out), summary(ref_out)
    assert data["status"] == "completed" and data["resumed"] == 2
    assert [s["index"] for s in data["steps"]] == list(range(len(data["steps"])))
    assert data["steps"][-1]["temperature"] == 299.0
    assert [s["temperature"] for s in data["steps"]] == [s["temperature"] for s in ref["steps"]]
    # the checkpoint holds the whole continuation state (the predictor's two states, the
    # step size, the force scale): the very same Newton iterations and result
    assert [s["newton_iterations"] for s in data["steps"]] == \
        [s["newton_iterations"] for s in ref["steps"]]
    np.testing.assert_allclose(final_displacement(out, path),
                               final_displacement(ref_out, path), rtol=0, atol=1e-12)
    times, disp, _ = series(out)
    assert times == [0.0, 0.5, 1.0]
    np.testing.assert_allclose(disp[-1], series(ref_out)[1][-1], atol=1e-8)
    assert len(list((out / "frames").glob("*.png"))) == 3 and (out / "folding.gif").is_file()
    # a completed run resumes to itself
    assert main(["run", str(path), "--out", str(out), "--resume"]) == 0
    assert "already completed" in capsys.readouterr().out


def test_kill_in_the_middle_of_a_write_leaves_valid_files(tmp_path, monkeypatch, reference):
    """The XML of the second output is half written when the process is 'killed': the series
    still lists the first step, whose files are complete; --resume rewrites the lost one."""
    path, out = write(tmp_path), tmp_path / "out"
    calls = {"n": 0}
    original = xdmf.write_bytes_atomic

    def dying_write(target, data):
        if str(target).endswith("result.xdmf") and b"step_00001" in data:
            with xdmf.atomic_path(target) as tmp:
                tmp.write_bytes(data[: len(data) // 2])
                calls["n"] += 1
                raise KeyboardInterrupt  # killed mid-write
        return original(target, data)

    with monkeypatch.context() as m:
        m.setattr(xdmf, "write_bytes_atomic", dying_write)
        assert main(["run", str(path), "--out", str(out), "--quiet"]) == 130
    assert calls["n"] == 1
    times, disp, cells = series(out)  # parses: the XML is whole
    assert times == [0.0] and np.all(disp[0] == 0) and "material" in cells[0]
    assert summary(out)["status"] == "interrupted"
    assert not list(out.glob(".result.xdmf.*"))  # no stray temporary
    assert main(["run", str(path), "--out", str(out), "--quiet", "--resume"]) == 0
    times, disp, _ = series(out)
    assert times == [0.0, 0.5, 1.0]
    ref_times, ref_disp, _ = series(reference[0])
    for a, b in zip(disp, ref_disp):
        np.testing.assert_allclose(a, b, atol=1e-8)
    assert sorted(p.name for p in (out / "result_h5").glob("step_*.h5")) == \
        ["step_00000.h5", "step_00001.h5", "step_00002.h5"]


def test_resume_refuses_changed_settings(capsys, tmp_path, reference):
    _, path = reference
    changed = write(tmp_path, RUN.replace("stop = 299.0", "stop = 298.0"))
    rc = main(["run", str(changed), "--out", str(reference[0]), "--resume"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "different settings" in err[0]


# ------------------------------------------------------------------ progress reporter
class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Tty(io.StringIO):
    def isatty(self):
        return True


def fake_step(index, value, iterations=4, output=False):
    from hydrofold.solvers import StepRecord, StepState

    return StepState(StepRecord(index, value, iterations, -1.0, 1e-12, output), value, 1.0,
                     np.zeros((2, 2)), ContinuationState(value, np.zeros(4), 1.0, ()))


def schedule():
    from hydrofold.solvers import Schedule

    return Schedule("temperature", 300.0, 284.0)


def test_progress_live_line_on_a_terminal():
    clock, stream = Clock(), Tty()
    rep = progress.ProgressReporter(stream, clock=clock, min_interval_s=0.0)
    assert rep.live
    rep.begin(schedule())
    clock.t = 5.0  # start-up (compilation, initial solve) is not a rate of progress
    rep.on_step(fake_step(0, 300.0))
    rep.on_attempt(296.0, 4.0)
    assert "remaining ~?" in stream.getvalue().split("\r")[-1]
    clock.t = 15.0
    rep.on_step(fake_step(1, 296.0))  # a quarter of the schedule in 10 s
    rep.on_attempt(292.0, 4.0)
    clock.t = 16.0
    rep.on_iteration(3, 2.5e-4)
    line = stream.getvalue().split("\r")[-1]
    assert "T = 292 K" in line and "step 2" in line and "Newton 3" in line
    assert "|r| 2.50e-04" in line and "elapsed 16s" in line
    assert "remaining ~33s" in line  # (16 - 5) s per quarter, three quarters to go
    rep.on_step(fake_step(2, 292.0))
    rep.end("completed")
    assert "\n" not in stream.getvalue()[:-1] and stream.getvalue().endswith("\n")


def test_progress_one_line_per_step_without_a_terminal():
    stream = io.StringIO()
    rep = progress.ProgressReporter(stream, clock=Clock())
    assert not rep.live
    rep.begin(schedule())
    rep.on_attempt(296.0, 4.0)
    rep.on_iteration(2, 1e-3)
    assert stream.getvalue() == ""
    rep.on_step(fake_step(1, 296.0, 5, True))
    rep.on_step(fake_step(2, 292.0))
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2 and "T = 296 K" in lines[0] and "(output)" in lines[0]
    assert "5 Newton iterations" in lines[0]


def test_progress_quiet_prints_nothing():
    stream = Tty()
    rep = progress.ProgressReporter(stream, quiet=True, clock=Clock())
    rep.begin(schedule())
    rep.on_attempt(296.0, 4.0)
    rep.on_iteration(1, 1.0)
    rep.on_step(fake_step(1, 296.0))
    rep.end("completed")
    assert stream.getvalue() == ""


def test_format_duration():
    assert [progress.format_duration(s) for s in (5, 65, 7300, float("inf"))] == \
        ["5s", "1m05s", "2h01m", "?"]


# ------------------------------------------------------------------ other commands
@pytest.mark.parametrize("command", ["run", "demo", "examples", "info"])
def test_help(capsys, command):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0 and command in capsys.readouterr().out


def test_demo_runs_the_heart(capsys, tmp_path):
    assert main(["demo", "--out", str(tmp_path / "demo"), "--smoke"]) == 0
    captured = capsys.readouterr()
    assert "results in" in captured.out and "T = 284 K" in captured.err
    data = summary(tmp_path / "demo")
    assert data["structure"] == "heart" and data["status"] == "completed"
    assert data["final_measures"]["end_rotation_deg"] > 200.0


def test_examples_lists_name_and_description(capsys, tmp_path, monkeypatch):
    from hydrofold.commands import examples as command

    path = write(tmp_path, RUN, "bilayer.toml")
    monkeypatch.setattr(command, "examples", lambda: {"bilayer": path})
    assert main(["examples"]) == 0
    assert capsys.readouterr().out.strip() == "bilayer  20 x 2 bilayer cooled by one kelvin"


def test_examples_copy_writes_editable_run_files(capsys, tmp_path):
    from hydrofold.run import examples

    assert main(["examples", "--copy", str(tmp_path / "mine"), "heart", "box"]) == 0
    copied = sorted(p.name for p in (tmp_path / "mine").iterdir())
    assert copied == ["box.toml", "heart.toml"]
    assert (tmp_path / "mine" / "heart.toml").read_bytes() == examples()["heart"].read_bytes()
    capsys.readouterr()
    # never overwrites; an unknown name is a one-line error naming it
    assert main(["examples", "--copy", str(tmp_path / "mine"), "heart"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["examples", "--copy", str(tmp_path / "other"), "hart"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'heart'" in err and not (tmp_path / "other").exists()
    assert main(["examples", "--copy", str(tmp_path / "all")]) == 0
    assert len(list((tmp_path / "all").glob("*.toml"))) == len(examples())


def test_a_folder_named_like_an_example_does_not_shadow_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "heart").mkdir()  # e.g. the output folder of an earlier `--out heart`
    from hydrofold.run import examples, resolve_run_file

    assert resolve_run_file("heart") == examples()["heart"]


def test_info(capsys):
    assert main(["info", "--json", "--devices"]) == 0
    facts = json.loads(capsys.readouterr().out)
    assert facts["jax_backend"] in ("cpu", "gpu", "cuda", "tpu") and facts["jax_x64"]
    assert facts["linear_solver_auto"] in ("pardiso", "superlu")
    assert isinstance(facts["pyvista"], bool) and facts["numba"]


def test_info_without_devices_asks_no_one(capsys):
    """Plain ``info`` answers from the packages' metadata: no JAX backend in it."""
    assert main(["info", "--json"]) == 0
    facts = json.loads(capsys.readouterr().out)
    assert facts["jax_backend"] is None and facts["jax"] and facts["numba"]
    assert main(["info"]) == 0
    assert "hydrofold info --devices" in capsys.readouterr().out


def test_continuation_resumed_from_its_state_takes_the_same_steps():
    """The state continuation yields is all it needs to go on: resumed from the state after
    any step, it takes exactly the steps (values, iterations, cuts) the whole path took,
    on a synthetic solve that fails big steps and converges small ones easily."""
    from hydrofold.errors import ConvergenceError
    from hydrofold.solvers import ContinuationOptions, NewtonResult, continuation

    opts = ContinuationOptions(initial_step=1.0, max_step=3.0, grow=1.5, cut=0.5,
                               easy_iterations=3)
    failures = []

    def solve(value, last, guess):
        if abs(value - last.value) > 2.0:
            failures.append(value)
            raise ConvergenceError("too big")
        return NewtonResult(guess + 1.0, True, 2 if abs(value - last.value) < 1.2 else 5,
                            0.0, 0.0, [1.0])

    start = ContinuationState.start(np.zeros(1), 0.0, 20.0, [5.0, 12.0], opts)
    whole = list(continuation(solve, start, 0.0, 20.0, opts))
    assert whole[-1].state.value == 20.0 and len(failures) > 1 and len(whole) > 8
    for k in (1, 3, len(whole) // 2):
        state = whole[k].state
        saved = ContinuationState.from_arrays(state.to_arrays())  # what a checkpoint keeps
        rest = list(continuation(solve, saved, 0.0, 20.0, opts))
        assert [(d.record.value, d.record.iterations, d.record.cuts) for d in rest] == \
            [(d.record.value, d.record.iterations, d.record.cuts) for d in whole[k + 1:]]
        assert rest[-1].state.cuts == whole[-1].state.cuts
        np.testing.assert_array_equal(rest[-1].state.x, whole[-1].state.x)


def test_a_failing_picture_does_not_stop_the_run(tmp_path, monkeypatch, reference):
    from hydrofold.run import pictures

    def broken(*args, **kwargs):
        raise RuntimeError("no renderer")

    monkeypatch.setattr(pictures, "draw_frame", broken)
    out = tmp_path / "out"
    text = RUN.replace("stop = 299.0", "stop = 299.5").replace("outputs = [299.5]", "")
    assert main(["run", str(write(tmp_path, text)), "--out", str(out), "--quiet"]) == 0
    data = summary(out)
    assert data["status"] == "completed" and data["frames"] == []
    assert len(data["warnings"]) == 2 and "no renderer" in data["warnings"][0]
    assert series(out)[0] == [0.0, 0.5] and not (out / "folding.gif").exists()


def test_out_folder_that_cannot_be_created_is_a_one_line_error(capsys, tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    code = main(["run", str(write(tmp_path)), "--out", str(blocker / "sub"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "--out" in err


def test_surfaces_passing_through_each_other_are_reported(capsys, tmp_path, monkeypatch,
                                                          reference):
    from hydrofold.run import summary as run_summary

    monkeypatch.setattr(run_summary, "measure",
                        lambda structure, u: {"structure": "x", "intersecting": True,
                                              "min_surface_distance": 0.0})
    out = tmp_path / "out"
    code = main(["run", str(write(tmp_path)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 0
    warnings = summary(out)["warnings"]
    assert any("pass through each other" in w and "contact" in w for w in warnings)
    assert "warning: surfaces pass through each other" in err


def test_intersection_with_contact_on_fails_the_run_check(capsys, tmp_path, monkeypatch,
                                                          reference):
    """With contact on, surfaces through each other mean the barrier failed: the results
    are written, the summary lists the failed check and the command exits 3 (not 0)."""
    from hydrofold.run import summary as run_summary

    monkeypatch.setattr(run_summary, "measure",
                        lambda structure, u: {"structure": "x", "intersecting": True,
                                              "min_surface_distance": 0.0})
    out = tmp_path / "out"
    text = RUN + "\n[contact]\nenabled = true\n"
    code = main(["run", str(write(tmp_path, text)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 3
    data = summary(out)
    assert data["status"] == "completed" and (out / "result.xdmf").is_file()
    failed = data["checks_failed"]
    assert [c["check"] for c in failed] == ["intersection"] * len(failed) and len(failed) == 3
    assert failed[0]["where"] == "T = 300 K"
    assert "self-checks failed (intersection" in data["message"]
    assert "error:" in err and "checks_failed" in err and "Traceback" not in err


def test_a_stability_not_computed_fails_the_run_check(capsys, tmp_path, monkeypatch,
                                                      reference):
    """Stability asked for at every output and the eigen solver gives no answer: exit 3 and
    the outputs named in checks_failed; without the fault the same run exits 0 with none."""
    from hydrofold.solvers import driver

    def no_answer(self, *args, **kwargs):
        raise RuntimeError("ARPACK error -9999: could not build an Arnoldi factorization")

    out = tmp_path / "ok"
    text = RUN.replace("initial_step = 0.25", "initial_step = 0.25\nstability = true")
    assert main(["run", str(write(tmp_path, text)), "--out", str(out), "--quiet"]) == 0
    assert summary(out)["checks_failed"] == []
    monkeypatch.setattr(driver.EquilibriumSolver, "stability", no_answer)
    out = tmp_path / "out"
    code = main(["run", str(write(tmp_path, text)), "--out", str(out), "--quiet"])
    capsys.readouterr()
    data = summary(out)
    assert code == 3 and data["status"] == "completed"
    assert {c["check"] for c in data["checks_failed"]} == {"stability"}
    outputs = [s["value"] for s in data["steps"] if s["output"]]
    assert [c["where"] for c in data["checks_failed"]] == [f"T = {v:g} K" for v in outputs]
