"""Building from a validated run file: the :class:`~hydrofold.model.Model`, the
:class:`~hydrofold.solvers.Schedule`, the Newton options and the linear solver name.

:func:`build_model` builds the model and checks every region name against the mesh;
:func:`schedule` merges the builder's default schedule with the file's and checks the output
values. Errors are :class:`~hydrofold.io.config.RunFileError`. The schema and the checks of
the file itself live in :mod:`hydrofold.io.config`, which re-exports these functions.
"""

from __future__ import annotations

import inspect
from dataclasses import replace
from typing import TYPE_CHECKING

from ..errors import ConfigError

if TYPE_CHECKING:
    from .config import RunConfig

# hydrofold.io.config imports this module to re-export its functions, so the schema is
# imported inside the functions (when it is complete), not here.

__all__ = ["build_model", "linear_solver", "newton_options", "schedule"]


def _material(cfg: RunConfig, region: str, sec):
    import numpy as np

    from ..materials import NeoHookean, UserMaterial
    from ..materials.gel import PNIPAMGel
    from .config import GelSection, NeoHookeanSection

    def arr(v):
        return np.asarray(v, dtype=float) if isinstance(v, list) else v
    try:
        if isinstance(sec, NeoHookeanSection):
            return NeoHookean(arr(sec.E), sec.nu, name=region, density=sec.density)
        if isinstance(sec, GelSection):
            overrides = {k: v for k, v in sec.model_dump(exclude_unset=True).items()
                         if k != "type" and v is not None}
            return PNIPAMGel.pnipam(name=region, **overrides)
        energy, admissible = cfg._user[region]
        return UserMaterial(energy, {k: arr(v) for k, v in sec.params.items()}, name=region,
                            admissible=admissible, density=sec.density)
    except ConfigError as exc:
        field = exc.field if exc.field.startswith("materials.") else f"materials.{exc.field}"
        raise cfg.error(field, exc.message) from None


def _label(material, region: str) -> str:
    """A legend label: ``PNIPAM gel``, ``polymer E = 3`` or the region name."""
    E = getattr(material, "E", None)
    if hasattr(material, "lambda0"):
        return "PNIPAM gel"
    if E is not None and getattr(E, "ndim", 0) == 0:
        return f"polymer E = {float(E):g}"
    return region


def _call_builder(cfg: RunConfig, smoke: bool):
    from ..model import Model
    from .config import builders

    name = cfg.structure.builder
    fn = builders()[name]
    params = cfg.structure.params()
    if smoke:
        sig = inspect.signature(fn).parameters
        if "smoke" in sig or any(p.kind is p.VAR_KEYWORD for p in sig.values()):
            params["smoke"] = True
    try:
        model = fn(**params)
    except ConfigError as exc:
        field = exc.field if exc.field.startswith("structure") else f"structure.{exc.field}"
        raise cfg.error(field, exc.message) from None
    if not isinstance(model, Model):
        raise cfg.error("structure.builder", f"builder {name!r} returned "
                        f"{type(model).__name__}, not a Model")
    return model


