"""Chi laws as values (docs/gel.md, "Chi laws"): Cai & Suo's law computes exactly what it did
before laws became values; the smooth-step law has the issue's form and sign; a law that is not
linear in T (the implicit temperature search) reproduces every fixed-mu analysis of Cai & Suo's
when it is Cai & Suo's written as a user law; the FE energy, kinetics and the design map take
any law."""

import json

import numpy as np
import pytest

from hydrofold._jax import jax, jnp
from hydrofold.analysis.objectives import TipPosition
from hydrofold.assembly.mixed import MixedGel, SolventBoundary
from hydrofold.cli import main
from hydrofold.errors import ConfigError
from hydrofold.materials import swelling_equilibria
from hydrofold.materials.chi_laws import CAI_SUO, TANH, chi_law, user_chi_law
from hydrofold.materials.design_fields import design_fields, parameter_map, stress_free_mu_jax, with_field
from hydrofold.materials.flory_huggins import GelCoefficients, make_coefficients
from hydrofold.materials.gel import PNIPAMGel, gel_energy, law_energy
from hydrofold.materials.solvent_transport import solvent_content, step_density
from hydrofold.mesh import grid
from hydrofold.model import Clamp, Model
from hydrofold.run.build import build_structure
from hydrofold.run.config import RunFileError, config_from_dict
from hydrofold.design import DesignProblem, MaterialVariable
from hydrofold.run.gel_law import gel_table
from hydrofold.solvers import (ContinuationOptions, History, NewtonOptions, Schedule,
                               TimeSchedule, simulate, simulate_kinetics)
from hydrofold.structures import BUILDERS

GEL = PNIPAMGel.pnipam()
MU = GEL.chemical_potential
F = jnp.asarray([[1.1, 0.2, 0.0], [-0.1, 0.95, 0.05], [0.0, 0.1, 1.05]])

# Values computed by hydrofold at commit 7eef32c (before chi laws were values), same calls.
MAIN = {
    "stress_free_mu": -0.03430455756897634,
    "stress_free_mu_other": -0.20998232806364356,
    "free 0.0 305.5": [1.1446348158004238, 1.4017883689880315, 1.7985475969703963],
    "free mu 284": [1.9358453579784303],
    "free mu 273": [2.0790084242024034],
    "bistable 0.0": [304.73768239151934, 305.80506348307324],
    "maxwell 0.0": 305.38641044305496,
    "eqT": [304.74235627273663, 305.73439764683303, 304.59301794910084, 285.6494320655958],
    "constrained": [2.9092733178511123, -0.009492819162980982],
    "plane": [2.4165260548331906],
    "moduli300": [0.01909870457083215, 0.43240284281241126, 0.04708951620019405,
                  0.006666666666666666],
    "moduli284": [0.01511276534054635, 0.4627988315356976, 0.06770739542338255,
                  0.005165701877366294],
    "W": -0.1396499857277804,
    "P": [-0.0596349297318321, -0.005751470315878122, 0.0006747432046868054,
          0.013502940631756246, -0.0715995068079927, 0.007755508584888192,
          -0.0006747432046868054, 0.004377754292444096, -0.06486015129914476],
    "W_entropic": -0.13359848634624324,
    "content": 0.8164537037037036,
    "step": -0.13947298971383165,
    "pmap_mu": [-0.04406330156898659, -0.034304557568976386, -0.025630292607098017],
    "pmap_nv_mu": [-0.034304557568976386, -0.03060085386527268],
    "dmu_dlambda0": 0.09417903240038826,
    "mixed value": -0.20324856650364265,
    "mixed K": 10.310861918123143,
    "mixed g_mu": [0.009948785803430556, -0.0005370947801542678, 0.0077066868707495306,
                   0.011118998539635973],
    "mixed g_u": [0.004962089523040989, 0.00597834243196075, 0.023683139238247674,
                  0.0022867906357423766],
}


def close(a, b):
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                               rtol=1e-12, atol=1e-15)


