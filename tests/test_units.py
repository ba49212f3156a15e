"""Physical units: quantity strings in every dimensional run-file field and on the command
line, the [units] table, the liquid-water check of bare temperatures, round trips between SI
and the model's units, and the units a summary states and reports in."""

import json
import math
import textwrap

import pytest

from hydrofold.cli import main
from hydrofold.commands.swell import register
from hydrofold.errors import ConfigError
from hydrofold.run import config_from_dict, load_config, resolve_run_file, run
from hydrofold.units import (BOLTZMANN_J_K, LIQUID_WATER_K, UnitSystem, kelvin,
                             parse_quantity)

KT_V = BOLTZMANN_J_K * 300.0 / 1e-28  # Pa: the model's stress unit at the defaults
MM = UnitSystem(length_m=1e-3, length_text="1 mm", time_s=1.0, time_text="1 s")
MESSAGE_25 = '25 is not a temperature of liquid water in K; did you mean "25 degC" (298.15 K)?'

BASE = {
    "structure": {"builder": "bilayer", "n_length": 10, "cell_type": "quad"},
    "materials": {"passive": {"type": "neo-hookean", "E": 0.05},
                  "gel": {"type": "gel"}},
    "constraints": [{"type": "clamp", "region": "left"},
                    {"type": "prescribed", "region": "right", "component": 1, "value": 0.0}],
    "gravity": {"acceleration": [0.0, -1e-5], "density": {"gel": 0.5}},
    "contact": {"enabled": True},
    "schedule": {"start": 300.0, "stop": 299.0, "outputs": [299.5]},
    "units": {"length": "mm"},
}


def test_the_model_stress_unit():
    # kT/v at 300 K with v = 1e-28 m^3 (a water molecule): 4.14e7 Pa
    assert UnitSystem().stress_pa == pytest.approx(4.1419e7, rel=1e-4)
    assert UnitSystem().stress_pa == KT_V
    assert UnitSystem(molecular_volume_m3=3e-29, kT_temperature_K=310.0).stress_pa == \
        pytest.approx(BOLTZMANN_J_K * 310.0 / 3e-29, rel=1e-15)


@pytest.mark.parametrize("text, kind, model, back_unit", [
    ("25 degC", "temperature", 298.15, "degC"),
    ("77 degF", "temperature", 298.15, "degF"),
    ("298.15 K", "temperature", 298.15, "K"),
    ("0.5 degC", "temperature_difference", 0.5, "delta_degC"),
    ("0.04496 1/degC", "inverse_temperature", 0.04496, "1/K"),
    ("200 kPa", "stress", 200e3 / KT_V, "kPa"),
    ("2 MPa", "stress", 2e6 / KT_V, "MPa"),
    ("50 um", "length", 0.05, "um"),
    ("1.1 g/cm^3", "density", 1.1, "kg/m^3"),
    ("9.81 m/s^2", "acceleration", 9.81 / (KT_V / (1000.0 * 1e-3)), "m/s^2"),
    ("1e-9 m^2/s", "diffusivity", 1e-9 / 1e-6, "mm^2/s"),
    ("10 min", "time", 600.0, "min"),
    ("2 K/min", "temperature_rate", 2.0 / 60.0, "K/min"),
    ("3 delta_degC/h", "temperature_rate", 3.0 / 3600.0, "K/s"),
    ("1 eV", "energy", 1.602176634e-19 / (BOLTZMANN_J_K * 300.0), "J"),
], ids=lambda v: str(v) if isinstance(v, str) else None)
def test_round_trip_si_to_model_and_back(text, kind, model, back_unit):
    q = parse_quantity(text, kind)
    value = MM.to_model(q, kind)
    assert value == pytest.approx(model, rel=1e-12)
    assert MM.from_model(value, kind, back_unit) == pytest.approx(
        q.to(back_unit).magnitude, rel=1e-12)
    assert MM.from_model(MM.value(text, kind), kind, str(q.units)) == pytest.approx(
        q.magnitude, rel=1e-12)


def test_a_bare_number_keeps_the_model_unit():
    for kind in ("stress", "length", "density", "acceleration", "time"):
        assert MM.value(0.37, kind) == 0.37
    assert MM.value(296.0, "temperature") == 296.0


