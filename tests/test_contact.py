"""Self-contact by the IPC barrier: surface extraction, derivatives vs finite differences,
CCD-safe steps, the floor plane, adaptive stiffness, two blocks pressed together (force
balance) and a gel bilayer that rolls past a full turn onto itself."""


import ipctk
import numpy as np
import pytest

from hydrofold.solvers import build_potential
from hydrofold.contact import ContactTerm, contact_surface, make_contact_term
from hydrofold.contact.barrier import STIFFNESS_KEY
from hydrofold.contact.floor import (FloorPlane, floor_gradient, floor_hessian_blocks,
                                     floor_max_step, floor_value)
from hydrofold.errors import ConfigError, ConvergenceError
from hydrofold.materials import NeoHookean
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.mesh import Mesh, box, grid, rectangle
from hydrofold.model import Clamp, ContactOptions, Gravity, LoadState, Model, Prescribed
from hydrofold.solvers import ContinuationOptions, Schedule, simulate


# ------------------------------------------------------------------------------ helpers
def stacked(lower: Mesh, upper: Mesh) -> Mesh:
    """One mesh holding two disconnected bodies, with regions ``lower``/``upper`` (cells),
    ``lower_bottom``/``upper_top`` and ``upper_nodes`` (nodes)."""
    n = lower.n_nodes
    return Mesh(np.concatenate([lower.points, upper.points]),
                np.concatenate([lower.cells, upper.cells + n]), lower.cell_type,
                {"lower": np.arange(lower.n_cells),
                 "upper": np.arange(lower.n_cells, lower.n_cells + upper.n_cells)}, {},
                {"lower_bottom": lower.nodes_of("bottom"), "upper_top": upper.nodes_of("top") + n,
                 "upper_nodes": np.arange(n, n + upper.n_nodes)})


def two_blocks(gap: float, cell_type: str = "quad9", n: int = 4) -> Mesh:
    """A 2 x 1 block under a 1 x 1 block (2D) or 2 x 2 x 1 under 1 x 1 x 1 (3D), ``gap``
    apart along the last axis."""
    if cell_type in ("quad", "quad9"):
        lower = grid([[0, 2.0], [0, 1.0]], [2 * n, n], cell_type)
        upper = grid([[0.5, 1.5], [1.0 + gap, 2.0 + gap]], [n, n], cell_type)
    else:
        lower = grid([[0, 2.0], [0, 2.0], [0, 1.0]], [2 * n, 2 * n, n], cell_type)
        upper = grid([[0.5, 1.5], [0.5, 1.5], [1.0 + gap, 2.0 + gap]], [n, n, n], cell_type)
    return stacked(lower, upper)


def block_model(mesh: Mesh, **contact) -> Model:
    return Model(mesh, {"all": NeoHookean(1.0, 0.3)}, [Clamp("lower_bottom")],
                 contact=ContactOptions(**contact))


def central_difference(f, u, v, h):
    return (f(u + h * v) - f(u - h * v)) / (2.0 * h)


def active_state(mesh, shift, seed=0):
    """A displacement that moves the upper body by ``shift`` along the last axis plus a small
    random perturbation (so that point-edge/face and edge-edge pairs are all generic)."""
    rng = np.random.default_rng(seed)
    u = np.zeros((mesh.n_nodes, mesh.dim))
    u[mesh.nodes_of("upper_nodes"), -1] = shift
    u += 2e-4 * rng.standard_normal(u.shape)
    return u.ravel()


def tip_rotation(points, displacements, bottom, top):
    """Accumulated rotation (deg) of the segment bottom -> top over a sequence of states."""
    angle, previous = 0.0, points[top] - points[bottom]
    for u in displacements:
        x = points + u
        d = x[top] - x[bottom]
        angle += np.degrees(np.arctan2(previous[0] * d[1] - previous[1] * d[0], previous @ d))
        previous = d
    return angle