# ------------------------------------------------------------------ Cai & Suo: today's numbers
def test_cai_suo_gives_the_numbers_of_before():
    other = GelCoefficients(nv=0.03, a0=-10.0, b0=0.03, a1=12.0, b1=-0.02)
    close(GEL.stress_free_mu(), MAIN["stress_free_mu"])
    close(swelling_equilibria.stress_free_mu(1.7, 295.0, other), MAIN["stress_free_mu_other"])
    close(swelling_equilibria.free_swelling_stretches(305.5, 0.0).stretch_from_dry, MAIN["free 0.0 305.5"])
    close(GEL.free_swelling(284.0).stretch_from_dry, MAIN["free mu 284"])
    close(GEL.free_swelling(273.0).stretch_from_dry, MAIN["free mu 273"])
    close(swelling_equilibria.bistable_range(0.0), MAIN["bistable 0.0"])
    close(swelling_equilibria.maxwell_temperature(0.0), MAIN["maxwell 0.0"])
    close(swelling_equilibria.equilibrium_temperature(np.array([1.2, 1.5, 2.0, 3.0]), 0.0), MAIN["eqT"])
    c = swelling_equilibria.constrained_swelling_stretch(284.0, MU)
    close([c.stretch_from_dry[0], c.constraint_stress[0]], MAIN["constrained"])
    close(swelling_equilibria.plane_strain_swelling_stretch(273.0, MU).stretch_from_dry, MAIN["plane"])
    close(GEL.small_strain_moduli(), MAIN["moduli300"])
    close(GEL.small_strain_moduli(284.0), MAIN["moduli284"])


def test_cai_suo_energy_kinetics_and_design_map_are_those_of_before():
    assert GEL.chi is CAI_SUO and GEL.energy_fn() is gel_energy  # the same compiled kernels
    p = dict(GEL.parameters())
    assert sorted(p) == sorted(["nv", "a0", "b0", "a1", "b1", "lambda0", "mu", "entropic",
                                "t_ref"])
    close(gel_energy(F, 287.0, p), MAIN["W"])
    close(np.asarray(jax.grad(gel_energy)(F, 287.0, p)).ravel(), MAIN["P"])
    close(gel_energy(F, 287.0, dict(p, entropic=1.0)), MAIN["W_entropic"])
    close(solvent_content(F, 290.0, p), MAIN["content"])
    M = jnp.eye(3)[:2, :2] * 0.3
    close(step_density(F, -0.03, jnp.asarray([0.1, -0.2]), 290.0, p, 0.5, M, 0.1),
          MAIN["step"])
    close(parameter_map(GEL, "lambda0", 3)(jnp.asarray([1.4, 1.5, 1.6]))["mu"], MAIN["pmap_mu"])
    close(parameter_map(GEL, "nv", 2)(jnp.asarray([0.01, 0.02]))["mu"], MAIN["pmap_nv_mu"])
    close(jax.grad(stress_free_mu_jax)(1.5, 300.0, GEL.coefficients), MAIN["dmu_dlambda0"])
    # the mixed (u, mu) element of kinetics at a random state
    mesh = grid([[0.0, 2.0], [0.0, 1.0]], [2, 1], "quad9")
    model = Model(mesh, {"all": GEL}, [Clamp("left")])
    gel = MixedGel(model)
    u = 0.03 * np.random.default_rng(0).normal(size=model.dofs.n_dofs)
    mu = gel.uniform_mu() + 0.01 * np.random.default_rng(1).normal(size=gel.n_mu)
    start = gel.start(0.5 * u)
    g_u, g_mu, K = gel.gradient_and_hessian(u, mu, 296.0, start, 0.7, storage="full")
    close(gel.value(u, mu, 296.0, start, 0.7), MAIN["mixed value"])
    close(abs(K).sum(), MAIN["mixed K"])
    close(g_mu[:4], MAIN["mixed g_mu"])
    close(g_u[:4], MAIN["mixed g_u"])


# ------------------------------------------------------------------ the laws themselves
def test_tanh_law_is_the_smooth_step_of_the_issue():
    """chi = (chi_L + chi_H)/2 - (chi_H - chi_L)/2 tanh((T_T - T)/Delta): chi_low when cold (a
    good solvent: swollen), chi_high when warm (collapsed), the mean at T_T."""
    p = {"chi_low": 0.1, "chi_high": 0.7, "transition_temperature": 307.0,
         "transition_width": 5.0}
    T = np.linspace(280.0, 330.0, 11)
    issue = 0.4 - 0.3 * np.tanh((307.0 - T) / 5.0)
    close(TANH(T, 0.3, p), issue)
    assert float(TANH(307.0, 0.2, p)) == pytest.approx(0.4)
    assert float(TANH(257.0, 0.2, p)) == pytest.approx(0.1, abs=1e-8)  # tanh(10)
    assert float(TANH(357.0, 0.9, p)) == pytest.approx(0.7, abs=1e-8)
    gel = PNIPAMGel.pnipam(chi="tanh", lambda0=2.0)
    cold, warm = (gel.free_swelling(T).stretch_from_dry[0] for T in (290.0, 315.0))
    assert cold > 2.0 > warm  # swollen below the transition, collapsed above


