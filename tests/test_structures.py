"""Structure builders (regions, materials, volumes, positions) and the shape measures on
deformations whose measures are known exactly."""

import numpy as np
import pytest

from hydrofold.analysis.shapes import (
    measure,
    min_surface_distance,
    mirror_symmetry_error,
    plane_frame,
    section_rotations,
)
from hydrofold.errors import ConfigError
from hydrofold.fem.kinematics import cell_geometry
from hydrofold.materials import NeoHookean
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.solvers import TimeSchedule
from hydrofold.structures import (
    BUILDERS,
    box,
    box_net,
    heart,
    hinged_beam,
    hinged_square,
    layered_beam,
    parallel_beams,
    piece_mesh,
    starfish,
)


def volumes(model):
    geo = cell_geometry(model.mesh.points, model.mesh.cells, model.mesh.element)
    vol = geo.dV.sum(axis=1)
    return {name: float(vol[model.mesh.cells_of(name)].sum()) for name in
            model.mesh.cell_regions}


def rotate_2d(points, angle, centre):
    c, s = np.cos(angle), np.sin(angle)
    rel = points - centre
    return centre + rel @ np.array([[c, s], [-s, c]])


# ------------------------------------------------------------------------------ builders
def test_layered_beam_regions_materials_and_volumes():
    m = layered_beam(20.0, [("gel", 0.5, "gel"),
                            ("polymer", 0.5, [("ends", 0.05), ("centre", 3.0), ("ends", 0.05)])],
                     segments=[5.0, 15.0], cells_along=40)
    assert set(m.materials) == {"gel", "ends", "centre"}
    assert isinstance(m.materials["gel"], PNIPAMGel)
    assert m.materials["centre"].E == 3.0 and m.materials["ends"].E == 0.05
    v = volumes(m)
    assert v["gel"] == pytest.approx(10.0) and v["polymer"] == pytest.approx(10.0)
    assert v["centre"] == pytest.approx(5.0) and v["ends"] == pytest.approx(5.0)
    c = m.mesh.cell_centroids()
    centre = c[m.mesh.cells_of("centre")]
    ends = c[m.mesh.cells_of("ends")]
    assert np.all((centre[:, 0] > 5) & (centre[:, 0] < 15) & (centre[:, 1] > 0.5))
    assert np.all(((ends[:, 0] < 5) | (ends[:, 0] > 15)) & (ends[:, 1] > 0.5))
    assert np.all(c[m.mesh.cells_of("gel")][:, 1] < 0.5)
    # free beam: pinned bottom node and vertical roller above it, at mid-span
    pin, roller = m.mesh.nodes_of("support_pin"), m.mesh.nodes_of("support_roller")
    np.testing.assert_allclose(m.mesh.points[pin], [[10.0, 0.0]])
    np.testing.assert_allclose(m.mesh.points[roller], [[10.0, 1.0]])
    assert m.geometry.segments == (0.0, 5.0, 15.0, 20.0)


def test_layered_beam_any_number_of_layers_and_named_segments():
    m = layered_beam(12.0, [("a", 0.2, 1.0), ("b", 0.3, "gel"), ("c", 0.5, [2.0, 0.5])],
                     segments=[0.0, 4.0, 12.0], cells_along=12, cell_type="quad")
    assert set(m.materials) == {"a", "b", "c_0", "c_1"}
    v = volumes(m)
    assert v["a"] == pytest.approx(2.4) and v["b"] == pytest.approx(3.6)
    assert v["c_0"] == pytest.approx(2.0) and v["c_1"] == pytest.approx(4.0)
    assert m.geometry.thickness == pytest.approx(1.0)


@pytest.mark.parametrize("kwargs, field", [
    ({"layers": []}, "layers"),
    ({"layers": [("a", 0.5, 1.0), ("a", 0.5, "gel")]}, "layers"),
    ({"layers": [("a", -0.5, 1.0)]}, "layers[0].thickness"),
    ({"segments": [25.0]}, "segments"),
    ({"layers": [("a", 0.5, [1.0, 2.0, 3.0])], "segments": [5.0]}, "layers[0].material"),
    ({"layers": [("a", 0.5, [("x", 1.0), ("x", 2.0)])], "segments": [5.0]}, "layers"),
    ({"layers": [("a", 0.5, "rubber")]}, "layers.a"),
    ({"cell_type": "hexahedron"}, "cell_type"),
    ({"clamp": "nowhere"}, "region"),
], ids=["empty", "duplicate", "thickness", "segment", "count", "conflict", "spec", "cell",
        "clamp"])
