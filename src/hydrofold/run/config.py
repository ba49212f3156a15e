"""Run files: the TOML input of ``hydrofold run``, validated before anything is computed.

A run file (``docs/runfiles.md``) maps one-to-one onto the Python API:

=================  ==========================================================================
TOML               Python
=================  ==========================================================================
``[structure]``    a builder of :data:`hydrofold.structures.BUILDERS` called with the keys
``[mesh]``         :func:`hydrofold.mesh.read_mesh` (physical groups become regions)
``[materials.R]``  the material of region R: :class:`~hydrofold.materials.NeoHookean`,
                   :meth:`PNIPAMGel.pnipam(**overrides) <hydrofold.materials.gel.PNIPAMGel>`,
                   :class:`~hydrofold.materials.UserMaterial` (energy from a Python file)
``[[constraints]]``:class:`~hydrofold.model.Clamp`, :class:`~hydrofold.model.Prescribed`
``[gravity]``      :class:`~hydrofold.model.Gravity`
``[contact]``      :class:`~hydrofold.model.ContactOptions` (overrides the builder's)
``[schedule]``     :class:`~hydrofold.solvers.Schedule` + ``ContinuationOptions`` (or, with
                   ``parameter = "time"``, :class:`~hydrofold.solvers.TimeSchedule`)
``[kinetics]``     :class:`~hydrofold.assembly.mixed.SolventBoundary` (immersed / sealed)
``[solver]``       :class:`~hydrofold.solvers.NewtonOptions` + the linear solver name
``[output]``       what the runner writes besides ``result.xdmf`` and ``summary.json``
``[units]``        the model's units (:class:`hydrofold.units.UnitSystem`): length, v, T of kT/v
``[sweep]``        a design sweep (``hydrofold sweep``; read by :mod:`hydrofold.run.sweep_spec`)
``[scatter]``      a yield study under fabrication scatter (``hydrofold sweep``; read by
                   :mod:`hydrofold.run.scatter`)
=================  ==========================================================================

Every dimensional value may be a quantity string (``"25 degC"``, ``"200 kPa"``, ``"50 um"``):
it is converted to the model's units (:mod:`hydrofold.units`) before the ranges are checked, so
the same one-line errors apply; a bare number keeps the model's unit (K, kT/v, the geometry's
length). ``overrides`` (``hydrofold run --set KEY=VALUE``) are applied to the parsed file first
(:mod:`hydrofold.run.overrides`).

:func:`load_config` reads and checks the file (types, ranges, unknown keys, builder name and
parameters, files) without importing JAX or the solvers, so that an input error is reported at
once; it executes no user code. Building the structure from it (loading a user module, once
per process: :mod:`hydrofold.run.usercode`), the schedule, the Newton options and the linear
solver are :mod:`hydrofold.run.build`'s. What a run's results depend on (the settings, every
file the run file names, hydrofold's version) is :func:`fingerprint`'s. Every error is a
:class:`RunFileError` (a :class:`~hydrofold.errors.ConfigError`) whose one-line message names
the file, the field as a dotted path (``materials.centre.E``) and what is allowed.
"""

from __future__ import annotations

import inspect
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping, Union

from pydantic import (BeforeValidator, ConfigDict, Field, PrivateAttr, ValidationError,
                      ValidationInfo, model_validator)
from pydantic_core import PydanticCustomError

from .. import viz  # a lazy package: its field and colour-map checks run when the keys are set
from ..errors import ConfigError
from ..structures.catalogue import BUILDERS, builder_signature
from ..structures.dimensions import PARAMETER_KINDS
from ..units import QuantityError, UnitSystem, is_quantity_text
from .fingerprint import PATH_KEYS, STEP_KEYS, config_hash, fingerprint, named_files
from .overrides import apply_overrides, override_of
from .schema import (Checked, Conversion, InUnits, Integer, NonNegative, Number, Numbers,
                     PairsInUnits, Positive, Real, RunFileError, UnitsSection, _kind, _Section,
                     did_you_mean, listing, unit_system)

