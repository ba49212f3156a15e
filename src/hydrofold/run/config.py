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
``[schedule]``     :class:`~hydrofold.solvers.Schedule` + ``ContinuationOptions``
``[solver]``       :class:`~hydrofold.solvers.NewtonOptions` + the linear solver name
``[output]``       what the runner writes besides ``result.xdmf`` and ``summary.json``
=================  ==========================================================================

:func:`load_config` reads and checks the file (types, ranges, unknown keys, builder name and
parameters, files, user energies). Building the structure from it, the schedule, the Newton
options and the linear solver are :mod:`hydrofold.run.build`'s. Every error is a
:class:`RunFileError` (a :class:`~hydrofold.errors.ConfigError`) whose one-line message names
the file, the field as a dotted path (``materials.centre.E``) and what is allowed.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib.util
import inspect
import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping, Union

from pydantic import (BaseModel, ConfigDict, Field, PlainValidator, PrivateAttr,
                      ValidationError, model_validator)
from pydantic_core import PydanticCustomError

from .._jax import jnp
from ..errors import ConfigError
from ..structures import BUILDERS

__all__ = ["STEP_KEYS", "RunConfig", "RunFileError", "config_from_dict", "config_hash",
           "did_you_mean", "listing", "load_config"]


class RunFileError(ConfigError):
    """A :class:`ConfigError` located in a run file: ``str()`` is ``"FILE: field: message"``.

    Attributes ``source`` (the file, or ``<dict>``), ``field`` (dotted path) and ``message``.
    """

    def __init__(self, source: str, field: str, message: str):
        super().__init__(field, message)
        self.source = str(source)
        self.args = (f"{self.source}: {field}: {message}",)


def did_you_mean(word: str, choices) -> str:
    """`` (did you mean 'x'?)`` for the choice closest to ``word``, or an empty string."""
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def listing(choices) -> str:
    """The choices, sorted, comma separated (``(none)`` if there are none)."""
    return ", ".join(sorted(str(c) for c in choices)) or "(none)"


# --------------------------------------------------------------------------- scalar types
def _range_text(low, high, low_incl, high_incl) -> str:
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    return (("[" if low is not None and low_incl else "(") + f"{lo}, {hi}"
            + ("]" if high is not None and high_incl else ")"))


def _kind(value: Any) -> str:
    return {bool: "a boolean", str: "a string", list: "an array", dict: "a table"}.get(
        type(value), type(value).__name__)


def _number_check(low=None, high=None, low_incl=False, high_incl=False, integer=False,
                  array=False, scalar_ok=False, length=None):
    """A pydantic validator of a number (or an array of numbers) in a range."""
    allowed = _range_text(low, high, low_incl, high_incl)
    what = "an integer" if integer else "a number"

    def one(value):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                integer and not isinstance(value, int)):
            raise PydanticCustomError("type", "expected {what} in {allowed}, got {got}",
                                      {"what": what, "allowed": allowed,
                                       "got": f"{value!r} ({_kind(value)})"})
        v = int(value) if integer else float(value)
        ok = math.isfinite(v) and (low is None or (v >= low if low_incl else v > low)) and \
            (high is None or (v <= high if high_incl else v < high))
        if not ok:
            raise PydanticCustomError("range", "{value} is outside the allowed range {allowed}",
                                      {"value": f"{v:g}", "allowed": allowed})
        return v

    def many(value):
        if scalar_ok and not isinstance(value, list):
            return one(value)
        if not isinstance(value, list) or not value or len(value) != (length or len(value)):
            n = f"an array of {length or ''} numbers".replace("  ", " ")
            raise PydanticCustomError("type", "expected {n}{alt}, got {got}",
                                      {"n": n, "alt": " or a number" if scalar_ok else "",
                                       "got": f"{value!r} ({_kind(value)})"})
        out = []
        for i, v in enumerate(value):
            try:
                out.append(one(v))
            except PydanticCustomError as exc:
                raise PydanticCustomError("item", "entry {i}: {msg}",
                                          {"i": i, "msg": exc.message()}) from None
        return out
    return many if array else one


def Number(low=None, high=None, low_incl=False, high_incl=False):  # noqa: N802 (a type)
    """A finite float (TOML int or float, not bool) in the given range."""
    return Annotated[float, PlainValidator(_number_check(low, high, low_incl, high_incl))]


def Integer(low=None, high=None):  # noqa: N802
    return Annotated[int, PlainValidator(_number_check(low, high, True, True, integer=True))]


