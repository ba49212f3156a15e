"""Timoshenko's bilayer formula, the circle-fit curvature, the eigenstrain material, finite-
element bilayer strips against the formula (plane strain, 3D narrow and wide strips, the gel),
and the ``hydrofold timoshenko`` command."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from hydrofold._jax import jax, jnp
from hydrofold.analysis import (bilayer_curvature, bilayer_strip_mesh, bilayer_strip_model,
                                fit_circle, gel_bilayer_chart, gel_timoshenko_curvature,
                                linearize_gel, measure_curvature, result_curvature,
                                strip_curvature, timoshenko_curvature)
from hydrofold.cli import main
from hydrofold.errors import ConfigError
from hydrofold.materials import NeoHookean, neo_hookean_energy
from hydrofold.materials.eigenstrain import (EigenstrainNeoHookean, eigenstrain_admissible,
                                             eigenstrain_energy)
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.mesh import grid
from hydrofold.model import Clamp, Model
from hydrofold.solvers import Schedule, simulate, solve_static

SOLVER = "superlu"  # a few thousand unknowns: the fastest here


# --------------------------------------------------------------------------- the formula

def beam_theory_curvature(a1, a2, E1, E2, e1, e2):
    """Oracle: plane sections, strain eps0 + kappa y (y up from the bottom of layer 2, layer 1
    on top), stress E_i (eps - e_i); zero axial force and zero moment give two linear
    equations for (eps0, kappa). Positive kappa: centre above (towards layer 1)."""
    layers = [(0.0, a2, E2, e2), (a2, a2 + a1, E1, e1)]
    A = np.zeros((2, 2))
    b = np.zeros(2)
    for y0, y1, E, e in layers:
        m0, m1, m2 = y1 - y0, (y1**2 - y0**2) / 2, (y1**3 - y0**3) / 3
        A += E * np.array([[m0, m1], [m1, m2]])
        b += E * e * np.array([m0, m1])
    eps0, kappa = np.linalg.solve(A, b)
    # the strip curls towards layer 1 when it is the less expanding one: centre on top means
    # the strain decreases upwards, kappa_geometric = -d eps / dy
    return -kappa


@pytest.mark.parametrize("h", [0.1, 1.0, 7.0])
def test_equal_layers_give_three_halves(h):
    assert timoshenko_curvature(1.0, 1.0, 1e-3, h) * h == pytest.approx(1.5e-3, rel=1e-14)


@pytest.mark.parametrize("m,n", [(1, 1), (0.5, 3), (2, 0.2), (0.1, 50), (7, 0.01)])
def test_formula_against_beam_theory(m, n):
    a2 = 0.7 / (1 + m)
    a1 = m * a2
    e1, e2 = -2e-4, 8e-4
    oracle = beam_theory_curvature(a1, a2, 2.5 * n, 2.5, e1, e2)
    assert timoshenko_curvature(m, n, e2 - e1, a1 + a2) == pytest.approx(oracle, rel=1e-10)
    assert bilayer_curvature(a1, a2, 2.5 * n, 2.5, e1, e2) == pytest.approx(oracle, rel=1e-10)
    # swapping the layers turns the curvature about (it still curls towards the old layer 1)
    assert timoshenko_curvature(1 / m, 1 / n, e1 - e2, a1 + a2) == pytest.approx(
        -oracle, rel=1e-10)


def test_states_map_moduli_and_mismatch():
    a1, a2, E1, E2, e1, e2, nu1, nu2 = 0.3, 0.6, 2.0, 0.5, 1e-4, 9e-4, 0.1, 0.45
    ps = beam_theory_curvature(a1, a2, E1 / (1 - nu1**2), E2 / (1 - nu2**2),
                               (1 + nu1) * e1, (1 + nu2) * e2)
    plate = beam_theory_curvature(a1, a2, E1 / (1 - nu1), E2 / (1 - nu2), e1, e2)
    args = (a1, a2, E1, E2, e1, e2, nu1, nu2)
    assert bilayer_curvature(*args, state="plane-strain") == pytest.approx(ps, rel=1e-10)
    assert bilayer_curvature(*args, state="plate") == pytest.approx(plate, rel=1e-10)
    assert bilayer_curvature(*args, state="beam") == pytest.approx(
        beam_theory_curvature(a1, a2, E1, E2, e1, e2), rel=1e-10)


@pytest.mark.parametrize("kwargs,field", [
    ({"m": 0.0}, "m"), ({"m": -1.0}, "m"), ({"n": 0.0}, "n"), ({"n": math.inf}, "n"),
    ({"strain_mismatch": math.nan}, "strain"), ({"thickness": 0.0}, "thickness"),
    ({"thickness": "thick"}, "thickness")])
def test_formula_validation(kwargs, field):
    args = {"m": 1.0, "n": 1.0, "strain_mismatch": 1e-3, "thickness": 1.0, **kwargs}
    with pytest.raises(ConfigError) as info:
        timoshenko_curvature(**args)
    assert info.value.field == field
    assert "allowed range" in info.value.message or "expected a number" in info.value.message


def test_state_validation():
    with pytest.raises(ConfigError, match="plane-stress"):
        bilayer_curvature(1, 1, 1, 1, 0, 1e-3, state="plane-stress")
    with pytest.raises(ConfigError) as info:
        bilayer_curvature(1, 1, 1, 1, 0, 1e-3, nu_1=0.5)
    assert info.value.field == "nu"


# --------------------------------------------------------------------------- the circle fit

def arc(radius, center, start, sweep, n):
    t = np.linspace(start, start + sweep, n)
    return np.column_stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)]), t


@pytest.mark.parametrize("sweep", [0.05, 1.0, 5.5], ids=["shallow", "1 rad", "past pi"])
def test_fit_recovers_exact_arc_and_sign(sweep):
    p, t = arc(3.0, (1.0, -2.0), 0.3, sweep, 41)
    fit = measure_curvature(p, parameter=t, trim=0.0)
    assert fit.curvature == pytest.approx(1 / 3.0, rel=1e-9)
    assert np.allclose(fit.center, (1.0, -2.0), atol=1e-8 * 3 / max(sweep, 0.1) ** 2)
    assert fit.residual < 1e-9 and fit.n_points == 41
    assert fit.turning_angle == pytest.approx(sweep, rel=1e-9)
    # followed the other way it turns clockwise: negative
    assert measure_curvature(p, parameter=-t, trim=0.0).curvature == pytest.approx(-1 / 3.0,
                                                                                   rel=1e-9)


def test_gauss_newton_beats_kasa_on_noise():
    rng = np.random.default_rng(0)
    p, t = arc(2.0, (0.0, 0.0), 0.0, 0.8, 200)
    p = p + 0.01 * rng.standard_normal(p.shape)
    center, radius, rms = fit_circle(p)
    A = np.column_stack([p, np.ones(len(p))])
    D, E, F = np.linalg.lstsq(A, -np.sum(p * p, axis=1), rcond=None)[0]
    c_kasa = -0.5 * np.array([D, E])
    r_kasa = math.sqrt(c_kasa @ c_kasa - F)
    rms_kasa = np.sqrt(np.mean((np.linalg.norm(p - c_kasa, axis=1) - r_kasa) ** 2))
    assert rms < rms_kasa  # the geometric fit minimizes the distances
    assert rms == pytest.approx(0.01, rel=0.2)
    assert radius == pytest.approx(2.0, rel=0.05)


def test_trim_projection_and_straight_line():
    p, t = arc(5.0, (0.0, 5.0), -np.pi / 2 - 0.4, 0.8, 81)  # a strip curling up
    x = np.column_stack([p[:, 0], np.linspace(0, 1, 81) ** 2, p[:, 1]])  # width coordinate
    x[:8, 2] += 0.3  # a perturbed end, outside the fitted part with trim 0.1
    x[-8:, 2] -= 0.2
    fit = measure_curvature(x, parameter=t, trim=0.1, plane=(0, 2))
    assert fit.curvature == pytest.approx(0.2, rel=1e-9) and fit.n_points == 65
    assert measure_curvature(x, parameter=t, trim=0.0, plane=(0, 2)).residual > 1e-2
    line = np.column_stack([np.linspace(0, 1, 11), 2 * np.linspace(0, 1, 11)])
    flat = measure_curvature(line)
    assert flat.curvature == 0.0 and flat.radius == math.inf


@pytest.mark.parametrize("kwargs,field", [
    ({"trim": 0.5}, "trim"), ({"trim": -0.1}, "trim"), ({"plane": (0, 0)}, "plane"),
    ({"plane": (0, 3)}, "plane"), ({"parameter": np.arange(3)}, "parameter")])
def test_fit_validation(kwargs, field):
    p, _ = arc(1.0, (0, 0), 0, 1, 10)
    with pytest.raises(ConfigError) as info:
        measure_curvature(p, **kwargs)
    assert info.value.field == field
    with pytest.raises(ConfigError):
        fit_circle(p[:2])


# --------------------------------------------------------------------- the eigenstrain solid

PARAMS = EigenstrainNeoHookean(2.0, 0.3, eigenstrain=0.01, expansion=-1e-3,
                               reference_temperature=300.0).parameters()
P_fn = jax.jit(jax.grad(eigenstrain_energy))


@pytest.mark.parametrize("T", [300.0, 290.0, 312.0])
def test_stress_free_at_the_free_stretch(T):
    s = 1.0 + 0.01 - 1e-3 * (T - 300.0)
    assert np.abs(np.asarray(P_fn(s * jnp.eye(3), T, PARAMS))).max() < 1e-12
    assert float(eigenstrain_energy(s * jnp.eye(3), T, PARAMS)) == pytest.approx(0.0, abs=1e-14)
    assert np.abs(np.asarray(P_fn(jnp.eye(3), T, PARAMS))).max() > 1e-3  # non-vacuous


def test_energy_is_scaled_neo_hookean_and_linear_limit():
    F = jnp.array([[1.02, 0.01, 0.0], [-0.02, 0.97, 0.03], [0.0, 0.01, 1.01]])
    s = 1.01
    assert float(eigenstrain_energy(F, 300.0, PARAMS)) == pytest.approx(
        s**3 * float(neo_hookean_energy(F / s, 300.0, PARAMS)), rel=1e-14)
    # small eigenstrain e at F = I: sigma = -3 K e I, K = E / (3 (1 - 2 nu))
    p = EigenstrainNeoHookean(2.0, 0.3, eigenstrain=1e-6).parameters()
    P = np.asarray(P_fn(jnp.eye(3), 300.0, p))
    assert np.allclose(P, -2.0 / (1 - 0.6) * 1e-6 * np.eye(3), rtol=1e-5, atol=1e-16)


def test_eigenstrain_validation_and_admissibility():
    for kwargs, field in [({"E": 0.0}, "E"), ({"nu": 0.5}, "nu"), ({"eigenstrain": -1.0},
                          "eigenstrain"), ({"expansion": math.nan}, "expansion"),
                          ({"reference_temperature": 0.0}, "reference_temperature"),
                          ({"E": [1.0, -1.0]}, "E")]:
        with pytest.raises(ConfigError) as info:
            EigenstrainNeoHookean(**{"E": 1.0, **kwargs})
        assert info.value.field == f"eigenstrain-neo-hookean.{field}"
    mat = EigenstrainNeoHookean(1.0, expansion=0.1)
    assert mat.eigenstrain_at(295.0) == pytest.approx(-0.5)
    p = mat.parameters()
    assert bool(eigenstrain_admissible(jnp.eye(3), 295.0, p))
    assert not bool(eigenstrain_admissible(jnp.eye(3), 289.0, p))  # free stretch < 0
    assert not bool(eigenstrain_admissible(-jnp.eye(3), 300.0, p))


def test_free_blocks_plane_strain_expand_by_one_plus_nu():
    """FE blocks with eigenstrain e: in 3D free, by 1 + e exactly; in plane strain the
    out-of-plane constraint adds (1 + nu) e to first order, and exactly the root of the
    in-plane stress at F = diag(s, s, 1)."""
    e, nu = 0.02, 0.3
    mat = EigenstrainNeoHookean(1.0, nu, eigenstrain=e)
    p = mat.parameters()

    def free_block(mesh):
        mesh = mesh.with_node_region("origin", lambda X: np.all(np.abs(X) < 1e-9, axis=1))
        cons = [Clamp("origin"), Clamp("left", (0,)), Clamp("bottom", (mesh.dim - 1,))]
        if mesh.dim == 3:
            cons.append(Clamp("front", (1,)))
        u, _ = solve_static(Model(mesh, {"all": mat}, cons), 300.0, linear_solver=SOLVER)
        return u

    u3 = free_block(grid([[0, 1], [0, 1], [0, 1]], [1, 1, 1], "hexahedron"))
    box = grid([[0, 1], [0, 1], [0, 1]], [1, 1, 1], "hexahedron")
    assert np.allclose(u3, e * box.points, atol=1e-10)
    sq = grid([[0, 2], [0, 1]], [2, 1], "quad9")
    u2 = free_block(sq)
    stretch = 1.0 + u2[:, 0].max() / 2.0
    assert np.allclose(u2, (stretch - 1.0) * sq.points, atol=1e-10)

    def in_plane_stress(s):
        return float(P_fn(jnp.diag(jnp.array([s, s, 1.0])), 300.0, p)[0, 0])

    exact = brentq(in_plane_stress, 1.0, 1.1, xtol=1e-15)
    assert stretch == pytest.approx(exact, abs=1e-10)
    assert stretch - 1 == pytest.approx((1 + nu) * e, rel=0.05)  # first order
    assert abs(stretch - 1 - e) > 0.2 * e  # and not e


# ----------------------------------------------------------- FE strips against the formula

def strip(m, n, nu1, nu2, e1, e2, divisions, cell_type="quad9", width=None, length=20.0):
    """Solve a free bilayer strip (h = 1) and fit its bond line (trim 1/4 at each end)."""
    a2 = 1.0 / (1 + m)
    mesh = bilayer_strip_mesh(length, m * a2, a2, *divisions, cell_type=cell_type,
                              width=width)
    model = bilayer_strip_model(mesh, EigenstrainNeoHookean(n, nu1, e1),
                                EigenstrainNeoHookean(1.0, nu2, e2))
    u, res = solve_static(model, 300.0, linear_solver=SOLVER)
    assert res.converged
    fit = strip_curvature(mesh, u, "centerline", trim=0.25, plane=(0, mesh.dim - 1))
    assert fit.residual < 1e-6
    formulas = {s: bilayer_curvature(m * a2, a2, n, 1.0, e1, e2, nu1, nu2, s)
                for s in ("beam", "plane-strain", "plate")}
    return fit.curvature, formulas


CASES = [(1.0, 1.0), (0.5, 3.0), (2.0, 0.2)]


@pytest.mark.parametrize("m,n", CASES, ids=[f"m={m:g},n={n:g}" for m, n in CASES])
def test_plane_strain_strip_matches_plane_strain_timoshenko(m, n):
    """quad9 strips: within 0.2% of Timoshenko with E/(1 - nu^2) and mismatch (1 + nu) e on
    every mesh (the far field, eps = eps0 + kappa y, lies in the quad9 space: the meshes
    agree to 1e-5); the plain beam formula is (1 + nu) = 30% low."""
    errors = []
    for div in [(10, 1, 1), (20, 2, 2), (40, 3, 3)]:
        fe, f = strip(m, n, 0.3, 0.3, 0.0, 1e-3, div)
        errors.append(fe / f["plane-strain"] - 1)
        assert fe / f["beam"] - 1 == pytest.approx(0.3, abs=0.005)
    assert max(abs(x) for x in errors) < 2e-3
    assert np.ptp(errors) < 2e-5
    # the remaining 0.12% is geometric nonlinearity, O(e): ten times smaller at e = 1e-4
    fe, f = strip(m, n, 0.3, 0.3, 0.0, 1e-4, (10, 1, 1))
    assert (fe / f["plane-strain"] - 1) / errors[0] == pytest.approx(0.1, rel=0.05)


def test_bilinear_strips_converge_to_timoshenko():
    """Linear quads lock in bending: the error falls with refinement at order ~2."""
    errors = []
    for div in [(10, 1, 1), (20, 2, 2), (40, 4, 4)]:
        fe, f = strip(1.0, 1.0, 0.3, 0.3, 0.0, 1e-4, div, "quad", length=10.0)
        errors.append(abs(fe / f["plane-strain"] - 1))
    assert errors[0] > 0.2 and errors[-1] < 0.03
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.5)


def test_plane_strain_with_unequal_poisson_ratios():
    """With nu1 != nu2 the moduli E/(1 - nu^2) and mismatch (1+nu2) e2 - (1+nu1) e1 both
    matter: FE within 0.1%; the beam and plate forms are 25% off."""
    for m, n in [(1.0, 1.0), (0.5, 3.0)]:
        fe, f = strip(m, n, 0.1, 0.45, -5e-4, 5e-4, (20, 2, 2))
        assert fe / f["plane-strain"] - 1 == pytest.approx(0.0, abs=1e-3)
        assert fe / f["beam"] - 1 > 0.25 and fe / f["plate"] - 1 > 0.25


def test_3d_narrow_strip_is_a_beam_and_wide_strip_a_plate():
    """hexahedron27 strips. Equal nu: the beam (E) and plate (E/(1-nu)) forms coincide and
    the FE is within 0.3% of them, 23% above plane strain. Unequal nu tells them apart: a
    strip b = h/5 wide follows the beam form (uniaxial stress), b = 4h the plate form
    (free plate, small deflection: equal curvature both ways, equibiaxial stress)."""
    fe, f = strip(0.5, 3.0, 0.3, 0.3, 0.0, 1e-3, (20, 1, 1), "hexahedron27", width=1.0)
    assert fe / f["beam"] - 1 == pytest.approx(0.0, abs=3e-3)
    assert fe / f["plane-strain"] - 1 == pytest.approx(-0.23, abs=0.01)
    fe, f = strip(0.5, 3.0, 0.1, 0.45, -5e-4, 5e-4, (20, 1, 1), "hexahedron27", width=0.2)
    assert abs(fe / f["beam"] - 1) < 0.01 < abs(fe / f["plate"] - 1)
    fe, f = strip(0.5, 3.0, 0.1, 0.45, -5e-4, 5e-4, (20, 1, 1), "hexahedron27", width=4.0)
    assert abs(fe / f["plate"] - 1) < 0.005 < 0.02 < abs(fe / f["beam"] - 1)


def test_strip_mesh_regions_and_validation():
    mesh = bilayer_strip_mesh(4.0, 0.25, 0.5, 4, 1, 2)
    assert np.allclose(mesh.points[mesh.nodes_of("interface"), 1], 0.5)
    assert mesh.nodes_of("pin").size == 1
    assert mesh.cells_of("layer1").size == 4 and mesh.cells_of("layer2").size == 8
    with pytest.raises(ConfigError) as info:
        bilayer_strip_mesh(4.0, 0.5, 0.5, 3, 1, 1, cell_type="quad")  # no mid-span node
    assert info.value.field == "n_length"
    with pytest.raises(ConfigError):
        bilayer_strip_mesh(-1.0, 0.5, 0.5, 4, 1, 1)


# ------------------------------------------------------------------------------ the gel

GEL = PNIPAMGel.pnipam()


def test_gel_linearization():
    lin = linearize_gel(GEL, 300.0)
    assert lin.swelling_strain == pytest.approx(0.0, abs=1e-12)
    E, nu, _, _ = GEL.small_strain_moduli()
    assert (lin.modulus, lin.poisson) == (pytest.approx(E), pytest.approx(nu))
    lin = linearize_gel(GEL, 299.5)
    (s,) = GEL.free_swelling(299.5).stable_stretches
    assert lin.swelling_strain == pytest.approx(s / 1.5 - 1, rel=1e-12)
    assert 0.015 < lin.swelling_strain < 0.025  # the gel is steep near 300 K
    assert lin.plane_strain_swelling_strain == pytest.approx(
        (1 + lin.poisson) * lin.swelling_strain, rel=0.02)


def test_gel_bilayer_curls_towards_passive_layer_as_timoshenko():
    """Gel (bottom) under a passive layer, 300 -> 299.5 K (free swelling strain 2%): the FE
    curvature is within 10% of the linearized plane-strain formula (measured: -1.6% for
    E = 0.05, +4% for E = 1; the gap is O(e), docs/timoshenko.md) and positive: curled
    towards the passive side, which ends up shorter."""
    chart = gel_bilayer_chart([0.05, 1.0], [299.5], length=10.0, divisions=(20, 2, 2))
    assert np.all(chart.fe_curvature > 0) and np.all(chart.formula_curvature > 0)
    assert np.all(np.abs(chart.relative_difference) < 0.10)
    assert chart.relative_difference[0, 0] < 0 < chart.relative_difference[1, 0]
    # the same through the result helper, with the deformed surfaces
    mesh = bilayer_strip_mesh(10.0, 0.5, 0.5, 20, 2, 2)
    result = simulate(bilayer_strip_model(mesh, NeoHookean(0.05, 0.3), GEL),
                      Schedule("temperature", 300.0, 299.5), linear_solver=SOLVER)
    fit = result_curvature(result, "centerline", trim=0.25)
    assert fit.curvature == pytest.approx(chart.fe_curvature[0, 0], rel=1e-6)
    x = mesh.points + result.displacement
    top, bottom = (np.ptp(x[mesh.nodes_of(side), 0]) for side in ("top", "bottom"))
    assert top < 10.0 < bottom
    assert fit.center[1] > 1.0  # the centre of curvature lies beyond the passive layer
    lin = chart.linearizations[0]
    assert chart.formula_curvature[0, 0] == pytest.approx(
        gel_timoshenko_curvature(lin, 0.05, 0.5, 0.5, 0.3))


def test_gel_chart_validation():
    with pytest.raises(ConfigError) as info:
        gel_bilayer_chart([0.05], [299.0, 301.0])
    assert info.value.field == "temperatures"
    with pytest.raises(ConfigError) as info:
        gel_bilayer_chart([0.0], [299.0])
    assert info.value.field == "passive_modulus"


# ------------------------------------------------------------------------------- the CLI

def test_cli_formula(capsys):
    assert main(["timoshenko", "--m", "1", "--n", "1", "--strain", "1e-3", "--thickness",
                 "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["curvature"] == pytest.approx(7.5e-4) and out["radius"] == pytest.approx(1 / 7.5e-4)
    assert main(["timoshenko", "--m", "0.5", "--n", "3", "--strain", "0", "--thickness", "1",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"curvature": 0.0, "radius": None}
    assert main(["timoshenko", "--m", "1", "--n", "1", "--strain", "1e-3", "--thickness",
                 "1"]) == 0
    assert "radius rho = 666.667" in capsys.readouterr().out


@pytest.mark.parametrize("argv,field", [
    (["--m", "0", "--n", "1", "--strain", "1e-3", "--thickness", "1"], "--m"),
    (["--m", "1", "--n", "1", "--strain", "1e-3", "--thickness", "-1"], "--thickness"),
    (["--m", "1", "--n", "1", "--strain", "nan", "--thickness", "1"], "--strain"),
    (["--m", "1", "--n", "1"], "--strain"),
    (["--gel", "--passive-modulus", "-1"], "--passive-modulus"),
    (["--gel", "--plot", "/no/such/dir/x.png"], "--plot"),
    (["--gel", "--plot", "chart.xyz"], "--plot")])
def test_cli_bad_input_exits_2_with_one_line(argv, field, capsys):
    assert main(["timoshenko", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"error: {field}" in err


def test_cli_gel_chart(tmp_path, capsys):
    png = tmp_path / "chart.png"
    assert main(["timoshenko", "--gel", "--passive-modulus", "0.2", "--temperature", "299.5",
                 "--length", "10", "--cells", "20", "--plot", str(png), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert png.stat().st_size > 10_000
    assert out["temperatures"] == [299.5] and out["passive_moduli"] == [0.2]
    assert out["fe_curvature"][0][0] > 0
    assert abs(out["relative_difference"][0][0]) < 0.1
