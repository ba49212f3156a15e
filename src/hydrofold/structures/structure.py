"""What a builder returns: a :class:`Structure` (the model, its default schedule, a geometry
value of its kind, material labels) and the geometry dataclasses the shape measures of
:mod:`hydrofold.analysis.shapes` dispatch on.

Lengths are in the units of the geometry; every value is frozen.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping, Union

from ..materials.base import Material
from ..model import Model
from ..solvers import ContinuationOptions, Schedule, TimeSchedule


@dataclass(frozen=True)
class BeamGeometry:
    """A straight layered plane-strain beam along x (``layered_beam``, the heart, the bilayer).

    length, thickness : x from 0 to ``length``, y from 0 to ``thickness``.
    layers : ``(name, y_bottom, y_top)`` of each layer, bottom to top.
    segments : the x breaks of the segments along the beam, 0 and ``length`` included.
    clamp : the clamped region (``"left"``, ``"right"``, ...), or None for a free beam
        supported at mid-span (or ``"none"``: no support).
    """

    length: float
    thickness: float
    layers: tuple[tuple[str, float, float], ...] = ()
    segments: tuple[float, ...] = ()
    clamp: str | None = None


@dataclass(frozen=True)
class RollGeometry(BeamGeometry):
    """A layered beam meant to roll into a tube of several turns (``swiss_roll``): the beam's
    fields, and its own measures (turns, inner radius, gap between successive turns) on top
    of the beam's (:func:`hydrofold.analysis.shapes.roll_measures`)."""


@dataclass(frozen=True)
class ParallelBeamsGeometry:
    """Two beams along x joined by a block ``x in [0, joint_length]`` (the figure eight).

    length : the beams' length beyond the joint; gap : between them.
    beams : ``(name, y_bottom, y_top)`` of the ``lower`` and the ``upper`` beam.
    """

    length: float
    joint_length: float
    gap: float
    beams: tuple[tuple[str, float, float], ...]


@dataclass(frozen=True)
class HingedBeamGeometry:
    """A polymer beam with gel hinges (the hinged square).

    hinges : ``(position, width, depth)`` per hinge, in order along x.
    gel_side : ``"bottom"`` or ``"top"``.
    clamp_portion : ``(x0, x1)`` of the clamped portion, or None (free beam).
    """

    length: float
    thickness: float
    hinges: tuple[tuple[float, float, float], ...]
    gel_side: str = "bottom"
    clamp_portion: tuple[float, float] | None = None


@dataclass(frozen=True)
class StarGeometry:
    """A star-fish bilayer membrane in the xy plane (3D)."""

    n_arms: int
    arm_length: float
    arm_width: float
    tip_width: float
    thickness: float
    centre_inradius: float


@dataclass(frozen=True)
class BoxNetGeometry:
    """A cross of square panels with gel fold lines (3D box net).

    panels : the panel names (the first is the base).
    closure_pairs : node regions (edge, edge) that meet when the box is closed.
    """

    side: float
    thickness: float
    panels: tuple[str, ...]
    closure_pairs: tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class MeshGeometry:
    """A model read from a mesh file: no structure-specific shape measures."""

    file: str = ""


Geometry = Union[BeamGeometry, RollGeometry, ParallelBeamsGeometry, HingedBeamGeometry,
                 StarGeometry, BoxNetGeometry, MeshGeometry]


def default_schedule(stop: float = 284.0, outputs=(296.0, 292.0, 288.0),
                     initial_step: float = 0.5, start: float = 300.0) -> Schedule:
    """A cooling schedule from ``start`` to ``stop`` K through ``outputs``."""
    return Schedule("temperature", float(start), float(stop), tuple(outputs),
                    steps=ContinuationOptions(initial_step=float(initial_step)))


@dataclass(frozen=True)
class Structure:
    """A built structure.

    name : the structure's name (``"heart"``; a mesh file's ``"mesh:part.msh"``).
    model : the finite-element model.
    schedule : its default schedule (a run file's ``[schedule]`` overrides it key by key): a
        temperature or load :class:`~hydrofold.solvers.Schedule`, or a
        :class:`~hydrofold.solvers.TimeSchedule` (swelling kinetics).
    geometry : a geometry value of the structure's kind (the shape measures dispatch on its
        type).
    labels : region -> legend label (regions of equal label share a colour and an entry).
    description : one line for summaries.
    """

    name: str
    model: Model
    schedule: Schedule | TimeSchedule
    geometry: Geometry
    labels: Mapping[str, str] = field(default_factory=dict)
    description: str = ""

    @property
    def mesh(self):
        return self.model.mesh

    @property
    def materials(self) -> Mapping[str, Material]:
        return self.model.materials

    @property
    def kinds(self) -> dict[str, str]:
        """Region -> material kind (``"gel"``, ``"polymer"``, ``"user"``)."""
        return {region: m.kind for region, m in self.model.materials.items()}

    def label(self, region: str) -> str:
        return str(self.labels.get(region, region))

    def with_model(self, model: Model, **changes) -> Structure:
        """The structure with another model (and any other field changed)."""
        return replace(self, model=model, **changes)
