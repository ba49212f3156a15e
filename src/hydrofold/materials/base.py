"""The material protocol: a strain-energy density as a pure JAX function.

A material supplies ``energy(F, T, params)``: the strain-energy density per unit *reference*
volume (units kT/v) as a function of the 3x3 deformation gradient ``F`` (measured from the
material's stress-free reference), the temperature ``T`` (K) and a dict of scalar parameters.
Stress and tangent come from automatic differentiation; no derivative is written by hand.

``parameters()`` returns the parameter dict; values may be arrays with one entry per cell of
the region the material is assigned to (patterned properties). ``admissible(F, T, params)``
says where the energy is defined (default: ``det F > 0``); the assembly reports inadmissible
states to the line search instead of evaluating the energy there. Besides the energy, a
material declares everything else the assembly and the outputs ask of it: its ``kind``
(:data:`MATERIAL_KINDS`: pictures colour gels green, outputs report swelling for gels), its
mass ``density`` (gravity) and its ``volumetric_split()`` (selective reduced integration).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol, runtime_checkable

import numpy as np

from ..errors import ConfigError
from .invariants import positive_volume

#: What a material is, for pictures and outputs: a swelling ``"gel"``, a passive ``"polymer"``
#: or another ``"user"`` material.
MATERIAL_KINDS = ("gel", "polymer", "user")


@runtime_checkable
class Material(Protocol):
    """What the assembly needs from a material.

    name : a label for errors and outputs.
    kind : one of :data:`MATERIAL_KINDS`.
    density : mass per reference volume, for gravity (0: weightless).
    """

    name: str
    kind: str
    density: float

    def parameters(self) -> Mapping[str, Any]:
        """Parameter name -> float, or array ``(n_cells_in_region,)``."""
        ...

    def energy_fn(self) -> Callable:
        """The pure function ``W(F, T, params) -> scalar``; the same object for all instances
        of a material class (cells whose materials share an energy are assembled together)."""
        ...

    def admissible_fn(self) -> Callable:
        """The pure function ``ok(F, T, params) -> bool``."""
        ...

    def volumetric_split(self) -> tuple[Callable, Callable] | None:
        """(shear part, volumetric part) of the energy, two functions like ``energy_fn()``
        summing to it, for selective reduced integration; None: the material has no split
        (it is integrated in full)."""
        ...


def check_kind(name: str, kind: str) -> str:
    """``kind`` if it is one of :data:`MATERIAL_KINDS`, else a one-line ConfigError."""
    if kind not in MATERIAL_KINDS:
        raise ConfigError(f"{name}.kind", f"{kind!r} is not one of "
                          + ", ".join(repr(k) for k in MATERIAL_KINDS))
    return kind


#: Default admissibility: det F > 0 (written in the invariants, see
#: :mod:`hydrofold.materials.invariants`; call it as ``positive_jacobian(F, T, params)``).
positive_jacobian = positive_volume


@dataclass(frozen=True)
class UserMaterial:
    """A material from any energy function: hydrofold's answer to ABAQUS UHYPER.

    Parameters
    ----------
    energy : ``W(F, T, params) -> scalar``, written with ``jax.numpy``; ``F`` is 3x3 (plane
        strain embeds the in-plane gradient with F33 = 1), ``T`` in K, ``params`` a dict.
    params : parameter values (floats, or arrays with one value per cell of the region).
    name : a label for outputs.
    admissible : optional ``ok(F, T, params) -> bool``; default det F > 0.
    density : mass density per reference volume, used by gravity.
    kind : ``"user"`` (default), ``"gel"`` (a user-written gel: drawn green) or
        ``"polymer"``.
    split : optional (shear part, volumetric part) of ``energy`` for selective reduced
        integration.

    Example
    -------
    >>> def mooney_rivlin(F, T, p):
    ...     C = F.T @ F; J = jnp.linalg.det(F)
    ...     I1 = jnp.trace(C) * J ** (-2 / 3)
    ...     I2 = 0.5 * (jnp.trace(C) ** 2 - jnp.trace(C @ C)) * J ** (-4 / 3)
    ...     return p["c10"] * (I1 - 3) + p["c01"] * (I2 - 3) + 0.5 * p["k"] * (J - 1) ** 2
    >>> mat = UserMaterial(mooney_rivlin, {"c10": 0.5, "c01": 0.1, "k": 10.0})
    """

    energy: Callable
    params: Mapping[str, Any] = field(default_factory=dict)
    name: str = "user"
    admissible: Callable | None = None
    density: float = 0.0
    kind: str = "user"
    split: tuple[Callable, Callable] | None = None

    def __post_init__(self):
        check_kind(self.name, self.kind)

    def parameters(self) -> Mapping[str, Any]:
        return dict(self.params)

    def energy_fn(self) -> Callable:
        return self.energy

    def admissible_fn(self) -> Callable:
        return self.admissible or positive_jacobian

    def volumetric_split(self) -> tuple[Callable, Callable] | None:
        return self.split


def broadcast_parameters(material: Material, n_cells: int) -> dict[str, np.ndarray]:
    """The material's parameters as float arrays ``(n_cells,)``."""
    out = {}
    for key, value in material.parameters().items():
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(n_cells, float(arr))
        elif arr.shape != (n_cells,):
            raise ConfigError(f"{material.name}.{key}", f"per-cell values need shape "
                              f"({n_cells},), got {arr.shape}")
        out[key] = arr
    return out
