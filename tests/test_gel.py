"""The PNIPAM gel energy: reference state, stationarity at the free-swelling root, derivatives,
small-strain moduli, admissibility guard, validation."""

import math

import numpy as np
import pytest

from hydrofold._jax import jax, jnp
from hydrofold.errors import ConfigError
from hydrofold.materials import swelling_equilibria
from hydrofold.materials.base import Material, broadcast_parameters
from hydrofold.materials.flory_huggins import CAI_SUO_2011, GelCoefficients
from hydrofold.materials.gel import ENTROPIC_FACTOR_DEFAULT, PNIPAMGel, gel_admissible, gel_energy

GEL = PNIPAMGel.pnipam()
GEL_ENTROPIC = PNIPAMGel.pnipam(entropic_factor=True)
P = jax.jit(jax.grad(gel_energy))
A_FN = jax.jit(jax.hessian(gel_energy))


def params(gel=GEL):
    return gel.parameters()


def test_preset_values_and_protocol():
    g = PNIPAMGel.pnipam()
    assert (g.a0, g.b0, g.a1, g.b1) == (-12.947, 0.04496, 17.92, -0.0569)
    assert (g.nv, g.lambda0, g.reference_temperature) == (0.01, 1.5, 300.0)
    assert g.mu is None and g.name == "gel" and g.density == 0.0
    assert g.entropic_factor is ENTROPIC_FACTOR_DEFAULT is False
    assert isinstance(g, Material)
    p = g.parameters()
    assert set(p) == {"nv", "lambda0", "a0", "b0", "a1", "b1", "mu", "entropic", "t_ref"}
    assert all(isinstance(v, float) for v in p.values())
    assert p["entropic"] == 0.0 and params(GEL_ENTROPIC)["entropic"] == 1.0
    assert broadcast_parameters(g, 4)["mu"].shape == (4,)
    assert PNIPAMGel.pnipam(nv=0.02).nv == 0.02


def test_coefficients_property():
    assert GEL.coefficients == CAI_SUO_2011 and PNIPAMGel() == GEL
    other = PNIPAMGel.pnipam(nv=0.02, b1=-0.06)
    assert other.coefficients == GelCoefficients(nv=0.02, b1=-0.06)
    p = other.parameters()
    assert (p["nv"], p["b1"]) == (0.02, -0.06)
    assert other.stress_free_mu() == swelling_equilibria.stress_free_mu(1.5, 300.0, other.coefficients)


def test_stress_free_mu():
    assert round(GEL.stress_free_mu(), 4) == -0.0343
    assert GEL.stress_free_mu() == pytest.approx(-0.03430, abs=5e-6)
    assert GEL.chemical_potential == GEL.stress_free_mu()
    assert PNIPAMGel.pnipam(mu=-0.05).chemical_potential == -0.05
    # The paper's printed B0 = 0.0449 instead of Cai & Suo's 0.04496:
    assert round(PNIPAMGel.pnipam(b0=0.0449).stress_free_mu(), 4) == -0.0359


@pytest.mark.parametrize("gel", [GEL, GEL_ENTROPIC], ids=["s=1", "s=T/Tref"])
def test_zero_stress_at_reference(gel):
    stress = np.asarray(P(jnp.eye(3), 300.0, params(gel)))
    assert np.abs(stress).max() < 1e-10
    # non-vacuous: away from T_ref the reference is prestressed
    assert np.abs(np.asarray(P(jnp.eye(3), 290.0, params(gel)))).max() > 1e-4


@pytest.mark.parametrize("gel", [GEL, GEL_ENTROPIC], ids=["s=1", "s=T/Tref"])
@pytest.mark.parametrize("T", [273.0, 284.0, 295.0, 303.0, 310.0])
def test_isotropic_stationarity_at_free_swelling_root(gel, T):
    (s,) = gel.free_swelling(T).stretch_from_reference(gel.lambda0)
    stress = np.asarray(P(s * jnp.eye(3), T, params(gel)))
    assert np.abs(stress).max() < 1e-10
    wrong = np.asarray(P(1.01 * s * jnp.eye(3), T, params(gel)))
    assert np.abs(wrong).max() > 1e-5


