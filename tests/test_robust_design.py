"""Design for yield (``[design.robust]``): the sample-average objective mean + k std and its
gradient, the samples' scattered design variables, the adjoint gradient of the robust
objective against finite differences, the samples on Dask workers, and the input errors."""

import importlib.util
import json

import numpy as np
import pytest
import tomli_w

from hydrofold.analysis.objectives import FoldAngles, evaluate
from hydrofold.cli import main
from hydrofold.design.robust import RobustProblem, robust_value
from hydrofold.run import examples, load_config
from hydrofold.run.design import design, design_problem, design_section
from hydrofold.run.design.robust import robust_problem
from hydrofold.structures import BUILDERS

SCATTER = {
    "samples": 8, "seed": 1, "method": "latin_hypercube",
    "success": ["end_rotation_deg > 250"],
    "parameters": [
        # a design variable (on a log scale): each sample scales the design's value
        {"key": "materials.centre.E", "distribution": "normal", "relative": 0.1,
         "nominal": 0.5},
        # a key that is not: each sample has its own gel swelling ratio
        {"key": "materials.gel.lambda0", "distribution": "uniform", "relative": 0.02},
    ],
}


def heart_design(tmp_path, samples=3, k=1.0, workers=1, **robust):
    """design-heart with a scatter of its centre's modulus and its length."""
    data = load_config(examples()["design-heart"]).model_dump(mode="json", exclude_unset=True)
    data["scatter"] = SCATTER
    data["materials"] = {"gel": {"type": "gel", "lambda0": 1.5}}
    data["design"]["robust"] = {"samples": samples, "seed": 7, "k": k, "workers": workers,
                                **robust}
    path = tmp_path / "robust-heart.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def test_robust_value_is_the_mean_plus_k_standard_deviations_and_its_gradient():
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal((5, 3)), rng.standard_normal(5)

    def sample(z):  # five smooth sample objectives of a 3-vector and their gradients
        return np.sin(a @ z) + b, np.cos(a @ z)[:, None] * a

    z, k = rng.standard_normal(3), 1.7
    values, grads = sample(z)
    total, mean, std, grad = robust_value(values, grads, k)
    assert mean == pytest.approx(values.mean(), rel=1e-14)
    assert std == pytest.approx(np.sqrt(np.sum((values - mean) ** 2) / 4), rel=1e-14)
    assert total == pytest.approx(mean + k * std, rel=1e-14)
    h = 1e-6
    fd = [(robust_value(sample(z + h * e)[0], None, k)[0]
           - robust_value(sample(z - h * e)[0], None, k)[0]) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(grad, fd, rtol=1e-7, atol=1e-9)
    # equal samples: no standard deviation, its gradient left out (not NaN)
    total, _, std, grad = robust_value(np.ones(4), np.ones((4, 3)), 2.0)
    assert std == 0.0 and total == 1.0 and np.all(grad == 1.0)


def test_a_scattered_design_variable_scatters_about_the_designs_value(tmp_path):
    cfg = load_config(heart_design(tmp_path, samples=4))
    section = design_section(cfg)
    nominal = design_problem(cfg, section, smoke=True)
    with robust_problem(cfg, section, nominal, smoke=True) as problem:
        assert isinstance(problem, RobustProblem) and len(problem.samples) == 2  # smoke
        for z in (nominal.z0, np.array([0.2, 0.9])):
            drawn = nominal.values(z)
            for sample, inputs in zip(problem.samples, problem.inputs):
                f = inputs["materials.centre.E"] / 0.5  # the file's E_centre
                values = sample.problem.values(z)
                assert values["E_centre"] == pytest.approx(f * drawn["E_centre"], rel=1e-12)
                assert values["E_ends"] == pytest.approx(drawn["E_ends"], rel=1e-12)
                gel = sample.problem.base.model.materials["gel"]
                assert gel.lambda0 == pytest.approx(inputs["materials.gel.lambda0"],
                                                    rel=1e-12)
        assert len({s.problem.base.model.materials["gel"].lambda0
                    for s in problem.samples}) == 2


def test_the_robust_gradient_matches_finite_differences(tmp_path):
    cfg = load_config(heart_design(tmp_path, k=1.5))
    section = design_section(cfg)
    nominal = design_problem(cfg, section, smoke=True)
    with robust_problem(cfg, section, nominal, smoke=True) as problem:
        z = np.array([0.55, 0.35])
        check = problem.check_gradient(z, directions=2)
        print("robust check:", check.max_relative_error, check.step, problem.last)
        assert check.passed and check.max_relative_error <= 1e-6
        ev = problem.evaluate(z)
        samples = [ev.terms[f"sample {i}"] for i in range(2)]
        assert ev.terms["std"] > 0.0  # the samples differ
        assert ev.objective == pytest.approx(np.mean(samples) + 1.5 * np.std(samples, ddof=1),
                                             rel=1e-12)


def test_samples_on_dask_workers_give_the_objective_computed_here(tmp_path):
    path = heart_design(tmp_path, samples=2)
    cfg = load_config(path)
    section = design_section(cfg)
    nominal = design_problem(cfg, section, smoke=True)
    z = np.array([0.5, 0.4])
    with robust_problem(cfg, section, nominal, smoke=True) as here:
        local = here.evaluate(z)
    cfg2 = load_config(heart_design(tmp_path, samples=2, workers=2))
    with robust_problem(cfg2, design_section(cfg2), nominal, smoke=True) as there:
        remote = there.evaluate(z)
        again = there.evaluate(z + 0.01)  # the actors keep their warm starts
    assert remote.objective == pytest.approx(local.objective, rel=1e-8)
    np.testing.assert_allclose(remote.gradient, local.gradient, rtol=1e-6)
    assert again.forward == "warm"


def test_bad_robust_input_is_one_line_and_exit_2(tmp_path, capsys):
    data = load_config(examples()["design-heart"]).model_dump(mode="json", exclude_unset=True)
    data["materials"] = {"gel": {"type": "gel", "lambda0": 1.5}}
    data["design"]["robust"] = {"samples": 4, "seed": 1}
    path = tmp_path / "noscatter.toml"
    path.write_text(tomli_w.dumps(data))
    assert main(["design", str(path), "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "design.robust" in err[0] and "[scatter]" in err[0]
    data["scatter"] = SCATTER  # seed 1: the one the yield is measured with
    path.write_text(tomli_w.dumps(data))
    assert main(["design", str(path), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "design.robust.seed" in err[0]
    data["design"]["robust"] = {"samples": 1, "seed": 2}
    path.write_text(tomli_w.dumps(data))
    assert main(["design", str(path), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "design.robust.samples" in err[0]
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_a_robust_design_measures_both_yields_on_a_fresh_sample(tmp_path):
    """The whole command at smoke size: optimise over 2 samples, best/ reproduces the drawn
    design's objective, and the starting and best designs' yields on the [scatter] sample."""
    out = tmp_path / "robust"
    data = json.loads(json.dumps(load_config(heart_design(tmp_path)).raw))
    data["design"]["max_iterations"] = 3
    data["scatter"]["samples"] = 2
    path = tmp_path / "short.toml"
    path.write_text(tomli_w.dumps(data))
    summary = design(path, out, smoke=True)
    assert summary.exit_code == 0, summary.message
    record = json.loads((out / "design.json").read_text())
    assert record["reproduced"]["agrees"]
    robust = record["robust"]
    assert robust["samples"] == 2 and robust["seed"] == 7 and robust["k"] == 1.0
    best = robust["best"]
    assert best["objective"] == pytest.approx(best["mean"] + best["std"], rel=1e-12)
    assert best["objective"] == pytest.approx(record["objective"][-1], rel=1e-12) or \
        best["objective"] <= record["objective"][-1]
    for which in ("start", "best"):
        y = record["yield"][which]
        assert y["n_samples"] == 2 and 0 <= y["successes"] <= 2
        report = json.loads((out / f"{which}-yield" / "yield.json").read_text())
        assert report["seed"] == 1 and report["successes"] == y["successes"]
    assert (out / "start.toml").is_file() and "yield on a fresh sample" in summary.message


def test_a_fold_angle_window_saturates_the_squared_error():
    """fold_angles with a window w: w^2 (1 - exp(-e / w^2)) of the plain term's e, with the
    gradient exp(-e / w^2) de (chain rule), e where small, w^2 far off."""
    structure = BUILDERS["hinged_square"](smoke=True)
    X = structure.mesh.points
    rng = np.random.default_rng(0)
    x = X + 0.02 * rng.standard_normal(X.shape)  # hinge angles of a degree or so
    for target, w in ((1.0, 2.0), (1.0, 40.0), (90.0, 5.0)):
        e, ge, gXe = evaluate(FoldAngles(target, 284.0).prepare(structure), x, X)
        v, gv, gXv = evaluate(FoldAngles(target, 284.0, window=w).prepare(structure), x, X)
        assert v == pytest.approx(w ** 2 * (1.0 - np.exp(-e / w ** 2)), rel=1e-12)
        f = np.exp(-e / w ** 2)
        np.testing.assert_allclose(gv, f * ge, rtol=1e-9, atol=1e-12 * np.abs(ge).max())
        np.testing.assert_allclose(gXv, f * gXe, rtol=1e-9, atol=1e-12 * np.abs(gXe).max())
        if w == 40.0:
            assert v == pytest.approx(e, rel=1e-3)  # small errors: the plain term
        if target == 90.0:
            assert e > 8000 and v == pytest.approx(w ** 2, rel=1e-12)  # far off: w^2


@pytest.mark.slow
def test_design_robust_smoke_raises_the_yield_it_measures(tmp_path):
    out = tmp_path / "robust"
    summary = design(examples()["design-robust"], out, smoke=True)
    assert summary.exit_code == 0, summary.message
    record = json.loads((out / "design.json").read_text())
    assert record["reproduced"]["agrees"]
    assert record["objective"][-1] < record["objective"][0]
    y = record["yield"]
    assert y["start"]["n_samples"] == y["best"]["n_samples"] == 4


def test_without_dask_a_robust_design_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    """The yields are sweeps: without dask.distributed (the [sweep] extra) the design says so
    before anything runs, exit 2, as hydrofold sweep does."""
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "distributed" else real(name, *a))
    path = heart_design(tmp_path)
    assert main(["design", str(path), "--out", str(tmp_path / "o"), "--smoke"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "design.robust" in err[0] and "[sweep]" in err[0]
    assert not (tmp_path / "o").exists()
