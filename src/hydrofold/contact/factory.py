"""Build the contact term of a Model from its ContactOptions (validation and defaults)."""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from .._jax import jax, jnp
from ..errors import ConfigError, check_range
from ..fem.kinematics import cell_geometry
from ..materials.base import broadcast_parameters
from ..model import ContactOptions, Model
from .barrier import ContactTerm
from .floor import FloorPlane, floor_min_distance
from .surface import contact_surface

#: CCD methods: ``ContactOptions.ccd`` picks one.
CCD_METHODS = ("tight_inclusion", "additive")

#: Temperature (K) at which the elastic stiffness scale is evaluated: the reference
#: temperature of the gels (an estimate of the stiffness is all the barrier needs).
SCALE_TEMPERATURE = 300.0


def _ccd_method(options: ContactOptions) -> str:
    method = options.ccd
    if method not in CCD_METHODS:
        raise ConfigError("contact.ccd", f"{method!r} is not one of {', '.join(CCD_METHODS)}")
    return method


def _check_options(options: ContactOptions) -> None:
    inf = math.inf
    if options.dhat is not None:
        check_range("contact.dhat", options.dhat, 0.0, inf)
    if options.stiffness is not None:
        check_range("contact.stiffness", options.stiffness, 0.0, inf)
    check_range("contact.dhat_relative", options.dhat_relative, 0.0, inf)
    check_range("contact.ccd_tolerance", options.ccd_tolerance, 0.0, inf)
    n_it = options.ccd_max_iterations
    if isinstance(n_it, bool) or not isinstance(n_it, (int, np.integer)) or n_it < 1:
        raise ConfigError("contact.ccd_max_iterations",
                          f"{n_it!r} is outside the allowed range: an integer >= 1")


def _floor_plane(options: ContactOptions, dim: int) -> FloorPlane | None:
    if options.floor is None:
        return None
    try:
        point, normal = options.floor
        point = np.asarray(point, dtype=float).ravel()
        normal = np.asarray(normal, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ConfigError("contact.floor", "expected (point, normal), two vectors of length "
                          f"{dim}") from None
    if point.size != dim or normal.size != dim:
        raise ConfigError("contact.floor", f"point and normal need {dim} components each, got "
                          f"{point.size} and {normal.size}")
    length = float(np.linalg.norm(normal))
    if not (np.all(np.isfinite(point)) and np.isfinite(length) and length > 0.0):
        raise ConfigError("contact.floor", "point must be finite and normal a finite, "
                          "non-zero vector")
    return FloorPlane(point, normal / length)


@partial(jax.jit, static_argnums=0)
def _tangent_at_identity(energy, T, params):
    """d2W/dF2 ``(3, 3, 3, 3)`` at ``F = I`` (compiled once per energy function)."""
    return jax.hessian(lambda F: energy(F, T, params))(jnp.eye(3))


def elastic_stiffness_scale(model: Model) -> float:
    """Estimate of the mean diagonal entry of the elastic stiffness matrix (kT/v
    length^(dim-2)): ``sum_cells n_nodes_per_cell * c * V_cell^(1 - 2/dim) / n_nodes`` with
    ``c`` the largest in-plane diagonal entry of the material tangent ``d2W/dF2`` at
    ``F = I`` (at :data:`SCALE_TEMPERATURE`; per region, at mean parameters) and ``V_cell`` the
    cell measure. The adaptive barrier stiffness is matched to it
    (:meth:`ContactTerm._minimum_stiffness`)."""
    mesh = model.mesh
    dim = mesh.dim
    volume = cell_geometry(mesh.points, mesh.cells, mesh.element).dV.sum(axis=1)
    plane = [0, 1, 3, 4] if dim == 2 else list(range(9))
    total = 0.0
    for region, material in model.materials.items():
        cells = mesh.cells_of(region)
        params = {k: jnp.asarray(float(np.mean(v))) for k, v in
                  broadcast_parameters(material, cells.size).items()}
        energy = material.energy_fn()
        A = np.asarray(_tangent_at_identity(energy, SCALE_TEMPERATURE, params)).reshape(9, 9)
        c = float(np.max(np.abs(np.diag(A)[plane])))
        total += c * float(np.sum(volume[cells] ** (1.0 - 2.0 / dim)))
    return mesh.element.n_nodes * total / mesh.n_nodes


def make_contact_term(model: Model) -> ContactTerm:
    """The IPC contact term of ``model`` (its ``contact`` options must be set).

    - surface: the mesh boundary split into linear pieces (:func:`contact_surface`);
    - ``dhat``: ``options.dhat`` or ``dhat_relative`` times the mean surface edge length;
    - stiffness: ``options.stiffness`` or adaptive (:meth:`ContactTerm.begin_solve`), from
      :func:`elastic_stiffness_scale` and ``dhat``;
    - CCD: ``ipctk.TightInclusionCCD(ccd_tolerance, ccd_max_iterations)``, or
      ``ipctk.AdditiveCCD()`` where the options carry ``ccd="additive"``.

    Raises ConfigError for options out of range, a floor of the wrong dimension or one the
    body does not lie strictly in front of, and a reference configuration whose surfaces
    already touch or intersect.
    """
    options = model.contact
    if options is None:
        raise ConfigError("contact", "the model has no contact options")
    _check_options(options)
    mesh = model.mesh
    surface = contact_surface(mesh)
    h_mean = surface.mean_edge_length(mesh.points)
    dhat = float(options.dhat) if options.dhat is not None else options.dhat_relative * h_mean
    floor = _floor_plane(options, mesh.dim)
    if floor is not None:
        s_min = floor_min_distance(floor, mesh.points[surface.nodes])
        if not s_min > 0.0:
            raise ConfigError("contact.floor", f"the body must lie strictly in front of the "
                              f"floor (along its normal); closest surface node at {s_min:g}")
    scale = 1.0 if options.stiffness is not None else elastic_stiffness_scale(model)
    term = ContactTerm(mesh.points, surface, dhat, options.ccd_tolerance,
                       int(options.ccd_max_iterations), options.stiffness, floor, scale,
                       model.dofs.free, _ccd_method(options))
    u0 = np.zeros(term.n_dofs)
    if term.has_intersections(u0) or not term.min_distance(u0) > 0.0:
        raise ConfigError("mesh", "surfaces touch or intersect in the reference "
                          "configuration; separate the bodies by a gap (contact needs a "
                          "positive distance between non-adjacent boundary pieces)")
    return term
