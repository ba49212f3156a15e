"""The ``[design]`` table of a run file (``hydrofold design``), validated before anything runs.

::

    [design]
    optimizer = "lbfgsb"      # L-BFGS-B (scipy); "mma" (nlopt) for constrained problems
    max_iterations = 60
    tolerance = 1e-12         # relative decrease of the objective that stops the optimiser

    [[design.variables]]      # a region's design field ...
    name = "E_ends"
    parameter = "materials.ends.E"
    lower = 0.01
    upper = 10.0
    log = true
    initial = 0.5             # default: the file's value

    [[design.variables]]      # ... a builder argument that moves the mesh ...
    name = "hinge_width"
    parameter = "structure.hinge_width"
    lower = 2.0
    upper = 4.0

    [[design.variables]]      # ... or a density per cell interpolating Young's modulus
    name = "stiffness"
    parameter = "materials.polymer.E"
    per_cell = true
    between = [0.02, 1.0]     # E at density 0 and 1
    interpolation = "simp"    # or "ramp"
    penalty = 3.0
    filter_radius = 1.0

    [[design.objective]]      # one table per term, summed
    type = "nodes"            # nodes | curve | tip_position | tip_rotation | fold_angles |
    temperature = 284.0       # closure_gap | fold_fraction | total_variation
    target = { run = "heart" }

On a time schedule (swelling kinetics, ``[schedule] parameter = "time"``) the design is one
through time (:class:`~hydrofold.design.KineticDesignProblem`): each term names the ``time``
of the state it reads instead of a temperature; ``fold_fraction`` (``fraction``, ``hinges``,
``target``, ``mode = "at" | "by" | "until"``, ``softness``) is how far hinges have folded
then; ``[design] times`` optionally fixes the path's step times (default: the starting
design's accepted ones).

    [[design.constraints]]
    type = "volume_fraction"
    variable = "stiffness"
    max = 0.5

Every dimensional value may be a quantity string, as in the rest of the run file: an
objective's ``temperature = "11 degC"``, a variable's bounds ``lower = "0.5 MPa"`` (in the kind
of what it designs: a modulus, a builder's length, ...), a per-cell field's ``between``
(Young's moduli). Every error is a :class:`~hydrofold.run.config.RunFileError` naming the
field.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal, Union

from pydantic import Field, ValidationError, ValidationInfo, model_validator
from pydantic_core import PydanticCustomError

from ...structures.dimensions import PARAMETER_KINDS
from ...units import QuantityError
from ..config import GelSection, NeoHookeanSection, RunConfig, _from_validation
from ..schema import (Conversion, InUnits, Integer, Number, Numbers, Positive, Real, _Section,
                      field_kinds)

__all__ = ["DesignSection", "RobustSection", "design_section", "parameter_kind"]

#: material field -> its kind, of the sections that have it (for a region the run file does
#: not give a material table of its own: the builder's)
_MATERIAL_KINDS = {**field_kinds(GelSection), **field_kinds(NeoHookeanSection)}


def parameter_kind(cfg: RunConfig, parameter: str) -> str:
    """The kind (:data:`hydrofold.units.KINDS`) of the run-file value ``parameter`` names
    (``structure.hinge_width``: a length; ``materials.ends.E``: a stress); a pure number when
    it has no unit."""
    parts = parameter.split(".")
    if parts[0] == "structure" and len(parts) > 1:
        head = re.split(r"[\[.]", parameter[len("structure."):], maxsplit=1)[0]
        kind = PARAMETER_KINDS.get(head, "dimensionless")
        return "stress" if kind == "material" else kind
    if parts[0] == "materials" and len(parts) == 3:
        mat = cfg.materials.get(parts[1])
        kinds = field_kinds(type(mat)) if isinstance(mat, (GelSection, NeoHookeanSection)) \
            else _MATERIAL_KINDS
        return kinds.get(parts[2], "dimensionless")
    return "dimensionless"


class VariableSection(_Section):
    name: str
    parameter: str
    lower: Real | None = None
    upper: Real | None = None
    log: bool = False
    initial: Numbers(scalar_ok=True) | None = None
    per_cell: bool = False
    between: Numbers(0.0, length=2) | None = None
    interpolation: Literal["simp", "ramp"] = "simp"
    penalty: Positive = 3.0
    filter_radius: Number(0.0, low_incl=True) = 0.0

    @model_validator(mode="before")
    @classmethod
    def _quantities(cls, data, info: ValidationInfo):
        """Bounds and initial values in the kind of what ``parameter`` names; a per-cell
        field's ``between`` are Young's moduli, its ``initial`` a density (a pure number)."""
        kind_of = (info.context or {}).get("kind_of")
        if not isinstance(data, dict) or kind_of is None or \
                not isinstance(data.get("parameter"), str):
            return data
        conversion = info.context["units"]
        per_cell = data.get("per_cell") is True
        kind = kind_of(data["parameter"])
        out = dict(data)
        for key in ("lower", "upper", "initial", "between"):
            if key not in data:
                continue
            of = "stress" if key == "between" else "dimensionless" if per_cell else kind
            try:
                out[key] = conversion.value(data[key], of, key)
            except QuantityError as exc:
                raise PydanticCustomError("quantity", "{msg}",
                                          {"msg": exc.message, "key": key}) from None
        return out


class _Term(_Section):
    """A term reads the state at ``temperature`` (a temperature schedule) or at ``time`` (a
    time schedule: swelling kinetics, a design through time); exactly one of them."""

    temperature: Annotated[Positive, InUnits("temperature")] | None = None
    time: Annotated[Positive, InUnits("time")] | None = None
    weight: Positive = 1.0

    @model_validator(mode="after")
    def _one_key(self):
        if (self.temperature is None) == (self.time is None):
            raise PydanticCustomError("term_key", "give temperature (a temperature schedule) "
                                      "or time (a time schedule), one of them")
        return self

    @property
    def at(self) -> float:
        """The temperature (K) or the time of the state the term reads."""
        return float(self.temperature if self.temperature is not None else self.time)


class NodesTerm(_Term):
    type: Literal["nodes"]
    target: Any
    nodes: str | None = None


class CurveTerm(_Term):
    type: Literal["curve"]
    target: Any
    line: Annotated[list, Field(min_length=2, max_length=2)]
    softness: Positive | None = None
    match_ends: bool = False


class TipPositionTerm(_Term):
    type: Literal["tip_position"]
    nodes: str
    target: Annotated[Numbers(), InUnits("length")]


class TipRotationTerm(_Term):
    type: Literal["tip_rotation"]
    target: Real


class FoldAnglesTerm(_Term):
    type: Literal["fold_angles"]
    target: Numbers(scalar_ok=True)
    window: Positive | None = None


class ClosureGapTerm(_Term):
    type: Literal["closure_gap"]
    softness: Positive | None = None


class FoldFractionTerm(_Term):
    type: Literal["fold_fraction"]
    fraction: Number(0.0, 2.0, low_incl=False)
    hinges: list[Integer(0)] | None = None
    target: Numbers(scalar_ok=True) = 90.0
    mode: Literal["at", "by", "until"] = "at"
    softness: Positive = 0.02


class TotalVariationTerm(_Section):
    type: Literal["total_variation"]
    variable: str
    weight: Positive = 1e-3
    epsilon: Positive = 1e-3


ObjectiveSection = Annotated[Union[NodesTerm, CurveTerm, TipPositionTerm, TipRotationTerm,
                                   FoldAnglesTerm, ClosureGapTerm, FoldFractionTerm,
                                   TotalVariationTerm],
                             Field(discriminator="type")]


class VolumeFractionSection(_Section):
    type: Literal["volume_fraction"]
    variable: str
    max: Number(0.0, 1.0, high_incl=True)


class RobustSection(_Section):
    """``[design.robust]``: the design's objective over a fixed sample of the run file's
    ``[scatter]`` (:mod:`hydrofold.design.robust`)."""

    samples: Integer(2) = 8
    seed: Integer(0) = 0
    method: Literal["latin_hypercube", "sobol"] = "latin_hypercube"
    k: Number(0.0, 10.0, low_incl=True, high_incl=True) = 1.0
    workers: Integer(1) | None = None


class DesignSection(_Section):
    optimizer: Literal["lbfgsb", "mma"] = "lbfgsb"
    max_iterations: Integer(1) = 60
    tolerance: Positive = 1e-12
    warm_start: bool = True
    variables: Annotated[list[VariableSection], Field(min_length=1)]
    objective: Annotated[list[ObjectiveSection], Field(min_length=1)]
    constraints: list[VolumeFractionSection] = []
    times: Annotated[list[Positive], InUnits("time")] | None = None
    robust: RobustSection | None = None


def design_section(cfg: RunConfig) -> DesignSection:
    """The validated ``[design]`` table of ``cfg``; a RunFileError if it has none or it is
    wrong."""
    raw = cfg.design
    if raw is None:
        raise cfg.error("design", "the run file has no [design] table (see docs/design.md)")
    try:
        section = DesignSection.model_validate(raw, context={
            "units": Conversion(cfg.unit_system),
            "kind_of": lambda parameter: parameter_kind(cfg, parameter)})
    except ValidationError as exc:
        err = _from_validation(exc, raw, cfg.source)  # located in the table itself
        field = "design" if err.field == "(top level)" else f"design.{err.field}"
        raise cfg.error(field, err.message) from None
    if section.optimizer == "lbfgsb" and section.constraints:
        raise cfg.error("design.optimizer", "constraints need optimizer = 'mma' (L-BFGS-B "
                        "takes bounds only)")
    names = [v.name for v in section.variables]
    for i, v in enumerate(section.variables):
        where = f"design.variables[{i}]"
        if names.count(v.name) > 1:
            raise cfg.error(f"{where}.name", f"{v.name!r} names two variables")
        if v.per_cell:
            if v.between is None:
                raise cfg.error(f"{where}.between", "a per-cell field needs between = [E at "
                                "density 0, E at density 1]")
        elif v.lower is None or v.upper is None:
            raise cfg.error(f"{where}.lower", "a variable needs lower and upper bounds")
        elif not v.lower < v.upper:
            raise cfg.error(f"{where}.upper", f"{v.upper:g} must be > lower {v.lower:g}")
        elif v.log and v.lower <= 0.0:
            raise cfg.error(f"{where}.lower", f"{v.lower:g} must be > 0 on a log scale")
    for i, c in enumerate(section.constraints):
        if c.variable not in names:
            raise cfg.error(f"design.constraints[{i}].variable", f"no variable {c.variable!r}")
    return section
