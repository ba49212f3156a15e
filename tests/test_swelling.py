"""Free, laterally constrained and plane-strain swelling equilibria of the PNIPAM gel."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad

from hydrofold._jax import jax, jnp
from hydrofold.errors import ConfigError
from hydrofold.materials import swelling_equilibria
from hydrofold.materials.flory_huggins import CAI_SUO_2011, GelCoefficients
from hydrofold.materials.gel import PNIPAMGel, gel_energy

MU_REF = swelling_equilibria.stress_free_mu()
P_FN = jax.jit(jax.grad(gel_energy))
C = CAI_SUO_2011


def wd_principal(l1, l2, l3, T, mu, nv=0.01):
    """Independent oracle: Wd from the three principal stretches from dry (numpy)."""
    J = l1 * l2 * l3
    phi = 1.0 / J
    chi = C.a0 + C.b0 * T + (C.a1 + C.b1 * T) * phi
    return (0.5 * nv * (l1**2 + l2**2 + l3**2 - 3 - 2 * np.log(J))
            + (J - 1) * np.log(1 - phi) + chi * (1 - phi) - mu * (J - 1))


# ---------------------------------------------------------------------------------------------
# chemical potential and the two corrections

def test_stress_free_mu_reference_value():
    assert round(MU_REF, 4) == -0.0343
    assert MU_REF == pytest.approx(-0.03430, abs=5e-6)
    assert swelling_equilibria.chemical_potential(1.5, 300.0) == MU_REF


def test_printed_b0_gives_other_mu():
    printed = replace(CAI_SUO_2011, b0=0.0449)
    assert round(swelling_equilibria.stress_free_mu(coefficients=printed), 4) == -0.0359


def test_chemical_potential_is_dWd_dJ():
    for lam, T in [(1.3, 280.0), (1.5, 300.0), (2.4, 305.0)]:
        J, h = lam**3, 1e-6
        fd = (wd_principal(*(3 * [(J + h) ** (1 / 3)]), T, 0.0)
              - wd_principal(*(3 * [(J - h) ** (1 / 3)]), T, 0.0)) / (2 * h)
        assert swelling_equilibria.chemical_potential(lam, T) == pytest.approx(fd, abs=1e-8)


def test_chemical_potential_vectorized():
    lam = np.array([1.2, 1.5, 2.0])
    out = swelling_equilibria.chemical_potential(lam, 300.0)
    assert out.shape == (3,) and out[1] == pytest.approx(MU_REF)


# ---------------------------------------------------------------------------------------------
# the JAX-derived pieces of mu_eq against the hand-derived closed forms (test oracles)

OTHER = GelCoefficients(nv=0.03, a0=-10.0, b0=0.03, a1=12.0, b1=-0.02)


def closed_forms(phi, T, c):
    """g, dg/dphi, g0, g1 of g = ln(1 - phi) + phi + (chi0 - chi1) phi^2 + 2 chi1 phi^3."""
    g0 = np.log1p(-phi) + phi + (c.a0 - c.a1) * phi**2 + 2 * c.a1 * phi**3
    g1 = (c.b0 - c.b1) * phi**2 + 2 * c.b1 * phi**3
    dg0 = -1 / (1 - phi) + 1 + 2 * (c.a0 - c.a1) * phi + 6 * c.a1 * phi**2
    dg1 = 2 * (c.b0 - c.b1) * phi + 6 * c.b1 * phi**2
    return g0 + T * g1, dg0 + T * dg1, g0, g1


def network_closed_forms(case, phi, l0):
    """e(phi) and de/dphi of each case (the network's share of mu_eq over Nv)."""
    if case == swelling_equilibria.FREE:
        return np.cbrt(phi) - phi, np.cbrt(phi) ** -2 / 3 - 1
    if case == swelling_equilibria.CONSTRAINED:
        lam3 = 1 / (l0 * l0 * phi)
        return (lam3 - 1 / lam3) / l0**2, -(lam3 * lam3 + 1)
    return 1 / l0 - phi, -np.ones_like(phi)


def _pieces(p, T, c):
    return (swelling_equilibria._g(p, T, c), swelling_equilibria._dg_dphi(p, T, c), swelling_equilibria._g0(p, c),
            swelling_equilibria._g1(p, c))


_PIECES = jax.jit(jax.vmap(_pieces, in_axes=(0, None, None)))


def jax_pieces(phi, T, c):
    """The JAX-derived g, dg/dphi, g0, g1 used by the analysis, at every phi."""
    return [np.asarray(x) for x in _PIECES(jnp.asarray(phi), T, c)]


PHI = np.concatenate([np.geomspace(1e-12, 1e-3, 200), np.linspace(1e-3, 0.99, 2000)])


@pytest.mark.parametrize("c", [CAI_SUO_2011, OTHER], ids=["cai-suo", "other"])
@pytest.mark.parametrize("T", [250.0, 284.0, 300.0, 305.4, 340.0])
def test_jax_mixing_potential_matches_closed_forms(T, c):
    for got, ref in zip(jax_pieces(PHI, T, c), closed_forms(PHI, T, c)):
        assert np.abs(got - ref).max() <= 1e-13 * max(1.0, np.abs(ref).max())
    g = swelling_equilibria.mixing_chemical_potential(PHI, T, c)
    assert np.abs(g - closed_forms(PHI, T, c)[0]).max() < 1e-13
    assert isinstance(swelling_equilibria.mixing_chemical_potential(0.3, T, c), float)


def test_jax_mixing_potential_near_the_dry_state():
    """Within 1e-3 of phi = 1 the state is carried as Jd = 1/phi, which moves phi by ~1e-16:
    the error is that of such a shift, ~1e-16 |dg/dphi| = ~1e-16 / (1 - phi)."""
    phi = 1 - np.geomspace(1e-3, 1e-15, 400)
    g, dg, _, _ = jax_pieces(phi, 300.0, CAI_SUO_2011)
    g_ref, dg_ref, _, _ = closed_forms(phi, 300.0, CAI_SUO_2011)
    assert np.all(np.abs(g - g_ref) <= 1e-15 / (1 - phi))
    assert np.all(np.abs(dg - dg_ref) <= 1e-15 / (1 - phi) ** 2)
    assert np.all(dg < 0)


@pytest.mark.parametrize("case", [swelling_equilibria.FREE, swelling_equilibria.CONSTRAINED, swelling_equilibria.PLANE_STRAIN])
@pytest.mark.parametrize("c", [CAI_SUO_2011, OTHER], ids=["cai-suo", "other"])
def test_equilibrium_kernels_match_closed_forms(case, c):
    """mu_eq = g + Nv e(phi) and its phi-derivative, per case, with l0 = 1.5 fixed."""
    mu_eq, slope = swelling_equilibria._EQUILIBRIUM[case]
    l0 = None if case == swelling_equilibria.FREE else 1.5
    phi = PHI[PHI < 1 / 1.5] if case == swelling_equilibria.CONSTRAINED else PHI
    for T in (273.0, 305.4):
        g, dg, _, _ = closed_forms(phi, T, c)
        e, de = network_closed_forms(case, phi, l0)
        ref, dref = g + c.nv * e, dg + c.nv * de
        assert np.abs(mu_eq(phi, T, l0, c) - ref).max() <= 1e-13 * max(1, np.abs(ref).max())
        assert np.abs(slope(phi, T, l0, c) - dref).max() <= 1e-13 * max(1, np.abs(dref).max())


@pytest.mark.parametrize("c", [CAI_SUO_2011, OTHER], ids=["cai-suo", "other"])
def test_temperature_of_phi_and_its_slope_match_closed_forms(c):
    mu = -0.02
    T_fn, dT_fn = swelling_equilibria._temperature_of_phi(mu, c)
    phi = np.linspace(0.01, 0.85, 500)
    _, dg0, g0, g1 = closed_forms(phi, 0.0, c)  # at T = 0, dg/dphi is dg0/dphi
    dg1 = 2 * (c.b0 - c.b1) * phi + 6 * c.b1 * phi**2
    e, de = network_closed_forms(swelling_equilibria.FREE, phi, None)
    num, dnum = mu - g0 - c.nv * e, -dg0 - c.nv * de
    T, dT = num / g1, (dnum * g1 - num * dg1) / g1**2
    np.testing.assert_allclose(T_fn(phi), T, rtol=1e-12)
    np.testing.assert_allclose(dT_fn(phi), dT, rtol=1e-10, atol=1e-10 * np.abs(dT).max())
    assert T_fn(float(phi[7])) == pytest.approx(T[7], rel=1e-12)  # the scalar path


def test_physical_segment_ends_at_the_root_of_g1():
    _, hi = swelling_equilibria._physical_segment(CAI_SUO_2011)
    c = CAI_SUO_2011
    assert hi == pytest.approx((c.b0 - c.b1) / (-2 * c.b1), rel=2e-12)
    no_root = replace(CAI_SUO_2011, b1=0.0)  # g1 = b0 phi^2 > 0 on (0, 1)
    assert swelling_equilibria._physical_segment(no_root)[1] == 1 - 1e-15


def test_other_coefficients_reuse_the_compiled_kernels():
    """The coefficients are traced arguments: a new Nv, chi etc. compiles nothing."""
    kernels = [k for pair in swelling_equilibria._EQUILIBRIUM.values() for k in pair]
    kernels += [swelling_equilibria._TEMPERATURE, swelling_equilibria._DTEMPERATURE, swelling_equilibria._G1,
                swelling_equilibria._FREE_ENERGY]

    def cache_sizes():
        return [(k._scalar._cache_size(), k._array._cache_size()) for k in kernels]

    def run(c):
        swelling_equilibria.free_swelling_stretches(290.0, 0.0, c)
        swelling_equilibria.constrained_swelling_stretch(290.0, 0.0, 1.5, c)
        swelling_equilibria.plane_strain_swelling_stretch(290.0, 0.0, 1.5, c)
        swelling_equilibria.maxwell_temperature(0.0, c)
        swelling_equilibria.equilibrium_temperature(np.linspace(1.2, 2, 7), 0.0, c)

    run(CAI_SUO_2011)
    before = cache_sizes()
    run(replace(CAI_SUO_2011, nv=0.02, a0=-13.0, b1=-0.06))
    assert cache_sizes() == before


# ---------------------------------------------------------------------------------------------
# free swelling

@pytest.mark.parametrize("mu, T, from_dry, from_ref, digits", [
    (-0.0343, 284.0, 1.9359, 1.2906, 4),
    (-0.0343, 273.0, 2.0791, 1.3860, 4),
    (MU_REF, 284.0, 1.93585, 1.29056, 5),
    (MU_REF, 273.0, 2.07901, 1.38601, 5),
    (MU_REF, 300.0, 1.5, 1.0, 12),
], ids=["284K-mu4", "273K-mu4", "284K", "273K", "Tref"])
def test_free_swelling_reference_numbers(mu, T, from_dry, from_ref, digits):
    """The reference numbers (docs/gel.md) are at the rounded mu = -0.0343 (4 decimals); with
    the exact stress-free mu (-0.0343046) they are checked to 5 decimals. (273 K gives 1.3860,
    not 1.3861: 1.38601 / 1.38604.)"""
    eq = swelling_equilibria.free_swelling_stretches(T, mu)
    assert eq.n_equilibria == 1 and eq.stable == (True,)
    assert round(eq.stretch_from_dry[0], digits) == pytest.approx(from_dry, abs=1e-12)
    assert round(eq.stretch_from_reference(1.5)[0], digits) == pytest.approx(from_ref,
                                                                            abs=1e-12)


def test_cooling_swells_heating_collapses():
    lams = [swelling_equilibria.free_swelling_stretches(T, MU_REF).stretch_from_dry[0]
            for T in (273, 284, 295, 300, 305, 310)]
    assert np.all(np.diff(lams) < 0)
    assert lams[3] - lams[4] > 0.3  # steep collapse just above 300 K


@pytest.mark.parametrize("mu", [MU_REF, 0.0, -0.1], ids=["mu-ref", "mu0", "mu-0.1"])
@pytest.mark.parametrize("T", [270.0, 290.0, 304.8, 305.3, 305.7, 320.0])
def test_roots_are_roots_and_none_missed(T, mu):
    eq = swelling_equilibria.free_swelling_stretches(T, mu)
    assert eq.n_equilibria >= 1
    assert list(eq.stretch_from_dry) == sorted(eq.stretch_from_dry)
    for lam in eq.stretch_from_dry:
        assert swelling_equilibria.chemical_potential(lam, T) == pytest.approx(mu, abs=1e-12)
    # brute force: sign changes on a very fine grid in stretch
    lam = np.concatenate([np.linspace(1.0 + 1e-9, 6.0, 400001), np.geomspace(6.0, 1e3, 5000)])
    r = swelling_equilibria.chemical_potential(lam, T) - mu
    assert np.count_nonzero(np.sign(r[:-1]) != np.sign(r[1:])) == eq.n_equilibria


def test_stability_is_second_derivative_of_free_energy():
    T, mu = 305.3, 0.0
    eq = swelling_equilibria.free_swelling_stretches(T, mu)
    assert eq.n_equilibria == 3
    for lam, stable in zip(eq.stretch_from_dry, eq.stable):
        J, h = lam**3, 1e-4

        def G(J):
            return swelling_equilibria.free_swelling_free_energy(J ** (1 / 3), T, mu)

        d2 = (G(J + h) - 2 * G(J) + G(J - h)) / h**2
        assert (d2 > 0) == stable


def test_bistable_range_at_mu_zero():
    lo, hi = swelling_equilibria.bistable_range(0.0)
    assert 300.0 < lo < hi < 310.0
    assert lo == pytest.approx(304.738, abs=2e-3) and hi == pytest.approx(305.805, abs=2e-3)
    eps = 1e-3
    for T in (lo + eps, 0.5 * (lo + hi), hi - eps):
        eq = swelling_equilibria.free_swelling_stretches(T, 0.0)
        assert eq.n_equilibria == 3
        assert eq.stable == (True, False, True)
    for T in (lo - eps, hi + eps, 300.0, 310.0):
        assert swelling_equilibria.free_swelling_stretches(T, 0.0).n_equilibria == 1


def test_no_bistability_at_reference_mu():
    assert swelling_equilibria.bistable_range(MU_REF) is None
    assert swelling_equilibria.maxwell_temperature(MU_REF) is None


def test_maxwell_temperature_equal_energy_and_equal_area():
    mu = 0.0
    lo, hi = swelling_equilibria.bistable_range(mu)
    Tm = swelling_equilibria.maxwell_temperature(mu)
    assert lo < Tm < hi
    assert Tm == pytest.approx(305.386, abs=2e-3)
    eq = swelling_equilibria.free_swelling_stretches(Tm, mu)
    collapsed, _, swollen = eq.stretch_from_dry
    G = [swelling_equilibria.free_swelling_free_energy(s, Tm, mu) for s in (collapsed, swollen)]
    assert G[0] == pytest.approx(G[1], abs=1e-10)
    # equal-area rule: the integral of (mu_eq - mu) dJ between the stable states vanishes
    area, _ = quad(lambda J: swelling_equilibria.chemical_potential(J ** (1 / 3), Tm) - mu,
                   collapsed**3, swollen**3, points=[eq.stretch_from_dry[1] ** 3],
                   epsabs=1e-13)
    assert abs(area) < 1e-9
    # below Tm the swollen state is the lower one
    eq = swelling_equilibria.free_swelling_stretches(Tm - 0.2, mu)
    G = [swelling_equilibria.free_swelling_free_energy(s, Tm - 0.2, mu) for s in eq.stable_stretches]
    assert G[1] < G[0]


def test_equilibrium_temperature_inverts_the_roots():
    for lam in (1.1, 1.5, 1.9, 2.5):
        T = swelling_equilibria.equilibrium_temperature(lam, MU_REF)
        eq = swelling_equilibria.free_swelling_stretches(T, MU_REF)
        assert min(abs(s - lam) for s in eq.stretch_from_dry) < 1e-9
    assert swelling_equilibria.equilibrium_temperature(1.5, MU_REF) == pytest.approx(300.0, abs=1e-9)


def test_branches_cover_the_range():
    br = swelling_equilibria.free_swelling_branches(0.0, 300.0, 310.0)
    assert [b.stable for b in br] == [True, False, True]
    for b in br:
        assert b.temperature.min() >= 300.0 - 1e-6 and b.temperature.max() <= 310.0 + 1e-6
        mu = swelling_equilibria.chemical_potential(b.stretch_from_dry, b.temperature)
        assert np.abs(mu).max() < 1e-10
    assert len(swelling_equilibria.free_swelling_branches(MU_REF, 270.0, 320.0)) == 1


# ---------------------------------------------------------------------------------------------
# laterally constrained layer and plane strain

@pytest.mark.parametrize("T", [273.0, 284.0, 300.0, 304.0])
def test_constrained_layer_equilibrium_and_stress(T):
    eq = swelling_equilibria.constrained_swelling_stretch(T, MU_REF, 1.5)
    assert eq.case == "laterally-constrained" and eq.n_equilibria == 1
    (l3,) = eq.stretch_from_dry
    h = 1e-6
    d3 = (wd_principal(1.5, 1.5, l3 + h, T, MU_REF) - wd_principal(1.5, 1.5, l3 - h, T, MU_REF))
    assert abs(d3 / (2 * h)) < 1e-8
    d1 = (wd_principal(1.5 + h, 1.5, l3, T, MU_REF)
          - wd_principal(1.5 - h, 1.5, l3, T, MU_REF)) / (2 * h)
    sigma11 = 1.5 / (1.5 * 1.5 * l3) * d1
    assert eq.constraint_stress[0] == pytest.approx(sigma11, abs=1e-8)
    # The same through the FE energy: F = diag(1, 1, l3/lambda0) from the reference.
    F = jnp.diag(jnp.array([1.0, 1.0, l3 / 1.5]))
    P = np.asarray(P_FN(F, T, PNIPAMGel.pnipam().parameters()))
    assert abs(P[2, 2]) < 1e-10
    J = l3 / 1.5
    assert P[0, 0] / J == pytest.approx(eq.constraint_stress[0], abs=1e-10)


def test_constrained_layer_reduces_to_reference_and_swells_more():
    ref = swelling_equilibria.constrained_swelling_stretch(300.0, MU_REF, 1.5)
    assert ref.stretch_from_dry[0] == pytest.approx(1.5, abs=1e-12)
    assert abs(ref.constraint_stress[0]) < 1e-12
    cold = swelling_equilibria.constrained_swelling_stretch(284.0, MU_REF, 1.5)
    free = swelling_equilibria.free_swelling_stretches(284.0, MU_REF)
    assert cold.stretch_from_dry[0] > free.stretch_from_dry[0]  # only one direction to grow
    assert cold.constraint_stress[0] < 0  # the substrate holds it in compression
    assert cold.volume_ratio[0] < free.volume_ratio[0]


@pytest.mark.parametrize("T", [273.0, 284.0, 300.0, 304.0])
def test_plane_strain_block_equilibrium(T):
    eq = swelling_equilibria.plane_strain_swelling_stretch(T, MU_REF, 1.5)
    assert eq.n_equilibria == 1
    (lam,) = eq.stretch_from_dry
    s = lam / 1.5
    F = jnp.diag(jnp.array([s, s, 1.0]))
    P = np.asarray(P_FN(F, T, PNIPAMGel.pnipam().parameters()))
    assert abs(P[0, 0]) < 1e-10 and abs(P[1, 1]) < 1e-10
    assert P[2, 2] / (s * s) == pytest.approx(eq.constraint_stress[0], abs=1e-10)
    if T == 300.0:
        assert s == pytest.approx(1.0, abs=1e-12)


def test_plane_strain_bistable_roots_are_roots():
    eq = swelling_equilibria.plane_strain_swelling_stretch(305.4, 0.0, 1.5)
    for lam, stable in zip(eq.stretch_from_dry, eq.stable):
        h = 1e-6
        d = (wd_principal(lam + h, lam + h, 1.5, 305.4, 0.0)
             - wd_principal(lam - h, lam - h, 1.5, 305.4, 0.0)) / (2 * h)
        assert abs(d) < 1e-8
    assert True in eq.stable


# ---------------------------------------------------------------------------------------------
# validation

@pytest.mark.parametrize("call, field", [
    (lambda: swelling_equilibria.free_swelling_stretches(0.0, MU_REF), "T"),
    (lambda: swelling_equilibria.free_swelling_stretches(-5.0, MU_REF), "T"),
    (lambda: swelling_equilibria.free_swelling_stretches(300.0, float("nan")), "mu"),
    (lambda: swelling_equilibria.free_swelling_stretches(300.0, MU_REF, GelCoefficients(nv=0.0)), "nv"),
    (lambda: swelling_equilibria.free_swelling_stretches(300.0, MU_REF, 0.01), "coefficients"),
    (lambda: swelling_equilibria.bistable_range(0.0, {"nv": 0.01}), "coefficients"),
    (lambda: swelling_equilibria.chemical_potential(1.0, 300.0), "stretch_from_dry"),
    (lambda: swelling_equilibria.chemical_potential(1.5, 0.0), "T"),
    (lambda: swelling_equilibria.stress_free_mu(lambda0=0.9), "lambda0"),
    (lambda: swelling_equilibria.stress_free_mu(T_ref=0.0), "T_ref"),
    (lambda: swelling_equilibria.constrained_swelling_stretch(300.0, MU_REF, -1.0), "lambda0"),
    (lambda: swelling_equilibria.free_swelling_branches(MU_REF, 310.0, 300.0), "t_max"),
], ids=["T0", "T-neg", "mu-nan", "nv0", "nv-float", "dict", "stretch1", "chem-T0",
        "lambda0", "tref", "constrained-l0", "branches-range"])
def test_validation(call, field):
    with pytest.raises(ConfigError) as err:
        call()
    assert err.value.field == field
