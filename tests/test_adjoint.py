"""Adjoint gradients through gel, gravity and contact against central finite differences.

Every check: forward solves converged to round-off (``TIGHT_NEWTON``), the difference step
chosen by a sweep, 10 random directions, relative error at most 1e-6; non-vacuous (gradient
norm > 0, contact pairs active where contact is the point, the contact term's share of the
sensitivity non-zero). Smoke-size structures here; the full-size ones are marked slow.
"""

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from hydrofold._jax import jax
from hydrofold.analysis.objectives import (ClosureGap, CurveDistance, FoldAngles, NodeDistance,
                                           TipPosition, TipRotation, beam_rotations, evaluate,
                                           spiral)
from hydrofold.analysis.shapes import measure, section_rotations
from hydrofold.assembly import ElasticEnergy
from hydrofold.assembly.sensitivity import ResidualSensitivity
from hydrofold.design import (CellField, DesignProblem, MaterialVariable, StructureVariable,
                              TotalVariation, WarmStart)
from hydrofold.materials import NeoHookean, PNIPAMGel
from hydrofold.materials.design_fields import parameter_map, stress_free_mu_jax, with_field
from hydrofold.materials.swelling_equilibria import free_swelling_stretches
from hydrofold.mesh import Mesh, box
from hydrofold.model import Clamp, Model
from hydrofold.solvers import ContinuationOptions, Schedule, build_potential, simulate
from hydrofold.structures import BUILDERS, Structure
from hydrofold.structures.structure import MeshGeometry

TOL = 1e-6


def checked(problem: DesignProblem, **kw) -> dict:
    out = problem.check_gradient(**kw)
    print(f"gradient check: step {out.step:g}, max relative error "
          f"{out.max_relative_error:.2e}, |gradient| {out.gradient_norm:.3g}")
    assert out.gradient_norm > 0.0
    assert out.directions == 10
    assert out.max_relative_error <= TOL, out.to_json()
    return out


# --------------------------------------------------------------------------- the pieces
@pytest.mark.parametrize("field,values", [("lambda0", [1.4, 1.5, 1.6]),
                                          ("nv", [0.005, 0.01, 0.02])])
def test_gel_parameter_map_matches_the_material(field, values):
    gel = PNIPAMGel.pnipam()
    mapped = parameter_map(gel, field, 3)(np.asarray(values))
    for i, v in enumerate(values):
        ref = with_field(gel, field, v).parameters()
        for key, value in ref.items():
            assert float(mapped[key][i]) == pytest.approx(value, rel=1e-12, abs=1e-15), key
    # the stress-free mu moves with lambda0 (so the map is not a copy of the field)
    assert float(mapped["mu"][0]) != pytest.approx(float(mapped["mu"][2]), rel=1e-3)
    assert stress_free_mu_jax(1.5, 300.0, gel.coefficients) == pytest.approx(-0.03430, abs=5e-6)


def test_neo_hookean_map_is_lame_from_young_by_jax():
    m = NeoHookean(E=0.5, nu=0.3)
    jac = jax.jacfwd(lambda E: parameter_map(m, "E", 2)(E)["shear_modulus"])(np.array([0.5, 3.]))
    np.testing.assert_allclose(np.diag(np.asarray(jac)), 1.0 / 2.6, rtol=1e-14)


def test_residual_sensitivities_against_finite_differences():
    """The JAX cell sums equal the numba residual; their derivatives in a cell's parameters
    and in the reference coordinates match differences of the numba residual (reduced
    integration of the volumetric part, gravity)."""
    s = BUILDERS["heart_gravity"](smoke=True, support="mid")
    model = replace(s.model, volumetric_integration="reduced")
    rng = np.random.default_rng(0)
    u = 0.05 * rng.standard_normal(model.dofs.n_dofs)
    lam = rng.standard_normal(model.dofs.n_dofs)
    lam[model.dofs.prescribed] = 0.0
    T = 290.0
    sens = ResidualSensitivity(model)
    work = ElasticEnergy(model).internal_force(u, T) @ lam
    assert sens.residual_work(u, T, lam) == pytest.approx(work, rel=1e-12)
    h = 1e-6
    ends = model.materials["ends"]
    n = model.mesh.cells_of("ends").size
    E = np.full(n, 0.05)
    dE = np.zeros(n)
    dE[3] = 1.0

    def work_E(values):
        m = replace(model, materials={**model.materials, "ends": with_field(ends, "E", values)})
        return ElasticEnergy(m).internal_force(u, T) @ lam
    fd = (work_E(E + h * dE) - work_E(E - h * dE)) / (2 * h)
    _, vjp = jax.vjp(parameter_map(ends, "E", n), E)
    ad = float(vjp(sens.parameters(u, T, lam)["ends"])[0][3])
    assert ad == pytest.approx(fd, rel=1e-6) and abs(ad) > 1e-3

    dX = rng.standard_normal(model.mesh.points.shape)
    gravity = build_potential(model).term("gravity")

    def work_X(points):
        mesh = Mesh(points, model.mesh.cells, model.mesh.cell_type, model.mesh.cell_regions,
                    model.mesh.facet_regions, model.mesh.node_regions)
        p = build_potential(replace(model, mesh=mesh))
        return p.gradient(u, T) @ lam
    fd = (work_X(model.mesh.points + h * dX) - work_X(model.mesh.points - h * dX)) / (2 * h)
    ad = np.sum((sens.elastic_coordinates(u, T, lam) + sens.gravity_coordinates(lam)) * dX)
    assert ad == pytest.approx(fd, rel=1e-6)
    assert np.any(sens.gravity_coordinates(lam)) and gravity is not None


