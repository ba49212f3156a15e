"""``hydrofold sweep``: the [sweep] table (one-line errors), cases on a local Dask cluster of
two worker processes equal to the same runs computed alone (bit for bit), a failed case
recorded while the others complete, a re-run that skips finished cases, the table and the
map; the bundled ``sweep-hinge`` example at full size in the slow suite.

The sweep runs the one-hinge builder (coarse: its smoke mesh) cooled 300 -> 298 K at five
hinge depths: 0.4, 0.5, 0.6, 0.75 and 1.5 (deeper than the beam: the builder refuses it, so that
case fails in its worker).
"""

import csv
import json
import logging
import math
import os
import textwrap
import tomllib

import numba
import numpy as np
import pytest

from hydrofold._threads import THREAD_VARIABLES, set_threads, threads_per_worker
from hydrofold.cli import main
from hydrofold.errors import ConfigError
from hydrofold.run import RunFileError, run
from hydrofold.run import sweep as module
from hydrofold.run.sweep import sweep
from hydrofold.run.sweep_spec import flatten_measures, make_cases, parse_sweep
from hydrofold.viz.sweep_map import plot_sweep_map

pytest.importorskip("distributed")

RUN = """\
# one hinge at five depths
[structure]
builder = "hinge"
thickness = 1.0
cells_per_unit = 1
cells_through = 2

[schedule]
start = 300.0
stop = 298.0
outputs = []

[output]
frames = false
gif = false

[sweep]
measures = ["fold_angle_deg"]
map = "fold_angle_deg"

[sweep.parameters]
structure.hinge_depth = DEPTHS
"""


def write(tmp_path, depths="[0.4, 0.5, 0.6, 0.75, 1.5]", text=RUN, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text).replace("DEPTHS", depths))
    return path


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    path = write(tmp)
    seen = []
    result = sweep(path, tmp / "out", workers=2,
                   on_case=lambda row, done, total: seen.append((row.name, done, total)))
    return tmp, path, result, seen


def test_cases_run_and_failures_are_recorded(swept):
    tmp, path, result, seen = swept
    assert [c.status for c in result.cases] == ["completed"] * 4 + ["failed"]
    failed = result.cases[4]
    # the error names the key the sweep set, not the hinge list the builder made of it
    assert "structure.hinge_depth: 1.5" in failed.message, failed.message
    angles = [c.measures["fold_angle_deg"] for c in result.cases[:4]]
    assert min(angles) > 0.5  # the hinges fold (up, on cooling)
    assert len(set(angles)) == 4  # each case is its own run
    assert sorted(done for _, done, _ in seen) == list(range(1, 6))
    assert {total for _, _, total in seen} == {5}
    assert result.n_failed == 1


def test_cases_equal_runs_alone_bit_for_bit(swept, monkeypatch):
    """A worker has cores // workers threads: the same run alone with that many threads
    ([solver] threads) gives the same numbers to the last bit."""
    tmp, path, result, _ = swept
    for name in THREAD_VARIABLES:  # set_threads changes the process: restored after the test
        if name in os.environ:
            monkeypatch.setenv(name, os.environ[name])
        else:
            monkeypatch.delenv(name, raising=False)
    before = numba.get_num_threads()
    try:
        _cases_equal_runs_alone(tmp, path, result, threads_per_worker(2))
    finally:
        set_threads(before)


def _cases_equal_runs_alone(tmp, path, result, threads):
    for case in make_cases(parse_sweep(tomllib.loads(path.read_text())["sweep"]))[:4]:
        alone = run(path, tmp / f"alone-{case.index}",
                    overrides={**case.overrides, "solver.threads": threads})
        assert alone.status == "completed"
        folder = tmp / "out" / "cases" / case.name
        in_sweep = json.loads((folder / "summary.json").read_text())
        assert in_sweep["final_measures"] == alone.data["final_measures"]
        keys = ("value", "newton_iterations", "energy", "residual_norm")
        assert [[s[k] for k in keys] for s in in_sweep["steps"]] == \
            [[s[k] for k in keys] for s in alone.data["steps"]]
        with np.load(folder / "checkpoint.npz") as a, \
                np.load(tmp / f"alone-{case.index}" / "checkpoint.npz") as b:
            assert np.array_equal(a["x"], b["x"]) and a["x"].size > 0
        row = result.cases[case.index]
        assert row.measures == flatten_measures(alone.data["final_measures"],
                                                ("fold_angle_deg",))


