"""The two kinetic examples at full size against the numbers of docs/kinetics.md (slow:
``python3 -m pytest -m slow``)."""

import numpy as np
import pytest

from hydrofold.analysis.shapes import measure
from hydrofold.run import build_structure, examples, load_config, schedule
from hydrofold.solvers import simulate_kinetics

pytestmark = pytest.mark.slow


def full(name):
    cfg = load_config(examples()[name])
    built = build_structure(cfg)
    result = simulate_kinetics(built.model, schedule(cfg, built))
    times = np.array([st.time for st in result.outputs])
    return built, result, times


def fraction_time(times, values, fraction):
    f = np.asarray(values) / values[-1]
    k = int(np.flatnonzero(f >= fraction)[0])
    return times[k - 1] + (fraction - f[k - 1]) * (times[k] - times[k - 1]) / (f[k] - f[k - 1])


def test_sequential_folding_full_size():
    built, result, times = full("sequential-folding")
    angles = np.array([measure(built, st.displacement, False)["hinge_angles_deg"]
                       for st in result.outputs])
    t80 = [fraction_time(times, angles[:, k], 0.8) for k in range(3)]
    assert t80[0] == pytest.approx(1.22, rel=0.05) and t80[2] == pytest.approx(t80[0], rel=1e-3)
    assert t80[1] == pytest.approx(4.53, rel=0.05)
    final = measure(built, result.outputs[-1].displacement)
    np.testing.assert_allclose(final["hinge_angles_deg"], 90.0, atol=0.5)
    assert final["end_gap_relative"] < 0.02 and not final["intersecting"]


def test_heart_kinetics_full_size_lags_then_reaches_the_equilibrium_heart():
    built, result, times = full("heart-kinetics")
    rotation = {round(st.time, 6): measure(built, st.displacement, False)["end_rotation_deg"]
                for st in result.outputs}
    assert rotation[8.0] == pytest.approx(246.9, abs=2.0)  # the end of the ramp
    assert rotation[40.0] == pytest.approx(275.5, abs=1.0)  # the equilibrium heart
