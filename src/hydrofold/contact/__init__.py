"""Self-contact by the IPC barrier (ipctk): folding surfaces that meet never pass through.

:func:`make_contact_term` turns a model's :class:`~hydrofold.model.ContactOptions` into a
:class:`ContactTerm`, an energy term of the total potential (:mod:`hydrofold.solvers.potential`)
that answers ``value / gradient / hessian / max_step / begin_solve`` (the driver's hook between
Newton solves). The mesh boundary is split into linear segments (2D) or triangles (3D); the
barrier acts between all non-adjacent pieces (self-contact and contact between bodies of one
mesh alike) and, optionally, against a rigid floor plane. See ``docs/contact.md``.

Importing this package imports ipctk.
"""

from .barrier import ContactTerm
from .factory import elastic_stiffness_scale, make_contact_term
from .floor import FloorPlane
from .surface import ContactSurface, contact_surface

__all__ = ["ContactSurface", "ContactTerm", "FloorPlane", "contact_surface",
           "elastic_stiffness_scale", "make_contact_term"]