def test_table_and_map(swept):
    tmp, _, result, _ = swept
    with open(tmp / "out" / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["case"] for r in rows] == [c.name for c in result.cases]
    assert list(rows[0])[:3] == ["case", "structure.hinge_depth", "status"]
    assert float(rows[0]["fold_angle_deg"]) == result.cases[0].measures["fold_angle_deg"]
    assert rows[4]["status"] == "failed" and rows[4]["fold_angle_deg"] == ""
    assert float(rows[0]["wall_time_s"]) > 0
    assert (tmp / "out" / "map.png").stat().st_size > 10_000
    record = json.loads((tmp / "out" / "sweep.json").read_text())
    assert record["n_cases"] == 5 and record["n_failed"] == 1
    pa = pytest.importorskip("pyarrow.parquet")
    table = pa.read_table(tmp / "out" / "sweep.parquet").to_pydict()
    assert table["fold_angle_deg"][:4] == [c.measures["fold_angle_deg"]
                                           for c in result.cases[:4]]


def test_rerun_skips_finished_cases(swept):
    tmp, _, result, _ = swept
    # the same cases without the failing depth: every case is finished, none runs again
    path = write(tmp, depths="[0.4, 0.5, 0.6, 0.75]", name="again.toml")
    before = {c.name: (tmp / "out" / "cases" / c.name / "summary.json").stat().st_mtime_ns
              for c in result.cases[:4]}
    again = sweep(path, tmp / "out", workers=2)
    assert [c.skipped for c in again.cases] == [True] * 4
    assert [c.measures for c in again.cases] == [c.measures for c in result.cases[:4]]
    assert {c.name: (tmp / "out" / "cases" / c.name / "summary.json").stat().st_mtime_ns
            for c in again.cases} == before


@pytest.mark.parametrize("sweep_text, field, fragment", [
    ("[sweep]\nmethod = \"grd\"\n[sweep.parameters]\n\"structure.hinge_width\" = [1.0]",
     "sweep.method", "'grid', 'latin_hypercube'"),
    ("[sweep]\nmesures = []\n[sweep.parameters]\n\"structure.hinge_width\" = [1.0]",
     "sweep.mesures", "did you mean 'measures'"),
    ("[sweep]\n", "sweep.parameters", "required"),
    ("[sweep.parameters]\n\"structure.hinge_width\" = { start = 1.0, stop = 2.0 }",
     "sweep.parameters.structure.hinge_width", "exactly one of num"),
    ("[sweep.parameters]\n\"structure.hinge_width\" = { start = 1.0, stop = 2.0, nun = 3 }",
     "sweep.parameters.structure.hinge_width.nun", "did you mean 'num'"),
    ("[sweep.parameters]\n\"structure.hinge_width\" = [1.0, \"2 mm\"]",
     "sweep.parameters.structure.hinge_width[1]", "same kind"),
    ("[sweep]\nmethod = \"latin_hypercube\"\n[sweep.parameters]\n"
     "\"structure.hinge_width\" = { start = 1.0, stop = 2.0 }", "sweep.samples",
     "integers >= 1"),
    ("[sweep]\nmeasures = [\"fold_angle\"]\n[sweep.parameters]\n"
     "\"structure.hinge_width\" = [1.0]", "sweep.measures[0]", "fold_angle_deg"),
    ("[sweep]\nmap_axes = [\"schedule.stop\"]\n[sweep.parameters]\n"
     "\"structure.hinge_width\" = [1.0]", "sweep.map_axes[0]", "is not swept"),
], ids=["method", "unknown-key", "no-parameters", "num-or-step", "range-key", "mixed",
        "samples", "measure", "map-axes"])