__all__ = ["PATH_KEYS", "STEP_KEYS", "RunConfig", "RunFileError", "check_user_chi",
           "config_from_dict", "config_hash", "did_you_mean", "fingerprint", "listing",
           "load_config", "named_files"]


class StructureSection(_Section):
    """``builder`` plus the builder's keyword arguments (checked against its signature;
    quantity strings converted by :data:`~hydrofold.structures.dimensions.PARAMETER_KINDS`);
    ``smoke = true``: the builder's smoke size, as ``--smoke`` asks for it (so that a run file
    written from a smoke-size run, a design's ``best.toml``, reproduces it as a plain run)."""

    model_config = ConfigDict(extra="allow", strict=True, frozen=True)
    builder: str
    smoke: bool = False

    @model_validator(mode="before")
    @classmethod
    def _quantities(cls, data, info: ValidationInfo):
        if not isinstance(data, dict):
            return data
        conversion = (info.context or {}).get("units") or Conversion(UnitSystem())
        out = dict(data)
        for key, value in data.items():
            kind = PARAMETER_KINDS.get(key)
            if kind is None or key == "builder":
                continue
            if kind == "material":
                if not is_quantity_text(value):
                    continue
                kind = "stress"
            try:
                out[key] = conversion.value(value, kind, key)
            except QuantityError as exc:
                raise PydanticCustomError("quantity", "{msg}",
                                          {"msg": exc.message, "key": key}) from None
        return out

    def params(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class MeshSection(_Section):
    file: str


Density = Annotated[NonNegative, InUnits("density")]


class NeoHookeanSection(_Section):
    type: Literal["neo-hookean"]
    E: Annotated[Numbers(0.0, scalar_ok=True), InUnits("stress")]
    nu: Number(-1.0, 0.5) = 0.3
    density: Density = 0.0


class GelSection(_Section):
    type: Literal["gel"]
    nv: Annotated[Positive, InUnits("stress")] | None = None
    lambda0: Number(1.0) | None = None
    a0: Real | None = None
    b0: Annotated[Real, InUnits("inverse_temperature")] | None = None
    a1: Real | None = None
    b1: Annotated[Real, InUnits("inverse_temperature")] | None = None
    mu: Annotated[Real, InUnits("energy")] | None = None
    reference_temperature: Annotated[Positive, InUnits("temperature")] | None = None
    entropic_factor: bool | None = None
    density: Density | None = None
    diffusivity: Annotated[Positive, InUnits("diffusivity")] | None = None  # L^2 per time unit
    # the mixing law (docs/gel.md, "Chi laws"): Cai & Suo's a0 ... b1 above, the smooth step's
    # four numbers, or a user's chi(T, phi, params) from a Python file
    chi: Literal["cai-suo", "tanh", "user"] | None = None
    chi_low: Real | None = None
    chi_high: Real | None = None
    transition_temperature: Annotated[Positive, InUnits("temperature")] | None = None
    transition_width: Annotated[Positive, InUnits("temperature_difference")] | None = None
    chi_module: str | None = None
    chi_function: str | None = None
    chi_params: dict[str, Real] | None = None


class UserSection(_Section):
    type: Literal["user"]
    module: str
    function: str
    params: dict[str, Numbers(scalar_ok=True)] = {}
    admissible: str | None = None
    density: Density = 0.0
    kind: Literal["gel", "polymer", "user"] = "user"


MaterialSection = Annotated[Union[NeoHookeanSection, GelSection, UserSection],
                            Field(discriminator="type")]


class ClampSection(_Section):
    type: Literal["clamp"]
    region: str
    components: list[Integer(0, 2)] | None = None


class PrescribedSection(_Section):
    type: Literal["prescribed"]
    region: str
    component: Integer(0, 2)
    value: Annotated[Real, InUnits("length")]


ConstraintSection = Annotated[Union[ClampSection, PrescribedSection],
                              Field(discriminator="type")]


class GravitySection(_Section):
    acceleration: Annotated[Numbers(), InUnits("acceleration")]
    density: dict[str, Density] | None = None


def _floor_lengths(value, info: ValidationInfo):
    """The floor's point is a length, its normal a direction."""
    if isinstance(value, list) and value and isinstance(value[0], list):
        conversion = (info.context or {}).get("units") or Conversion(UnitSystem())
        try:
            return [conversion.value(value[0], "length"), *value[1:]]
        except QuantityError as exc:
            raise PydanticCustomError("quantity", "{msg}", {"msg": exc.message}) from None
    return value


class ContactSection(_Section):
    enabled: bool = True
    dhat: Annotated[Positive, InUnits("length")] | None = None
    stiffness: Positive | None = None
    floor: Annotated[list[Numbers()], BeforeValidator(_floor_lengths)] | None = None
    ccd_tolerance: Positive | None = None
    ccd_max_iterations: Integer(1) | None = None
    dhat_relative: Positive | None = None


class ScheduleSection(_Section):
    """Every key optional: given keys override the builder's default schedule. A time
    schedule (``parameter = "time"``, swelling kinetics) takes the temperature from
    ``temperature_history`` or a ramp (``ramp_rate`` with ``ramp_temperatures``), else holds
    ``temperature``; ``bath_mu_history`` shifts the bath's chemical potential in time
    (:mod:`hydrofold.run.kinetics_file`)."""

    parameter: Literal["temperature", "load", "time"] | None = None
    start: Annotated[Real, InUnits("schedule_value")] | None = None
    stop: Annotated[Real, InUnits("schedule_value")] | None = None
    outputs: Annotated[list[Real], InUnits("schedule_value")] | None = None
    temperature: Annotated[Positive, InUnits("temperature")] | None = None
    initial_step: Annotated[Positive, InUnits("schedule_step")] | None = None
    min_step: Annotated[Positive, InUnits("schedule_step")] | None = None
    max_step: Annotated[Positive, InUnits("schedule_step")] | None = None
    grow: Number(1.0, low_incl=True) | None = None
    cut: Number(0.0, 1.0) | None = None
    easy_iterations: Integer(0) | None = None
    predictor: Literal["hermite", "tangent", "extrapolate", "previous"] | None = None
    target_iterations: Integer(0) | None = None
    path: Literal["auto", "plain", "arclength"] | None = None
    stability: bool | None = None
    temperature_history: Annotated[list[Numbers(length=2)],
                                   PairsInUnits("time", "temperature")] | None = None
    ramp_rate: Annotated[Positive, InUnits("temperature_rate")] | None = None
    ramp_temperatures: Annotated[Numbers(0.0, length=2), InUnits("temperature")] | None = None
    bath_mu_history: Annotated[list[Numbers(length=2)],
                               PairsInUnits("time", "energy")] | None = None


class KineticsSection(_Section):
    """Swelling kinetics (a time schedule): which free gel surfaces touch the bath
    (``immersed``: regions, default every free gel surface; ``sealed``: regions taken out),
    and whether to follow the equilibrium path at the output temperatures for comparison."""

    immersed: list[str] | None = None
    sealed: list[str] = []
    equilibrium_reference: bool = False


class SolverSection(_Section):
    linear_solver: Literal["auto", "pardiso", "superlu", "amg"] = "auto"
    tangent: Literal["auto", "exact", "projected"] = "auto"
    rtol: Positive = 1e-8
    atol: NonNegative = 1e-10
    xtol: Positive = 1e-8
    max_iterations: Integer(1) = 30
    exact_tangent_below: Number(0.0, 1.0, high_incl=True) = 1e-2
    armijo: Number(0.0, 1.0) = 1e-4
    max_backtracks: Integer(1) = 30
    linear_method: Literal["auto", "direct", "krylov"] = "auto"
    volumetric_integration: Literal["full", "reduced"] | None = None  # a Model option
    # MKL, OpenMP, OpenBLAS, numba (and XLA at 1) threads of this run; None: the process's
    # own (hydrofold._threads)
    threads: Integer(1) | None = None


class OutputSection(_Section):
    """What the runner writes besides the series and the summary, and how pictures look."""

    frames: bool = True
    gif: bool = True
    vtu: bool = False
    view: Numbers(length=2) = [25.0, -60.0]
    field: Checked(lambda name: viz.check_field(name)) = "material"
    colormap: Checked(lambda name: viz.colormap(name)) = "viridis"
    gif_duration: Number(0.0, 60.0, high_incl=True) = 3.0
    fps: Number(0.0, 50.0, high_incl=True) = 10.0
    interpolate: bool = False
    length_unit: str | None = None  # None: [units] length, else "h" (the layer thickness)
    dpi: Number(20.0, 600.0, low_incl=True, high_incl=True) = 100.0  # pixels per inch
    measures: list[str] | None = None  # plotted against time in measures.png (time schedules)


class RunConfig(_Section):
    """A validated run file. ``source`` is the file (or a label), ``base_dir`` the folder
    that relative paths in it refer to."""

    structure: StructureSection | None = None
    mesh: MeshSection | None = None
    materials: dict[str, MaterialSection] = {}
    constraints: list[ConstraintSection] | None = None
    gravity: GravitySection | None = None
    contact: ContactSection | None = None
    schedule: ScheduleSection = ScheduleSection()
    kinetics: KineticsSection | None = None
    solver: SolverSection = SolverSection()
    output: OutputSection = OutputSection()
    units: UnitsSection | None = None
    sweep: dict[str, Any] | None = None  # checked by hydrofold.run.sweep_spec
    scatter: dict[str, Any] | None = None  # checked by hydrofold.run.scatter
    # ``hydrofold design``'s table, validated by hydrofold.run.design.config (``hydrofold run``
    # runs the starting design and leaves it alone)
    design: dict[str, Any] | None = None

    _source: str = PrivateAttr("<dict>")
    _base_dir: Path = PrivateAttr(Path("."))
    _overrides: dict = PrivateAttr(default_factory=dict)  # dotted key -> value as given
    _origin: str = PrivateAttr("overrides")
    _units: UnitSystem = PrivateAttr(default_factory=UnitSystem)
    _units_used: dict = PrivateAttr(default_factory=dict)  # kind -> units as written
    _raw: dict = PrivateAttr(default_factory=dict)  # the file's dict before the overrides

    @property
    def source(self) -> str:
        return self._source

    @property
    def overrides(self) -> dict[str, Any]:
        """The overridden keys and their values as given (``hydrofold run --set``)."""
        return dict(self._overrides)

    @property
    def unit_system(self) -> UnitSystem:
        """The :class:`~hydrofold.units.UnitSystem` of the file's ``[units]``."""
        return self._units

    @property
    def units_used(self) -> dict[str, list[str]]:
        """Kind -> the units the file (and its overrides) wrote quantities in."""
        return {k: list(v) for k, v in self._units_used.items()}

    @property
    def raw(self) -> dict[str, Any]:
        """The run file's dict as read, before the overrides."""
        return dict(self._raw)

    @property
    def base_dir(self) -> Path:
        return self._base_dir

    def error(self, field: str, message: str, kind: str = "") -> RunFileError:
        return RunFileError(self._source, field, message, override_of(field, self._overrides),
                            self._origin, kind)


# --------------------------------------------------------------------------- errors
def _dotted(loc: tuple, data: Any) -> str:
    """Dotted path of a pydantic location in the raw data (union members and tags, which
    pydantic inserts into the location, are skipped)."""
    out = ""
    cur = data
    for item in loc:
        if isinstance(cur, dict) and isinstance(item, str) and item in cur:
            out = f"{out}.{item}" if out else item
            cur = cur[item]
        elif isinstance(cur, list) and isinstance(item, int) and 0 <= item < len(cur):
            out = f"{out}[{item}]"
            cur = cur[item]
    return out


_TAGS = {"materials": "'gel', 'neo-hookean', 'user'", "constraints": "'clamp', 'prescribed'"}


def _from_validation(exc: ValidationError, data: dict, source: str,
                     overrides: Mapping[str, Any] = {}, origin: str = "overrides"
                     ) -> RunFileError:
    errors = exc.errors()
    err = errors[0]
    field = _dotted(err["loc"], data)
    kind = err["type"]
    ctx = err.get("ctx") or {}
    if kind == "unknown_key":
        field = f"{field}.{ctx['key']}" if field else str(ctx["key"])
        message = err["msg"]
    elif kind == "missing":
        field = f"{field}.{err['loc'][-1]}" if field else str(err["loc"][-1])
        message = "required key is missing"
    elif kind == "union_tag_invalid":
        field = f"{field}.type"
        message = f"unknown type {ctx.get('tag')!r}; allowed: {ctx.get('expected_tags')}"
    elif kind == "union_tag_not_found":
        field = f"{field}.type"
        message = "required key is missing; allowed: " + _TAGS.get(str(err["loc"][0]), "?")
    elif kind in ("type", "range", "item", "quantity", "choice"):
        if kind == "quantity" and ctx.get("key"):
            field = f"{field}.{ctx['key']}" if field else str(ctx["key"])
        message = err["msg"]
    else:
        msg = err["msg"]
        message = f"{msg[:1].lower()}{msg[1:]}, got {err.get('input')!r}"
    if len(errors) > 1:
        message += f" (and {len(errors) - 1} more error{'s' if len(errors) > 2 else ''})"
    field = field or "(top level)"
    return RunFileError(source, field, message, override_of(field, overrides), origin,
                        "unknown_key" if kind == "unknown_key" else "")


# --------------------------------------------------------------------------- loading
def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None,
                origin: str = "overrides") -> RunConfig:
    """Read and validate a run file (see the module docstring), with ``overrides`` (dotted
    key -> value, :mod:`hydrofold.run.overrides`) applied first."""
    path = Path(path)
    if not path.is_file():
        raise RunFileError(str(path), "FILE", "no such file" if not path.exists()
                           else "not a file")
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise RunFileError(str(path), "(syntax)", f"invalid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RunFileError(str(path), "FILE", f"cannot read: {exc}") from None
    return config_from_dict(data, source=str(path), base_dir=path.parent,
                            overrides=overrides, origin=origin)


def config_from_dict(data: Mapping[str, Any], source: str = "<dict>",
                     base_dir: str | Path = ".", overrides: Mapping[str, Any] | None = None,
                     origin: str = "overrides") -> RunConfig:
    """Validate a run-file dict (the parsed TOML) and check builder, files and user
    energies. ``source`` labels error messages; relative paths refer to ``base_dir``.
    ``overrides`` (dotted key -> value) are set first; errors about them say so (``origin``:
    where they came from). Quantity strings are converted with the file's ``[units]``."""
    raw = dict(data)
    overrides = dict(overrides or {})
    try:
        data = apply_overrides(raw, overrides)
    except ConfigError as exc:
        raise RunFileError(source, exc.field, exc.message, exc.field, origin) from None
    try:
        units_section = UnitsSection.model_validate(data.get("units") or {}) \
            if isinstance(data.get("units"), dict) else None
        system = unit_system(units_section)
    except ValidationError as exc:
        inner = _from_validation(exc, data.get("units"), source, overrides, origin)
        field = f"units.{inner.field}"
        raise RunFileError(source, field, inner.message, override_of(field, overrides),
                           origin, inner.kind) from None
    except QuantityError as exc:
        raise RunFileError(source, exc.field, exc.message, override_of(exc.field, overrides),
                           origin) from None
    conversion = Conversion(system)
    try:
        cfg = RunConfig.model_validate(data, context={"units": conversion})
    except ValidationError as exc:
        # locate errors in [units] by their own path too
        raise _from_validation(exc, data, source, overrides, origin) from None
    cfg._source = source
    cfg._base_dir = Path(base_dir)
    cfg._overrides = overrides
    cfg._origin = origin
    cfg._units = system
    cfg._units_used = conversion.used
    cfg._raw = raw
    if (cfg.structure is None) == (cfg.mesh is None):
        raise cfg.error("structure", "give exactly one of [structure] (a builder) and [mesh] "
                        "(a mesh file)")
    if cfg.structure is not None:
        _check_builder(cfg)
    else:
        file = cfg.base_dir / cfg.mesh.file
        if not file.is_file():
            raise cfg.error("mesh.file", f"no such file: {str(file)!r}")
        if not cfg.materials:
            raise cfg.error("materials", "a [mesh] run needs a [materials.GROUP] table for "
                            "each physical group of cells")
    for region, mat in cfg.materials.items():
        # a module is checked to exist here and executed when the structure is built
        if isinstance(mat, UserSection) and not (cfg.base_dir / mat.module).is_file():
            raise cfg.error(f"materials.{region}.module",
                            f"no such file: {str(cfg.base_dir / mat.module)!r}")
        if isinstance(mat, GelSection) and mat.chi == "user":
            check_user_chi(cfg, region, mat)
    return cfg


def _check_builder(cfg: RunConfig) -> None:
    name = cfg.structure.builder
    known = BUILDERS
    if name not in known:
        raise cfg.error("structure.builder", f"unknown builder {name!r}"
                        f"{did_you_mean(name, known)}; allowed: {listing(known)}",
                        "unknown_key")
    sig = builder_signature(name)  # read from the source: the builder is not imported
    params = cfg.structure.params()
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return
    accepted = [n for n, p in sig.parameters.items()
                if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and n != "smoke"]
    for key, value in params.items():
        if key not in accepted:
            raise cfg.error(f"structure.{key}", f"unknown parameter of builder {name!r}"
                            f"{did_you_mean(key, accepted)}; allowed: {listing(accepted)}",
                            "unknown_key")
        kind = _simple_kind(sig.parameters[key])
        if kind is not None and not _KINDS[kind][0](value):
            raise cfg.error(f"structure.{key}", f"expected {_KINDS[kind][1]}, got {value!r} "
                            f"({_kind(value)})")
    for key in accepted:
        if sig.parameters[key].default is inspect.Parameter.empty and key not in params:
            raise cfg.error(f"structure.{key}", f"required parameter of builder {name!r} "
                            "is missing")


_KINDS = {"bool": (lambda v: isinstance(v, bool), "true or false"),
          "int": (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
          "float": (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
                    "a number"),
          "str": (lambda v: isinstance(v, str), "a string")}


def _simple_kind(param: inspect.Parameter) -> str | None:
    """``bool``, ``int``, ``float`` or ``str`` when a builder parameter is annotated with
    exactly that type (or, unannotated, has such a default); None: the builder checks."""
    ann = param.annotation
    if ann is not inspect.Parameter.empty:
        name = ann if isinstance(ann, str) else getattr(ann, "__name__", None)
        return name if name in _KINDS else None
    default = param.default
    for name in _KINDS:  # bool before int: True is an int
        if type(default).__name__ == name:
            return name
    return None


def check_user_chi(cfg: RunConfig, region: str, mat: GelSection) -> None:
    """A gel table with ``chi = "user"`` names its module and function, and the module
    exists; it is executed when the structure is built (:func:`hydrofold.run.gel_law.
    load_user_chi`), never by a command that only reads the file."""
    field = f"materials.{region}"
    for key in ("chi_module", "chi_function"):
        if getattr(mat, key) is None:
            raise cfg.error(f"{field}.{key}", "required with chi = 'user'")
    file = Path(cfg.base_dir) / mat.chi_module
    if not file.is_file():
        raise cfg.error(f"{field}.chi_module", f"no such file: {str(file)!r}")
