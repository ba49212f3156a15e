"""Yield under scatter (``[scatter]``, ``hydrofold sweep``): the seeded sampler and its
marginals, the Wilson score interval, the success criteria (checked expressions, no eval; bad
input one line naming the field, exit 2), Spearman rank correlations recovering a planted
dependence, and one tiny scatter of the one-hinge builder at its smoke size on Dask writing
``yield.json`` and ``yield.png``. No finite elements but in the last test."""

import json
import math
import textwrap

import numpy as np
import pytest

from hydrofold.analysis.criteria import CriterionError, parse_criterion
from hydrofold.analysis.yield_stats import (leading_parameters, rank_correlations,
                                            unit_sample, wilson_interval)
from hydrofold.cli import main
from hydrofold.errors import ConfigError
from hydrofold.run import examples
from hydrofold.run.config import load_config
from hydrofold.run.scatter_spec import (CRITERION_NAMES, parse_scatter, scatter_cases,
                                        sweep_study)

RUN = """\
[structure]
builder = "hinge"
thickness = 1.0
hinge_depth = 0.6
cells_per_unit = 1
cells_through = 2

[schedule]
start = 300.0
stop = 298.0
outputs = []

[output]
frames = false
gif = false

[scatter]
samples = 4
seed = 3
success = ["fold_angle_deg > THRESHOLD", "not intersecting"]
parameters = [
  { key = "structure.hinge_depth", distribution = "uniform", relative = 0.1 },
  { key = "schedule.stop", distribution = "normal", std = "0.01 K", nominal = "25 degC" },
]
"""


def spec_of(table, data=None, stability=False):
    return parse_scatter(table, data if data is not None else {"structure": {"a": 2.0}},
                         stability=stability)


# ----------------------------------------------------------------------------- the sampler
@pytest.mark.parametrize("method", ["latin_hypercube", "sobol"])
def test_the_sample_is_seeded(method):
    a, b = unit_sample(method, 16, 3, seed=7), unit_sample(method, 16, 3, seed=7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, unit_sample(method, 16, 3, seed=8))
    assert a.shape == (16, 3) and a.min() >= 0 and a.max() < 1


def test_a_latin_hypercube_hits_every_stratum_once_and_sobol_needs_a_power_of_2():
    u = unit_sample("latin_hypercube", 20, 2, seed=0)
    for column in u.T:
        assert sorted(np.floor(column * 20).astype(int)) == list(range(20))
    with pytest.raises(ValueError, match="power of 2"):
        unit_sample("sobol", 20, 2, seed=0)


def test_marginals_uniform_range_and_normal_moments():
    uniform = spec_of({"samples": 400, "success": ["stable"], "parameters": [
        {"key": "structure.a", "distribution": "uniform", "relative": 0.1}]}, stability=True)
    v = np.array([c.overrides["structure.a"] for c in scatter_cases(uniform)])
    assert v.min() >= 1.8 and v.max() <= 2.2  # 2.0 +- 10 %
    assert v.min() < 1.8 + 0.4 / 400 and v.max() > 2.2 - 0.4 / 400  # every stratum drawn
    normal = spec_of({"samples": 4000, "seed": 5, "success": ["stable"], "parameters": [
        {"key": "structure.a", "distribution": "normal", "std": 0.3}]}, stability=True)
    v = np.array([c.overrides["structure.a"] for c in scatter_cases(normal)])
    # inverse CDF of a stratified sample: the moments are much closer than 1/sqrt(n)
    assert abs(v.mean() - 2.0) < 0.003 and abs(v.std() / 0.3 - 1.0) < 0.01
    assert abs(np.mean(np.abs(v - 2.0) < 0.3) - 0.6827) < 0.005  # one sigma holds 68.27 %


def test_quantities_scatter_in_their_unit_and_a_difference_converts_as_a_difference():
    spec = spec_of({"samples": 8, "success": ["stable"], "parameters": [
        {"key": "schedule.stop", "distribution": "normal", "std": "0.5 K"}]},
        data={"schedule": {"stop": "10 degC"}}, stability=True)
    p = spec.parameters[0]
    assert (p.nominal, p.spread, p.unit) == (10.0, pytest.approx(0.5), "degC")
    cases = scatter_cases(spec)
    assert all(c.overrides["schedule.stop"].endswith(" degC") for c in cases)
    assert [c.name for c in cases] == [c.name for c in scatter_cases(spec)]  # seeded
    assert len(scatter_cases(spec, smoke=True)) == 4


# ----------------------------------------------------------------------------- Wilson
def test_wilson_interval_against_known_values():
    # Wilson (1927) at 95 %: 8 of 10 -> [0.4902, 0.9433]; 0 of n -> [0, z^2 / (n + z^2)]
    assert wilson_interval(8, 10) == pytest.approx((0.49016, 0.94332), abs=1e-5)
    z2 = 1.959963984540054 ** 2
    assert wilson_interval(0, 10) == (0.0, pytest.approx(z2 / (10 + z2)))
    assert wilson_interval(10, 10) == (pytest.approx(1 - z2 / (10 + z2)), 1.0)
    low, high = wilson_interval(5, 10)
    assert low == pytest.approx(1 - high)  # symmetric about 1/2
    narrow = wilson_interval(8, 10, confidence=0.5)
    assert narrow[0] > 0.49016 and narrow[1] < 0.94332