def test_literal_paper_equation_gives_other_mu():
    """Eq. (2) of the paper taken literally, -(J-1) ln(J/(J-1)) - chi/J, differs from the
    Flory-Rehner form by +chi; with chi(phi) that moves the stress-free mu to +0.0403."""
    c = CAI_SUO_2011
    lam0, T, nv = 1.5, 300.0, 0.01

    def mixing(Jd, literal):
        phi = 1.0 / Jd
        chi = c.a0 + c.b0 * T + (c.a1 + c.b1 * T) * phi
        if literal:
            return -((Jd - 1.0) * jnp.log(Jd / (Jd - 1.0)) + chi / Jd)
        return (Jd - 1.0) * jnp.log1p(-phi) + chi * (1.0 - phi)

    def wd_iso(Jd, literal):  # Wd at the isotropic stretch, mu = 0
        lam = Jd ** (1.0 / 3.0)
        return 0.5 * nv * (3 * lam**2 - 3 - 2 * jnp.log(Jd)) + mixing(Jd, literal)

    mu_of = {lit: float(jax.grad(wd_iso)(lam0**3, lit)) for lit in (False, True)}
    assert mu_of[False] == pytest.approx(swelling_equilibria.stress_free_mu(lam0, T), abs=1e-13)
    assert round(mu_of[False], 4) == -0.0343
    assert round(mu_of[True], 4) == 0.0403


@pytest.mark.parametrize("gel", [GEL, GEL_ENTROPIC], ids=["s=1", "s=T/Tref"])
def test_gradient_against_finite_differences(gel):
    rng = np.random.default_rng(1)
    F = np.eye(3) * 1.1 + 0.08 * rng.standard_normal((3, 3))
    T = 287.0
    p = params(gel)
    grad = np.asarray(P(jnp.asarray(F), T, p))
    h = 1e-6
    fd = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            dF = np.zeros((3, 3))
            dF[i, j] = h
            fd[i, j] = (float(gel_energy(F + dF, T, p)) - float(gel_energy(F - dF, T, p))) / (2 * h)
    assert np.linalg.norm(grad) > 1e-3
    assert np.allclose(grad, fd, atol=1e-8, rtol=1e-6)


def test_tangent_against_finite_differences_and_symmetric():
    rng = np.random.default_rng(2)
    F = jnp.asarray(np.eye(3) * 0.95 + 0.05 * rng.standard_normal((3, 3)))
    p, T = params(), 296.0
    A = np.asarray(A_FN(F, T, p)).reshape(9, 9)
    h = 1e-6
    fd = np.zeros((9, 9))
    for k in range(9):
        dF = np.zeros(9)
        dF[k] = h
        dF = jnp.asarray(dF.reshape(3, 3))
        fd[:, k] = (np.asarray(P(F + dF, T, p)) - np.asarray(P(F - dF, T, p))).ravel() / (2 * h)
    assert np.linalg.norm(A) > 1e-3
    assert np.allclose(A, fd, atol=1e-7, rtol=1e-5)
    assert np.allclose(A, A.T, atol=1e-12)


def test_tangent_at_reference_gives_network_shear_and_bulk_modulus():
    A = np.asarray(A_FN(jnp.eye(3), 300.0, params()))
    G = GEL.nv / GEL.lambda0
    assert A[0, 1, 0, 1] == pytest.approx(G, rel=1e-10)
    assert GEL.network_shear_modulus() == pytest.approx(0.0066667, abs=1e-7)
    # Hand-derived oracle: K = -phi0 dmu_eq/dphi at phi0 = lambda0^-3.
    c, phi, T, nv = CAI_SUO_2011, 1.5**-3, 300.0, 0.01
    chi0, chi1 = c.a0 + c.b0 * T, c.a1 + c.b1 * T
    dmu = (-1 / (1 - phi) + 1 + 2 * (chi0 - chi1) * phi + 6 * chi1 * phi**2
           + nv * (phi ** (-2 / 3) / 3 - 1))
    K = -phi * dmu
    lam = A[0, 0, 1, 1]
    assert lam + 2 * G / 3 == pytest.approx(K, rel=1e-9)
    E, nu, K2, G2 = GEL.small_strain_moduli()
    assert (K2, G2) == (pytest.approx(K, rel=1e-9), pytest.approx(G, rel=1e-10))
    assert E == pytest.approx(9 * K * G / (3 * K + G), rel=1e-9)
    assert E == pytest.approx(2 * G * (1 + nu), rel=1e-9)
    assert 0.0 < nu < 0.5 and 0.015 < E < 0.025


