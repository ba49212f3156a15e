"""Calibration to a lab's gel (docs/calibrate.md): synthetic measurements made with known
parameters and noise are recovered within the intervals the fits report; one chi law fitted to
the other's curve leaves the misfit documented in docs/calibrate.md; the fitted D reproduces
the transient it came from; a shape fit recovers the heart's two moduli from its own noisy
outline; ``hydrofold calibrate`` writes its folder and refuses bad input on one line."""

import json

import numpy as np
import pytest

from hydrofold.analysis.fit_statistics import CONDITION_LIMIT, fit_statistics
from hydrofold.analysis.objectives import line_nodes
from hydrofold.analysis.swelling_fit import SwellingData, SwellingModel, fit_free_swelling
from hydrofold.analysis.transient_fit import TransientData, fit_diffusivity
from hydrofold.assembly.mixed import SolventBoundary
from hydrofold.cli import main
from hydrofold.materials import swelling_equilibria
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.mesh import grid
from hydrofold.model import Clamp, Model
from hydrofold.run import build_structure, examples, load_config, schedule
from hydrofold.run.calibrate_data import read_swelling, read_transient
from hydrofold.run.calibrate_shape import fit_shape, shape_problem
from hydrofold.run.config import config_from_dict
from hydrofold.run.design.build import run_data
from hydrofold.run.gel_file import gel_from_run_file
from hydrofold.solvers import ContinuationOptions, History, NewtonOptions, TimeSchedule
from hydrofold.solvers import simulate, simulate_kinetics


def curve(gel, T, protocol="heating"):
    """The gel's free-swelling stretch from dry on the protocol's branch (the fit's model)."""
    model = SwellingModel(gel, ["nv"])
    return model.stretches(model.values(), SwellingData(T, np.ones_like(T), "volume", "dry",
                                                        protocol))


def within_intervals(fit, true):
    stats = fit.statistics
    for name, value in true.items():
        lo, hi = stats.interval(name)
        assert lo <= value <= hi, (name, value, lo, hi)


# ------------------------------------------------------------------ free swelling
def test_synthetic_cai_suo_batch_is_recovered_within_its_intervals():
    """A batch (nv, lambda0, a0 moved from Cai & Suo's), a heating curve of volume ratios to
    dry every 1 K and a cooling curve of diameter ratios to the as-prepared state every 2 K,
    each with 2 % noise, fitted from Cai & Suo's own numbers: each within its interval, and nv
    determined (a swelling curve determines the network's stiffness least: with every 2 K, or
    nv = 0.02, its standard error is of the order of its value)."""
    true = {"nv": 0.05, "lambda0": 1.6, "a0": -12.85}
    gel = PNIPAMGel.pnipam(**true)
    rng = np.random.default_rng(2)
    T = np.arange(278.0, 318.01, 1.0)
    heating = SwellingData(T, curve(gel, T) ** 3 * (1 + 0.02 * rng.standard_normal(T.size)),
                           "volume", "dry", "heating", "heating")
    Tc = np.arange(316.0, 279.9, -2.0)
    cooling = SwellingData(Tc, curve(gel, Tc, "cooling") / 1.6
                           * (1 + 0.02 * rng.standard_normal(Tc.size)),
                           "diameter", "as-prepared", "cooling", "cooling")
    fit = fit_free_swelling([heating, cooling], PNIPAMGel.pnipam(), list(true))
    within_intervals(fit, true)
    stats = fit.statistics
    assert stats.warnings == ()
    assert 0.01 < stats.residual_std < 0.03  # the noise
    se = dict(zip(stats.names, stats.standard_errors))
    assert se["nv"] < 0.4 * true["nv"] and se["lambda0"] < 0.01 and se["a0"] < 0.01
    assert np.all(np.abs(stats.correlations) <= 1.0 + 1e-12)
    # the fitted state of the cooling curve is the collapsed branch where both exist
    assert fit.stretches[1][0] < 1.3