@pytest.mark.parametrize("key, value, read, expected", [
    ("materials.passive.E", "2 MPa", lambda c: c["materials"]["passive"]["E"], 2e6 / KT_V),
    ("materials.passive.E", ["2 MPa", "4 MPa"], lambda c: c["materials"]["passive"]["E"],
     [2e6 / KT_V, 4e6 / KT_V]),
    ("materials.passive.density", "1200 kg/m^3",
     lambda c: c["materials"]["passive"]["density"], 1.2),
    ("materials.gel.nv", "0.4 MPa", lambda c: c["materials"]["gel"]["nv"], 0.4e6 / KT_V),
    ("materials.gel.mu", "-1.42e-22 J", lambda c: c["materials"]["gel"]["mu"],
     -1.42e-22 / (BOLTZMANN_J_K * 300.0)),
    ("materials.gel.b0", "0.04496 1/degC", lambda c: c["materials"]["gel"]["b0"], 0.04496),
    ("materials.gel.b1", "-0.0569 1/K", lambda c: c["materials"]["gel"]["b1"], -0.0569),
    ("materials.gel.reference_temperature", "27 degC",
     lambda c: c["materials"]["gel"]["reference_temperature"], 300.15),
    ("materials.gel.density", "1 g/cm^3", lambda c: c["materials"]["gel"]["density"], 1.0),
    ("constraints[1].value", "5 um", lambda c: c["constraints"][1]["value"], 0.005),
    ("gravity.acceleration", [0.0, "-9.81 m/s^2"], lambda c: c["gravity"]["acceleration"],
     [0.0, -9.81 / KT_V]),
    ("gravity.density.gel", "1000 kg/m^3", lambda c: c["gravity"]["density"]["gel"], 1.0),
    ("contact.dhat", "20 um", lambda c: c["contact"]["dhat"], 0.02),
    ("contact.floor", [["-50 um", "0 m"], [0.0, 1.0]], lambda c: c["contact"]["floor"],
     [[-0.05, 0.0], [0.0, 1.0]]),
    ("schedule.start", "27 degC", lambda c: c["schedule"]["start"], 300.15),
    ("schedule.stop", "298.5 K", lambda c: c["schedule"]["stop"], 298.5),
    ("schedule.outputs", ["26.5 degC", 299.5], lambda c: c["schedule"]["outputs"],
     [299.65, 299.5]),
    ("schedule.initial_step", "0.25 degC", lambda c: c["schedule"]["initial_step"], 0.25),
    ("schedule.min_step", "1 mK", lambda c: c["schedule"]["min_step"], 1e-3),
    ("schedule.max_step", "0.9 degF", lambda c: c["schedule"]["max_step"], 0.5),
    ("structure.length", "20 mm", lambda c: c["structure"]["length"], 20.0),
    ("structure.gel_thickness", "500 um", lambda c: c["structure"]["gel_thickness"], 0.5),
    ("structure.passive_E", "2 MPa", lambda c: c["structure"]["passive_E"], 2e6 / KT_V),
    ("structure.stop", "25 degC", lambda c: c["structure"]["stop"], 298.15),
], ids=lambda v: v if isinstance(v, str) and "." in v and " " not in v else None)
def test_every_dimensional_field_takes_a_quantity(key, value, read, expected):
    cfg = config_from_dict(BASE, overrides={key: value})
    got = read(cfg.model_dump())
    if isinstance(got, list) and isinstance(got[0], list):  # the floor: [point, normal]
        got, expected = sum(got, []), sum(expected, [])
    assert got == pytest.approx(expected, rel=1e-12)
    assert config_from_dict(BASE).model_dump() != cfg.model_dump()


def test_load_schedule_values_are_load_factors():
    cfg = config_from_dict(BASE, overrides={
        "schedule": {"parameter": "load", "start": 0.0, "stop": 1.0, "outputs": [0.5],
                     "temperature": "20 degC", "initial_step": 0.1}})
    assert cfg.schedule.temperature == pytest.approx(293.15)
    assert (cfg.schedule.start, cfg.schedule.stop, cfg.schedule.initial_step) == (0.0, 1.0, 0.1)


def test_units_table_changes_the_reference():
    default = config_from_dict(BASE, overrides={"materials.passive.E": "200 kPa"})
    changed = config_from_dict(BASE, overrides={
        "materials.passive.E": "200 kPa", "units.molecular_volume": "3e-29 m^3",
        "units.kT_temperature": "310 K", "units.length": "50 um",
        "structure.length": "1 mm"})
    assert default.materials["passive"].E == pytest.approx(200e3 / KT_V, rel=1e-12)
    assert changed.materials["passive"].E == pytest.approx(
        200e3 * 3e-29 / (BOLTZMANN_J_K * 310.0), rel=1e-12)
    assert changed.structure.params()["length"] == pytest.approx(20.0, rel=1e-12)
    assert changed.unit_system.length_m == pytest.approx(50e-6, rel=1e-15)


