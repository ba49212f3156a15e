"""The bundled examples: files, and a smoke-size run of each equilibrium example with one
regression number (the two kinetic examples run in tests/test_kinetics_run.py).

The regression values were measured at smoke size (``smoke=True``) on this code; each test
also asserts the physically meaningful facts of its figure (mirror symmetry, opposite senses,
equal arms, hinge angles growing on cooling). Every example runs here at smoke size (CI).
"""

import numpy as np
import pytest

from hydrofold.analysis.shapes import measure
from hydrofold.run import build_structure, examples, load_config, schedule
from hydrofold.solvers import simulate
from hydrofold.structures import BUILDERS

NAMES = ["heart", "heart-gravity", "figure-eight", "starfish", "hinged-square", "box",
         "swiss-roll", "heart-calibrated"]
SWEEPS = ["sweep-hinge", "yield-hinged-square"]  # hydrofold sweep: tests/test_sweep.py,
#   tests/test_scatter.py
DESIGNS = ["design-heart", "design-hinges", "design-field", "design-sequence",
           "design-robust"]  # test_design*.py, test_robust_design.py
KINETIC = ["heart-kinetics", "sequential-folding"]  # tests/test_kinetics_run.py


def test_every_example_is_bundled_with_a_description():
    assert sorted(examples()) == sorted(NAMES + SWEEPS + DESIGNS + KINETIC)
    for name in NAMES + SWEEPS + DESIGNS + KINETIC:
        bundled = examples()[name]
        assert bundled.is_file(), bundled
        first = bundled.read_text().splitlines()[0]
        assert first.startswith("# ") and name in first  # the one-line description


@pytest.mark.parametrize("name", NAMES)
def test_every_example_loads_and_builds_at_smoke_size(name):
    cfg = load_config(examples()[name])
    built = build_structure(cfg, smoke=True)
    assert cfg.structure.builder in BUILDERS
    assert built.name == cfg.structure.builder
    sched = schedule(cfg, built)
    assert sched.start == 300.0 and sched.stop in (284.0, 273.0)


@pytest.mark.parametrize("name", KINETIC)
def test_kinetic_examples_load_with_a_time_schedule(name):
    cfg = load_config(examples()[name])
    sched = schedule(cfg, build_structure(cfg, smoke=True))
    assert sched.parameter == "time" and sched.start == 0.0 and sched.stop == 40.0
    assert sched.temperature.initial == 300.0 and sched.temperature(sched.stop) == 284.0


def run(builder: str, **params):
    """Smoke-size run through the Python API with the builder's schedule; returns the
    structure and the measures at every output temperature."""
    built = BUILDERS[builder](smoke=True, **params)
    result = simulate(built.model, built.schedule,
                      linear_solver="superlu" if built.mesh.dim == 2 else "auto")
    return built, {round(st.temperature, 6): measure(built, st.displacement)
                   for st in result.outputs}


def test_heart_smoke():
    _, out = run("heart")
    final = out[284.0]
    # regression: end rotation 272.8 deg at smoke size (275.5 at full size)
    assert final["end_rotation_deg"] == pytest.approx(272.8, abs=2.0)
    left, right = final["end_rotations_deg"]
    assert left == pytest.approx(-right, rel=1e-6)  # mirror symmetric
    assert final["symmetry_error_relative"] < 1e-6
    ends, centre, _ = final["segment_turn_deg"]
    assert ends > 2 * centre  # soft ends roll, the stiff centre bends gently
    assert 180.0 < final["end_rotation_deg"] < 300.0 and not final["intersecting"]
    rotations = [out[T]["end_rotation_deg"] for T in sorted(out, reverse=True)]
    assert np.all(np.diff(rotations) > 0)  # rolls further on every cooling step


def test_heart_calibrated_smoke_rolls_its_ends_one_over_the_other():
    """The heart with the gel calibrated to the made-up batch (docs/calibrate.md): its ends
    meet, and contact sends one over the other (at smoke size 249 / 297 deg; full size
    248 / 301, benchmarks/examples.toml), where the default gel's ends stay apart."""
    cfg = load_config(examples()["heart-calibrated"])
    built = build_structure(cfg, smoke=True)
    result = simulate(built.model, schedule(cfg, built))
    assert result.outputs[-1].temperature == 284.0
    final = measure(built, result.outputs[-1].displacement)
    small, large = sorted(abs(a) for a in final["end_rotations_deg"])
    assert small == pytest.approx(248.9, abs=3.0) and large == pytest.approx(296.6, abs=3.0)
    assert final["symmetry_error_relative"] > 0.05  # not mirror symmetric: one end over
    assert not final["intersecting"] and final["min_surface_distance"] > 0.0