def rolled(structure, radius: float) -> np.ndarray:
    """The displacement that rolls a beam along x about the circle of ``radius`` below it
    (the section at x turns by x / radius): a cheap state past half a turn and more."""
    X = structure.mesh.points
    r = radius - X[:, 1]
    phi = X[:, 0] / radius
    x = np.stack([r * np.sin(phi), radius - r * np.cos(phi)], axis=1)
    return x - X


def test_differentiable_measures_equal_the_shape_measures():
    s = BUILDERS["hinged_square"](smoke=True)
    X = s.mesh.points
    u = rolled(s, 30.0)
    m = measure(s, u, surface_distance=False)
    fold = FoldAngles(90.0, 284.0).prepare(s)
    np.testing.assert_allclose(FoldAngles.angles(fold, X + u, X), m["hinge_angles_deg"],
                               atol=1e-10)
    assert min(m["hinge_angles_deg"]) > 10.0  # not a trivial state
    value, _, _ = evaluate(fold, X + u, X)
    assert value == pytest.approx(np.mean((np.array(m["hinge_angles_deg"]) - 90.0) ** 2))
    # section rotations (unwrapped) as in the measures, on a strip rolled 1.6 turns
    b = BUILDERS["heart"](smoke=True)
    from hydrofold.analysis.shapes import _stations
    _, bot, top = _stations(b.mesh.points, np.arange(b.mesh.n_nodes), 0.0, 1.0)
    ub = rolled(b, 25.0 / (3.2 * np.pi))
    ref = section_rotations(b.mesh.points, ub, bot, top, origin=13)
    ours = beam_rotations(b.mesh.points + ub, b.mesh.points, bot, top, 13)
    np.testing.assert_allclose(np.asarray(ours), ref, atol=1e-12)
    assert np.ptp(ref) > 3 * np.pi  # rolled past a turn and a half: the unwrap is exercised


# --------------------------------------------------------------------------- gradient checks
def heart_problem(builder="heart", variables=None, objective=None, params=None):
    s = BUILDERS[builder](smoke=True, **(params or {}))
    result = simulate(s.model, s.schedule, linear_solver="superlu")
    target = {round(st.temperature, 6): s.mesh.points + st.displacement
              for st in result.outputs}
    variables = variables or [MaterialVariable("E_centre", "centre", "E", 0.01, 10.0, True,
                                               0.5),
                              MaterialVariable("E_ends", "ends", "E", 0.01, 10.0, True, 0.5)]
    objective = objective or [NodeDistance(target[284.0], 284.0)]
    return DesignProblem(lambda p: BUILDERS[builder](smoke=True, **p), params or {},
                         variables, objective, linear_solver="superlu"), target


def test_gradient_region_moduli_on_the_heart():
    problem, _ = heart_problem()
    checked(problem)


def test_gradient_cell_field_on_a_bilayer_strip_two_temperatures():
    params = dict(length=10.0, layers=[["gel", 0.5, "gel"], ["polymer", 0.5, 0.05]],
                  clamp="left")
    problem = DesignProblem(
        lambda p: BUILDERS["layered_beam"](smoke=True, **p), params,
        [CellField("rho", "polymer", 0.02, 1.0, "simp", 3.0, filter_radius=1.5)],
        [TipPosition("right", [6.0, 4.0], 296.0),
         CurveDistance(spiral((0.1, 0.4), 10.0, (0.0, 0.5)), 292.0, (1, 0.5),
                       match_ends=True)],
        penalties=[TotalVariation("rho", 1e-2)], linear_solver="superlu")
    problem.z0 = np.linspace(0.3, 0.7, problem.n)
    assert problem.n == 10
    assert sp.issparse(problem._filters["rho"])  # held sparse, chained by its transpose
    checked(problem)