def test_tanh_free_swelling_solves_the_closed_form():
    """For a chi that does not depend on phi, mu = ln(1 - phi) + phi + chi phi^2
    + Nv (phi^(1/3) - phi) (Flory-Rehner); the roots found by JAX and brentq satisfy it, and the
    stress-free mu is the closed form at lambda0, T_ref."""
    gel = PNIPAMGel.pnipam(chi="tanh", lambda0=2.0, nv=0.004, transition_width=3.0)
    chi_p = gel.chi_values

    def closed(phi, T):
        chi = float(TANH(T, phi, chi_p))
        return np.log1p(-phi) + phi + chi * phi**2 + 0.004 * (phi ** (1 / 3) - phi)
    assert gel.stress_free_mu() == pytest.approx(closed(2.0 ** -3, 300.0), rel=1e-12)
    for T in (285.0, 304.0, 307.0, 312.0):
        eq = gel.free_swelling(T)
        assert eq.n_equilibria >= 1
        for s in eq.stretch_from_dry:
            assert closed(s ** -3.0, T) == pytest.approx(gel.chemical_potential, abs=1e-13)
    # the temperature of a state is the root of the same equation
    s = np.array([1.4, 1.7, 1.95, 2.5])
    T = swelling_equilibria.equilibrium_temperature(s, gel.chemical_potential, gel.coefficients)
    for si, Ti in zip(s[:3], T[:3]):
        assert closed(si ** -3.0, Ti) == pytest.approx(gel.chemical_potential, abs=1e-12)
    assert np.isnan(T[3])  # that swollen a state would need chi below chi_low: no T


def test_a_law_not_linear_in_t_reproduces_cai_suo_when_it_is_cai_suo():
    """Cai & Suo's chi written as a user law (so that T(phi) is searched, not explicit):
    bistable range, Maxwell temperature, branches and the temperature of a state agree with the
    explicit path to 1e-9 K."""
    law = user_chi_law(CAI_SUO.function, CAI_SUO.defaults, "cai-suo, searched")
    c = make_coefficients(law, 0.01)
    assert not c.law.linear_in_temperature
    lo, hi = swelling_equilibria.bistable_range(0.0, c)
    close_k = dict(rel=0, abs=1e-9)
    assert lo == pytest.approx(MAIN["bistable 0.0"][0], **close_k)
    assert hi == pytest.approx(MAIN["bistable 0.0"][1], **close_k)
    assert swelling_equilibria.maxwell_temperature(0.0, c) == pytest.approx(MAIN["maxwell 0.0"], **close_k)
    np.testing.assert_allclose(swelling_equilibria.equilibrium_temperature([1.2, 1.5, 2.0, 3.0], 0.0, c),
                               MAIN["eqT"], atol=1e-9)
    ref = swelling_equilibria.free_swelling_branches(0.0, 280.0, 320.0, n_points=40)
    got = swelling_equilibria.free_swelling_branches(0.0, 280.0, 320.0, c, n_points=40)
    assert [b.stable for b in got] == [b.stable for b in ref] == [True, False, True]
    for a, b in zip(ref, got):
        np.testing.assert_allclose(b.temperature, a.temperature, atol=1e-9)
        np.testing.assert_allclose(b.stretch_from_dry, a.stretch_from_dry, rtol=1e-9)
    assert swelling_equilibria.bistable_range(MU, c) is None  # continuous at the reference mu


