"""Contact events: strips whose ends meet, rolls of several turns and their measures.

The roll measures are checked on exact shapes (a circle and the involute of a circle, whose
turns, radius and gap between turns are known in closed form); the solver is checked on the
runs that used to stall at a contact event (docs/contact.md, "Contact events").
"""

from __future__ import annotations

import numpy as np
import pytest

from hydrofold.analysis.shapes import (_stations, roll_measures, section_rotations,
                                      shape_measures)
from hydrofold.structures import BUILDERS
from hydrofold.structures.structure import RollGeometry


def _strip_on_curve(mesh, length, thickness, centre_fn, normal_fn, t0, t1):
    """Displacement ``(n_nodes, 2)`` that maps the straight strip ``x in [0, length]``,
    ``y in [0, thickness]`` onto a curve: station x goes to parameter
    ``t = t0 + (t1 - t0) x / length`` and the section to ``centre(t) + (y - h/2) n(t)``."""
    X = mesh.points
    t = t0 + (t1 - t0) * X[:, 0] / length
    x = centre_fn(t) + (X[:, 1] - 0.5 * thickness)[:, None] * normal_fn(t)
    return x - X


@pytest.mark.parametrize("turns", [0.75, 1.0, 2.5])
def test_roll_measures_of_a_circle(turns):
    """A strip laid on a circle of mid radius R: turns exact, hollow radius R - h/2, and
    (past one turn) zero gap: the turns lie on each other's mid-lines, so the clear gap
    is minus the thickness."""
    R, h = 2.0, 0.4
    st = BUILDERS["swiss_roll"](length=2 * np.pi * R * turns, cells_along=200 * turns,
                               layers=(("gel", 0.2, "gel"), ("polymer", 0.2, 0.05)))
    L = st.geometry.length

    def centre(t):
        return R * np.column_stack([np.sin(t), 1.0 - np.cos(t)])

    def normal(t):  # inward normal: the section's +y turns with the tangent
        return np.column_stack([-np.sin(t), np.cos(t)])

    u = _strip_on_curve(st.model.mesh, L, h, centre, normal, 0.0, 2 * np.pi * turns)
    m = shape_measures(st.geometry, st.model.mesh, u)
    assert m["turns"] == pytest.approx(turns, rel=1e-9)
    assert m["inner_radius"] == pytest.approx(R - 0.5 * h, rel=1e-4)
    if turns >= 1.0:
        assert m["layer_gap"] == pytest.approx(-h, abs=1e-6)
    else:
        assert "layer_gap" not in m


def test_roll_measures_of_an_involute():
    """The involute of a circle of radius a, c(t) = a (cos t + t sin t, sin t - t cos t),
    has tangent angle t, radius of curvature a t, and its turns are exactly 2 pi a apart
    along the normal: a strip of thickness h laid on it has gap 2 pi a - h between turns,
    (t1 - t0) / 2 pi turns and inner radius a (t0 + pi) - h / 2 (the mean radius of
    curvature of the first turn)."""
    a, h, t0, t1 = 0.3, 0.5, 4.0, 4.0 + 2 * np.pi * 2.25
    st = BUILDERS["swiss_roll"](length=30.0, cells_along=600)

    def centre(t):
        return a * np.column_stack([np.cos(t) + t * np.sin(t), np.sin(t) - t * np.cos(t)])

    def normal(t):
        return np.column_stack([-np.sin(t), np.cos(t)])

    thickness = st.geometry.thickness
    assert thickness == pytest.approx(h)
    u = _strip_on_curve(st.model.mesh, st.geometry.length, h, centre, normal, t0, t1)
    m = shape_measures(st.geometry, st.model.mesh, u)
    assert m["turns"] == pytest.approx(2.25, rel=1e-9)
    assert m["inner_radius"] == pytest.approx(a * (t0 + np.pi) - h / 2, rel=1e-4)
    assert m["layer_gap"] == pytest.approx(2 * np.pi * a - h, rel=1e-4)
    assert m["layer_gap_min"] == pytest.approx(2 * np.pi * a - h, rel=1e-4)
    # the same numbers from the roll's far end (the inner end is found, not assumed)
    rev = roll_measures(*(np.asarray(v)[::-1] for v in _midline(st, u)))
    assert rev["inner_radius"] == pytest.approx(m["inner_radius"], rel=1e-9)
    assert rev["turns"] == pytest.approx(m["turns"], rel=1e-12)


def _midline(st, u):
    mesh = st.model.mesh
    _, bot, top = _stations(mesh.points, np.arange(mesh.n_nodes), 0.0, st.geometry.thickness)
    x = mesh.points + u
    return (0.5 * (x[bot] + x[top]), section_rotations(mesh.points, u, bot, top),
            np.linalg.norm(x[top] - x[bot], axis=1))


def test_roll_geometry_is_a_beam_geometry():
    st = BUILDERS["swiss_roll"](smoke=True)
    assert isinstance(st.geometry, RollGeometry)
    m = shape_measures(st.geometry, st.model.mesh, np.zeros_like(st.model.mesh.points))
    assert m["turns"] == 0.0 and "end_rotation_deg" in m