def test_synthetic_tanh_gel_is_recovered_within_its_intervals():
    """The smooth-step gel's curve with 2 % noise in volume: lambda0 and the step's height,
    temperature and width recovered within their intervals (in 8 noise draws, 30 of the 32
    intervals held the true value). chi_low is not identified by such a curve: with mu
    stress-free at lambda0 and T_ref below the step, the swollen plateau is lambda0^3 whatever
    chi_low is, and the fit says so."""
    true = {"lambda0": 2.0, "chi_high": 0.85, "transition_temperature": 306.0,
            "transition_width": 3.0}
    gel = PNIPAMGel.pnipam(chi="tanh", chi_low=0.45, **true)
    rng = np.random.default_rng(2)
    T = np.arange(284.0, 330.01, 2.0)
    data = SwellingData(T, curve(gel, T, "equilibrium") ** 3
                        * (1 + 0.02 * rng.standard_normal(T.size)), "volume", "dry",
                        "equilibrium")
    fit = fit_free_swelling([data], PNIPAMGel.pnipam(chi="tanh", chi_low=0.45), list(true))
    within_intervals(fit, true)
    assert 0.01 < fit.statistics.residual_std < 0.03
    assert fit.statistics.warnings == ()
    law = ["chi_low", "chi_high", "transition_temperature", "transition_width"]
    fit = fit_free_swelling([data], PNIPAMGel.pnipam(chi="tanh", lambda0=2.0), law)
    assert any(w.startswith("chi_low is poorly determined") for w in fit.statistics.warnings)


@pytest.mark.slow  # 80 s: four fits of 31 points
def test_each_law_fitted_to_the_others_curve_leaves_the_documented_misfit():
    """docs/calibrate.md, "One law against the other": noise-free curves, each fitted by its
    own law (exact) and by the other (the misfits quoted there)."""
    T = np.arange(273.0, 318.01, 1.5)
    cai_suo = SwellingData(T, curve(PNIPAMGel.pnipam(), T) ** 3, "volume", "dry", "heating")
    own = fit_free_swelling([cai_suo], PNIPAMGel.pnipam(a0=-12.9, b0=0.0449),
                            ["a0", "b0", "a1", "b1"])
    assert own.rms < 1e-6
    other = fit_free_swelling([cai_suo], PNIPAMGel.pnipam(chi="tanh", chi_low=0.3,
                                                           chi_high=0.9,
                                                           transition_temperature=302.0),
                              ["chi_low", "chi_high", "transition_temperature",
                               "transition_width"])
    assert other.rms == pytest.approx(CAI_SUO_BY_TANH_RMS, rel=0.1)
    tanh = PNIPAMGel.pnipam(chi="tanh", lambda0=2.0)
    smooth = SwellingData(T, curve(tanh, T) ** 3, "volume", "dry", "heating")
    own = fit_free_swelling([smooth], PNIPAMGel.pnipam(chi="tanh", lambda0=2.0, chi_low=0.2,
                                                       transition_temperature=304.0),
                            ["chi_low", "chi_high", "transition_temperature",
                             "transition_width"])
    assert own.rms < 1e-6
    # least squares is local: from Cai & Suo's own numbers it stops at 27 % rms
    start = {"a0": -3.0, "b0": 0.0115, "a1": 5.0, "b1": -0.015}
    other = fit_free_swelling([smooth], PNIPAMGel.pnipam(lambda0=2.0, **start),
                              ["a0", "b0", "a1", "b1"])
    assert other.rms == pytest.approx(TANH_BY_CAI_SUO_RMS, rel=0.1)


# the rms misfits (of ln volume ratio) of docs/calibrate.md, measured by the test above
CAI_SUO_BY_TANH_RMS = 0.0959
TANH_BY_CAI_SUO_RMS = 0.0582


def test_the_statistics_warn_where_the_data_cannot_identify_a_parameter():
    rng = np.random.default_rng(0)
    a = rng.standard_normal(20)
    J = np.c_[a, 2.0 * a + 1e-7 * rng.standard_normal(20), rng.standard_normal(20)]
    stats = fit_statistics(["p", "q", "r"], np.array([1.0, 1.0, 1.0]),
                           0.01 * rng.standard_normal(20), J)
    assert stats.condition > CONDITION_LIMIT
    assert any("cannot identify" in w and "p and q" in w for w in stats.warnings)
    good = fit_statistics(["p", "r"], np.array([1.0, 1.0]), 0.01 * rng.standard_normal(20),
                          J[:, [0, 2]])
    assert good.warnings == ()