@pytest.mark.parametrize("key, value, field, fragment", [
    ("schedule.stop", "200 kPa", "schedule.stop", "is a pressure (modulus, stress); expected "
     "a temperature"),
    ("materials.passive.E", "3 mm", "materials.passive.E", "is a length; expected a pressure"),
    ("schedule.stop", "25 degX", "schedule.stop", "unknown unit 'degX'"),
    ("units.length", "3 kg", "units.length", "expected a length"),
    ("units.report.temperature", "MPa", "units.report.temperature",
     "not a unit of a temperature"),
    ("units.lenght", "mm", "units.lenght", "did you mean 'length'"),
], ids=["dimension", "modulus", "unit", "units-length", "report-unit", "units-key"])
def test_unit_errors_are_one_line(key, value, field, fragment):
    with pytest.raises(ConfigError) as err:
        config_from_dict(BASE, overrides={key: value})
    text = str(err.value)
    assert f"{field}: " in text and fragment in text and "\n" not in text, text


def test_a_length_needs_the_length_unit():
    data = {k: v for k, v in BASE.items() if k != "units"}
    with pytest.raises(ConfigError, match=r"structure.length: '20 mm' needs the model's "
                       r"length unit: set it in \[units\]"):
        config_from_dict(data, overrides={"structure.length": "20 mm"})
    # moduli and temperatures do not need it
    config_from_dict(data, overrides={"materials.passive.E": "2 MPa", "schedule.stop": "25 degC"})


# ------------------------------------------------------------------ liquid water
@pytest.mark.parametrize("key, value, message", [
    ("schedule.start", 25, MESSAGE_25),
    ("schedule.stop", 27, 'schedule.stop: 27 is not a temperature of liquid water in K; did '
     'you mean "27 degC" (300.15 K)?'),
    ("schedule.outputs", [299.5, 10.0], "schedule.outputs: entry 1: 10 is not a temperature "
     'of liquid water in K; did you mean "10 degC" (283.15 K)?'),
    ("materials.gel.reference_temperature", 25, MESSAGE_25),
    ("schedule", {"parameter": "load", "start": 0.0, "stop": 1.0, "temperature": 25},
     MESSAGE_25),
    ("schedule.stop", 400.0, '400 is not a temperature of liquid water in K; did you mean '
     '"400 degC" (673.15 K)?'),
], ids=["start", "stop", "outputs", "gel-reference", "load-temperature", "hot"])
def test_bare_temperature_outside_liquid_water(key, value, message):
    with pytest.raises(ConfigError) as err:
        config_from_dict(BASE, overrides={key: value})
    assert message in str(err.value), str(err.value)
    assert f"[{LIQUID_WATER_K[0]:g}, {LIQUID_WATER_K[1]:g}]" in str(err.value)


def test_liquid_water_in_a_run_file_from_the_cli(capsys, tmp_path):
    path = tmp_path / "cold.toml"
    path.write_text(textwrap.dedent("""\
        [structure]
        builder = "bilayer"
        [schedule]
        start = 27
        stop = 20
        """))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"hydrofold run: error: {path}: schedule.start: 27 is not a "
                          'temperature of liquid water in K; did you mean "27 degC" '
                          "(300.15 K)?"), err
    assert len(err.splitlines()) == 1 and not (tmp_path / "out").exists()


def test_the_rule_keeps_supercooled_water_and_the_box():
    assert kelvin(273.0) == 273.0 and kelvin(253.15) == 253.15 and kelvin(373.15) == 373.15
    with pytest.raises(ConfigError, match="253.15"):
        kelvin(253.0)
    box = load_config(resolve_run_file("box"))  # the paper's box is cooled to 273.0 K
    assert box.schedule.stop == 273.0
    assert kelvin("-5 degC") == pytest.approx(268.15) and kelvin("25 K") == 25.0


def _swell_args(argv):
    import argparse

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    register(sub)
    return parser.parse_args(["swell", *argv])


