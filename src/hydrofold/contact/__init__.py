"""Self-contact by the IPC barrier (ipctk): folding surfaces that meet never pass through.

:func:`make_contact_term` turns a model's :class:`~hydrofold.model.ContactOptions` into a
:class:`ContactTerm`, an energy term of the total potential (:mod:`hydrofold.solvers.potential`)
that answers ``value / gradient / hessian / max_step / begin_solve`` (the driver's hook between
Newton solves). The mesh boundary is split into linear segments (2D) or triangles (3D); the
barrier acts between all non-adjacent pieces (self-contact and contact between bodies of one
mesh alike) and, optionally, against a rigid floor plane. See ``docs/contact.md``.

Importing this package imports ipctk.
"""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "barrier": ["ContactTerm"],
    "factory": ["elastic_stiffness_scale", "make_contact_term"],
    "floor": ["FloorPlane"],
    "surface": ["ContactSurface", "contact_surface"],
})
