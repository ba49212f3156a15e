"""Time schedules through run files: the schema and its one-line errors, a kinetic run's files
(summary steps with the time, XDMF with mu and the solvent concentration, frames labelled with
time and temperature, measures.png, the equilibrium reference), Ctrl-C + ``--resume`` ending
like an uninterrupted run, and the two bundled kinetic examples at smoke size (full size in
the slow suite).
"""

import json
import textwrap
import tomllib

import meshio
import numpy as np
import pytest

from hydrofold.analysis.shapes import measure
from hydrofold.cli import main
from hydrofold.run import RunFileError, build_structure, config_from_dict, examples, progress
from hydrofold.run import run as run_file
from hydrofold.run import schedule
from hydrofold.run.kinetics_file import solvent_boundary
from hydrofold.solvers import ContinuationState, TimeSchedule, simulate_kinetics
from hydrofold.structures import BUILDERS
from hydrofold.viz import Scene

RUN = """\
# a short clamped bilayer cooled by a ramp, in time
[structure]
builder = "layered_beam"
length = 4.0
cells_along = 8
clamp = "left"

[materials.gel]
type = "gel"
diffusivity = 2.0

[schedule]
parameter = "time"
stop = 1.0
outputs = [0.25, 0.5]
ramp_rate = 4.0
ramp_temperatures = [300.0, 298.0]
initial_step = 0.01
grow = 1.5

[kinetics]
equilibrium_reference = true

[output]
field = "mu"

[solver]
linear_solver = "superlu"
"""