def test_heart_gravity_smoke_differs_from_the_heart():
    _, out = run("heart_gravity")
    final = out[284.0]
    # regression: 298.6 deg at smoke size (and at full size); the heart gives 272.8 / 275.5
    assert final["end_rotation_deg"] == pytest.approx(298.6, abs=2.0)
    assert final["end_rotation_deg"] > 272.8 + 15.0
    assert final["symmetry_error_relative"] < 1e-6
    assert not final["intersecting"] and final["min_surface_distance"] > 0.0


def test_figure_eight_smoke():
    _, out = run("figure_eight")
    final = out[284.0]
    assert final["opposite_senses"]
    # regression: +324.9 (upper) and -324.6 (lower) deg at smoke size
    assert final["upper_tip_rotation_deg"] == pytest.approx(324.9, abs=3.0)
    assert final["lower_tip_rotation_deg"] == pytest.approx(-324.6, abs=3.0)
    assert final["upper_closure_relative"] < 0.25 and final["lower_closure_relative"] < 0.25
    assert not final["intersecting"]


def test_hinged_square_smoke():
    _, out = run("hinged_square")
    final = out[284.0]
    angles = final["hinge_angles_deg"]
    # regression: 90.1, 90.1, 90.7 deg at smoke size, end held on the clamped portion
    np.testing.assert_allclose(angles, 90.0, atol=5.0)
    assert np.mean(angles) == pytest.approx(90.3, abs=1.5)
    assert final["end_gap_relative"] < 0.02 and not final["intersecting"]
    history = np.array([out[T]["hinge_angles_deg"] for T in sorted(out, reverse=True)])
    assert np.all(np.diff(history, axis=0) > 0)  # every hinge folds further on cooling



def test_starfish_smoke():
    _, out = run("starfish")
    final = out[284.0]
    heights = final["tip_heights"]
    assert len(heights) == 5
    assert final["tip_height_spread_relative"] < 1e-6  # all arms alike
    # regression: mean tip angle 115.8 deg and tip height 6.76 at smoke size
    assert np.mean(final["tip_angles_deg"]) == pytest.approx(115.8, abs=3.0)
    assert final["tip_height_mean"] == pytest.approx(6.76, abs=0.2)
    assert not final["intersecting"]
    means = [out[T]["tip_height_mean"] for T in sorted(out, reverse=True)]
    assert np.all(np.diff(means) > 0)



def test_box_smoke():
    _, out = run("box")
    final = out[273.0]
    angles = final["panel_angles_deg"]
    walls = [angles[k] for k in ("front", "back", "left", "right")]
    # regression: walls 89.4-89.6 deg, lid 168.7 deg at smoke size (full: 89-90, 178.6)
    np.testing.assert_allclose(walls, 89.5, atol=3.0)
    assert angles["lid"] == pytest.approx(168.7, abs=5.0)  # folded twice: back wall + lid
    assert final["closure_gaps_relative"]["front_left_edge/left_front_edge"] < 0.05
    assert not final["intersecting"]
    history = [np.mean([out[T]["panel_angles_deg"][k] for k in ("front", "left")])
               for T in sorted(out, reverse=True)]
    assert np.all(np.diff(history) > 0)



def test_swiss_roll_smoke():
    built, out = run("swiss_roll")
    final = out[284.0]
    # regression: 1.50 turns, inner radius 0.888, layer gap 0.21 (min 0.090) at smoke size (a
    # strip 10 long; 1.55 turns and radius 0.823 while a step at the aimed iterations grew by
    # grow^(1/4) instead of grow^(1/2), which took other steps into the contact events: the
    # rolled state depends on the path by which the turns slid onto each other); the full
    # example (24 long) rolls past two turns
    assert final["turns"] == pytest.approx(1.50, abs=0.05)
    assert final["inner_radius"] == pytest.approx(0.888, rel=0.05)
    assert 0.0 < final["layer_gap_min"] <= final["layer_gap"] < 0.5
    assert not final["intersecting"] and final["min_surface_distance"] > 0.0
    turns = [out[T]["turns"] for T in sorted(out, reverse=True)]
    assert np.all(np.diff(turns) > 0)  # rolls further on every cooling step


def test_heart_example_through_the_runner(tmp_path):
    """``hydrofold run heart --smoke``: the runner stores the shape measures of every output."""
    from hydrofold.run import run as run_file

    summary = run_file(examples()["heart"], tmp_path / "heart", smoke=True)
    assert summary.status == "completed"
    final = summary.data["final_measures"]
    assert final["structure"] == "heart"
    assert final["end_rotation_deg"] == pytest.approx(272.8, abs=2.0)
    assert [m["value"] for m in summary.data["measures"]] == [300.0, 296.0, 292.0, 288.0, 284.0]