def test_layered_beam_rejects_bad_input(kwargs, field):
    with pytest.raises(ConfigError) as err:
        layered_beam(**{"length": 20.0, **kwargs})
    assert err.value.field == field


def test_parallel_beams_gap_joint_and_tips():
    m = parallel_beams(10.0, gap=0.5, joint_length=1.0, cells_along=20)
    v = volumes(m)
    assert v["joint"] == pytest.approx(1.0 * 2.5)
    for beam in ("lower", "upper"):
        assert v[beam] == pytest.approx(10.0)
    c = m.mesh.cell_centroids()
    in_gap = (c[:, 0] > 1.0) & (c[:, 1] > 1.0) & (c[:, 1] < 1.5)
    assert not np.any(in_gap)
    # the gels face the gap: upper gel just above it, lower gel just below
    assert np.all(c[m.mesh.cells_of("upper_gel")][:, 1] < 2.0)
    assert np.all(c[m.mesh.cells_of("lower_gel")][:, 1] > 0.5)
    for beam, y0, y1 in m.geometry.beams:
        tip = m.mesh.points[m.mesh.nodes_of(f"{beam}_tip")]
        np.testing.assert_allclose(tip[:, 0], 11.0)
        assert tip[:, 1].min() == pytest.approx(y0) and tip[:, 1].max() == pytest.approx(y1)
    assert m.model.constraints[0].region == "left"


def test_hinged_beam_hinge_positions_depths_and_clamp():
    hinges = [(10.0, 2.0, 0.5), (20.0, 3.0, 0.75)]
    m = hinged_beam(30.0, 1.0, hinges, clamp_portion=4.0, cells_along=60, cells_through=4)
    v = volumes(m)
    assert v["gel"] == pytest.approx(2.0 * 0.5 + 3.0 * 0.75)
    assert v["polymer"] == pytest.approx(30.0 - v["gel"])
    c = m.mesh.cell_centroids()
    for k, (pos, width, depth) in enumerate(hinges):
        h = c[m.mesh.cells_of(f"hinge{k}")]
        assert np.all(np.abs(h[:, 0] - pos) < width / 2) and np.all(h[:, 1] < depth)
        assert v[f"hinge{k}"] == pytest.approx(width * depth)
    assert np.all(c[m.mesh.cells_of("clamped")][:, 0] < 4.0)
    assert v["clamped"] == pytest.approx(4.0)
    assert m.geometry.hinges == ((10.0, 2.0, 0.5), (20.0, 3.0, 0.75))
    top = hinged_beam(30.0, 1.0, hinges, gel_side="top", clamp_portion=None, cells_along=30)
    assert np.all(top.mesh.cell_centroids()[top.mesh.cells_of("hinge1")][:, 1] > 0.25)


@pytest.mark.parametrize("hinges, field", [
    ([(10.0, 2.0, 1.5)], "hinges[0].depth"),
    ([(10.0, 4.0, 0.5), (12.0, 2.0, 0.5)], "hinges"),
    ([(0.5, 2.0, 0.5)], "hinges[0].position"),
], ids=["depth", "overlap", "outside"])
def test_hinged_beam_rejects_bad_hinges(hinges, field):
    with pytest.raises(ConfigError) as err:
        hinged_beam(30.0, 1.0, hinges)
    assert err.value.field == field


