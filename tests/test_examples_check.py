"""The full-size example check (benchmarks/examples.py): its README reading and its
comparisons, and the README's example rows against benchmarks/examples.toml (the runs
themselves are CI's: ``python benchmarks/examples.py --check``)."""

import importlib.util
import json
import math
import tomllib
from pathlib import Path

import pytest

from hydrofold.run import examples

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("examples_check", ROOT / "benchmarks" /
                                              "examples.py")
check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check)
EXPECTATIONS = tomllib.loads((ROOT / "benchmarks" / "examples.toml").read_text())


def test_every_bundled_example_is_checked_at_full_size():
    assert set(examples()) - set(EXPECTATIONS) == set()
    assert set(EXPECTATIONS) <= set(examples())


def test_the_readme_states_what_the_checks_measure_and_nothing_else():
    rows = check.readme_rows((ROOT / "README.md").read_text())
    problems = [p for name, s in EXPECTATIONS.items() for p in
                check.readme_problems(name, s, rows)]
    assert problems == []


def test_a_readme_number_no_check_measures_is_found():
    spec = {"check": [{"text": "ends roll 275.5 deg", "expr": "1", "value": 1, "tol": 0}],
            "time_text": "~20 s"}
    rows = {"heart": "| `heart` (Fig. 1b) | x = 3 | ends roll 275.5 deg, gap 0.4 %, ~20 s |"}
    assert check.readme_problems("heart", spec, rows) == [
        "README's row for `heart` states 0.4 that no check of benchmarks/examples.toml "
        "measures"]
    rows = {"heart": "| `heart` | x | ends roll 275.4 deg, ~20 s |"}
    problems = check.readme_problems("heart", spec, rows)
    assert "README's row for `heart` does not say 'ends roll 275.5 deg'" in problems
    assert check.readme_problems("box", spec, rows) == ["README has no table row for `box`"]


@pytest.mark.parametrize("rule, value, passed", [
    ({"value": 2.0, "tol": 0.1}, 2.05, True), ({"value": 2.0, "tol": 0.1}, 2.2, False),
    ({"value": 2.0, "tol": 0.1}, math.nan, False), ({"max": 1e-12}, 1e-15, True),
    ({"max": 1e-12}, math.nan, False), ({"max": 1e-12}, 1e-9, False), ({}, True, True),
    ({}, False, False)])
def test_a_check_compares_and_a_nan_fails(rule, value, passed):
    ok, measured, _ = check.evaluate({"expr": "x", **rule}, {"x": value})
    assert ok is passed


def test_a_check_that_cannot_be_evaluated_fails():
    ok, _, how = check.evaluate({"expr": "final['turns']", "value": 1.0, "tol": 1.0},
                                {"final": {}})
    assert not ok and "cannot be evaluated: KeyError" in how


def test_names_the_checks_see(tmp_path):
    summary = {"final_measures": {"angle": [90.0]},
               "measures": [{"time": t, "value": t, "temperature": 284.0, "angle": [a]}
                            for t, a in ((0.0, 0.0), (1.0, 40.0), (2.0, 80.0), (3.0, 90.0))],
               "equilibrium_measures": [{"temperature": 284.0, "angle": [95.0]}]}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    (tmp_path / "yield.json").write_text(json.dumps({"yield": 0.25}))
    ns = check.namespace(tmp_path)
    assert ns["scatter"]["yield"] == 0.25
    # 80 % of 90 = 72 lies at 0.8 of the way from t = 1 to t = 2
    assert ns["fraction_time"]("angle", 0, 0.8) == pytest.approx(1.8)
    assert ns["at"](2.0)["angle"] == [80.0]
    assert ns["equilibrium_at"](1.0)["angle"] == [95.0]
    # a design's best run: its outputs by time
    (tmp_path / "design.json").write_text(json.dumps({"status": "completed"}))
    (tmp_path / "best").mkdir()
    (tmp_path / "best" / "summary.json").write_text(json.dumps(summary))
    ns = check.namespace(tmp_path)
    assert ns["best_at"](1.0)["angle"] == [40.0] and ns["best"] == {"angle": [90.0]}
    assert ns["best_time_of"]("angle", 0, 60.0) == pytest.approx(1.5)
    with pytest.raises(KeyError):
        ns["at"](2.5)