# ----------------------------------------------------------------------------- criteria
def test_criteria_hold_fail_and_have_margins():
    measures = {"hinge_angles_deg": [88.0, 91.0, 93.5], "end_gap_relative": 0.01,
                "stable": True}
    cases = [("all(abs(a - 90) < 5 for a in hinge_angles_deg)", True, 1.5),
             ("all(abs(a - 90) < 3 for a in hinge_angles_deg)", False, -0.5),
             ("end_gap_relative < 0.02", True, 0.01),
             ("stable", True, 1.0), ("not stable", False, -1.0),
             ("max(abs(a - 90) for a in hinge_angles_deg) <= 3.5", True, 0.0),
             ("88 < mean(hinge_angles_deg) < 91", True, 1 / 6),  # mean 90.83
             ("hinge_angles_deg[2] > 95 or end_gap_relative < 0.005", False, -0.005)]
    for text, holds, margin in cases:
        criterion = parse_criterion(text, "scatter.success[0]", CRITERION_NAMES)
        got, m = criterion.evaluate(measures)
        assert got is holds, text
        assert m == pytest.approx(margin, abs=1e-12) and (m > 0) == holds, text
    values, threshold, label = parse_criterion(
        cases[0][0], "f", CRITERION_NAMES).quantity(measures)
    assert values == [2.0, 1.0, 3.5] and threshold == 5.0 and label == "abs(a - 90)"


@pytest.mark.parametrize("text, fragment", [
    ("__import__('os').system('true')", "the function \"__import__('os').system\" is not"),
    ("__import__('os')", "the function '__import__' is not allowed"),
    ("hinge_angles_deg.__class__", "Attribute"),
    ("end_gap_relativ < 0.02", "did you mean 'end_gap_relative'"),
    ("max(hinge_angles_deg, key=abs) < 1", "a keyword argument"),
    ("(lambda: 1)()", "the function 'lambda: 1'"), ("lambda: 1", "Lambda"),
    ("'a' < end_gap_relative", "the constant 'a'"),
    ("end_gap_relative <", "is not an expression"),
    ("hinge_angles_deg[0.5] > 1", "not an integer"),
])
def test_bad_criteria_are_refused(text, fragment):
    with pytest.raises(ConfigError, match=r"^scatter.success\[1\]: ") as info:
        parse_criterion(text, "scatter.success[1]", CRITERION_NAMES)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_a_criterion_on_a_measure_the_run_lacks_says_which():
    criterion = parse_criterion("end_gap_relative < 0.02", "scatter.success[0]",
                                CRITERION_NAMES)
    with pytest.raises(CriterionError, match="reads end_gap_relative, which the run does "
                       "not measure; it measures fold_angle_deg"):
        criterion.evaluate({"fold_angle_deg": 80.0})
    with pytest.raises(CriterionError, match="is a list"):
        parse_criterion("hinge_angles_deg < 3", "f", CRITERION_NAMES).evaluate(
            {"hinge_angles_deg": [1.0]})


@pytest.mark.parametrize("old, new, field, fragment", [
    ('samples = 4', 'samples = 0', "scatter.samples", "integers >= 1"),
    ('samples = 4', 'samples = 12\nmethod = "sobol"', "scatter.samples", "power of 2"),
    ('samples = 4', 'samples = 4\nmethod = "halton"', "scatter.method", "not one of latin_hypercube, sobol"),
    ('seed = 3', 'sed = 3', "scatter.sed", "did you mean 'seed'"),
    ('distribution = "uniform"', 'distribution = "lognormal"',
     "scatter.parameters[0].distribution", "not one of normal, uniform"),
    ('relative = 0.1', 'relative = -0.1', "scatter.parameters[0].relative", "> 0"),
    ('relative = 0.1', 'std = 0.1', "scatter.parameters[0].std", "half_width or relative"),
    ('relative = 0.1', 'relativ = 0.1', "scatter.parameters[0].relativ",
     "did you mean 'relative'"),
    ('"structure.hinge_depth"', '"structure.hinge_width"', "scatter.parameters[0].nominal",
     "not set in the run file"),
    ('std = "0.01 K"', 'std = "0.2 m"', "scatter.parameters[1].std", "cannot be written"),
    ('"not intersecting"', '"not intersectin"', "scatter.success[1]",
     "did you mean 'intersecting'"),
    ('"not intersecting"', '"stable"', "scatter.success[1]", "schedule.stability = true"),
    ('"not intersecting"', '"open(1)"', "scatter.success[1]", "the function 'open'"),
], ids=["samples", "sobol", "method", "key", "distribution", "relative", "spread-kind",
        "spread-key", "nominal", "unit", "measure", "stable", "function"])