def write(tmp_path, text=RUN, name="run.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def summary(out):
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("kinetic")
    path = write(tmp)
    assert main(["run", str(path), "--out", str(tmp / "out"), "--quiet"]) == 0
    return tmp / "out", path


# ------------------------------------------------------------------ the schema
def test_time_schedule_from_a_run_file():
    cfg = config_from_dict({"structure": {"builder": "layered_beam", "length": 4.0},
                            "schedule": {"parameter": "time", "stop": 2.0, "outputs": [1.0],
                                         "temperature_history": [[0.0, 300.0], [1.0, 290.0]],
                                         "bath_mu_history": [[0.0, 0.0], [0.5, 0.01]],
                                         "grow": 1.2},
                            "kinetics": {"immersed": ["bottom"], "sealed": ["left"]}})
    sched = schedule(cfg, build_structure(cfg, smoke=True))
    assert isinstance(sched, TimeSchedule)
    assert sched.temperature(0.5) == pytest.approx(295.0) and sched.temperature(3.0) == 290.0
    assert sched.bath(0.25) == pytest.approx(0.005) and sched.outputs == (1.0,)
    assert sched.steps.grow == 1.2 and sched.steps.initial_step == pytest.approx(2e-4)
    boundary = solvent_boundary(cfg)
    assert boundary.immersed == ("bottom",) and boundary.sealed == ("left",)
    ramp = schedule(config_from_dict({"structure": {"builder": "layered_beam"}, "schedule": {
        "parameter": "time", "stop": 10.0, "ramp_rate": 2.0,
        "ramp_temperatures": [300.0, 290.0]}}))
    assert ramp.temperature(2.5) == pytest.approx(295.0) and ramp.temperature(9.0) == 290.0


BASE = {"structure": {"builder": "layered_beam", "length": 4.0}}


@pytest.mark.parametrize("schedule_keys, kinetics, field, words", [
    ({"parameter": "time"}, None, "schedule.stop", "required for a time schedule"),
    ({"parameter": "time", "stop": 1.0, "ramp_rate": 2.0}, None, "schedule.ramp_temperatures",
     "required with ramp_rate"),
    ({"parameter": "time", "stop": 1.0, "ramp_temperatures": [300.0, 290.0]}, None,
     "schedule.ramp_rate", "required with ramp_temperatures"),
    ({"parameter": "time", "stop": 1.0, "ramp_rate": 2.0, "ramp_temperatures": [300, 290],
      "temperature_history": [[0, 300]]}, None, "schedule.ramp_rate", "give one of"),
    ({"parameter": "time", "stop": 1.0, "temperature_history": [[1.0, 300], [0.5, 290]]}, None,
     "schedule.temperature_history[1]", "before the previous one"),
    ({"parameter": "time", "stop": 1.0, "outputs": [2.0]}, None, "schedule.outputs[0]",
     "outside the schedule"),
    ({"parameter": "time", "stop": 1.0, "temperature_history": [[0, 300], [1, -5]]}, None,
     "schedule.temperature_history", "is not a temperature of liquid water"),
    ({"stop": 290.0, "ramp_rate": 2.0}, None, "schedule.ramp_rate",
     "only for a time schedule"),
    ({"stop": 290.0}, {"immersed": ["bottom"]}, "kinetics", "only for a time schedule"),
])
def test_bad_time_schedules_are_one_line_errors(schedule_keys, kinetics, field, words):
    data = dict(BASE, schedule=schedule_keys)
    if kinetics is not None:
        data["kinetics"] = kinetics
    with pytest.raises(RunFileError) as err:
        cfg = config_from_dict(data)
        schedule(cfg, build_structure(cfg, smoke=True))
    assert err.value.field == field and words in err.value.message
    assert "\n" not in str(err.value)


def test_bad_boundary_region_and_diffusivity_are_one_line_errors(capsys, tmp_path):
    path = write(tmp_path, RUN.replace("equilibrium_reference = true", 'immersed = ["botom"]'))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "kinetics.immersed" in err and "did you mean 'bottom'" in err and "\n" not in err
    bad = write(tmp_path, RUN.replace("diffusivity = 2.0", "diffusivity = 0.0"), "bad.toml")
    assert main(["run", str(bad), "--out", str(tmp_path / "out")]) == 2
    assert "materials.gel.diffusivity" in capsys.readouterr().err


# ------------------------------------------------------------------ a kinetic run's files
def test_kinetic_run_writes_time_mu_and_concentration(reference):
    out, _ = reference
    data = summary(out)
    assert data["status"] == "completed" and data["schedule"]["parameter"] == "time"
    steps = data["steps"]
    assert [s["time"] for s in steps][0] == 0.0 and steps[-1]["time"] == 1.0
    assert all(b["time"] > a["time"] for a, b in zip(steps, steps[1:]))
    volumes = [s["gel_volume_ratio"] for s in steps]
    assert volumes[0] == pytest.approx(1.0) and np.all(np.diff(volumes) > 0)  # it swells
    assert [m["time"] for m in data["measures"]] == [0.0, 0.25, 0.5, 1.0]
    assert [m["temperature"] for m in data["measures"]] == [300.0, 299.0, 298.0, 298.0]
    frames = sorted(p.name for p in (out / "frames").glob("*.png"))
    assert frames[1] == "frame_001_t=0.25.png" and len(frames) == 4
    structure = build_structure(config_from_dict({"structure": {"builder": "layered_beam"}}))
    scene = Scene.from_json(structure.mesh, np.zeros(structure.mesh.n_cells, np.int64),
                            data["picture"]["scene"])
    assert scene.title(0.25) == "layered beam  t = 0.25, T = 299 K"  # frame titles
    assert scene.title(0.0) == "layered beam  t = 0, T = 300 K"
    assert (out / "measures.png").stat().st_size > 10_000 and data["files"]["measures"]
    # the equilibrium path at the output temperatures: the kinetics lags it while cooling
    eq = {m["temperature"]: m for m in data["equilibrium_measures"]}
    assert sorted(eq) == [298.0, 299.0, 300.0]
    at_half = data["measures"][2]
    assert at_half["end_rotation_deg"] < 0.9 * eq[298.0]["end_rotation_deg"]
    assert at_half["gel_volume_ratio"] < eq[298.0]["gel_volume_ratio"]
    # the series: mu and the solvent concentration per node, NaN off the gel
    with meshio.xdmf.TimeSeriesReader(str(out / "result.xdmf")) as reader:
        reader.read_points_cells()
        times, point, _ = zip(*(reader.read_data(k) for k in range(reader.num_steps)))
    assert list(times) == [0.0, 0.25, 0.5, 1.0]
    mu, conc = point[-1]["mu"], point[-1]["solvent_concentration"]
    structure = build_structure(config_from_dict({"structure": {
        "builder": "layered_beam", "length": 4.0, "cells_along": 8, "clamp": "left"}}))
    gel_nodes = np.unique(structure.mesh.cells[structure.mesh.cells_of("gel")])
    polymer_only = np.setdiff1d(np.arange(structure.mesh.n_nodes), gel_nodes)
    assert np.all(np.isnan(mu[polymer_only])) and np.all(np.isfinite(mu[gel_nodes]))
    bath = -0.0343
    assert np.nanmax(np.abs(point[0]["mu"] - bath)) < 1e-4  # uniform at the start
    assert np.nanmin(mu) < bath - 1e-4  # cooled: the interior's mu has dropped
    assert np.all(conc[gel_nodes] > 1 - 1.5 ** -3 - 1e-9)  # it took up solvent


def test_frames_and_plot_coloured_by_mu_and_the_solvent_content(reference, capsys):
    """``[output] field = "mu"`` colours the frames by each gel cell's mean mu (NaN, 'no
    value', on the polymer), written as cell data beside the nodal mu; ``hydrofold plot
    --field`` redraws by mu or the solvent content; a temperature run refuses them."""
    out, _ = reference
    data = summary(out)
    assert data["picture"]["field"] == "mu"
    low, high = data["picture"]["value_range"]
    bath = -0.0343
    assert low < bath - 1e-4 and high == pytest.approx(bath, abs=1e-4)  # cooled: mu drops
    with meshio.xdmf.TimeSeriesReader(str(out / "result.xdmf")) as reader:
        points, cells = reader.read_points_cells()
        _, point, cell = reader.read_data(reader.num_steps - 1)
    mu_cell = cell["mu"][0]
    structure = build_structure(config_from_dict({"structure": {
        "builder": "layered_beam", "length": 4.0, "cells_along": 8, "clamp": "left"}}))
    mesh = structure.mesh
    gel = mesh.cells_of("gel")
    polymer = np.setdiff1d(np.arange(mesh.n_cells), gel)
    assert np.all(np.isnan(mu_cell[polymer])) and np.all(np.isfinite(mu_cell[gel]))
    # each cell's mean of the (linear) corner field lies within its nodal values
    nodal = point["mu"][mesh.cells[gel]]
    assert np.all(mu_cell[gel] >= nodal.min(axis=1) - 1e-12)
    assert np.all(mu_cell[gel] <= nodal.max(axis=1) + 1e-12)
    content = cell["solvent_concentration"][0]
    assert np.all(content[gel] > 1 - 1.5 ** -3) and np.all(np.isnan(content[polymer]))
    for field in ("mu", "solvent_concentration"):
        target = out / f"plot_{field}.png"
        assert main(["plot", str(out), "--field", field, "--out", str(target)]) == 0
        assert target.stat().st_size > 10_000
    bad = config_from_dict({"structure": {"builder": "layered_beam"},
                            "output": {"field": "mu"}})
    with pytest.raises(RunFileError, match="output.field: 'mu' is a field of swelling "
                                           "kinetics, only for a time schedule"):
        schedule(bad, build_structure(bad))


def interrupt_at(monkeypatch, index):
    original = progress.ProgressReporter.on_step

    def on_step(self, state):
        original(self, state)
        if state.record.index == index:
            raise KeyboardInterrupt

    monkeypatch.setattr(progress.ProgressReporter, "on_step", on_step)


def test_interrupted_kinetic_run_resumes_to_the_same_end(capsys, tmp_path, monkeypatch,
                                                        reference):
    ref_out, _ = reference
    path, out = write(tmp_path), tmp_path / "out"
    with monkeypatch.context() as m:
        interrupt_at(m, 3)  # not an output: the predictor's two states matter
        assert main(["run", str(path), "--out", str(out), "--quiet"]) == 130
    assert "interrupted after step 3 (t = " in capsys.readouterr().err
    assert main(["run", str(path), "--out", str(out), "--quiet", "--resume"]) == 0
    data, ref = summary(out), summary(ref_out)
    assert data["status"] == "completed" and data["resumed"] == 1
    assert [s["time"] for s in data["steps"]] == [s["time"] for s in ref["steps"]]
    assert [s["newton_iterations"] for s in data["steps"]] == \
        [s["newton_iterations"] for s in ref["steps"]]
    with np.load(out / "checkpoint.npz") as a, np.load(ref_out / "checkpoint.npz") as b:
        np.testing.assert_allclose(ContinuationState.from_arrays(a).x,
                                   ContinuationState.from_arrays(b).x, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ the bundled examples
def test_heart_kinetics_smoke_lags_the_equilibrium_path(tmp_path):
    """The heart cooled at 2 K per unit time (ramp 8 units, comparable to h^2/D* ~ 6): its
    ends roll up behind the equilibrium path and catch up after the ramp."""
    result = run_file(examples()["heart-kinetics"], tmp_path / "hk", smoke=True)
    assert result.status == "completed"
    data = result.data
    eq = {m["temperature"]: m for m in data["equilibrium_measures"]}
    by_time = {m["time"]: m for m in data["measures"]}
    during = by_time[4.0]  # T = 292 K, halfway down the ramp
    lag = eq[during["temperature"]]["end_rotation_deg"] - during["end_rotation_deg"]
    assert during["temperature"] == 292.0 and lag > 10.0
    end_of_ramp = by_time[8.0]
    assert end_of_ramp["end_rotation_deg"] < eq[284.0]["end_rotation_deg"] - 10.0
    final = by_time[40.0]
    # regression: 272.8 deg at smoke size, the equilibrium heart's (test_examples.py)
    assert final["end_rotation_deg"] == pytest.approx(eq[284.0]["end_rotation_deg"], abs=0.1)
    assert final["end_rotation_deg"] == pytest.approx(272.8, abs=2.0)
    rotations = [m["end_rotation_deg"] for m in data["measures"]]
    assert np.all(np.diff(rotations) > -1e-6) and not final["intersecting"]
    assert (tmp_path / "hk" / "measures.png").is_file()


def t_fraction(times, angles, fraction):
    """The first time a hinge has reached ``fraction`` of its final angle (interpolated)."""
    f = np.asarray(angles) / angles[-1]
    k = int(np.flatnonzero(f >= fraction)[0])
    return times[k - 1] + (fraction - f[k - 1]) * (times[k] - times[k - 1]) / (f[k] - f[k - 1])


def test_sequential_folding_smoke_folds_the_thin_hinges_first():
    built = BUILDERS["sequential_folding"](smoke=True)
    result = simulate_kinetics(built.model, built.schedule, linear_solver="superlu")
    times = [st.time for st in result.outputs]
    angles = np.array([measure(built, st.displacement, False)["hinge_angles_deg"]
                       for st in result.outputs])
    thin_1, thick, thin_2 = (t_fraction(times, angles[:, k], 0.8) for k in range(3))
    assert thin_1 == pytest.approx(thin_2, rel=0.05)  # the two thin hinges alike
    assert thick > 2.5 * thin_1  # the thick one takes about four times as long
    final = measure(built, result.outputs[-1].displacement)
    # regression (smoke): 89.7, 90.7, 89.9 deg, the equilibrium's; the end on the clamp
    np.testing.assert_allclose(final["hinge_angles_deg"], 90.0, atol=1.5)
    assert final["end_gap_relative"] < 0.02 and not final["intersecting"]


def test_times_diffusivities_and_rates_in_physical_units(tmp_path):
    """With ``[units] length`` and ``time`` set, times, the diffusivity and the ramp rate may
    be quantities: a 1 mm layer, tau = 1 min, D = 1e-9 m^2/s is D tau / L^2 = 0.06 in the
    model; 2 K/min is 2 K per tau; "30 s" is 0.5 tau. The same run written in bare model
    numbers validates to the same values."""
    text = RUN.replace('diffusivity = 2.0', 'diffusivity = "1e-9 m^2/s"').replace(
        "stop = 1.0\noutputs = [0.25, 0.5]\nramp_rate = 4.0",
        'stop = "1 min"\noutputs = ["15 s", "30 s"]\nramp_rate = "2 K/min"').replace(
        "initial_step = 0.01", 'initial_step = "0.6 s"') + \
        '\n[units]\nlength = "1 mm"\ntime = "1 min"\n'
    cfg = config_from_dict(tomllib.loads(text), source="u.toml")
    assert cfg.materials["gel"].diffusivity == pytest.approx(1e-9 * 60.0 / 1e-6)
    sched = cfg.schedule
    assert (sched.stop, sched.outputs, sched.ramp_rate) == (pytest.approx(1.0),
                                                            [0.25, 0.5], pytest.approx(2.0))
    assert sched.initial_step == pytest.approx(0.01)
    history = config_from_dict(tomllib.loads(
        text.replace('ramp_rate = "2 K/min"\nramp_temperatures = [300.0, 298.0]',
                     'temperature_history = [["0 s", "27 degC"], ["1 min", 296.0]]')),
        source="u.toml").schedule.temperature_history
    assert history == [[0.0, pytest.approx(300.15)], [pytest.approx(1.0), 296.0]]
    # a time with a unit needs the model's time unit; a bare temperature in a history is
    # checked like any other
    with pytest.raises(RunFileError) as info:
        config_from_dict(tomllib.loads(text.replace('time = "1 min"\n', "")),
                         source="u.toml")
    assert "[units]" in str(info.value) and "time" in str(info.value)
    with pytest.raises(RunFileError) as info:
        config_from_dict(tomllib.loads(
            text.replace('ramp_rate = "2 K/min"\nramp_temperatures = [300.0, 298.0]',
                         "temperature_history = [[0.0, 27.0], [1.0, 296.0]]")),
            source="u.toml")
    assert 'did you mean "27 degC"' in str(info.value)
    assert info.value.field == "schedule.temperature_history"
