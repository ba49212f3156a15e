"""The gel's free energy written once: GelCoefficients, chi and Wd, shared by the FE energy and
the swelling analysis."""

from dataclasses import asdict, replace

import numpy as np
import pytest

from hydrofold._jax import jax, jnp
from hydrofold.errors import ConfigError
from hydrofold.materials.flory_huggins import (
    CAI_SUO_2011,
    GelCoefficients,
    chi,
    dry_free_energy,
    mixing_free_energy,
    network_free_energy,
)
from hydrofold.materials.gel import PNIPAMGel, gel_energy


def test_preset_is_cai_suo_with_nv_0_01():
    assert asdict(CAI_SUO_2011) == {"nv": 0.01, "a0": -12.947, "b0": 0.04496, "a1": 17.92,
                                    "b1": -0.0569}
    assert GelCoefficients() == CAI_SUO_2011
    c = GelCoefficients(nv=1, a0=-13)
    assert isinstance(c.nv, float) and isinstance(c.a0, float)
    with pytest.raises(AttributeError):
        CAI_SUO_2011.nv = 0.02  # frozen


@pytest.mark.parametrize("field, value, allowed", [
    ("nv", 0.0, "(0, inf)"),
    ("nv", -0.01, "(0, inf)"),
    ("nv", float("inf"), "(0, inf)"),
    ("nv", float("nan"), "(0, inf)"),
    ("a0", float("nan"), "(-inf, inf)"),
    ("b0", float("inf"), "(-inf, inf)"),
    ("b1", float("-inf"), "(-inf, inf)"),
    ("a1", "x", "expected a number"),
])
def test_validation_names_the_field(field, value, allowed):
    with pytest.raises(ConfigError) as err:
        GelCoefficients(**{field: value})
    assert err.value.field == field and allowed in str(err.value)
    with pytest.raises(ConfigError):
        replace(CAI_SUO_2011, **{field: value})  # replace validates too


def test_chi_on_floats_numpy_and_jax():
    c = CAI_SUO_2011
    T, phi = 300.0, 1.5**-3
    assert chi(T, phi, c) == c.a0 + c.b0 * T + (c.a1 + c.b1 * T) * phi
    T_arr, phi_arr = np.array([280.0, 300.0]), np.array([0.1, 0.3])
    ref = c.a0 + c.b0 * T_arr + (c.a1 + c.b1 * T_arr) * phi_arr
    assert isinstance(chi(T_arr, phi_arr, c), np.ndarray)
    np.testing.assert_array_equal(chi(T_arr, phi_arr, c), ref)
    np.testing.assert_allclose(np.asarray(chi(jnp.asarray(T_arr), jnp.asarray(phi_arr), c)),
                               ref, rtol=1e-15)


def test_dry_free_energy_is_its_three_terms():
    c, I1d, Jd, T, mu = CAI_SUO_2011, 7.1, 3.3, 290.0, -0.03
    phi = 1 / Jd
    mixing = (Jd - 1) * np.log(1 - phi) + chi(T, phi, c) * (1 - phi)
    assert float(mixing_free_energy(Jd, T, c)) == pytest.approx(mixing, rel=1e-14)
    network = 0.5 * c.nv * (I1d - 3 - 2 * np.log(Jd))
    assert float(network_free_energy(I1d, Jd, c.nv)) == pytest.approx(network, rel=1e-14)
    assert float(dry_free_energy(I1d, Jd, T, mu, c)) == pytest.approx(
        network + mixing - mu * (Jd - 1), rel=1e-14)


def test_fe_energy_is_the_dry_free_energy_at_lambda0_F():
    gel = PNIPAMGel.pnipam(nv=0.02, a1=18.0)
    p = gel.parameters()
    F = jnp.asarray([[1.1, 0.05, 0.0], [0.0, 0.95, 0.02], [0.01, 0.0, 1.03]])
    l0 = gel.lambda0
    I1d, Jd = l0**2 * float(jnp.sum(F * F)), l0**3 * float(jnp.linalg.det(F))
    Wd = float(dry_free_energy(I1d, Jd, 287.0, gel.chemical_potential, gel.coefficients))
    assert float(gel_energy(F, 287.0, p)) == pytest.approx(Wd / l0**3, rel=1e-13)
    assert GelCoefficients.from_parameters(p) == gel.coefficients


def test_a_pytree_whose_values_are_traced():
    leaves, tree = jax.tree_util.tree_flatten(CAI_SUO_2011)
    assert leaves == [0.01, -12.947, 0.04496, 17.92, -0.0569]
    assert jax.tree_util.tree_unflatten(tree, leaves) == CAI_SUO_2011
    f = jax.jit(lambda T, c: chi(T, 0.3, c))
    assert float(f(300.0, CAI_SUO_2011)) == pytest.approx(chi(300.0, 0.3, CAI_SUO_2011))
    other = replace(CAI_SUO_2011, a0=-12.0, b1=-0.05)
    assert float(f(300.0, other)) == pytest.approx(chi(300.0, 0.3, other))
    assert f._cache_size() == 1
