"""Units and suggestions: a unit typo gets a did-you-mean (``degc`` -> ``degC``, ``Mpa`` ->
``MPa``, ``UM`` -> ``um``), and so does an unknown design region; every temperature, bound
and modulus of ``[design]`` and ``[sweep]`` takes a quantity string, converted exactly as the
rest of the run file is. Each error is one line naming the field, exit status 2 (through
``hydrofold.cli.main``)."""

import pytest

from hydrofold.cli import main
from hydrofold.errors import ConfigError
from hydrofold.run import examples, load_config
from hydrofold.run.design.config import design_section, parameter_kind
from hydrofold.run.sweep_spec import parse_sweep
from hydrofold.units import QuantityError, UnitSystem, check_unit, parse_quantity

RUN = """\
[structure]
builder = "bilayer"
n_length = 8
cell_type = "quad"

[schedule]
start = 300.0
stop = 299.5
outputs = []
"""


def one_line_error(capsys, argv):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err.strip()


@pytest.mark.parametrize("text, kind, suggestion", [
    ("11 degc", "temperature", "degC"),
    ("2 Mpa", "stress", "MPa"),
    ("2 kpaa", "stress", "kPa"),
    ("50 UM", "length", "um"),
    ("5 Min", "time", "min"),
    ("300 k", "temperature", "K"),          # pint reads k as Boltzmann's constant
    ("25 deg C", "temperature", "degC"),    # and this as degree * coulomb
    ("3 Mpa", None, "MPa"),                 # a quantity of any kind (a sweep's values)
])
def test_a_unit_typo_gets_a_did_you_mean(text, kind, suggestion):
    with pytest.raises(QuantityError) as info:
        parse_quantity(text, kind, "f")
    assert f"did you mean {suggestion!r}" in info.value.message, info.value.message


def test_a_unit_far_from_any_gets_no_guess():
    with pytest.raises(QuantityError) as info:
        parse_quantity("1 xyzzy", "stress", "f")
    assert "did you mean" not in info.value.message and "xyzzy" in info.value.message


def test_the_suggested_units_are_units_of_their_kind():
    from hydrofold.units import COMMON_UNITS

    for kind, units in COMMON_UNITS.items():
        for unit in units:
            parse_quantity(f"1 {unit}", kind, "f")  # raises if one were not


def test_a_report_unit_typo_gets_a_did_you_mean():
    with pytest.raises(QuantityError) as info:
        check_unit("degc", "temperature", "units.report.temperature")
    assert "did you mean 'degC'" in info.value.message


def test_a_unit_typo_in_a_run_file_and_in_a_set(capsys, tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(RUN.replace("stop = 299.5", 'stop = "26 degc"'))
    err = one_line_error(capsys, ["run", str(path), "--out", str(tmp_path / "o")])
    assert "schedule.stop" in err and "did you mean 'degC'" in err
    path.write_text(RUN)
    err = one_line_error(capsys, ["run", str(path), "--out", str(tmp_path / "o"),
                                  "--set", "structure.passive_E=2 Mpa"])
    assert "structure.passive_E" in err and "did you mean 'MPa'" in err
    assert "(from --set structure.passive_E)" in err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ [design] quantities
def design_file(tmp_path, **replacements):
    text = examples()["design-heart"].read_text()
    for old, new in replacements.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "design.toml"
    path.write_text(text)
    return path


def test_design_bounds_and_temperatures_take_quantities(tmp_path):
    plain = design_section(load_config(examples()["design-heart"]))
    path = design_file(tmp_path, **{
        "lower = 0.01\nupper = 10.0\nlog = true\n\n[[design.variables]]\nname = \"E_ends\"":
        'lower = "0.414 MPa"\nupper = "414 MPa"\nlog = true\n\n[[design.variables]]\n'
        'name = "E_ends"',
        "temperature = 284.0": 'temperature = "10.85 degC"'})
    cfg = load_config(path)
    section = design_section(cfg)
    stress_pa = UnitSystem().stress_pa  # kT/v in Pa: 4.14e7 at the defaults
    assert section.variables[0].lower == pytest.approx(0.414e6 / stress_pa)
    assert section.variables[0].upper == pytest.approx(414e6 / stress_pa)
    assert section.variables[0].lower == pytest.approx(plain.variables[0].lower, rel=1e-3)
    assert section.objective[0].temperature == pytest.approx(284.0)
    assert section.variables[1] == plain.variables[1]  # bare numbers stay in model units


def test_design_quantities_of_the_wrong_kind_or_a_typo(capsys, tmp_path):
    path = design_file(tmp_path, **{"temperature = 284.0": 'temperature = "11 degc"'})
    err = one_line_error(capsys, ["design", str(path), "--out", str(tmp_path / "o")])
    assert "design.objective[0].temperature" in err and "did you mean 'degC'" in err
    path = design_file(tmp_path, **{"lower = 0.01\nupper = 10.0\nlog = true\n\n"
                                    "[[design.variables]]\nname = \"E_ends\"":
                                    'lower = "0.5 mm"\nupper = 10.0\nlog = true\n\n'
                                    '[[design.variables]]\nname = "E_ends"'})
    err = one_line_error(capsys, ["design", str(path), "--out", str(tmp_path / "o")])
    assert "design.variables[0].lower" in err and "a length" in err and "pressure" in err


def test_what_a_design_parameter_is():
    cfg = load_config(examples()["design-hinges"])
    assert parameter_kind(cfg, "structure.hinge_width") == "length"
    assert parameter_kind(cfg, "structure.E_polymer") == "stress"
    assert parameter_kind(cfg, "materials.gel.lambda0") == "dimensionless"
    assert parameter_kind(cfg, "materials.gel.nv") == "stress"
    assert parameter_kind(cfg, "materials.polymer.E") == "stress"


def test_an_unknown_design_region_gets_a_did_you_mean(capsys, tmp_path):
    path = design_file(tmp_path, **{'parameter = "materials.ends.E"':
                                    'parameter = "materials.endz.E"'})
    err = one_line_error(capsys, ["design", str(path), "--out", str(tmp_path / "o"),
                                  "--smoke"])
    assert "design.variables" in err and "'endz'" in err and "did you mean 'ends'" in err
    path = design_file(tmp_path, **{'parameter = "materials.ends.E"':
                                    'parameter = "materials.ends.e"'})
    err = one_line_error(capsys, ["design", str(path), "--out", str(tmp_path / "o"),
                                  "--smoke"])
    assert "'e' is not a design field" in err and "did you mean 'E'" in err


# ------------------------------------------------------------------ [sweep] quantities
def test_sweep_values_take_quantities_and_typos_get_a_did_you_mean():
    spec = parse_sweep({"parameters": {"schedule.stop": {"start": "10 degC", "stop": "25 degC",
                                                         "num": 4},
                                       "structure.passive_E": ["0.5 MPa", "5 MPa"]}})
    stop, modulus = spec.parameters
    assert stop.unit == "degC" and stop.values == (10.0, 15.0, 20.0, 25.0)
    assert modulus.unit == "MPa" and modulus.values == (0.5, 5.0)
    assert stop.override(15.0) == "15 degC"
    with pytest.raises(ConfigError) as info:
        parse_sweep({"parameters": {"schedule.stop": {"start": "10 degC",
                                                      "stop": "25 degc", "num": 4}}})
    assert "sweep.parameters.schedule.stop.stop" in str(info.value)
    assert "did you mean 'degC'" in str(info.value)