def test_swelling_files_read_units_and_ratio_kinds(tmp_path):
    """The same states written as volume ratios to dry in K and as length ratios to the
    as-prepared state in degC read as the same stretches."""
    gel = PNIPAMGel.pnipam()
    T = np.array([290.0, 300.0, 310.0])
    s = curve(gel, T)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("# protocol = heating\ntemperature [K], volume ratio [dry]\n"
                 + "".join(f"{t:.17g}, {v:.17g}\n" for t, v in zip(T, s ** 3)))
    b.write_text("# a comment\n# protocol = heating\ntemperature [degC], length ratio "
                 "[as-prepared]\n" + "".join(f"{t - 273.15:.17g}, {v:.17g}\n"
                                            for t, v in zip(T, s / gel.lambda0)))
    da, db = read_swelling(a), read_swelling(b)
    np.testing.assert_allclose(db.temperature, T, rtol=1e-12)
    assert (db.quantity, db.reference, db.protocol) == ("length", "as-prepared", "heating")
    la = da.ratio ** (1 / 3)
    lb = db.ratio * gel.lambda0
    np.testing.assert_allclose(la, lb, rtol=1e-12)


# ------------------------------------------------------------------ transient
def test_fitted_diffusivity_reproduces_the_transient_it_came_from():
    """A 1 mm layer on a substrate heated 296 -> 300 K simulated in mm and s with D = 2e-10
    m^2/s on a finer column than the fit's, its thickness with 0.5 % noise: the fit (one
    simulation at D = 1, time scaled) recovers D within its interval and its model follows the
    noise-free transient to a fraction of the noise."""
    gel = PNIPAMGel.pnipam()
    D_true = 2e-10
    T0, T1 = 296.0, 300.0
    l0, mu = float(gel.lambda0), gel.chemical_potential
    stretch = swelling_equilibria.constrained_swelling_stretch(T0, mu, l0, gel.coefficients)
    # the reference thickness (mm): 1 mm in equilibrium at T0
    h = l0 / min(stretch.stable_stretches or stretch.stretch_from_dry,
                 key=lambda s: abs(s - l0))
    mesh = grid([[0.0, 0.05 * h], [0.0, h]], [1, 16], "quad9")
    model = Model(mesh, {"all": gel.with_values(diffusivity=D_true / 1e-6)},
                  [Clamp("bottom"), Clamp("left", (0,)), Clamp("right", (0,))])
    # D t / l^2 from 0.03 to 30 (near T_ref the gel's D* is small: it ends close to 25)
    times = np.geomspace(150.0, 1.5e5, 20)
    sched = TimeSchedule(stop=times[-1], outputs=tuple(times[:-1]),
                         temperature=History(((0.0, T0), (0.0, T1))),
                         steps=ContinuationOptions(initial_step=1.0, grow=1.15,
                                                   max_step=2000.0))
    result = simulate_kinetics(model, sched, NewtonOptions(rtol=1e-10, atol=1e-12),
                               boundary=SolventBoundary(immersed=("top",)))
    top = int(np.argmax(mesh.points[:, 1] - 1e-3 * mesh.points[:, 0]))
    # the thickness over its value at t = 0 (1 mm: equilibrium at T0)
    clean = np.array([h + st.displacement[top, 1] for st in result.outputs[1:]])
    assert h + result.outputs[0].displacement[top, 1] == pytest.approx(1.0, rel=1e-8)
    assert clean[0] > 0.97 and clean[-1] < 0.76  # it deswells by a quarter
    rng = np.random.default_rng(3)
    noisy = clean * (1.0 + 0.005 * rng.standard_normal(clean.size))
    data = TransientData(times, noisy, "layer", "thickness", 1e-3, (T0, T1))
    fit = fit_diffusivity(data, gel, resolution=3)
    lo, hi = fit.statistics.interval("D")
    assert lo <= D_true <= hi, (fit.diffusivity, lo, hi)
    assert hi - lo < 0.2 * D_true
    assert np.max(np.abs(fit.model(times) / clean - 1.0)) < 0.005
    assert 0.003 < fit.statistics.residual_std < 0.008


