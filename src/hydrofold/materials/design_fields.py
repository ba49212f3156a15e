"""Design fields of the materials: the numbers an inverse design may change, and the map from
them to the energy's parameters, written with ``jax.numpy``.

A material's energy sees its parameters through ``parameters()`` (the neo-Hookean solid: the
shear modulus and Lame's lambda; the gel: Nv, lambda0, mu, ...), but a design changes the
numbers a user writes: Young's modulus ``E``, the gel's ``nv`` or ``lambda0``. The
:func:`parameter_map` of a material and field is the function from the field's values (one per
cell) to *all* of the material's parameters, in JAX, so that the adjoint
(:mod:`hydrofold.solvers.adjoint`) chains its per-cell sensitivities through it by
``jax.vjp``: Young's modulus through :func:`~hydrofold.materials.neohookean.lame_from_young`,
the gel's lambda0 and Nv also through the stress-free chemical potential they set when ``mu``
is not given. :func:`with_field` returns the material with the new values (what the forward
solve uses); the two agree by construction (``tests/test_adjoint.py`` checks it).

========================  =============================  ===================================
material                  design fields                  per cell
========================  =============================  ===================================
``NeoHookean``            ``E``                          yes
``PNIPAMGel``             ``nv``, ``lambda0``, the chi   no (one value per region)
                          law's parameters
``UserMaterial``          every key of its ``params``    yes
========================  =============================  ===================================
"""

from __future__ import annotations

from dataclasses import replace
from functools import singledispatch
from typing import Any, Callable

import numpy as np

from .._jax import jax, jnp
from ..errors import ConfigError
from .base import UserMaterial, broadcast_parameters
from .flory_huggins import Coefficients, coefficients_from_parameters, dry_free_energy
from .gel import PNIPAMGel
from .neohookean import NeoHookean, lame_from_young

__all__ = ["design_fields", "field_value", "parameter_map", "per_cell", "stress_free_mu_jax",
           "with_field"]

#: ``values (n_cells,) -> {parameter: (n_cells,)}``: a material's parameters as a JAX function
#: of one design field.
ParameterMap = Callable[[Any], dict[str, Any]]


@singledispatch
def design_fields(material) -> tuple[str, ...]:
    """The fields of ``material`` a design may change (empty for an unknown material)."""
    return ()


@design_fields.register
def _(material: NeoHookean) -> tuple[str, ...]:
    return ("E",)


@design_fields.register
def _(material: PNIPAMGel) -> tuple[str, ...]:
    return ("nv", "lambda0", *material.chi.parameters)


@design_fields.register
def _(material: UserMaterial) -> tuple[str, ...]:
    return tuple(material.params)


def per_cell(material) -> bool:
    """Whether ``material``'s design fields may take one value per cell."""
    return not isinstance(material, PNIPAMGel)


def _check_field(material, field: str, name: str) -> None:
    known = design_fields(material)
    if field not in known:
        raise ConfigError(name, f"{type(material).__name__} {material.name!r} has no design "
                          f"field {field!r}; its fields: {', '.join(known) or '(none)'}")


def field_value(material, field: str, n_cells: int, name: str = "field") -> np.ndarray:
    """The current values ``(n_cells,)`` of ``material``'s design ``field``."""
    _check_field(material, field, name)
    if isinstance(material, UserMaterial):
        value = material.params[field]
    elif isinstance(material, PNIPAMGel) and field in material.chi.parameters:
        value = material.chi_values[field]
    else:
        value = getattr(material, field)
    return np.broadcast_to(np.asarray(value, dtype=float), (n_cells,)).copy()


def with_field(material, field: str, values, name: str = "field"):
    """``material`` with its design ``field`` set to ``values`` (a number, or ``(n_cells,)``
    for a per-cell field); the material validates the values as it always does."""
    _check_field(material, field, name)
    values = np.asarray(values, dtype=float)
    if values.ndim and not per_cell(material):
        if np.ptp(values) != 0.0:
            raise ConfigError(name, f"{type(material).__name__} takes one {field} per region, "
                              "not one per cell")
        values = values.reshape(-1)[0]
    value: Any = float(values) if values.ndim == 0 else values
    if isinstance(material, UserMaterial):
        return replace(material, params={**material.params, field: value})
    if isinstance(material, PNIPAMGel):
        return material.with_values(**{field: value})
    return replace(material, **{field: value})


@singledispatch
def parameter_map(material, field: str, n_cells: int) -> ParameterMap:
    """``values (n_cells,) -> {every parameter of material: (n_cells,)}``, a JAX function:
    the parameters ``with_field(material, field, values).parameters()`` would give."""
    raise ConfigError("field", f"{type(material).__name__} has no design fields")


def _fixed(material, n_cells: int) -> dict[str, Any]:
    return {k: jnp.asarray(v) for k, v in broadcast_parameters(material, n_cells).items()}


@parameter_map.register
def _(material: NeoHookean, field: str, n_cells: int) -> ParameterMap:
    _check_field(material, field, "field")
    nu = float(material.nu)

    def params(values):
        shear_modulus, lame_lambda = lame_from_young(jnp.asarray(values), nu)
        return {"shear_modulus": shear_modulus, "lame_lambda": lame_lambda}
    return params


@parameter_map.register
def _(material: UserMaterial, field: str, n_cells: int) -> ParameterMap:
    _check_field(material, field, "field")
    fixed = _fixed(material, n_cells)

    def params(values):
        return {**fixed, field: jnp.asarray(values)}
    return params


def stress_free_mu_jax(lambda0, t_ref, coefficients: Coefficients):
    """The chemical potential (kT) that makes the free-swollen reference (stretch ``lambda0``
    from dry) stress-free at ``t_ref``, in JAX: ``dWd/dJd`` at ``Jd = lambda0^3`` along free
    swelling at mu = 0, the formula of
    :func:`~hydrofold.materials.swelling_equilibria.chemical_potential`, differentiable in
    ``lambda0`` and in the coefficients (Nv among them)."""
    def free_energy(Jd):
        return dry_free_energy(3.0 * Jd ** (2.0 / 3.0), Jd, t_ref, 0.0, coefficients)
    return jax.grad(free_energy)(lambda0 ** 3)


@parameter_map.register
def _(material: PNIPAMGel, field: str, n_cells: int) -> ParameterMap:
    _check_field(material, field, "field")
    fixed = _fixed(material, n_cells)
    t_ref = float(material.reference_temperature)
    derived_mu = material.mu is None

    def params(values):
        values = jnp.asarray(values)
        out = {**fixed, field: values}
        if derived_mu:
            coeffs = coefficients_from_parameters(material.chi, out)  # leaves (n_cells,)
            out["mu"] = jax.vmap(stress_free_mu_jax, in_axes=(0, None, 0))(
                out["lambda0"], t_ref, coeffs)
        return out
    return params