@pytest.mark.parametrize("T", [290.0, 273.0])
def test_small_strain_moduli_about_swollen_state(T):
    E, nu, K, G = GEL.small_strain_moduli(T)
    (lam,) = GEL.free_swelling(T).stretch_from_dry
    assert G == pytest.approx(GEL.nv / lam, rel=1e-9)
    E2, nu2, K2, G2 = GEL_ENTROPIC.small_strain_moduli(T)
    assert (E2, nu2) == (pytest.approx(E * T / 300.0, rel=1e-9), pytest.approx(nu, rel=1e-9))


def test_entropic_factor_scales_energy():
    F = jnp.diag(jnp.array([1.1, 1.0, 0.97]))
    for T in (284.0, 300.0, 310.0):
        on = float(gel_energy(F, T, params(GEL_ENTROPIC)))
        off = float(gel_energy(F, T, params(GEL)))
        assert on == pytest.approx(off * T / 300.0, rel=1e-13)


@pytest.mark.parametrize("F", [0.5 * np.eye(3), np.diag([1.0, 1.0, -1.0]),
                               (1.0 / 1.5) * np.eye(3), np.zeros((3, 3))],
                         ids=["below-dry", "inverted", "exactly-dry", "collapsed"])
def test_admissibility_guard(F):
    F = jnp.asarray(F)
    p = params()
    assert not bool(gel_admissible(F, 300.0, p))
    assert math.isfinite(float(gel_energy(F, 300.0, p)))
    assert np.all(np.isfinite(np.asarray(P(F, 300.0, p))))
    assert np.all(np.isfinite(np.asarray(A_FN(F, 300.0, p))))


def test_admissible_just_above_dry_and_vectorized():
    p = params()
    F = jnp.stack([jnp.eye(3), (1.0001 / 1.5) * jnp.eye(3), 0.6 * jnp.eye(3)])
    ok = jax.vmap(gel_admissible, in_axes=(0, None, None))(F, 300.0, p)
    W = jax.jit(jax.vmap(gel_energy, in_axes=(0, None, None)))(F, 300.0, p)
    assert np.asarray(ok).tolist() == [True, True, False]
    assert np.all(np.isfinite(np.asarray(W)))


@pytest.mark.parametrize("overrides, field, allowed", [
    ({"nv": 0.0}, "gel.nv", "(0, inf)"),
    ({"nv": -1.0}, "gel.nv", "(0, inf)"),
    ({"lambda0": 1.0}, "gel.lambda0", "(1, inf)"),
    ({"lambda0": 0.8}, "gel.lambda0", "(1, inf)"),
    ({"reference_temperature": 0.0}, "gel.reference_temperature", "(0, inf)"),
    ({"a0": float("nan")}, "gel.a0", "(-inf, inf)"),
    ({"mu": float("inf")}, "gel.mu", "(-inf, inf)"),
    ({"nv": float("inf")}, "gel.nv", "(0, inf)"),
    ({"density": -1.0}, "gel.density", "[0, inf)"),
    ({"entropic_factor": "yes"}, "gel.entropic_factor", "true or false"),
], ids=["nv0", "nv-neg", "lambda0-1", "lambda0-low", "tref0", "a0-nan", "mu-inf", "nv-inf", "density",
        "flag"])
def test_validation_names_field(overrides, field, allowed):
    with pytest.raises(ConfigError) as err:
        PNIPAMGel.pnipam(**overrides)
    assert err.value.field == field
    assert field in str(err.value) and allowed in str(err.value)