@pytest.mark.parametrize("n_arms", [4, 5])
def test_starfish_has_n_equal_symmetric_arms(n_arms):
    m = starfish(n_arms=n_arms, smoke=True)
    g = m.geometry
    v = volumes(m)
    arms = [v[f"arm{k}"] for k in range(n_arms)]
    trapezoid = 0.5 * (g.arm_width + g.tip_width) * g.arm_length
    np.testing.assert_allclose(arms, trapezoid * g.thickness, rtol=1e-12)
    polygon = n_arms * g.centre_inradius * g.arm_width / 2
    assert v["gel"] == pytest.approx((polygon + n_arms * trapezoid) * 0.5)
    assert v["tips"] == pytest.approx(n_arms * 0.5 * 0.4 * g.arm_length
                                      * (g.tip_width + 0.6 * g.tip_width
                                         + 0.4 * g.arm_width) * 0.5)
    # the mesh maps onto itself under a rotation by 2 pi / n about z
    P = m.mesh.points
    a = 2 * np.pi / n_arms
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    from scipy.spatial import cKDTree
    dist, _ = cKDTree(P).query(P @ R.T)
    assert dist.max() < 1e-9
    assert {f"tip{k}" for k in range(n_arms)} <= set(m.mesh.node_regions)
    assert isinstance(m.materials["tips"], NeoHookean) and m.materials["tips"].E == 1.0


def test_box_net_is_a_cross_of_six_panels():
    m = box_net(cell_size=2.5, cells_per_hinge=2, cell_type="hexahedron", contact=False)
    v = volumes(m)
    s, w, e = 10.0, 2.3, 1.3
    assert m.geometry.panels == ("base", "front", "back", "left", "right", "lid")
    assert v["base"] == pytest.approx(s * s)
    for wall in ("front", "left", "right"):
        assert v[wall] == pytest.approx(s * (s + 2 * e))
    assert v["back"] == pytest.approx((s - 1.0) * (s + 2 * e))  # lid_offset = 1 shorter
    assert v["lid"] == pytest.approx((s + 2 * e) ** 2)
    assert v["gel"] == pytest.approx(4 * s * w * 0.75 + (s + 2 * e) * w * 0.75)
    c = m.mesh.cell_centroids()
    for cx, cy in ((-w / 2, -w / 2), (s + w / 2, -w / 2), (-w / 2, s + w / 2),
                   (s + w / 2, s + w / 2)):  # the corners between the fold lines are empty
        assert not np.any((np.abs(c[:, 0] - cx) < w / 2) & (np.abs(c[:, 1] - cy) < w / 2))
    assert m.model.contact is None
    assert box_net(cell_size=5.0, cells_per_hinge=2, cell_type="hexahedron").model.contact.enabled


def test_presets_are_registered_with_schedules():
    for name in ("heart", "heart_gravity", "figure_eight", "starfish", "hinged_square", "box",
                 "layered_beam", "parallel_beams", "hinged_beam", "box_net", "bilayer"):
        assert name in BUILDERS
    for name, fn in BUILDERS.items():  # every builder has a smoke size and a schedule
        built = fn(smoke=True)
        sched = built.schedule
        if isinstance(sched, TimeSchedule):  # a kinetic builder: cooling in time
            assert sched.start == 0.0 and sched.temperature.initial == 300.0
            assert sched.temperature(sched.stop) < 300.0
        else:
            assert sched.start == 300.0 and sched.stop < 300.0
        assert built.name and set(built.labels) == set(built.materials)
        assert built.kinds and set(built.kinds.values()) <= {"gel", "polymer", "user"}


def test_hinged_square_geometry_closes_a_square():
    m = hinged_square(smoke=True)
    pos = [p for p, _, _ in m.geometry.hinges]
    np.testing.assert_allclose(np.diff(pos), 10.0)
    assert pos[0] - 10.0 == pytest.approx(2.0)  # lands in the middle of the clamped portion


# ------------------------------------------------------------------------------ measures
def test_rigid_rotation_about_the_clamp_gives_end_rotation():
    m = layered_beam(20.0, clamp="left", cells_along=20)
    P = m.mesh.points
    u = rotate_2d(P, np.radians(30.0), np.array([0.0, 0.0])) - P
    out = measure(m, u)
    np.testing.assert_allclose(out["end_rotations_deg"], [30.0, 30.0], atol=1e-9)
    assert "symmetry_error_relative" not in out
    assert out["tip_distance_relative"] == pytest.approx(1.0)