# ------------------------------------------------------------------ shape
def test_shape_fit_recovers_the_hearts_two_moduli_from_its_noisy_outline():
    """The heart at its smoke size with E = 3 and 0.05 at 284 K, its mid-line sampled at 40
    points with noise of 0.05 (a fifth of the beam's thickness): fitted from design-heart's
    equal moduli 0.5, both moduli lie within their intervals."""
    cfg = load_config(examples()["design-heart"])
    data = run_data(cfg)
    data.pop("design")
    data["structure"] = {**data["structure"], "E_centre": 3.0, "E_ends": 0.05}
    truth = config_from_dict(data, cfg.source, cfg.base_dir)
    built = build_structure(truth, smoke=True)
    result = simulate(built.model, schedule(truth, built))
    state = [o for o in result.outputs if abs(o.temperature - 284.0) < 1e-9][0]
    nodes = line_nodes(built, 1, 0.5)
    x = built.mesh.points[nodes] + state.displacement[nodes]
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))]
    u = np.linspace(0.0, arc[-1], 40)
    points = np.c_[np.interp(u, arc, x[:, 0]), np.interp(u, arc, x[:, 1])]
    points += 0.05 * np.random.default_rng(1).standard_normal(points.shape)
    outlines = [(284.0, points)]
    problem, line = shape_problem(cfg, ["materials.centre.E", "materials.ends.E"], outlines,
                                  None, smoke=True)
    fit = fit_shape(problem, outlines, line)
    stats = fit.statistics
    for name, value in (("materials.centre.E", 3.0), ("materials.ends.E", 0.05)):
        lo, hi = stats.interval(name)
        assert lo <= value <= hi, (name, lo, hi)
        assert hi - lo < 0.2 * value
    assert stats.warnings == ()
    assert 0.03 < fit.rms < 0.07  # the noise's distance to the curve


# ------------------------------------------------------------------ the command
def test_calibrate_swelling_command_on_the_bundled_batch(tmp_path, capsys):
    out = tmp_path / "fit"
    assert main(["calibrate", "swelling", "batch-swelling-heating.csv",
                 "batch-swelling-cooling.csv", "--fit", "nv", "lambda0", "a0",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "95 % interval" in text and "correlations" in text and "[materials.gel]" in text
    assert {p.name for p in out.iterdir()} >= {"fit.png", "report.json", "report.txt",
                                                "gel.toml"}
    report = json.loads((out / "report.json").read_text())
    gel = gel_from_run_file(str(out / "gel.toml"), "--gel")
    for name in ("nv", "lambda0", "a0"):
        assert getattr(gel, name) == pytest.approx(report["parameters"][name]["value"],
                                                   rel=1e-12)
    # the batch is made up from nv = 0.02, lambda0 = 1.6, a0 = -12.85: nv and lambda0 lie
    # within their 95 % intervals, a0 2.2 standard errors off (docs/calibrate.md)
    for name, value, within in (("nv", 0.02, 1.96), ("lambda0", 1.6, 1.96),
                                ("a0", -12.85, 2.5)):
        fitted = report["parameters"][name]
        assert abs(fitted["value"] - value) <= within * fitted["standard_error"], name
    # the bundled example's gel is this fit's
    heart = gel_from_run_file(f"{examples()['heart-calibrated']}:gel", "--gel")
    for name in ("nv", "lambda0", "a0"):
        assert float(getattr(heart, name)) == pytest.approx(report["parameters"][name]["value"],
                                                   rel=1e-4)


def test_the_bundled_transient_reads_in_si():
    data = read_transient("batch-transient.csv")
    assert (data.sample, data.measure, data.size) == ("cube", "edge", pytest.approx(1e-3))
    assert data.temperatures == (pytest.approx(300.0), pytest.approx(293.0))


@pytest.mark.parametrize("args, message", [
    (["swelling", "nope.csv", "--fit", "nv"], "nope.csv: no such file"),
    (["swelling", "batch-swelling-heating.csv", "--fit", "E"], "'E' is not a number of the"),
    (["swelling", "batch-swelling-heating.csv", "--fit", "nv", "--bounds", "nv=1:0"],
     "expected LOW < HIGH"),
    (["swelling", "batch-swelling-heating.csv", "--fit", "nv", "--bounds", "a0=1:2"],
     "not among the fitted numbers"),
    (["swelling", "batch-swelling-heating.csv", "--fit", "nv", "--initial", "nv=-1"],
     "--initial"),
    (["transient", "batch-swelling-heating.csv"], "sample"),
    (["transient", "batch-transient.csv", "--resolution", "0"], "--resolution"),
    (["shape", "heart", "--outline", "batch-transient.csv", "--fit", "materials.centre.E"],
     "temperature"),
])
def test_calibrate_errors_are_one_line_with_exit_2(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exc:
        code = main(["calibrate", *args, "--out", str(tmp_path / "o")])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err, err
