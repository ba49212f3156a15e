"""The Model: a mesh, a material per region, constraints, loads and contact options.

A model is data (frozen dataclasses). :func:`hydrofold.solvers.build_potential` turns it into
the total potential (elastic energy + gravity + contact) that the solvers minimize. This module
also holds the two small values every energy term is evaluated with: the :class:`LoadState`
(temperature and load factor) and the :class:`DofMap` (which unknowns are free).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np

from .errors import ConfigError
from .materials.base import Material
from .mesh.mesh import Mesh


@dataclass(frozen=True)
class Clamp:
    """Fix displacement components (default: all) of the nodes of ``region`` to zero."""

    region: str
    components: tuple[int, ...] | None = None


@dataclass(frozen=True)
class Prescribed:
    """Prescribe displacement component ``component`` of the nodes of ``region`` to
    ``value`` times the load factor (the load factor is 1 in temperature continuation)."""

    region: str
    component: int
    value: float


@dataclass(frozen=True)
class Gravity:
    """Body force rho g per reference volume: ``acceleration`` (a vector of length dim, in
    length units per ... such that rho * g is in kT/v per length) times each material's
    ``density`` (or the per-region ``density`` override here). Scaled by the load factor in
    load continuation, applied in full in temperature continuation."""

    acceleration: tuple[float, ...]
    density: Mapping[str, float] | None = None


@dataclass(frozen=True)
class ContactOptions:
    """Self-contact by the IPC barrier (see :mod:`hydrofold.contact`).

    dhat : barrier activation distance (None: a fraction of the mean boundary edge length).
    stiffness : barrier stiffness kappa (None: chosen adaptively as ipctk recommends).
    floor : optional rigid plane ``(point, normal)`` the body cannot pass.
    ccd_tolerance, ccd_max_iterations : tight-inclusion CCD settings.
    ccd : "tight_inclusion" or "additive" (ipctk.AdditiveCCD: ~40x faster on nearly
        parallel sheets, slightly more conservative steps).
    """

    enabled: bool = True
    dhat: float | None = None
    stiffness: float | None = None
    floor: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    ccd_tolerance: float = 1e-4
    ccd_max_iterations: int = 100_000
    dhat_relative: float = 0.05
    ccd: str = "tight_inclusion"


@dataclass(frozen=True)
class Model:
    """A finite-element model.

    Attributes
    ----------
    mesh : the mesh (2D meshes are plane strain).
    materials : region name -> material; the regions must cover every cell exactly once
        (``"all"`` names the whole mesh).
    constraints : clamps and prescribed displacements.
    gravity : optional body force.
    contact : optional self-contact options.
    volumetric_integration : "full" or "reduced": selective reduced integration of the
        volumetric part of materials that declare it (``volumetric_split``), against
        volumetric locking of nearly incompressible solids (nu -> 0.5) on quadratic cells.
    """

    mesh: Mesh
    materials: Mapping[str, Material]
    constraints: Sequence[Clamp | Prescribed] = ()
    gravity: Gravity | None = None
    contact: ContactOptions | None = None
    volumetric_integration: str = "full"

    def __post_init__(self):
        object.__setattr__(self, "constraints", tuple(self.constraints))
        if self.volumetric_integration not in ("full", "reduced"):
            raise ConfigError("volumetric_integration", f"{self.volumetric_integration!r} is "
                              "not one of 'full', 'reduced'")
        if not self.materials:
            raise ConfigError("materials", "at least one region needs a material")
        for region, material in self.materials.items():
            if not isinstance(material, Material):
                hint = (" (an energy function: wrap it as UserMaterial(energy, params))"
                        if callable(material) else "")
                raise ConfigError(f"materials.{region}", f"{type(material).__name__} is not a "
                                  "material: it needs name, kind, density, parameters(), "
                                  f"energy_fn(), admissible_fn() and volumetric_split(){hint}")
        self.material_of_cell()  # validates coverage
        for c in self.constraints:
            self.mesh.nodes_of(c.region)
            comps = c.components if isinstance(c, Clamp) else (c.component,)
            for k in comps or ():
                if not 0 <= int(k) < self.mesh.dim:
                    raise ConfigError("constraints.component",
                                      f"{k} is outside the allowed range 0..{self.mesh.dim - 1}")
        if self.gravity is not None and len(self.gravity.acceleration) != self.mesh.dim:
            raise ConfigError("gravity.acceleration", f"needs {self.mesh.dim} components")

    @property
    def region_names(self) -> list[str]:
        return list(self.materials)

    def material_of_cell(self) -> np.ndarray:
        """Index into ``materials`` of each cell; raises if a cell has none or two."""
        owner = -np.ones(self.mesh.n_cells, dtype=np.int64)
        for i, region in enumerate(self.materials):
            cells = self.mesh.cells_of(region)
            if np.any(owner[cells] >= 0):
                other = list(self.materials)[owner[cells][owner[cells] >= 0][0]]
                raise ConfigError("materials", f"regions {other!r} and {region!r} overlap; "
                                  "each cell needs exactly one material")
            owner[cells] = i
        if np.any(owner < 0):
            raise ConfigError("materials", f"{int(np.sum(owner < 0))} cells have no material; "
                              "assign a material to every region (or to 'all')")
        return owner

    @cached_property
    def dofs(self) -> DofMap:
        """The free and prescribed unknowns of the model (computed once)."""
        dofs, values = self.prescribed()
        return DofMap.of(self.mesh.n_nodes, self.mesh.dim, dofs, values)

    def prescribed(self) -> tuple[np.ndarray, np.ndarray]:
        """(dof indices, values at load factor 1) of all constrained dofs; later constraints
        win where two constrain the same dof."""
        dim = self.mesh.dim
        values: dict[int, float] = {}
        for c in self.constraints:
            nodes = self.mesh.nodes_of(c.region)
            if isinstance(c, Clamp):
                comps = range(dim) if c.components is None else c.components
                for k in comps:
                    for d in (nodes * dim + int(k)).tolist():
                        values[d] = 0.0
            else:
                for d in (nodes * dim + int(c.component)).tolist():
                    values[d] = float(c.value)
        dofs = np.array(sorted(values), dtype=np.int64)
        return dofs, np.array([values[d] for d in dofs.tolist()], dtype=float)


@dataclass(frozen=True)
class LoadState:
    """Where on a path the energy is evaluated: the temperature (K) and the load factor that
    scales gravity and the prescribed displacements (1 in temperature continuation)."""

    temperature: float
    load_factor: float = 1.0


def as_load(load: LoadState | float) -> LoadState:
    """``load`` as a :class:`LoadState`; a bare number is a temperature (K) at load factor
    1, so that ``potential.energy(u, 300.0)`` reads as it should."""
    if isinstance(load, LoadState):
        return load
    return LoadState(float(load))


@dataclass(frozen=True, eq=False)
class DofMap:
    """The unknowns of a model: nodal displacements flattened node-major
    (dof = node * dim + component), split into free and prescribed.

    Attributes
    ----------
    n_dofs, dim : number of unknowns, space dimension.
    free : ``(n_free,)`` free dofs, ascending.
    prescribed : ``(n_prescribed,)`` constrained dofs, ascending.
    values : ``(n_prescribed,)`` their values at load factor 1.
    free_index : ``(n_dofs,)`` position of each dof among the free ones (-1: prescribed).
    """

    n_dofs: int
    dim: int
    free: np.ndarray
    prescribed: np.ndarray
    values: np.ndarray
    free_index: np.ndarray

    @classmethod
    def of(cls, n_nodes: int, dim: int, prescribed: np.ndarray, values: np.ndarray) -> DofMap:
        n_dofs = n_nodes * dim
        mask = np.ones(n_dofs, bool)
        mask[prescribed] = False
        free = np.flatnonzero(mask)
        index = -np.ones(n_dofs, dtype=np.int64)
        index[free] = np.arange(free.size)
        return cls(n_dofs, dim, free, np.asarray(prescribed, np.int64),
                   np.asarray(values, float), index)

    @property
    def n_free(self) -> int:
        return int(self.free.size)

    def full(self, x_free: np.ndarray, load_factor: float = 1.0) -> np.ndarray:
        """The full dof vector ``(n_dofs,)`` from the free values and the prescribed values
        at ``load_factor``."""
        u = np.empty(self.n_dofs)
        u[self.free] = x_free
        u[self.prescribed] = load_factor * self.values
        return u