def arc_displacement(P, L, R):
    """Bend a straight beam (x along, y through) onto circles of radius R - y about (L/2, R):
    the section at x rotates by (x - L/2) / R (exactly)."""
    phi = (P[:, 0] - L / 2) / R
    r = R - P[:, 1]
    x = np.column_stack([L / 2 + r * np.sin(phi), R - r * np.cos(phi)])
    return x - P


def test_arc_rotations_are_unwrapped_and_symmetric():
    L, R = 25.0, 2.0  # the ends roll by 6.25 rad = 358 deg each
    m = heart(smoke=True)
    u = arc_displacement(m.mesh.points, L, R)
    out = measure(m, u, surface_distance=False)
    expected = np.degrees(L / 2 / R)
    np.testing.assert_allclose(out["end_rotations_deg"], [-expected, expected], rtol=1e-10)
    assert out["end_rotation_deg"] == pytest.approx(expected)
    np.testing.assert_allclose(out["segment_turn_deg"],
                               np.degrees(np.array([7.5, 10.0, 7.5]) / R), rtol=1e-10)
    assert out["symmetry_error_relative"] < 1e-12


def test_clamped_beam_rolled_past_a_full_turn_counts_from_the_clamp():
    L = 20.0
    R = L / np.radians(450.0)  # the tip rolls 450 deg about the clamped end
    m = layered_beam(L, clamp="left", cells_along=40)
    P = m.mesh.points
    phi = P[:, 0] / R
    r = R - P[:, 1]
    u = np.column_stack([r * np.sin(phi), R - r * np.cos(phi)]) - P
    out = measure(m, u, surface_distance=False)
    np.testing.assert_allclose(out["end_rotations_deg"], [0.0, 450.0], atol=1e-9)
    assert out["end_rotation_deg"] == pytest.approx(450.0)


def test_symmetry_error_detects_a_perturbation():
    m = heart(smoke=True)
    P = m.mesh.points
    u = arc_displacement(P, 25.0, 6.0)
    node = int(np.argmin(np.linalg.norm(P - [3.0, 0.0], axis=1)))
    u[node] += [0.0, 0.05]
    err = measure(m, u, surface_distance=False)["symmetry_error_relative"]
    assert err == pytest.approx(0.05 / 25.0, rel=1e-9)
    axis = np.flatnonzero(np.abs(P[:, 0] - 12.5) < 1e-12)
    assert mirror_symmetry_error(P, np.zeros_like(P), 12.5, axis) < 1e-12


def test_section_rotations_count_full_turns():
    t = np.linspace(0.0, 3.0 * np.pi, 40)  # a 540 deg roll
    bottom = np.column_stack([np.zeros(40), t])
    top = bottom + np.column_stack([-np.sin(t), np.cos(t)])
    P = np.concatenate([np.column_stack([t, np.zeros(40)]), np.column_stack([t, np.ones(40)])])
    u = np.concatenate([bottom, top]) - P
    rot = section_rotations(P, u, np.arange(40), np.arange(40, 80))
    np.testing.assert_allclose(rot, t, atol=1e-12)


def fold_about(P, x_hinge, angle, pivot_y, moved):
    out = P.copy()
    out[moved] = rotate_2d(P[moved], angle, np.array([x_hinge, pivot_y]))  # CCW fold
    return out


def test_hinge_angles_and_end_gap_of_a_hand_folded_beam():
    m = hinged_square(smoke=True, free_end=10.0 - 0.5 - 0.5)
    P = m.mesh.points
    pos = [p for p, _, _ in m.geometry.hinges]
    # an L: fold only at the first hinge (about its centre on the mid-line)
    x = fold_about(P, pos[0], np.pi / 2, 0.5, P[:, 0] > pos[0])
    out = measure(m, x - P, surface_distance=False)
    np.testing.assert_allclose(out["hinge_angles_deg"], [90.0, 0.0, 0.0], atol=1e-9)
    # the square: fold every hinge by 90 deg, outermost first
    x = P.copy()
    pivot_y = None
    for p in pos:
        moved = P[:, 0] > p
        x_new = x.copy()
        pivot = np.argmin(np.linalg.norm(P - [p, 0.5], axis=1))
        pivot_y = P[pivot, 1]
        centre = x[pivot]
        rel = x[moved] - centre
        x_new[moved] = centre + rel @ np.array([[0.0, 1.0], [-1.0, 0.0]])
        x = x_new
    out = measure(m, x - P, surface_distance=False)
    np.testing.assert_allclose(out["hinge_angles_deg"], [90.0, 90.0, 90.0], atol=1e-9)
    # the folds turn the line y = pivot_y into three sides of a square; the end face lies
    # flat at height pivot_y + side - free_end, above the top face (y = 1) of the clamp
    gap = pivot_y + 10.0 - 9.0 - 1.0
    assert gap > 0.4
    assert out["end_gap"] == pytest.approx(gap, abs=1e-9)
    assert out["end_gap_relative"] == pytest.approx(gap / 10.0, abs=1e-10)