@pytest.mark.parametrize("argv, temperatures", [
    (["--temperature", "25degC", "30degC"], [298.15, 303.15]),
    (["--temperature", "25", "degC", "30", "degC"], [298.15, 303.15]),
    (["--temperature", "25 degC", "284"], [298.15, 284.0]),
    (["-T", "284", "--reference-temperature", "27", "degC"], [284.0]),
], ids=["joined", "separate", "quoted", "reference"])
def test_swell_takes_celsius(capsys, argv, temperatures):
    args = _swell_args([*argv, "--json"])
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert [p["temperature"] for p in out["points"]] == pytest.approx(temperatures, abs=1e-9)
    if "--reference-temperature" in argv:
        assert out["reference_temperature"] == pytest.approx(300.15)


def test_swell_refuses_a_bare_celsius_temperature(capsys):
    assert main(["swell", "--temperature", "25", "30"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"hydrofold swell: error: --temperature: {MESSAGE_25}"), err


def test_swell_moduli_and_mu_with_units(capsys):
    args = _swell_args(["-T", "284", "--nv", "0.41419 MPa", "--mu", "-1.4207e-22 J",
                        "--json"])
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nv"] == pytest.approx(0.41419e6 / KT_V, rel=1e-12)
    assert out["mu"] == pytest.approx(-1.4207e-22 / (BOLTZMANN_J_K * 300.0), rel=1e-12)


# ------------------------------------------------------------------ the summary
def test_summary_states_its_units_and_reports_in_the_users(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(textwrap.dedent("""\
        [structure]
        builder = "bilayer"
        n_length = 10
        cell_type = "quad"
        length = "20 mm"
        passive_E = "2 MPa"

        [units]
        length = "mm"

        [schedule]
        start = "26.85 degC"
        stop = "25.85 degC"
        outputs = ["26.35 degC"]
        initial_step = "0.25 degC"

        [solver]
        linear_solver = "superlu"

        [output]
        frames = false
        gif = false
        """))
    done = run(path, tmp_path / "out")
    assert done.status == "completed", done.message
    data = json.loads((tmp_path / "out" / "summary.json").read_text())
    units = data["units"]
    assert units["model"]["temperature"] == "K"
    assert units["model"]["stress"].startswith("kT/v (4.142e+07 Pa)")
    assert units["model"]["length"] == "L (0.001 m)"
    assert units["reference"]["kT_over_v_Pa"] == pytest.approx(KT_V)
    for name, value in data["final_measures"].items():
        if isinstance(value, (int, float, list)) and not isinstance(value, bool):
            assert f"measures.{name}" in units["fields"], name
    assert units["fields"]["measures.height"] == "L (0.001 m)"
    assert units["report"] == {"temperature": "degC", "stress": "MPa", "length": "mm"}
    report = data["report"]
    assert report["schedule"]["stop"] == pytest.approx(25.85, abs=1e-9)
    steps = [s for s in data["steps"] if s["output"]]
    assert [o["temperature"] for o in report["outputs"]] == pytest.approx(
        [s["temperature"] - 273.15 for s in steps], abs=1e-9)
    assert report["moduli"]["passive"]["E"] == pytest.approx(2.0, rel=1e-12)
    assert data["materials"]["0"]["parameters"]["E"] == pytest.approx(2e6 / KT_V, rel=1e-12) \
        or data["materials"]["1"]["parameters"]["E"] == pytest.approx(2e6 / KT_V, rel=1e-12)
    assert report["final_measures"]["height"] == pytest.approx(
        data["final_measures"]["height"], rel=1e-12)  # L is 1 mm: mm equals the model unit
    assert math.isclose(data["schedule"]["stop"], 299.0, abs_tol=1e-9)


def test_a_time_or_diffusivity_with_a_unit_needs_the_time_unit():
    """Kinetic time is in l^2/D unless [units] time sets the model's time unit: a time, a
    diffusivity or a rate of temperature change with a unit is then an error naming
    [units]."""
    no_time = UnitSystem(length_m=1e-3)
    for text, kind in (("10 min", "time"), ("1e-9 m^2/s", "diffusivity"),
                       ("2 K/min", "temperature_rate")):
        with pytest.raises(ConfigError) as info:
            no_time.value(text, kind, "schedule.stop")
        assert "[units]" in info.value.message and info.value.field == "schedule.stop"
    # tau = L^2 / D makes the gel's diffusivity 1: a 1 mm layer with D = 1e-9 m^2/s
    tau = UnitSystem(length_m=1e-3, time_s=1e-6 / 1e-9)
    assert tau.value("1e-9 m^2/s", "diffusivity") == pytest.approx(1.0)
    assert tau.value("1000 s", "time") == pytest.approx(1.0)