def test_bad_sweep_table_is_one_line(capsys, tmp_path, sweep_text, field, fragment):
    text = RUN.split("[sweep]")[0] + sweep_text + "\n"
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert f"{path}: {field}:" in err and fragment in err, err
    assert not (tmp_path / "out").exists()


def test_unknown_swept_key_stops_the_sweep(tmp_path):
    path = write(tmp_path, depths="[0.5]")
    path.write_text(path.read_text().replace("structure.hinge_depth", "structure.hinge_dpth"))
    with pytest.raises(RunFileError, match=r"structure.hinge_dpth: unknown parameter .*"
                       r"did you mean 'hinge_depth'.*from sweep.parameters"):
        sweep(path, tmp_path / "out", workers=1)


def test_every_case_refused_is_an_error(tmp_path):
    # bare temperatures of 25 and 20 (K): each case is refused before anything runs
    path = write(tmp_path, depths="[0.5]")
    path.write_text(path.read_text().replace("structure.hinge_depth = [0.5]",
                                             '"schedule.stop" = [25, 20]'))
    with pytest.raises(ConfigError, match=r'schedule.stop: 25 is not a temperature of liquid '
                       r'water in K; did you mean "25 degC" \(298.15 K\)\?'):
        sweep(path, tmp_path / "out", workers=1)
    assert not (tmp_path / "out").exists()


def test_ranges_and_latin_hypercube():
    spec = parse_sweep({"parameters": {
        "structure.hinge_width": {"start": 1.0, "stop": 2.0, "step": 0.25},
        "schedule.stop": {"start": "10 degC", "stop": "25 degC", "num": 4},
        "structure.cells_through": [2, 3]}})
    assert spec.parameters[0].values == (1.0, 1.25, 1.5, 1.75, 2.0)
    assert spec.parameters[1].values == (10.0, 15.0, 20.0, 25.0)
    assert spec.parameters[1].column == "schedule.stop [degC]"
    cases = make_cases(spec)
    assert len(cases) == 5 * 4 * 2
    assert cases[1].overrides == {"structure.hinge_width": 1.0, "schedule.stop": "10 degC",
                                  "structure.cells_through": 3}
    assert cases[1].name == "001-hinge_width=1-stop=10degC-cells_through=3"
    assert len(make_cases(spec, smoke=True)) == 2 * 2 * 2
    lhs = parse_sweep({"method": "latin_hypercube", "samples": 8, "seed": 3, "parameters": {
        "structure.hinge_width": {"start": 1.0, "stop": 3.0}, "structure.cells_through": [2, 4]}})
    drawn = make_cases(lhs)
    widths = sorted(c.overrides["structure.hinge_width"] for c in drawn)
    # a Latin hypercube puts one sample in each of the 8 equal bins of [1, 3]
    assert [math.floor((w - 1.0) / 0.25) for w in widths] == list(range(8))
    assert {c.overrides["structure.cells_through"] for c in drawn} == {2, 4}
    assert [c.overrides for c in make_cases(lhs)] == [c.overrides for c in drawn]  # seeded


@pytest.mark.parametrize("scattered", [False, True], ids=["grid", "samples"])
def test_map_of_two_parameters(tmp_path, scattered):
    rng = np.random.default_rng(0)
    if scattered:
        x, y = rng.uniform(1, 4, 20), rng.uniform(10, 25, 20)
    else:
        x, y = (v.ravel() for v in np.meshgrid([1.0, 2.0, 3.0, 4.0], [10.0, 15.0, 20.0]))
    values = 30.0 * x * (1.0 - (y - 10.0) / 20.0)
    values[3] = np.nan  # a failed case
    path = plot_sweep_map(tmp_path / "map.png", x, values, "width", "angle [deg]", y,
                          "stop [degC]", "chart")
    assert path.stat().st_size > 20_000