def test_gradient_layer_thickness_moves_the_mesh():
    params = dict(length=10.0, layers=[["gel", 0.5, "gel"], ["polymer", 0.5, 0.05]],
                  clamp="left")
    problem = DesignProblem(
        lambda p: BUILDERS["layered_beam"](smoke=True, **p), params,
        [StructureVariable("gel", "layers[0][1]", 0.2, 1.0),
         StructureVariable("polymer", "layers[1][1]", 0.2, 1.0, True)],
        [TipPosition("right", [6.0, 4.0], 294.0), TipRotation(120.0, 292.0)],
        linear_solver="superlu")
    dX = problem.coordinate_map(problem.variables[0], params)
    assert np.ptp(dX[:, 1]) == pytest.approx(1.0) and not np.any(dX[:, 0])  # moves y only
    checked(problem)


def test_gradient_hinge_width_and_depth_with_contact_active():
    """The hinged square closing on itself: the free end rests on the clamped portion, held
    by the barrier, at both output temperatures of the objective."""
    problem = DesignProblem(
        lambda p: BUILDERS["hinged_square"](smoke=True, **p),
        dict(hinge_width=3.2, hinge_depth=0.7),
        [StructureVariable("width", "hinge_width", 2.0, 4.0),
         StructureVariable("depth", "hinge_depth", 0.5, 0.74)],
        [FoldAngles(90.0, 284.0), ClosureGap(284.0, 100.0), FoldAngles(60.0, 292.0)],
        linear_solver="superlu")
    out = checked(problem)
    ev = problem.evaluate(problem.z0, gradient=False)
    structure = problem.structure(problem.values(problem.z0))
    contact = build_potential(structure.model).term("contact")
    u = structure.model.dofs.full(ev.states[284.0])
    assert contact.n_active(u) > 0
    assert out.base.forward in ("warm", "path")


def test_gradient_heart_on_its_floor_with_gravity():
    """heart-gravity on its floor: floor and self-contact active, gravity on, moduli and a
    segment length (mesh moving), two output temperatures."""
    problem, target = heart_problem(
        "heart_gravity",
        [MaterialVariable("E_centre", "centre", "E", 0.01, 10.0, True),
         MaterialVariable("E_ends", "ends", "E", 0.01, 10.0, True),
         StructureVariable("end", "end_length", 6.0, 9.0)],
        None, dict(end_length=7.5))
    problem = DesignProblem(problem.build, problem.params, problem.variables,
                            [NodeDistance(target[284.0] * 1.1, 284.0),
                             NodeDistance(target[292.0] * 0.9, 292.0)], linear_solver="superlu")
    ev = problem.evaluate(problem.z0, gradient=False)
    structure = problem.structure(problem.values(problem.z0))
    contact = build_potential(structure.model).term("contact")
    assert contact.n_active(structure.model.dofs.full(ev.states[284.0])) > 0
    checked(problem)


@pytest.mark.slow
def test_gradient_full_size_hinged_square_and_heart():
    problem = DesignProblem(
        lambda p: BUILDERS["hinged_square"](**p), dict(hinge_width=2.9, hinge_depth=0.75),
        [StructureVariable("width", "hinge_width", 2.0, 4.0),
         StructureVariable("depth", "hinge_depth", 0.65, 0.85)],
        [FoldAngles(90.0, 284.0), ClosureGap(284.0, 100.0)])
    checked(problem)
    s = BUILDERS["heart"]()
    result = simulate(s.model, s.schedule)
    target = s.mesh.points + result.outputs[-1].displacement
    problem = DesignProblem(
        lambda p: BUILDERS["heart"](**p), {},
        [MaterialVariable("E_centre", "centre", "E", 0.01, 10.0, True, 0.5),
         MaterialVariable("E_ends", "ends", "E", 0.01, 10.0, True, 0.5)],
        [NodeDistance(target, 284.0)])
    checked(problem)


def test_gradient_gel_parameters_of_a_region():
    """lambda0 and Nv of the gel layer (each also sets the stress-free mu, through the JAX
    parameter map)."""
    params = dict(length=8.0, layers=[["gel", 0.5, "gel"], ["polymer", 0.5, 0.05]],
                  clamp="left")
    problem = DesignProblem(
        lambda p: BUILDERS["layered_beam"](smoke=True, **p), params,
        [MaterialVariable("lambda0", "gel", "lambda0", 1.3, 1.7),
         MaterialVariable("nv", "gel", "nv", 0.005, 0.02, True)],
        [TipPosition("right", [5.0, 3.0], 296.0)], linear_solver="superlu")
    checked(problem)