def test_gel_takes_a_law_by_name_and_checks_its_parameters():
    gel = PNIPAMGel.pnipam(chi="tanh", chi_high=0.8, transition_temperature=305.0)
    assert gel.chi is TANH and chi_law("tanh") is TANH
    assert gel.chi_values == {"chi_low": 0.1, "chi_high": 0.8, "transition_temperature": 305.0,
                              "transition_width": 5.0}
    assert set(gel.parameters()) == {"nv", "chi_low", "chi_high", "transition_temperature",
                                     "transition_width", "lambda0", "mu", "entropic", "t_ref"}
    assert gel.energy_fn() is law_energy(TANH) is not gel_energy
    assert design_fields(gel) == ("nv", "lambda0", "chi_low", "chi_high",
                                  "transition_temperature", "transition_width")
    assert with_field(gel, "chi_low", 0.2).chi_values["chi_low"] == 0.2
    with pytest.raises(ConfigError, match=r"gel\.a0: a parameter of the 'cai-suo' chi law"):
        PNIPAMGel.pnipam(chi="tanh", a0=-12.0)
    with pytest.raises(ConfigError, match=r"gel\.chi_hi: unknown gel parameter"):
        PNIPAMGel.pnipam(chi="tanh", chi_hi=0.8)
    with pytest.raises(ConfigError, match=r"transition_width: -1.0 is outside the allowed"):
        PNIPAMGel.pnipam(chi="tanh", transition_width=-1.0)
    with pytest.raises(ConfigError, match=r"chi: unknown chi law 'flory'"):
        PNIPAMGel.pnipam(chi="flory")
    with pytest.raises(ConfigError, match=r"chi_function: chi\(T=300, phi=0.2, params\) failed"):
        user_chi_law(lambda T, phi, p: p["missing"], {"a": 1.0})


def test_tanh_design_map_sets_the_stress_free_mu_by_jax():
    gel = PNIPAMGel.pnipam(chi="tanh", lambda0=2.0)
    values = [0.05, 0.1, 0.2]
    mapped = parameter_map(gel, "chi_low", 3)(jnp.asarray(values))
    for i, v in enumerate(values):
        ref = with_field(gel, "chi_low", v).parameters()
        for key, value in ref.items():
            assert float(mapped[key][i]) == pytest.approx(value, rel=1e-12, abs=1e-15), key
    assert float(mapped["mu"][0]) != pytest.approx(float(mapped["mu"][2]), rel=1e-3)


# ------------------------------------------------------------------ FE and kinetics, any law
def quarter_square(gel, n=2):
    mesh = grid([[0.0, 0.5]] * 2, [n, n], "quad9")
    return Model(mesh, {"all": gel}, [Clamp("xmin", (0,)), Clamp("ymin", (1,))])


def test_fe_block_and_its_kinetics_swell_to_the_tanh_root():
    """A free plane-strain block of the tanh gel heated 300 -> 310 K: the equilibrium solver
    and the long-time state of kinetics (mu a field, the law's own energy in the mixed element)
    both reach the plane-strain root of the law, which is not Cai & Suo's."""
    gel = PNIPAMGel.pnipam(chi="tanh", lambda0=2.0)
    model = quarter_square(gel)
    tight = NewtonOptions(rtol=1e-12, atol=1e-14)
    root = swelling_equilibria.plane_strain_swelling_stretch(310.0, gel.chemical_potential, 2.0,
                                                  gel.coefficients).stretch_from_dry
    assert len(root) == 1
    expected = root[0] / 2.0 - 1.0  # the in-plane strain from the reference
    assert expected < -0.1  # it shrinks
    same_network = PNIPAMGel.pnipam(lambda0=2.0)
    cai_suo = swelling_equilibria.plane_strain_swelling_stretch(
        310.0, same_network.chemical_potential, 2.0).stretch_from_dry[0] / 2.0 - 1.0
    assert abs(cai_suo - expected) > 0.05
    u = simulate(model, Schedule("temperature", 300.0, 310.0, outputs=()), tight).displacement
    corner = int(np.argmax(model.mesh.points.sum(axis=1)))
    np.testing.assert_allclose(u[corner] / 0.5, [expected, expected], rtol=1e-8)
    sched = TimeSchedule(stop=400.0, temperature=History(((0.0, 300.0), (0.0, 310.0))),
                         steps=ContinuationOptions(initial_step=1e-2, grow=1.6, max_step=50.0))
    result = simulate_kinetics(model, sched, tight,
                               boundary=SolventBoundary(sealed=("xmin", "ymin")))
    assert result.steps[3].gel_volume_ratio > (1.0 + expected) ** 2 + 0.05  # it took time
    final = result.steps[-1]
    np.testing.assert_allclose(final.displacement[corner] / 0.5, [expected, expected],
                               rtol=1e-6)
    mu = final.chemical_potential[result.problem.gel.mu_nodes]
    np.testing.assert_allclose(mu, gel.chemical_potential, atol=1e-9)