# ------------------------------------------------------------------------------ surface
@pytest.mark.parametrize("cell_type, n_pieces", [("quad", 1), ("quad9", 2)])
def test_surface_2d_segments_through_all_boundary_nodes(cell_type, n_pieces):
    mesh = rectangle(3.0, 1.0, 6, 2, cell_type)
    surf = contact_surface(mesh)
    n_facets = 2 * (6 + 2)
    assert surf.edges.shape == (n_pieces * n_facets, 2) and surf.faces.shape == (0, 3)
    x = mesh.points
    length = np.linalg.norm(x[surf.edges[:, 1]] - x[surf.edges[:, 0]], axis=1).sum()
    assert length == pytest.approx(2 * (3.0 + 1.0), rel=1e-12)
    on_boundary = ((np.isclose(x[:, 0], 0) | np.isclose(x[:, 0], 3))
                   | (np.isclose(x[:, 1], 0) | np.isclose(x[:, 1], 1)))
    assert np.array_equal(surf.nodes, np.flatnonzero(on_boundary))


@pytest.mark.parametrize("cell_type, n_tri", [("hexahedron", 2), ("hexahedron27", 8)])
def test_surface_3d_triangles_cover_the_box(cell_type, n_tri):
    mesh = box(2.0, 1.0, 0.5, 2, 2, 1, cell_type)
    surf = contact_surface(mesh)
    n_facets = 2 * (2 * 2 + 2 * 1 + 2 * 1)
    assert surf.faces.shape == (n_tri * n_facets, 3)
    x = mesh.points[surf.faces]
    area = 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1)
    assert area.sum() == pytest.approx(2 * (2 * 1 + 2 * 0.5 + 1 * 0.5), rel=1e-12)
    # each undirected edge once; a closed triangulated surface has E = 3F/2
    assert len({tuple(sorted(e)) for e in surf.edges.tolist()}) == surf.edges.shape[0]
    assert surf.edges.shape[0] == 3 * surf.faces.shape[0] // 2