def test_gradient_check_at_a_jump_of_the_cell_count_takes_the_one_sided_difference():
    """The hinge at smoke size spreads round(8 + width) cells along: 10 at width 2.5, 11 just
    above. At 2.5 every step that widens the hinge changes the mesh, so each direction is
    differenced on the side that keeps it (second order, one-sided), as the adjoint's dX/dv is
    one-sided there; a wrong one-sided formula would miss the tolerance."""
    problem = DesignProblem(
        lambda p: BUILDERS["hinge"](smoke=True, **p), dict(hinge_width=2.5),
        [StructureVariable("width", "hinge_width", 2.0, 3.0),
         MaterialVariable("E", "polymer", "E", 0.5, 2.0, True)],
        [FoldAngles(40.0, 296.0)], schedule=replace(BUILDERS["hinge"](smoke=True).schedule,
                                                     stop=296.0, outputs=()),
        linear_solver="superlu")
    out = checked(problem)
    assert "backward" in out.schemes or "forward" in out.schemes
    assert any(s != "central" for _, _, s in out.sweep)


# --------------------------------------------------------------------------- warm starts
def _gel_cube(params):
    """A free gel cube at mu = 0 (one hex8, symmetry supports), heated 300 -> 305 K: 305 K
    lies in its bistable range, where the free-swelling equation has three roots (swollen,
    middle, collapsed), the middle one unstable; the path from 300 K stays swollen."""
    gel = PNIPAMGel.pnipam(mu=0.0, nv=params.get("nv", 0.01))
    mesh = box(1.0, 1.0, 1.0, 1, 1, 1, "hexahedron")
    model = Model(mesh, {"all": gel}, [Clamp("left", (0,)), Clamp("front", (1,)),
                                       Clamp("bottom", (2,))])
    schedule = Schedule("temperature", 300.0, 305.0, path="plain",
                        steps=ContinuationOptions(initial_step=0.5, max_step=0.5))
    return Structure("gel cube", model, schedule, MeshGeometry("cube"))


def test_a_warm_start_on_another_branch_falls_back_to_the_path():
    base = _gel_cube({})
    X = base.mesh.points
    problem = DesignProblem(_gel_cube, {}, [MaterialVariable("nv", "all", "nv", 0.005, 0.02,
                                                             True)],
                            [NodeDistance(1.2 * X, 305.0)], linear_solver="superlu")
    path = problem.evaluate(problem.z0)
    swollen, middle, collapsed = sorted(free_swelling_stretches(305.0, 0.0)
                                        .stretch_from_reference(1.5), reverse=True)
    dofs = base.model.dofs
    corner = np.argmax(X.sum(axis=1))
    u = dofs.full(path.states[305.0]).reshape(X.shape)
    assert path.forward == "path" and 1.0 + u[corner, 0] == pytest.approx(swollen, abs=1e-8)
    assert path.stability[305.0].stable

    def warm(stretch, reference):
        states = {305.0: ((stretch - 1.0) * X).ravel()[dofs.free]}
        return WarmStart(dofs.n_free, states, path.warm.force_scale, reference)

    # on the path's own branch the warm start is taken
    again = problem.evaluate(problem.z0, warm=warm(swollen, path.warm.reference))
    assert again.forward == "warm"
    assert again.objective == pytest.approx(path.objective, rel=1e-10)
    # a chain of warm starts that drifted to the collapsed branch (Newton converges there,
    # a stable state): too far from the last path evaluation's state, so the path again
    drifted = problem.evaluate(problem.z0, warm=warm(collapsed, path.warm.reference))
    assert drifted.forward == "path"
    assert drifted.objective == pytest.approx(path.objective, rel=1e-10)
    # a warm start (here with no reference to compare with) whose Newton solve converges to
    # the unstable middle root: refused for its stability, so the path again
    unstable = problem.evaluate(problem.z0, warm=warm(middle, None))
    assert unstable.forward == "path" and unstable.stability[305.0].stable
    assert unstable.objective == pytest.approx(path.objective, rel=1e-10)
    # ... where taken as it is (no gradient asked, so no stability), it is the middle root
    taken = problem.evaluate(problem.z0, gradient=False, warm=warm(middle, None))
    u = dofs.full(taken.states[305.0]).reshape(X.shape)
    assert taken.forward == "warm" and 1.0 + u[corner, 0] == pytest.approx(middle, abs=1e-8)
