"""Full-size runs of the paper's structures against the numbers in README and
docs/structures.md (slow: ``python3 -m pytest -m slow``; the box takes about 2 minutes)."""

import numpy as np
import pytest

from hydrofold.analysis.shapes import measure
from hydrofold.solvers import simulate
from hydrofold.structures import BUILDERS

pytestmark = pytest.mark.slow


def run_full(builder: str):
    built = BUILDERS[builder]()
    result = simulate(built.model, built.schedule)
    return measure(built, result.outputs[-1].displacement)


def test_heart_full_size():
    m = run_full("heart")
    assert m["end_rotation_deg"] == pytest.approx(275.5, abs=1.5)
    assert m["symmetry_error_relative"] < 1e-8


def test_hinged_square_full_size_closes():
    m = run_full("hinged_square")
    np.testing.assert_allclose(m["hinge_angles_deg"], 90.0, atol=5.0)
    assert m["end_gap_relative"] < 0.02 and not m["intersecting"]


def test_box_full_size_closes():
    m = run_full("box")
    angles = m["panel_angles_deg"]
    np.testing.assert_allclose([angles[k] for k in ("front", "back", "left", "right")], 90.0,
                               atol=5.0)
    assert m["lid_tilt_deg"] < 5.0 and not m["intersecting"]