def test_kinetics_refuses_two_laws_in_one_model():
    mesh = grid([[0.0, 2.0], [0.0, 0.5, 1.0]], [2, [1, 1]], "quad9")
    model = Model(mesh, {"y0": GEL, "y1": PNIPAMGel.pnipam(chi="tanh", name="y1")},
                  [Clamp("left")])
    with pytest.raises(ConfigError, match="share one chi law"):
        MixedGel(model)


def test_adjoint_gradient_of_tanh_parameters():
    """The tanh law's transition temperature and chi_high as design variables of a bilayer's
    gel (through the stress-free mu they set, by JAX): adjoint against central differences."""
    gel = {"type": "gel", "chi": "tanh", "lambda0": 2.0}
    params = dict(length=8.0, layers=[["gel", 0.5, gel], ["polymer", 0.5, 0.05]],
                  clamp="left")
    problem = DesignProblem(
        lambda p: BUILDERS["layered_beam"](smoke=True, **p), params,
        [MaterialVariable("T_t", "gel", "transition_temperature", 300.0, 315.0),
         MaterialVariable("chi_high", "gel", "chi_high", 0.5, 0.9)],
        [TipPosition("right", [6.0, 3.0], 305.0)],
        schedule=Schedule("temperature", 300.0, 305.0, outputs=()),
        linear_solver="superlu")
    out = problem.check_gradient(directions=10)
    assert out.gradient_norm > 0.0
    assert out.passed and out.max_relative_error <= 1e-6, out


# ------------------------------------------------------------------ run files
USER_CHI = '''
import jax.numpy as jnp


def chi(T, phi, p):
    return p["c0"] + p["c1"] * (T - 300.0) + p["c2"] * phi * phi
'''


def test_run_file_chooses_the_law_and_writes_it_back(tmp_path):
    (tmp_path / "my_chi.py").write_text(USER_CHI)
    tables = {
        "tanh": {"type": "gel", "chi": "tanh", "transition_temperature": "33 degC",
                 "transition_width": "2 K", "lambda0": 2.0},
        "user": {"type": "gel", "chi": "user", "chi_module": "my_chi.py",
                 "chi_function": "chi", "chi_params": {"c0": 0.3, "c1": 0.01, "c2": 0.4}},
    }
    for name, table in tables.items():
        cfg = config_from_dict({"structure": {"builder": "heart"}, "materials": {"gel": table}},
                               base_dir=tmp_path)
        gel = build_structure(cfg, smoke=True).model.materials["gel"]
        written = gel_table(gel)
        again = build_structure(config_from_dict(
            {"structure": {"builder": "heart"}, "materials": {"gel": written}},
            base_dir=tmp_path), smoke=True).model.materials["gel"]
        assert again.chi_values == gel.chi_values and again.lambda0 == gel.lambda0
        assert again.stress_free_mu() == gel.stress_free_mu()
    assert gel.chi.source[1] == "chi" and gel.chi_values["c2"] == 0.4
    T, phi = 305.0, 0.3
    assert float(gel.chi(T, phi, gel.chi_values)) == pytest.approx(0.3 + 0.05 + 0.4 * 0.09)
    assert written["chi"] == "user" and written["chi_params"] == {"c0": 0.3, "c1": 0.01,
                                                                  "c2": 0.4}


@pytest.mark.parametrize("table,message", [
    ({"chi": "tanh", "a0": 1.0}, "materials.gel.a0: a parameter of the 'cai-suo' chi law"),
    ({"chi_low": 0.2}, "materials.gel.chi_low: a parameter of the 'tanh' chi law; set chi"),
    ({"chi": "tanh", "chi_module": "x.py"}, "materials.gel.chi_module: only with chi = 'user'"),
    ({"chi": "tanh", "transition_width": -1}, "materials.gel.transition_width: -1 is outside"),
    ({"chi": "flory"}, "materials.gel.chi: input should be 'cai-suo', 'tanh' or 'user'"),
    ({"chi": "user"}, "materials.gel.chi_module: required with chi = 'user'"),
    ({"chi": "user", "chi_module": "my_chi.py", "chi_function": "chai"},
     "materials.gel.chi_function: .* has no function 'chai' \\(did you mean 'chi'\\?\\); "
     "functions: chi"),
    ({"chi": "user", "chi_module": "my_chi.py", "chi_function": "chi", "chi_params": {}},
     r"materials.gel.chi_function: chi\(T=300, phi=0.2, params\) failed: KeyError"),
])
def test_run_file_law_errors_name_the_key(tmp_path, table, message):
    (tmp_path / "my_chi.py").write_text(USER_CHI)
    with pytest.raises(RunFileError, match=message):
        cfg = config_from_dict({"structure": {"builder": "heart"},
                                "materials": {"gel": {"type": "gel", **table}}},
                               base_dir=tmp_path)
        build_structure(cfg, smoke=True)


