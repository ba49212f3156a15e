"""``hydrofold swell`` through a stand-alone argparse parser (the lead's cli.main adds the same
subcommand and turns ConfigError into a one-line message with exit status 2)."""

import argparse
import json

import pytest

from hydrofold.commands import swell
from hydrofold.errors import ConfigError


def parse(argv):
    parser = argparse.ArgumentParser(prog="hydrofold")
    sub = parser.add_subparsers(dest="command", required=True)
    swell.register(sub)
    return parser.parse_args(["swell", *argv])


def run(argv):
    args = parse(argv)
    return args.func(args)


def test_json_output(capsys):
    assert run(["--temperature", "284", "273", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"mu", "nv", "lambda0", "points", "bistable_range",
            "maxwell_temperature"} <= set(out)
    assert round(out["mu"], 4) == -0.0343 and out["nv"] == 0.01 and out["lambda0"] == 1.5
    assert [p["temperature"] for p in out["points"]] == [284.0, 273.0]
    p284 = out["points"][0]
    assert {"temperature", "stretch_from_dry", "stable", "stretch_from_reference"} <= set(p284)
    assert round(p284["stretch_from_dry"][0], 4) == 1.9358
    assert round(p284["stretch_from_reference"][0], 4) == 1.2906
    assert p284["stable"] == [True]
    assert out["bistable_range"] is None and out["maxwell_temperature"] is None


def test_json_three_branches_at_mu_zero(capsys):
    assert run(["-T", "305.3", "310", "--mu", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    lo, hi = out["bistable_range"]
    assert lo < 305.3 < hi and lo < out["maxwell_temperature"] < hi
    pt = out["points"][0]
    assert pt["stable"] == [True, False, True]
    assert pt["stretch_from_dry"] == sorted(pt["stretch_from_dry"])
    assert len(out["points"][1]["stretch_from_dry"]) == 1


def test_table_output(capsys):
    assert run(["-T", "284", "305", "--mu", "0"]) == 0
    text = capsys.readouterr().out
    assert "stretch from dry" in text and "bistable range: 304.7" in text
    assert text.count("305.000") == 3


def test_range_without_temperatures_tabulates(capsys):
    assert run(["--range", "280", "300", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["points"]) == swell.N_TABLE_POINTS
    assert out["points"][0]["temperature"] == 280.0


@pytest.mark.parametrize("extra", [["--mu", "0"], [], ["-T", "284", "305.3", "--mu", "0"]],
                         ids=["mu0", "mu-ref", "with-temperatures"])
def test_plot_writes_png(tmp_path, capsys, extra):
    path = tmp_path / "swelling.png"
    argv = ["--plot", str(path), "--range", "280", "310"] + extra
    assert run(argv) == 0
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert str(path) in capsys.readouterr().out


@pytest.mark.parametrize("argv, field", [
    (["-T", "0"], "--temperature"),
    (["-T", "300", "-5"], "--temperature"),
    (["-T", "nan"], "--temperature"),
    (["-T", "300", "--nv", "0"], "--nv"),
    (["-T", "300", "--lambda0", "1"], "--lambda0"),
    (["-T", "300", "--lambda0", "0.5"], "--lambda0"),
    (["-T", "300", "--reference-temperature", "0"], "--reference-temperature"),
    (["-T", "300", "--mu", "inf"], "--mu"),
    (["--range", "310", "300"], "--range"),
    (["--range", "300", "300"], "--range"),
    ([], "--temperature"),
    (["--plot", "/nonexistent-dir-hydrofold/x.png"], "--plot"),
    (["--plot", "PLOT.unknownformat"], "--plot"),
], ids=["T0", "T-neg", "T-nan", "nv0", "lambda0-1", "lambda0-low", "tref0", "mu-inf",
        "range-reversed", "range-empty", "nothing", "plot-dir", "plot-format"])
def test_bad_input_raises_config_error(argv, field, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as err:
        run(argv)
    assert err.value.field == field
    assert not list(tmp_path.iterdir())


def test_plot_range_reversed_with_plot(tmp_path):
    with pytest.raises(ConfigError, match="--range"):
        run(["--plot", str(tmp_path / "x.png"), "--range", "320", "270"])


def test_argparse_type_error_exits_2(capsys):
    with pytest.raises(SystemExit) as err:
        parse(["-T", "warm"])
    assert err.value.code == 2