# ------------------------------------------------------------------- derivatives (FD)
@pytest.mark.parametrize("cell_type", ["quad", "quad9", "hexahedron"])
def test_barrier_value_gradient_hessian_vs_finite_differences(cell_type):
    mesh = two_blocks(0.05, cell_type, n=2 if cell_type == "hexahedron" else 4)
    term = make_contact_term(block_model(mesh, dhat=0.02, stiffness=10.0))
    u = active_state(mesh, -0.04)  # gap 0.01 < dhat
    assert term.n_active(u) > 0
    assert 0.0 < term.min_distance(u) < term.dhat and not term.has_intersections(u)
    g = term.gradient(u)
    assert np.linalg.norm(g) > 1e-3 and term.value(u) > 0
    rng = np.random.default_rng(1)
    for _ in range(3):
        v = rng.standard_normal(u.size)
        v[~np.isin(np.arange(u.size) // mesh.dim, term.surface.nodes)] = 0.0
        fd = central_difference(term.value, u, v, 1e-7)
        assert fd == pytest.approx(g @ v, rel=1e-6)
        H = term.barrier_hessian(u, project=False)
        fd_g = central_difference(term.gradient, u, v, 1e-7)
        assert np.linalg.norm(fd_g - H @ v) <= 1e-5 * np.linalg.norm(H @ v)
    # the Newton Hessian is the PSD projection of every pair's block; it differs from the
    # exact one here (non-vacuous) and is positive semi-definite
    Hp = term.barrier_hessian(u).toarray()
    He = term.barrier_hessian(u, project=False).toarray()
    assert np.allclose(Hp, Hp.T) and np.allclose(He, He.T, atol=1e-9 * np.abs(He).max())
    assert np.linalg.eigvalsh(Hp).min() >= -1e-10 * np.abs(Hp).max()
    assert np.abs(Hp - He).max() > 1e-6 * np.abs(He).max()


def test_gradient_and_hessian_map_like_ipctk_to_full_dof():
    mesh = two_blocks(0.05, "quad9")
    term = make_contact_term(block_model(mesh, dhat=0.02, stiffness=10.0))
    u = active_state(mesh, -0.04)
    V, collisions = term._state(u)
    g_surface = term.potential.gradient(collisions, term.mesh, V)
    assert np.allclose(term.gradient(u), 10.0 * term.mesh.to_full_dof(g_surface))
    H_surface = term.potential.hessian(collisions, term.mesh, V,
                                       project_hessian_to_psd=ipctk.PSDProjectionMethod.CLAMP)
    H_full = 10.0 * term.mesh.to_full_dof(H_surface)
    assert abs(term.barrier_hessian(u) - H_full).max() < 1e-12 * abs(H_full).max()


def test_floor_barrier_is_ipctk_barrier_on_squared_distance():
    floor = FloorPlane(np.array([0.0, -0.1]), np.array([0.0, 1.0]))
    dhat, kappa = 0.05, 3.0
    x = np.array([[0.3, -0.08], [0.1, -0.06], [0.0, 0.5]])  # s = 0.02, 0.04, 0.6
    s = x[:, 1] + 0.1
    expect = kappa * sum(ipctk.barrier(si * si, dhat * dhat) for si in s[:2])
    assert floor_value(floor, x, dhat, kappa) == pytest.approx(expect, rel=1e-13)
    g = floor_gradient(floor, x, dhat, kappa)
    dbdx = [ipctk.barrier_first_derivative(si * si, dhat * dhat) for si in s[:2]]
    assert np.allclose(g[:2, 1], kappa * 2 * s[:2] * dbdx) and not g[2].any() and not g[:, 0].any()
    active, blocks = floor_hessian_blocks(floor, x, dhat, kappa, project=False)
    d2 = [2 * ipctk.barrier_first_derivative(si * si, dhat * dhat)
          + 4 * si * si * ipctk.barrier_second_derivative(si * si, dhat * dhat) for si in s[:2]]
    assert np.array_equal(active, [0, 1]) and np.allclose(blocks[:, 1, 1], kappa * np.array(d2))
    assert floor_value(floor, x - [0, 0.03], dhat, kappa) == np.inf  # vertex 0 behind
    # analytic CCD: vertex 0 moves down by 0.05 through the plane (s0 = 0.02)
    x1 = x.copy()
    x1[0, 1] -= 0.05
    assert floor_max_step(floor, x, x1) == pytest.approx(0.8 * 0.02 / 0.05)
    assert floor_max_step(floor, x, x + [0.0, 1.0]) == 1.0


def test_floor_term_derivatives_and_ccd():
    mesh = grid([[0, 1.0], [0.01, 0.51]], [4, 2], "quad9")
    model = Model(mesh, {"all": NeoHookean(1.0, 0.3)},
                  contact=ContactOptions(dhat=0.02, stiffness=1e4,
                                         floor=((0.0, 0.0), (0.0, 2.0))))
    term = make_contact_term(model)
    rng = np.random.default_rng(2)
    u = 2e-3 * rng.standard_normal(term.n_dofs)
    assert term.n_active(u) > 0 and np.linalg.norm(term.gradient(u)) > 1e-3
    v = rng.standard_normal(u.size)
    assert central_difference(term.value, u, v, 1e-8) == pytest.approx(term.gradient(u) @ v,
                                                                         rel=1e-6)
    fd_g = central_difference(term.gradient, u, v, 1e-8)
    Hv = term.barrier_hessian(u, project=False) @ v
    assert np.linalg.norm(fd_g - Hv) <= 1e-5 * np.linalg.norm(Hv)
    down = np.zeros((mesh.n_nodes, 2))
    down[:, 1] = -0.1  # would put the whole body below the floor
    alpha = term.max_step(u, down.ravel())
    assert 0.0 < alpha < 1.0
    assert term.min_distance(u + alpha * down.ravel()) > 0.0


def test_block_resting_on_the_floor_carries_its_weight():
    """Gravity presses a free block onto the floor: the floor's barrier force is its weight."""
    mesh = grid([[0, 1.0], [0.01, 0.51]], [4, 2], "quad9")
    rho, g = 2.0, 0.1
    model = Model(mesh, {"all": NeoHookean(1.0, 0.3)}, [Clamp("left", (0,))],
                  gravity=Gravity((0.0, -g), {"all": rho}),
                  contact=ContactOptions(floor=((0.0, 0.0), (0.0, 1.0))))
    system = build_potential(model)
    term = system.term("contact")
    result = simulate(system, Schedule("load", 0.0, 1.0, temperature=300.0,
                                       steps=ContinuationOptions(initial_step=0.5)),
                      linear_solver="superlu")
    u = result.steps[-1].displacement.ravel()
    weight = rho * g * 1.0 * 0.5
    assert term.n_active(u) > 0 and 0.0 < term.min_distance(u) < term.dhat
    assert u.reshape(-1, 2)[:, 1].min() < -0.5 * (0.01 - term.dhat)  # it sank onto the floor
    floor_force = term.gradient(u).reshape(-1, 2).sum(axis=0)
    assert floor_force[1] == pytest.approx(-weight, rel=1e-6)
    assert abs(floor_force[0]) < 1e-12


# ----------------------------------------------------------------------------- CCD
@pytest.mark.parametrize("method", ["tight_inclusion", "additive"])
def test_ccd_step_caps_a_move_that_would_interpenetrate(method):
    mesh = two_blocks(0.05, "quad9")
    term = ContactTerm(mesh.points, contact_surface(mesh), 0.01, 1e-4, 100_000,
                       stiffness=1.0, ccd_method=method)
    u = np.zeros(term.n_dofs)
    move = np.zeros((mesh.n_nodes, 2))
    move[mesh.nodes_of("upper_nodes"), 1] = -0.3  # 0.25 into the lower block
    move = move.ravel()
    assert term.has_intersections(u + move)  # non-vacuous: the full step interpenetrates
    alpha = term.max_step(u, move)
    assert 0.0 < alpha < 1.0
    assert not term.has_intersections(u + alpha * move)
    assert term.min_distance(u + alpha * move, within=1.0) > 0.0
    assert term.max_step(u, -move) == 1.0  # moving apart is free


def test_ccd_catches_tunnelling_that_a_static_check_misses():
    mesh = two_blocks(0.05, "quad9")
    term = make_contact_term(block_model(mesh))
    move = np.zeros((mesh.n_nodes, 2))
    move[mesh.nodes_of("upper_nodes"), 1] = -2.5  # straight through, out below
    move = move.ravel()
    u = np.zeros(term.n_dofs)
    assert not term.has_intersections(u + move)
    alpha = term.max_step(u, move)
    assert 0.0 < alpha < 0.05 / 2.5


def test_intersecting_start_is_refused_before_newton():
    mesh = two_blocks(0.05, "quad9")
    term = make_contact_term(block_model(mesh))
    u = np.zeros((mesh.n_nodes, 2))
    u[mesh.nodes_of("upper_nodes"), 1] = -0.3
    with pytest.raises(ConvergenceError, match="passing through"):
        term.begin_solve(u.ravel(), None, lambda: np.zeros(term.n_dofs))


# ---------------------------------------------------------------- adaptive stiffness
def test_adaptive_stiffness_is_the_elastic_stiffness_halfway_into_the_barrier():
    """kappa g''(dhat / 2) equals the elastic stiffness scale (g(d) = b(d^2, dhat^2), its
    second derivative from ipctk's barrier derivatives), whatever forces the solves start
    with: a fresh term at a state in contact has the kappa of one that followed a path there
    (a resumed run goes on with the same barrier)."""
    mesh = two_blocks(0.05, "quad9")
    model = block_model(mesh, dhat=0.02)
    term = make_contact_term(model)
    dhat, d = 0.02, 0.01
    x, D = d * d, dhat * dhat
    d2g = (2 * ipctk.barrier_first_derivative(x, D)
           + 4 * x * ipctk.barrier_second_derivative(x, D))
    assert d2g > 0 and term.stiffness_scale > 0
    assert term.stiffness * d2g == pytest.approx(term.stiffness_scale, rel=1e-12)
    kappa0 = term.stiffness
    assert term.max_stiffness == pytest.approx(100 * kappa0)
    u = active_state(mesh, -0.04)
    assert term.n_active(u) > 0
    g_unit = term.gradient(u) / term.stiffness
    adapted = term.begin_solve(np.zeros(term.n_dofs), None, lambda: np.ones(term.n_dofs))
    adapted = term.begin_solve(u, None, lambda: -7.0 * kappa0 * g_unit, adapted)
    assert term.stiffness == kappa0 == adapted[STIFFNESS_KEY]
    resumed = make_contact_term(model)
    resumed.begin_solve(u, None, lambda: -1e6 * g_unit)
    assert resumed.stiffness == kappa0
    fixed = make_contact_term(block_model(mesh, dhat=0.02, stiffness=3.0))
    assert fixed.begin_solve(u, None, lambda: -g_unit) == {}  # nothing adapts
    assert fixed.stiffness == 3.0


def test_adaptive_stiffness_doubles_while_the_gap_keeps_closing():
    """ipctk.update_barrier_stiffness: below 1e-9 of the bounding-box diagonal and shrinking,
    judged from the numbers the caller hands back (the term keeps no history: a fresh term
    handed the same numbers takes the same kappa)."""
    mesh = two_blocks(0.05, "quad")
    term = make_contact_term(block_model(mesh, dhat=0.02))
    kappa_min, eps = term.stiffness, 1e-9 * term.bbox_diagonal

    def closed_to(gap):
        u = np.zeros((mesh.n_nodes, 2))
        u[mesh.nodes_of("upper_nodes"), 1] = gap - 0.05
        return u.ravel()

    zero = np.zeros(term.n_dofs)
    a = term.begin_solve(zero, None, lambda: zero)
    a = term.begin_solve(closed_to(0.5 * eps), None, lambda: zero, a)  # first time below
    assert term.stiffness == kappa_min == a[STIFFNESS_KEY]
    b = term.begin_solve(closed_to(0.25 * eps), None, lambda: zero, a)
    assert term.stiffness == 2 * kappa_min == b[STIFFNESS_KEY]
    fresh = make_contact_term(block_model(mesh, dhat=0.02))
    assert fresh.begin_solve(closed_to(0.25 * eps), None, lambda: zero, a) == b
    assert fresh.stiffness == 2 * kappa_min
    term.adopt(None)  # a state that adapted nothing: the initial kappa
    assert term.stiffness == kappa_min
    term.adopt(b)
    assert term.stiffness == 2 * kappa_min
    c = term.begin_solve(closed_to(0.25 * eps), None, lambda: zero, b)  # not shrinking
    assert term.stiffness == 2 * kappa_min
    term.begin_solve(closed_to(0.4 * eps), None, lambda: zero, c)  # opening: unchanged
    assert term.stiffness == 2 * kappa_min
    term.begin_solve(closed_to(0.4 * eps), None, lambda: zero)  # no numbers: a path's start
    assert term.stiffness == kappa_min


# ------------------------------------------------------------------------- validation
@pytest.mark.parametrize("options, field", [
    ({"dhat": 0.0}, "contact.dhat"), ({"dhat": -1.0}, "contact.dhat"),
    ({"stiffness": 0.0}, "contact.stiffness"), ({"dhat_relative": np.nan}, "contact.dhat_relative"),
    ({"ccd_tolerance": 0.0}, "contact.ccd_tolerance"),
    ({"ccd_max_iterations": 0}, "contact.ccd_max_iterations"),
    ({"ccd_max_iterations": 2.5}, "contact.ccd_max_iterations"),
    ({"floor": ((0.0, 0.0, 0.0), (0.0, 1.0))}, "contact.floor"),
    ({"floor": ((0.0, 0.0), (0.0, 0.0))}, "contact.floor"),
    ({"floor": ((0.0, 0.5), (0.0, 1.0))}, "contact.floor"),  # floor cuts the body
], ids=lambda x: str(x))
def test_bad_options_raise_config_error(options, field):
    mesh = two_blocks(0.05, "quad")
    with pytest.raises(ConfigError) as err:
        make_contact_term(block_model(mesh, **options))
    assert err.value.field == field


def test_touching_bodies_at_rest_raise_config_error():
    with pytest.raises(ConfigError) as err:
        make_contact_term(block_model(two_blocks(0.0, "quad")))
    assert err.value.field == "mesh"


def test_contact_off_builds_no_contact_term():
    m = rectangle(1, 1, 1, 1, "quad")
    for options in (None, ContactOptions(enabled=False)):
        pot = build_potential(Model(m, {"all": NeoHookean(1.0)}, contact=options))
        assert [t.name for t in pot.terms] == ["elastic"]
    pot = build_potential(Model(m, {"all": NeoHookean(1.0)}, contact=ContactOptions()))
    assert [t.name for t in pot.terms] == ["elastic", "contact"]


# ------------------------------------------------------------------ pressed blocks
def test_pressed_blocks_contact_force_balances_the_applied_load():
    mesh = two_blocks(0.01, "quad9")
    model = Model(mesh, {"lower": NeoHookean(1.0, 0.3), "upper": NeoHookean(2.0, 0.3)},
                  [Clamp("lower_bottom"), Clamp("upper_top", (0,)),
                   Prescribed("upper_top", 1, -0.05)], contact=ContactOptions())
    system = build_potential(model)
    term = system.term("contact")
    distances = []
    hessian = term.hessian

    def recording_hessian(u, load, projected=False, storage="upper"):  # at every iterate
        distances.append(term.min_distance(u, within=1.0))
        return hessian(u, load, projected, storage)

    term.hessian = recording_hessian
    result = simulate(system, Schedule("load", 0.0, 1.0, temperature=300.0,
                                       steps=ContinuationOptions(initial_step=0.25)),
                      linear_solver="superlu")
    assert result.steps[-1].load_factor == 1.0 and len(distances) > 10
    assert min(distances) > 0.0
    upper, top = mesh.nodes_of("upper_nodes"), mesh.nodes_of("upper_top")
    lower = np.setdiff1d(np.arange(mesh.n_nodes), upper)
    bottom = mesh.nodes_of("lower_bottom")
    for state in result.steps:
        u = state.displacement.ravel()
        assert not term.has_intersections(u)
    u = result.steps[-1].displacement.ravel()
    assert term.n_active(u) > 0 and 0.0 < term.min_distance(u) < term.dhat
    reactions = system.reactions(u, LoadState(300.0, 1.0))
    load = reactions[top, 1].sum()
    contact = term.gradient(u).reshape(-1, 2)
    on_upper = contact[upper].sum(axis=0)
    assert abs(load) > 1e-3  # non-vacuous: the blocks are pressed
    assert abs(on_upper[1] - load) <= 1e-6 * abs(load)
    assert abs(contact[lower].sum(axis=0)[1] + on_upper[1]) <= 1e-9 * abs(load)
    assert abs(reactions[bottom, 1].sum() + load) <= 1e-6 * abs(load)


# ------------------------------------------------------------------ rolling bilayer
def bilayer_model(contact: bool) -> Model:
    mesh = grid([[0, 20.0], [0, 0.5, 1.0]], [40, [1, 1]], "quad9")
    return Model(mesh, {"y0": PNIPAMGel.pnipam(), "y1": NeoHookean(0.05, 0.3)},
                 [Clamp("left")], contact=ContactOptions() if contact else None)


def test_bilayer_without_contact_passes_through_itself():
    """The reason for the test below: the free strip rolls into itself."""
    model = bilayer_model(contact=False)
    result = simulate(model, Schedule("temperature", 300.0, 293.0,
                                      steps=ContinuationOptions(initial_step=0.25,
                                                                max_step=0.5)),
                      linear_solver="superlu")
    probe = make_contact_term(bilayer_model(contact=True))
    assert probe.has_intersections(result.steps[-1].displacement.ravel())


def test_bilayer_rolls_past_a_full_turn_onto_itself():
    model = bilayer_model(contact=True)
    mesh = model.mesh
    system = build_potential(model)
    term = system.term("contact")
    distances, energies = [], []
    solve = [0]
    hessian, begin_solve, gradient_and_tangent = (term.hessian, term.begin_solve,
                                                  system.gradient_and_tangent)

    def recording_begin_solve(u, load, force, adapted=None):
        solve[0] += 1
        return begin_solve(u, load, force, adapted)

    def recording_hessian(u, load, projected=False, storage="upper"):  # at every iterate
        distances.append(term.min_distance(u, within=1.0))
        return hessian(u, load, projected, storage)

    def recording_gt(u, load, projected=False, storage="upper"):
        energies.append((solve[0], system.energy(u, load)))
        return gradient_and_tangent(u, load, projected, storage)

    term.begin_solve, term.hessian = recording_begin_solve, recording_hessian
    system.gradient_and_tangent = recording_gt
    result = simulate(system, Schedule("temperature", 300.0, 290.0,
                                       steps=ContinuationOptions(initial_step=0.25,
                                                                 max_step=0.5)),
                      linear_solver="superlu")
    assert result.steps[-1].temperature == 290.0
    tip = np.flatnonzero(np.isclose(mesh.points[:, 0], 20.0))
    bottom, top = tip[np.argmin(mesh.points[tip, 1])], tip[np.argmax(mesh.points[tip, 1])]
    angle = tip_rotation(mesh.points, [s.displacement for s in result.steps], bottom, top)
    assert angle > 370.0  # past a full turn
    u = result.steps[-1].displacement.ravel()
    assert term.n_active(u) > 0  # wrapped onto itself
    assert min(distances) > 0.0 and len(distances) > 100
    assert not any(term.has_intersections(s.displacement.ravel()) for s in result.steps)
    # the total energy never increases over the accepted Newton iterates of a solve
    by_solve: dict[int, list[float]] = {}
    for k, e in energies:
        by_solve.setdefault(k, []).append(e)
    for values in by_solve.values():
        e = np.array(values)
        assert np.all(np.diff(e) <= 1e-12 * np.maximum(1.0, np.abs(e[:-1])))
