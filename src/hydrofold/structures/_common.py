"""Helpers shared by the structure builders: material specs, labels, checks, supports."""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import fields, replace
from typing import Any

import numpy as np

from ..errors import ConfigError, check_range
from ..materials.base import Material
from ..materials.gel import PNIPAMGel
from ..materials.neohookean import NeoHookean
from ..mesh.mesh import Mesh
from ..model import ContactOptions

#: Poisson's ratio of the passive polymers when a spec gives only Young's modulus.
PASSIVE_NU = 0.3

MaterialSpec = Any  # Material | float (neo-Hookean E) | "gel" | {"type": ..., ...}


def make_material(spec: MaterialSpec, name: str, field: str) -> Material:
    """A material from a spec.

    ``spec`` is a :class:`~hydrofold.materials.base.Material` (used as is), a number (a
    neo-Hookean polymer with that Young's modulus in kT/v and nu = :data:`PASSIVE_NU`), the
    string ``"gel"`` (the PNIPAM preset), or a dict ``{"type": "gel", **overrides}`` /
    ``{"type": "neo-hookean", "E": ..., "nu": ...}``. ``field`` names the input in errors.
    """
    if isinstance(spec, Material):
        return spec
    if isinstance(spec, bool):
        raise ConfigError(field, f"expected a material, a Young's modulus or 'gel', got {spec!r}")
    if isinstance(spec, (int, float, np.floating, np.integer)):
        # the number is the modulus the user wrote under ``field``
        return NeoHookean(check_range(field, spec, 0.0, None), PASSIVE_NU, name=name)
    if isinstance(spec, str):
        if spec.lower() == "gel":
            return PNIPAMGel.pnipam(name=name)
        raise ConfigError(field, f"{spec!r} is not a material; use 'gel', a Young's modulus "
                          "(number > 0) or a table with type = 'gel' | 'neo-hookean'")
    if isinstance(spec, Mapping):
        spec = dict(spec)
        kind = str(spec.pop("type", "neo-hookean")).lower()
        if kind == "gel":
            try:
                return PNIPAMGel.pnipam(name=name, **spec)
            except TypeError as exc:
                raise ConfigError(field, f"unknown gel parameter: {exc}") from None
        if kind in ("neo-hookean", "neohookean", "polymer"):
            unknown = set(spec) - {"E", "nu", "density"}
            if unknown or "E" not in spec:
                raise ConfigError(field, "a neo-Hookean polymer takes E (> 0), nu in (-1, 0.5) "
                                  f"and density; got {sorted(spec)}")
            return NeoHookean(spec["E"], float(spec.get("nu", PASSIVE_NU)), name=name,
                              density=float(spec.get("density", 0.0)))
        raise ConfigError(f"{field}.type", f"{kind!r} is not one of 'gel', 'neo-hookean'")
    raise ConfigError(field, f"expected a material, a Young's modulus or 'gel', got {spec!r}")


def label_of(material: Material) -> str:
    """A short legend label: ``"PNIPAM gel"``, ``"polymer E = 3"`` (a neo-Hookean polymer of
    one modulus) or the material's name."""
    if isinstance(material, PNIPAMGel):
        return "PNIPAM gel"
    if isinstance(material, NeoHookean) and np.ndim(material.E) == 0:
        return f"polymer E = {float(material.E):g}"
    return str(material.name)


def positive(field: str, value: float) -> float:
    return check_range(field, value, 0.0, None)


def positive_int(field: str, value: int, low: int = 1) -> int:
    try:
        v = int(value)
    except (TypeError, ValueError):
        raise ConfigError(field, f"expected an integer >= {low}, got {value!r}") from None
    if v != value or v < low:
        raise ConfigError(field, f"{value!r} is outside the allowed range: integers >= {low}")
    return v


def check_cell_type(cell_type: str, allowed: Sequence[str], field: str = "cell_type") -> str:
    if cell_type not in allowed:
        raise ConfigError(field, f"{cell_type!r} is not allowed; use one of {', '.join(allowed)}")
    return cell_type


def contact_options(contact: bool | ContactOptions | Mapping | None,
                    default: ContactOptions | None) -> ContactOptions | None:
    """Normalize a builder's ``contact`` argument: True/False, options, a dict of fields,
    or None (the builder's default)."""
    if contact is None:
        return default
    if isinstance(contact, ContactOptions):
        return contact
    if isinstance(contact, bool):
        if not contact:
            return None
        return default if default is not None else ContactOptions()
    if isinstance(contact, Mapping):
        base = default if default is not None else ContactOptions()
        known = {f.name for f in fields(ContactOptions)}
        unknown = set(contact) - known
        if unknown:
            raise ConfigError("contact", f"unknown options {sorted(unknown)}; known: "
                              f"{sorted(known)}")
        return replace(base, **dict(contact))
    raise ConfigError("contact", f"expected true, false or a table of options, got {contact!r}")


def nearest_node(mesh: Mesh, point: Sequence[float]) -> int:
    """Index of the mesh node nearest ``point``."""
    d = np.linalg.norm(mesh.points - np.asarray(point, dtype=float), axis=1)
    return int(np.argmin(d))


def divisions_by_length(lengths: Sequence[float], total: int, minimum: int = 1) -> list[int]:
    """Split ``total`` cells over intervals in proportion to their lengths (each >= minimum)."""
    lengths = np.asarray(lengths, dtype=float)
    raw = total * lengths / lengths.sum()
    return [max(minimum, round(r)) for r in raw]


def keyword_fields(mapping: Mapping[str, str]) -> Callable:
    """A builder decorator: a ConfigError raised for an inner input that the builder made
    from one of its keyword arguments names that keyword instead (a preset that builds
    ``layers[0].thickness`` from ``gel_thickness`` reports ``gel_thickness``).

    ``mapping``: inner field (or the start of one, up to a ``.``) -> keyword, tried in order.
    The decorated builder keeps its signature (run files check keys against it)."""
    def decorate(builder: Callable) -> Callable:
        @functools.wraps(builder)
        def wrapped(*args, **kwargs):
            try:
                return builder(*args, **kwargs)
            except ConfigError as exc:
                for inner, keyword in mapping.items():
                    if exc.field == inner or exc.field.startswith(inner + "."):
                        raise ConfigError(keyword, exc.message) from None
                raise
        return wrapped
    return decorate