def build_model(cfg: RunConfig, smoke: bool = False):
    """The :class:`~hydrofold.model.Model` of a run file: the builder's model (``smoke``
    asks builders that accept it for their smoke size) or the mesh file's, with the file's
    materials, constraints, gravity and contact options applied. Raises
    :class:`RunFileError` for unknown regions and mismatched sizes."""
    from ..mesh import read_mesh
    from ..model import Clamp, ContactOptions, Gravity, Model, Prescribed
    from .config import ClampSection, _did_you_mean, _listing

    if cfg.structure is not None:
        base = _call_builder(cfg, smoke)
        mesh, materials = base.mesh, dict(base.materials)
        constraints, gravity, contact = base.constraints, base.gravity, base.contact
        volumetric = getattr(base, "volumetric_integration", "full")
        meta = dict(base.metadata)
    else:
        file = cfg.base_dir / cfg.mesh.file
        try:
            mesh = read_mesh(file)
        except ConfigError as exc:
            raise cfg.error("mesh.file", exc.message) from None
        materials, constraints, gravity, contact, volumetric = {}, (), None, None, "full"
        meta = {"structure": f"mesh:{cfg.mesh.file}", "schedule": {}}
    overridden = []
    for region, sec in cfg.materials.items():
        field = f"materials.{region}"
        if region not in materials:
            if cfg.mesh is not None and region != "all" and region not in mesh.cell_regions:
                raise cfg.error(field, f"the mesh file {cfg.mesh.file!r} has no physical group "
                                f"{region!r} of cells{_did_you_mean(region, mesh.cell_regions)}"
                                f"; groups: {_listing(mesh.cell_regions)}")
            if cfg.structure is not None:
                owned = (" has no material of its own in this structure"
                         if region in mesh.cell_regions else
                         f" is unknown{_did_you_mean(region, materials)}")
                raise cfg.error(field, f"region {region!r}{owned}; regions with materials: "
                                f"{_listing(materials)}")
        materials[region] = _material(cfg, region, sec)
        overridden.append(region)

    known = set(mesh.region_names()) | {"all"}
    if cfg.constraints is not None:
        constraints = []
        for i, c in enumerate(cfg.constraints):
            field = f"constraints[{i}]"
            if c.region not in known:
                raise cfg.error(f"{field}.region", f"unknown region {c.region!r}"
                                f"{_did_you_mean(c.region, known)}; known: {_listing(known)}")
            comps = c.components if isinstance(c, ClampSection) else [c.component]
            for k in comps or ():
                if k >= mesh.dim:
                    key = "components" if isinstance(c, ClampSection) else "component"
                    raise cfg.error(f"{field}.{key}", f"{k} is outside the allowed range "
                                    f"0..{mesh.dim - 1} (the mesh is {mesh.dim}D)")
            constraints.append(
                Clamp(c.region, None if c.components is None else tuple(c.components))
                if isinstance(c, ClampSection) else Prescribed(c.region, c.component, c.value))
    if cfg.gravity is not None:
        if len(cfg.gravity.acceleration) != mesh.dim:
            raise cfg.error("gravity.acceleration", f"needs {mesh.dim} components (the mesh "
                            f"is {mesh.dim}D), got {len(cfg.gravity.acceleration)}")
        for region in cfg.gravity.density or {}:
            if region not in materials:
                raise cfg.error(f"gravity.density.{region}", "unknown region"
                                f"{_did_you_mean(region, materials)}; regions with "
                                f"materials: {_listing(materials)}")
        gravity = Gravity(tuple(cfg.gravity.acceleration), cfg.gravity.density)
    if cfg.contact is not None:
        given = cfg.contact.model_dump(exclude_unset=True)
        if "floor" in given:
            floor = given["floor"]
            if len(floor) != 2 or any(len(v) != mesh.dim for v in floor):
                raise cfg.error("contact.floor", f"expected [point, normal], two arrays of "
                                f"{mesh.dim} numbers, got {floor!r}")
            given["floor"] = (tuple(floor[0]), tuple(floor[1]))
        contact = ContactOptions(**given) if contact is None else replace(contact, **given)
    names = dict(meta.get("material_names") or {})
    for region in materials:
        if region in overridden or region not in names:
            names[region] = _label(materials[region], region)
    meta["material_names"] = names
    meta["run_file"] = cfg.source
    integration = cfg.solver.volumetric_integration or volumetric
    try:
        return Model(mesh=mesh, materials=materials, constraints=constraints, gravity=gravity,
                     contact=contact, volumetric_integration=integration, metadata=meta)
    except ConfigError as exc:
        raise cfg.error(exc.field, exc.message) from None



def schedule(cfg: RunConfig, model=None):
    """The :class:`~hydrofold.solvers.Schedule`: the builder's default schedule
    (``model.metadata["schedule"]``) overridden key by key by ``[schedule]``. Builder
    default outputs outside a changed range are dropped; the file's own are checked."""
    from ..solvers import ContinuationOptions, Schedule
    from .config import _STEP_KEYS

    defaults = dict((model.metadata.get("schedule") or {}) if model is not None else {})
    defaults.update(defaults.pop("steps", None) or {})
    given = cfg.schedule.model_dump(exclude_unset=True)
    merged = {**defaults, **given}
    temp = merged.get("parameter", "temperature") == "temperature"
    start = float(merged.get("start", 300.0 if temp else 0.0))
    stop = float(merged.get("stop", 284.0 if temp else 1.0))
    if temp:
        for key, v in (("start", start), ("stop", stop)):
            if not v > 0:
                raise cfg.error(f"schedule.{key}", f"temperature {v:g} K is outside the "
                                "allowed range (0, inf)")
    if start == stop:
        raise cfg.error("schedule.stop", f"{stop:g} equals start; the schedule needs a range")
    span = stop - start
    outputs = []
    for i, v in enumerate(merged.get("outputs") or ()):
        inside = 0.0 < (v - start) / span <= 1.0
        if not inside and "outputs" in given:
            raise cfg.error(f"schedule.outputs[{i}]", f"{v:g} is outside the schedule; "
                            f"allowed: between start {start:g} (excluded) and stop {stop:g}")
        if inside:
            outputs.append(float(v))
    steps = ContinuationOptions(**{k: merged[k] for k in _STEP_KEYS if k in merged})
    try:
        return Schedule(parameter="temperature" if temp else "load", start=start, stop=stop,
                        outputs=tuple(outputs), temperature=float(merged.get("temperature",
                                                                             300.0)),
                        steps=steps)
    except ConfigError as exc:
        raise cfg.error(exc.field, exc.message) from None


def newton_options(cfg: RunConfig):
    """:class:`~hydrofold.solvers.NewtonOptions` from ``[solver]``."""
    from ..solvers import NewtonOptions

    return NewtonOptions(**cfg.solver.model_dump(exclude={"linear_solver",
                                                           "volumetric_integration"}))


def linear_solver(cfg: RunConfig) -> str:
    """The linear solver name of ``[solver]`` (``auto``, ``pardiso``, ``superlu``, ``amg``);
    ``pardiso`` needs pypardiso installed."""
    from ..solvers.linear import pardiso_available

    name = cfg.solver.linear_solver
    if name == "pardiso" and not pardiso_available():
        raise cfg.error("solver.linear_solver", "'pardiso' needs pypardiso (x86-64 only), "
                        "which is not installed; allowed here: 'auto', 'superlu', 'amg'")
    return name