def test_min_surface_distance_between_two_strips():
    def region_of(j, i):
        return None if i == 1 else ["all_strips", f"strip{i}"]

    from hydrofold.model import Model
    from hydrofold.structures import MeshGeometry, Structure, default_schedule
    mesh = piece_mesh([0.0, 4.0], [0.0, 1.0, 1.1, 2.1], [4], [1, 1, 1], "quad9", region_of)
    model = Structure("strips", Model(mesh, {"all_strips": NeoHookean(1.0)}),
                      default_schedule(), MeshGeometry())
    u = np.zeros((mesh.n_nodes, 2))
    out = min_surface_distance(mesh, u)
    assert out["min_surface_distance"] == pytest.approx(0.1) and not out["intersecting"]
    upper = mesh.nodes_of("strip2")
    u[upper, 1] = -0.06
    assert min_surface_distance(mesh, u)["min_surface_distance"] == pytest.approx(0.04)
    u[upper, 1] = -0.3
    assert measure(model, u)["intersecting"]


def test_plane_frame_and_box_panel_angles_of_a_hand_folded_box():
    m = box_net(cell_size=5.0, cells_per_hinge=2, cell_type="hexahedron", contact=False)
    P = m.mesh.points
    s, w = 10.0, 2.3
    x = P.copy()

    def rot(points, axis, angle, origin):
        k = np.asarray(axis, float)
        k /= np.linalg.norm(k)
        v = points - origin
        c, sn = np.cos(angle), np.sin(angle)
        return origin + v * c + np.cross(k, v) * sn + np.outer(v @ k, k) * (1 - c)

    half = np.pi / 2
    X, Y = P[:, 0], P[:, 1]
    col, row = (X >= 0) & (X <= s), (Y >= 0) & (Y <= s)  # the fold lines span the base only
    eps = 1e-9
    front = (Y < -w + eps) | ((Y < -w / 2) & col)
    back = (Y > s + w - eps) | ((Y > s + w / 2) & col)
    left = (X < -w + eps) | ((X < -w / 2) & row)
    right = (X > s + w - eps) | ((X > s + w / 2) & row)
    x[front] = rot(P[front], [1, 0, 0], -half, [0, -w / 2, 0])
    x[left] = rot(P[left], [0, 1, 0], half, [-w / 2, 0, 0])
    x[right] = rot(P[right], [0, 1, 0], -half, [s + w / 2, 0, 0])
    x[back] = rot(P[back], [1, 0, 0], half, [0, s + w / 2, 0])
    y_lid_hinge = 2 * s + w - 1.0 + w / 2  # the back wall is lid_offset = 1 shorter
    lid = P[:, 1] > y_lid_hinge
    hinge_line = rot(np.array([[0.0, y_lid_hinge, 0.0]]), [1, 0, 0], half,
                     [0, s + w / 2, 0])[0]
    x[lid] = rot(x[lid], [1, 0, 0], half, hinge_line)
    out = measure(m, x - P, surface_distance=False)
    for wall in ("front", "back", "left", "right"):
        assert out["panel_angles_deg"][wall] == pytest.approx(90.0, abs=1e-9)
    assert out["panel_angles_deg"]["lid"] == pytest.approx(180.0, abs=1e-9)
    assert out["lid_tilt_deg"] == pytest.approx(0.0, abs=1e-9)
    assert out["wall_angle_error_deg"] == pytest.approx(0.0, abs=1e-9)
    top = P[m.mesh.nodes_of("base_top")]
    centre, normal = plane_frame(top, top + [1.0, 2.0, 3.0])
    np.testing.assert_allclose(normal, [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(centre, top.mean(axis=0) + [1.0, 2.0, 3.0])


def test_starfish_tip_heights_of_a_paraboloid_lift():
    m = starfish(n_arms=5, smoke=True)
    P = m.mesh.points
    u = np.zeros_like(P)
    u[:, 2] = 0.1 * (P[:, 0] ** 2 + P[:, 1] ** 2)
    out = measure(m, u, surface_distance=False)
    tips = [P[m.mesh.nodes_of(f"tip{k}")] for k in range(5)]
    expected = [float(np.mean(t[:, 2] + 0.1 * (t[:, 0] ** 2 + t[:, 1] ** 2))) for t in tips]
    np.testing.assert_allclose(out["tip_heights"], expected, rtol=1e-12)
    assert out["tip_height_spread_relative"] < 1e-12
    u[m.mesh.nodes_of("tip2"), 2] += 0.5
    assert measure(m, u, surface_distance=False)["tip_height_spread_relative"] > 0.01


def test_measure_of_an_unknown_structure_gives_the_distance_only():
    from dataclasses import replace
    from hydrofold.structures import MeshGeometry
    m = replace(heart(smoke=True), name="mine", geometry=MeshGeometry("mine.msh"))
    out = measure(m, np.zeros((m.mesh.n_nodes, 2)))
    assert set(out) == {"structure", "min_surface_distance", "intersecting"}
    assert out["min_surface_distance"] > 0
    import json
    json.dumps(measure(heart(smoke=True), np.zeros((m.mesh.n_nodes, 2))))


def test_box_preset_smoke_is_small():
    assert box(smoke=True).mesh.n_cells < 300


def test_errors_name_the_keyword_the_builder_was_given():
    """A builder that makes inner inputs from its keywords (a preset's ``gel_thickness``
    becomes ``layers[0].thickness``) reports a bad value under the keyword the user wrote."""
    import inspect

    from hydrofold.errors import ConfigError
    from hydrofold.structures import BUILDERS

    checked = 0
    for name, builder in BUILDERS.items():
        for key, param in inspect.signature(builder).parameters.items():
            if not isinstance(param.default, float) or param.default <= 0 or \
                    (name, key) == ("bilayer", "stop"):  # smoke sets its own stop
                continue
            with pytest.raises(ConfigError) as err:
                builder(smoke=True, **{key: -1.0})
            assert err.value.field == key, (name, key, err.value.field)
            checked += 1
    assert checked > 40  # every positive length and modulus of every builder


def test_sequential_folding_takes_a_thickness_and_width_per_hinge():
    """thicknesses / widths per hinge: each hinge's gel is three quarters of its own
    thickness deep and its own width wide (the geometry the fold measures read), a hinge as
    thick as the beam is not notched; wrong lengths and a hinge thicker than the beam are
    one-line errors naming the field."""
    build = BUILDERS["sequential_folding"]
    s = build(side=4.0, clamp_length=2.0, free_end=2.0, order=["thin", "thin", "thick"],
              thicknesses=[0.4, 0.7, 1.0], widths=[1.1, 2.0, 2.9], contact=False, smoke=True)
    hinges = s.geometry.hinges
    assert [w for _, w, _ in hinges] == [1.1, 2.0, 2.9]
    assert [d for _, _, d in hinges] == pytest.approx([0.3, 0.525, 0.75])
    X = s.mesh.points
    for k, top in enumerate([0.4, 0.7, 1.0]):
        pos, width, _ = hinges[k]
        inside = np.abs(X[:, 0] - pos) < width / 2 - 1e-9
        assert X[inside, 1].max() == pytest.approx(top)
    for kwargs, field in ((dict(thicknesses=[0.4, 0.7]), "thicknesses"),
                          (dict(thicknesses=[0.4, 1.2, 1.0]), "thicknesses[1]"),
                          (dict(widths=[1.0, -2.0, 2.9]), "widths[1]")):
        with pytest.raises(ConfigError) as exc:
            build(order=["thin", "thin", "thick"], **kwargs)
        assert exc.value.field == field