@pytest.mark.slow
def test_bundled_sweep_hinge_full_size(tmp_path, capsys):
    """The design chart of the bundled example: 7 widths x 4 temperatures."""
    assert main(["sweep", "sweep-hinge", "--out", str(tmp_path / "chart")]) == 0
    with open(tmp_path / "chart" / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 28 and {r["status"] for r in rows} == {"completed"}
    angle = {(float(r["structure.hinge_width"]), float(r["schedule.stop [degC]"])):
             float(r["fold_angle_deg"]) for r in rows}
    # the hinge of the hinged square (2.9 wide, 90 deg at 284 K) lies between 2.5 and 3.0
    assert angle[(2.5, 10.0)] < 90.0 < angle[(3.0, 10.0)]
    for T in (10.0, 15.0, 20.0, 25.0):  # wider folds further, at every temperature
        widths = sorted(w for w, t in angle if t == T)
        assert all(angle[(a, T)] < angle[(b, T)] for a, b in zip(widths, widths[1:]))
    assert (tmp_path / "chart" / "map.png").stat().st_size > 30_000


def test_bundled_sweep_hinge_is_a_chart_of_width_and_temperature():
    from hydrofold.run import examples, load_config

    cfg = load_config(examples()["sweep-hinge"])
    spec = parse_sweep(cfg.sweep, cfg.source)
    assert [p.column for p in spec.parameters] == ["structure.hinge_width",
                                                   "schedule.stop [degC]"]
    assert spec.parameters[0].values == (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
    assert spec.parameters[1].values == (10.0, 15.0, 20.0, 25.0)
    assert len(make_cases(spec)) == 28 and len(make_cases(spec, smoke=True)) == 4
    assert spec.map_measure == "fold_angle_deg"


def test_ctrl_c_in_a_sweep_exits_130_and_a_rerun_goes_on(tmp_path, capsys, monkeypatch):
    """Ctrl-C after the first case (the cases run here, in this process, in place of Dask):
    exit 130, the table holds the finished case and the others as "interrupted"; the same
    command again skips the finished case and runs the rest."""
    path = write(tmp_path, depths="[0.5, 0.75]")
    ran = []

    def here(pending, data, source, base_dir, out, smoke, spec, rows, total, on_case,
             scheduler, workers, dashboard=None, stop_after=None):
        for case, overrides in pending:
            if ran and stop_after is not None and len(ran) >= stop_after:
                raise KeyboardInterrupt
            outcome = module.run_case(data, source, base_dir, overrides,
                                      str(out / module.CASES / case.name), smoke)
            ran.append(case.name)
            rows[case.index] = module.CaseResult(
                case.index, case.name, case.inputs, outcome["status"], outcome["message"],
                flatten_measures(outcome["final_measures"], spec.measures),
                outcome["wall_time_s"])

    monkeypatch.setattr(module, "_run_pending", lambda *a: here(*a, stop_after=1))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 130
    assert "interrupted after 1 of 2 cases" in capsys.readouterr().err
    with open(out / "sweep.csv") as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["completed", "interrupted"]
    monkeypatch.setattr(module, "_run_pending", here)
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 0
    assert len(ran) == 2  # the first case was not run again
    with open(out / "sweep.csv") as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["completed", "completed"]


def test_the_teardown_keeps_the_nannys_kill_warning_off_the_console(caplog):
    """A worker slow to exit at the end of a sweep is killed by its nanny with a warning; the
    results are all in, so the warning is not the sweep's last console line, while an error
    still is, and the logger's level is restored."""
    nanny = logging.getLogger("distributed.nanny")

    class Cluster:
        def close(self):
            nanny.warning("Worker process still alive after 4.0 seconds, killing")
            nanny.error("a real failure")

    class Client:
        closed = False

        def close(self):
            Client.closed = True

    before = nanny.level
    with caplog.at_level(logging.INFO):
        nanny.setLevel(before)  # caplog set the root's level only
        module._close(Client(), Cluster())
    messages = [r.getMessage() for r in caplog.records if r.name == "distributed.nanny"]
    assert Client.closed
    assert messages == ["a real failure"]
    assert nanny.level == before