def test_bad_scatter_table_is_one_line_exit_2(capsys, tmp_path, old, new, field, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(RUN.replace("THRESHOLD", "1").replace(old, new))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert f"{path}: {field}:" in err and fragment in err, err
    assert not (tmp_path / "out").exists()


def test_sweep_and_scatter_together_are_refused(tmp_path):
    path = tmp_path / "both.toml"
    path.write_text(RUN.replace("THRESHOLD", "1") +
                    '[sweep.parameters]\n"structure.hinge_width" = [1.0]\n')
    with pytest.raises(ConfigError, match="not both"):
        sweep_study(load_config(path))


# ----------------------------------------------------------------------------- rank correlation
def test_rank_correlation_recovers_a_planted_monotone_dependence():
    rng = np.random.default_rng(0)
    x1, x2, x3 = rng.uniform(size=(3, 200))
    # y rises with x1 (monotone, far from linear, a little noise); the margin falls with x2
    # (exactly monotone); x3 is noise; success follows y
    y = np.exp(6 * x1) + 0.01 * rng.normal(size=200)
    margin = -100 * (x2 - 0.5) ** 3
    table = rank_correlations({"x1": x1, "x2": x2, "x3": x3, "c": np.ones(200)},
                              {"y": y, "margin": margin, "success": (y > 20).astype(float)})
    assert table["x1"]["y"]["rho"] > 0.99
    assert table["x2"]["margin"]["rho"] == pytest.approx(-1.0)  # monotone, decreasing
    assert abs(table["x3"]["y"]["rho"]) < 0.25 and abs(table["x3"]["margin"]["rho"]) < 0.25
    assert table["c"]["y"]["rho"] is None  # a constant column has no rank correlation
    lead = leading_parameters(table)
    assert [(r["parameter"], r["with"]) for r in lead[:2]] == [("x2", "margin"),
                                                                ("x1", "y")]
    assert lead[2]["parameter"] == "x3" and lead[3] == {"parameter": "c", "rho": None,
                                                         "with": None, "p_value": None}


def test_rank_correlation_skips_rows_that_are_not_finite():
    x = [1.0, 2.0, 3.0, 4.0, 5.0]
    table = rank_correlations({"x": x}, {"m": [1.0, math.nan, 3.0, 4.0, 6.0]})
    assert table["x"]["m"]["n"] == 4 and table["x"]["m"]["rho"] == pytest.approx(1.0)


# ----------------------------------------------------------------------------- end to end
def test_a_tiny_scatter_runs_on_dask_and_writes_its_yield(tmp_path, capsys):
    pytest.importorskip("distributed")
    path = tmp_path / "scatter.toml"
    # a threshold between the folds of the shallowest and the deepest hinge of the sample
    # (0.54-0.66 deep at 298.15 K fold by a few degrees): read off a first pass below
    path.write_text(textwrap.dedent(RUN).replace("THRESHOLD", "0"))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2", "--smoke",
                 "--quiet"]) == 0
    report = json.loads((out / "yield.json").read_text())
    assert report["n_samples"] == 4 and report["n_completed"] == 4
    assert report["successes"] == 4 and report["interval"] == list(wilson_interval(4, 4))
    assert (out / "yield.png").stat().st_size > 10_000
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("yield 4/4 = 100 % (95 % interval 51-100 %)"), line
    angles = sorted(r["margins"][0] for r in report["rows"])  # margin of angle > 0: the angle
    assert angles[0] > 0 and len(set(angles)) == 4
    # the fold angle rises with the hinge depth at these depths (a monotone dependence the
    # rank correlation must find, with rho = 1 on 4 samples) and not with a 0.01 K scatter
    # of the end temperature as strongly
    rho = report["correlations"]["structure.hinge_depth"]["fold_angle_deg > 0"]["rho"]
    assert abs(rho) == pytest.approx(1.0)
    assert report["leading_parameters"][0]["parameter"] == "structure.hinge_depth"
    # a threshold between the second and the third angle: 2 of 4 succeed, rows that the
    # re-run takes from the finished cases
    threshold = 0.5 * (angles[1] + angles[2])
    path.write_text(textwrap.dedent(RUN).replace("THRESHOLD", f"{threshold:.12g}"))
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--smoke",
                 "--quiet"]) == 0
    report = json.loads((out / "yield.json").read_text())
    assert report["successes"] == 2 and report["yield"] == 0.5
    assert report["criteria"][0]["passed"] == 2 and report["criteria"][1]["passed"] == 4
    assert report["correlations"]["structure.hinge_depth"]["success"]["rho"] == \
        pytest.approx(math.copysign(math.sqrt(0.8), rho))


def test_bundled_yield_hinged_square_scatters_depth_and_swelling_ratio():
    cfg = load_config(examples()["yield-hinged-square"])
    spec, cases, scatter = sweep_study(cfg)
    assert [(p.key, p.distribution, p.nominal, p.spread) for p in scatter.parameters] == [
        ("structure.hinge_depth", "normal", 0.75, pytest.approx(0.0375)),
        ("materials.gel.lambda0", "normal", 1.5, pytest.approx(0.15))]
    assert len(cases) == 32 and len(scatter_cases(scatter, smoke=True)) == 4
    assert [c.text for c in scatter.criteria][1:] == ["end_gap_relative < 0.02", "stable"]
    assert cfg.schedule.stability is True