def test_a_user_law_runs_when_built_once_per_process_and_is_fingerprinted(tmp_path):
    """Reading the run file does not execute the chi module (a resume check, plot); the first
    build does, a second build takes the loaded module; its content is in the fingerprint."""
    from hydrofold.run.fingerprint import fingerprint, named_files

    marker = tmp_path / "ran.txt"
    (tmp_path / "my_chi.py").write_text(
        f"open({str(marker)!r}, 'a').write('x')\n" + USER_CHI)
    data = {"structure": {"builder": "heart"},
            "materials": {"gel": {"type": "gel", "chi": "user", "chi_module": "my_chi.py",
                                  "chi_function": "chi",
                                  "chi_params": {"c0": -0.2, "c1": 0.002, "c2": 0.5}}}}
    cfg = config_from_dict(data, base_dir=tmp_path)
    assert not marker.exists()
    assert named_files(cfg)["materials.gel.chi_module"] == tmp_path / "my_chi.py"
    before = fingerprint(cfg)
    build_structure(cfg, smoke=True)
    build_structure(config_from_dict(data, base_dir=tmp_path), smoke=True)
    assert marker.read_text() == "x"
    (tmp_path / "my_chi.py").write_text((tmp_path / "my_chi.py").read_text() + "\n# edited\n")
    assert fingerprint(cfg) != before


# ------------------------------------------------------------------ hydrofold swell
def test_swell_command_with_the_tanh_law_and_a_run_files_gel(tmp_path, capsys):
    args = ["swell", "--chi", "tanh", "--chi-parameter", "transition_temperature=33degC",
            "chi_high=0.8", "--lambda0", "2", "-T", "290", "310", "--json"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    gel = PNIPAMGel.pnipam(chi="tanh", transition_temperature=306.15, chi_high=0.8,
                           lambda0=2.0)
    assert report["chi"] == "tanh" and report["chi_parameters"]["chi_high"] == 0.8
    assert report["mu"] == pytest.approx(gel.stress_free_mu(), rel=1e-12)
    for pt in report["points"]:
        assert pt["stretch_from_dry"] == pytest.approx(
            list(gel.free_swelling(pt["temperature"]).stretch_from_dry), rel=1e-12)
    (tmp_path / "my_chi.py").write_text(USER_CHI)
    (tmp_path / "gel.toml").write_text(
        '[materials.g]\ntype = "gel"\nchi = "user"\nchi_module = "my_chi.py"\n'
        'chi_function = "chi"\nchi_params = {c0 = 0.3, c1 = 0.01, c2 = 0.4}\nlambda0 = 1.8\n')
    assert main(["swell", "--gel", str(tmp_path / "gel.toml"), "-T", "300", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["chi"] == "user:chi" and report["lambda0"] == 1.8
    assert report["points"][0]["stretch_from_reference"] == pytest.approx([1.0], rel=1e-12)


@pytest.mark.parametrize("args,message", [
    (["--chi", "tanh", "--chi-parameter", "chi_hi=0.8"], "--chi-parameter: 'chi_hi=0.8': "
                                                         "expected NAME=VALUE"),
    (["--chi", "tanh", "--chi-parameter", "transition_width=-2"],
     "--chi-parameter.transition_width: -2.0 is outside the allowed range"),
    (["--chi-parameter", "a0=1"], "--chi-parameter: the 'cai-suo' law takes its coefficients"),
    (["--gel", "missing.toml"], "--gel: no such file"),
])
def test_swell_command_law_errors(args, message, capsys):
    assert main(["swell", "-T", "300", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