def Numbers(low=None, high=None, length=None, scalar_ok=False):  # noqa: N802
    """A non-empty array of finite floats in (low, high) (or one float if ``scalar_ok``)."""
    return Annotated[Any, PlainValidator(_number_check(low, high, array=True, length=length,
                                                       scalar_ok=scalar_ok))]


Positive = Number(0.0)
NonNegative = Number(0.0, low_incl=True)
Real = Number()


# --------------------------------------------------------------------------- sections
class _Section(BaseModel):
    """Strict, frozen, no unknown keys (with a did-you-mean)."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data):
        if isinstance(data, dict) and cls.model_config.get("extra") == "forbid":
            allowed = list(cls.model_fields)
            for key in data:
                if key not in allowed:
                    raise PydanticCustomError(
                        "unknown_key", "unknown key{hint}; allowed: {allowed}",
                        {"key": key, "hint": did_you_mean(key, allowed),
                         "allowed": listing(allowed)})
        elif not isinstance(data, dict):
            raise PydanticCustomError("type", "expected a table, got {got}",
                                      {"got": f"{data!r} ({_kind(data)})"})
        return data


class StructureSection(_Section):
    """``builder`` plus the builder's keyword arguments (checked against its signature)."""

    model_config = ConfigDict(extra="allow", strict=True, frozen=True)
    builder: str

    def params(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class MeshSection(_Section):
    file: str


class NeoHookeanSection(_Section):
    type: Literal["neo-hookean"]
    E: Numbers(0.0, scalar_ok=True)
    nu: Number(-1.0, 0.5) = 0.3
    density: NonNegative = 0.0


class GelSection(_Section):
    type: Literal["gel"]
    nv: Positive | None = None
    lambda0: Number(1.0) | None = None
    a0: Real | None = None
    b0: Real | None = None
    a1: Real | None = None
    b1: Real | None = None
    mu: Real | None = None
    reference_temperature: Positive | None = None
    entropic_factor: bool | None = None
    density: NonNegative | None = None


class UserSection(_Section):
    type: Literal["user"]
    module: str
    function: str
    params: dict[str, Numbers(scalar_ok=True)] = {}
    admissible: str | None = None
    density: NonNegative = 0.0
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
    value: Real


ConstraintSection = Annotated[Union[ClampSection, PrescribedSection],
                              Field(discriminator="type")]


class GravitySection(_Section):
    acceleration: Numbers()
    density: dict[str, NonNegative] | None = None


class ContactSection(_Section):
    enabled: bool = True
    dhat: Positive | None = None
    stiffness: Positive | None = None
    floor: list[Numbers()] | None = None
    ccd_tolerance: Positive | None = None
    ccd_max_iterations: Integer(1) | None = None
    dhat_relative: Positive | None = None


class ScheduleSection(_Section):
    """Every key optional: given keys override the builder's default schedule."""

    parameter: Literal["temperature", "load"] | None = None
    start: Real | None = None
    stop: Real | None = None
    outputs: list[Real] | None = None
    temperature: Positive | None = None
    initial_step: Positive | None = None
    min_step: Positive | None = None
    max_step: Positive | None = None
    grow: Number(1.0, low_incl=True) | None = None
    cut: Number(0.0, 1.0) | None = None
    easy_iterations: Integer(0) | None = None
    predictor: Literal["extrapolate", "previous"] | None = None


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
    volumetric_integration: Literal["full", "reduced"] | None = None  # a Model option


class OutputSection(_Section):
    frames: bool = True
    gif: bool = True
    vtu: bool = False
    view: Numbers(length=2) = [25.0, -60.0]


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
    solver: SolverSection = SolverSection()
    output: OutputSection = OutputSection()

    _source: str = PrivateAttr("<dict>")
    _base_dir: Path = PrivateAttr(Path("."))
    _user: dict = PrivateAttr(default_factory=dict)  # region -> (energy, admissible)

    @property
    def source(self) -> str:
        return self._source

    @property
    def base_dir(self) -> Path:
        return self._base_dir

    def error(self, field: str, message: str) -> RunFileError:
        return RunFileError(self._source, field, message)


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


def _from_validation(exc: ValidationError, data: dict, source: str) -> RunFileError:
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
    elif kind in ("type", "range", "item"):
        message = err["msg"]
    else:
        msg = err["msg"]
        message = f"{msg[:1].lower()}{msg[1:]}, got {err.get('input')!r}"
    if len(errors) > 1:
        message += f" (and {len(errors) - 1} more error{'s' if len(errors) > 2 else ''})"
    return RunFileError(source, field or "(top level)", message)


# --------------------------------------------------------------------------- loading
def load_config(path: str | Path) -> RunConfig:
    """Read and validate a run file (see the module docstring)."""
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
    return config_from_dict(data, source=str(path), base_dir=path.parent)


def config_from_dict(data: Mapping[str, Any], source: str = "<dict>",
                     base_dir: str | Path = ".") -> RunConfig:
    """Validate a run-file dict (the parsed TOML) and check builder, files and user
    energies. ``source`` labels error messages; relative paths refer to ``base_dir``."""
    data = dict(data)
    try:
        cfg = RunConfig.model_validate(data)
    except ValidationError as exc:
        raise _from_validation(exc, data, source) from None
    cfg._source = source
    cfg._base_dir = Path(base_dir)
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
        if isinstance(mat, UserSection):
            cfg._user[region] = _load_user_energy(cfg, region, mat)
    return cfg


def _check_builder(cfg: RunConfig) -> None:
    name = cfg.structure.builder
    known = BUILDERS
    if name not in known:
        raise cfg.error("structure.builder", f"unknown builder {name!r}"
                        f"{did_you_mean(name, known)}; allowed: {listing(known)}")
    sig = inspect.signature(known[name])
    params = cfg.structure.params()
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return
    accepted = [n for n, p in sig.parameters.items()
                if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and n != "smoke"]
    for key, value in params.items():
        if key not in accepted:
            raise cfg.error(f"structure.{key}", f"unknown parameter of builder {name!r}"
                            f"{did_you_mean(key, accepted)}; allowed: {listing(accepted)}")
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


def _load_user_energy(cfg: RunConfig, region: str, mat: UserSection):
    field = f"materials.{region}"
    file = cfg.base_dir / mat.module
    if not file.is_file():
        raise cfg.error(f"{field}.module", f"no such file: {str(file)!r}")
    digest = hashlib.sha1(str(file.resolve()).encode()).hexdigest()[:12]
    spec = importlib.util.spec_from_file_location(f"hydrofold_user_{digest}", file)
    if spec is None or spec.loader is None:
        raise cfg.error(f"{field}.module", f"cannot load {str(file)!r} as a Python module")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 (any error in user code is an input error)
        raise cfg.error(f"{field}.module", f"importing {str(file)!r} failed: "
                        f"{type(exc).__name__}: {_first_line(exc)}") from None
    functions = [n for n, v in vars(module).items() if callable(v) and not n.startswith("_")]

    def get(key: str, name: str):
        fn = getattr(module, name, None)
        if not callable(fn):
            raise cfg.error(f"{field}.{key}", f"{str(file)!r} has no function {name!r}"
                            f"{did_you_mean(name, functions)}; functions: "
                            f"{listing(functions)}")
        return fn

    energy = get("function", mat.function)
    admissible = get("admissible", mat.admissible) if mat.admissible else None
    # one evaluation at F = I so that a broken energy fails here, not in the solver
    try:
        params = {k: jnp.asarray(v if not isinstance(v, list) else v[0])
                  for k, v in mat.params.items()}
        value = float(energy(jnp.eye(3), 300.0, params))
    except Exception as exc:  # noqa: BLE001
        raise cfg.error(f"{field}.function", f"{mat.function}(F=I, T=300, params) failed: "
                        f"{type(exc).__name__}: {_first_line(exc)}") from None
    if not math.isfinite(value):
        raise cfg.error(f"{field}.function", f"{mat.function}(F=I, T=300, params) = {value}; "
                        "the energy must be finite at the reference")
    return energy, admissible


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else ""


#: The step-control keys of ``[schedule]`` (``ContinuationOptions``); ``--resume`` may change
#: them, e.g. to get past a failed step.
STEP_KEYS = ("initial_step", "min_step", "max_step", "grow", "cut", "easy_iterations",
              "predictor")


def config_hash(cfg: RunConfig) -> str:
    """A fingerprint of the settings that define the results: everything but ``[output]``,
    the Newton and linear-solver options and the step control (which ``--resume`` may
    change, e.g. to get past a failed step)."""
    data = cfg.model_dump(mode="json", exclude_unset=True)
    data.pop("output", None)
    data["solver"] = {k: v for k, v in data.get("solver", {}).items()
                      if k == "volumetric_integration"}
    data["schedule"] = {k: v for k, v in data.get("schedule", {}).items()
                        if k not in STEP_KEYS}
    text = json.dumps(data, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
