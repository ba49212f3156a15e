"""Building from a validated run file: the :class:`~hydrofold.structures.Structure` (model,
default schedule, geometry, labels), the :class:`~hydrofold.solvers.Schedule`, the Newton
options and the linear solver name.

:func:`build_structure` calls the file's builder (or reads its mesh file), applies the file's
materials, constraints, gravity and contact and checks every region name against the mesh;
:func:`schedule` merges the structure's default schedule with the file's ``[schedule]`` and
checks the output values. Errors are :class:`~hydrofold.run.config.RunFileError`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np

from ..errors import ConfigError
from ..materials import NeoHookean, UserMaterial
from ..materials.gel import PNIPAMGel
from ..mesh import read_mesh
from ..model import Clamp, ContactOptions, Gravity, Model, Prescribed
from ..solvers import (ContinuationOptions, NewtonOptions, Schedule, TimeSchedule,
                       pardiso_available)
from ..structures import BUILDERS, MeshGeometry, Structure, default_schedule, label_of
from .gel_law import gel_law_overrides
from .config import (STEP_KEYS, ClampSection, GelSection, NeoHookeanSection, RunConfig,
                     did_you_mean, listing)
from .kinetics_file import is_time_schedule, time_schedule
from .usercode import user_energy

__all__ = ["build_structure", "linear_solver", "newton_options", "schedule"]


def _material(cfg: RunConfig, region: str, sec):
    def arr(v):
        return np.asarray(v, dtype=float) if isinstance(v, list) else v
    try:
        if isinstance(sec, NeoHookeanSection):
            return NeoHookean(arr(sec.E), sec.nu, name=region, density=sec.density)
        if isinstance(sec, GelSection):
            overrides = {k: v for k, v in sec.model_dump(exclude_unset=True).items()
                         if k != "type" and v is not None}
            return PNIPAMGel.pnipam(name=region, **gel_law_overrides(cfg, region, overrides))
        energy, admissible = user_energy(cfg, region, sec)
        return UserMaterial(energy, {k: arr(v) for k, v in sec.params.items()}, name=region,
                            admissible=admissible, density=sec.density, kind=sec.kind)
    except ConfigError as exc:
        field = exc.field if exc.field.startswith("materials.") else f"materials.{exc.field}"
        raise cfg.error(field, exc.message) from None


def _call_builder(cfg: RunConfig, smoke: bool) -> Structure:
    name = cfg.structure.builder
    params = cfg.structure.params()
    try:
        built = BUILDERS[name](**params, smoke=smoke)
    except ConfigError as exc:
        field = exc.field if exc.field.startswith("structure") else f"structure.{exc.field}"
        raise cfg.error(field, exc.message) from None
    if not isinstance(built, Structure):
        raise cfg.error("structure.builder", f"builder {name!r} returned "
                        f"{type(built).__name__}, not a Structure")
    return built


def build_structure(cfg: RunConfig, smoke: bool = False) -> Structure:
    """The :class:`~hydrofold.structures.Structure` of a run file: the builder's (``smoke``:
    its smoke size) or the mesh file's, with the file's materials, constraints, gravity and
    contact options applied. Raises :class:`RunFileError` for unknown regions and mismatched
    sizes."""
    if cfg.structure is not None:
        base = _call_builder(cfg, smoke or cfg.structure.smoke)
        model = base.model
        mesh, materials = model.mesh, dict(model.materials)
        constraints, gravity, contact = model.constraints, model.gravity, model.contact
        volumetric = model.volumetric_integration
        labels = dict(base.labels)
        name, default, geometry, description = (base.name, base.schedule, base.geometry,
                                                base.description)
    else:
        file = cfg.base_dir / cfg.mesh.file
        try:
            mesh = read_mesh(file)
        except ConfigError as exc:
            raise cfg.error("mesh.file", exc.message) from None
        materials, constraints, gravity, contact, volumetric = {}, (), None, None, "full"
        labels = {}
        name, default, geometry = f"mesh:{cfg.mesh.file}", default_schedule(), \
            MeshGeometry(cfg.mesh.file)
        description = f"the mesh of {cfg.mesh.file}"
    for region, sec in cfg.materials.items():
        field = f"materials.{region}"
        if region not in materials:
            if cfg.mesh is not None and region != "all" and region not in mesh.cell_regions:
                raise cfg.error(field, f"the mesh file {cfg.mesh.file!r} has no physical group "
                                f"{region!r} of cells{did_you_mean(region, mesh.cell_regions)}"
                                f"; groups: {listing(mesh.cell_regions)}")
            if cfg.structure is not None:
                owned = (" has no material of its own in this structure"
                         if region in mesh.cell_regions else
                         f" is unknown{did_you_mean(region, materials)}")
                raise cfg.error(field, f"region {region!r}{owned}; regions with materials: "
                                f"{listing(materials)}")
        materials[region] = _material(cfg, region, sec)
        labels[region] = label_of(materials[region])

    known = set(mesh.region_names()) | {"all"}
    if cfg.constraints is not None:
        constraints = []
        for i, c in enumerate(cfg.constraints):
            field = f"constraints[{i}]"
            if c.region not in known:
                raise cfg.error(f"{field}.region", f"unknown region {c.region!r}"
                                f"{did_you_mean(c.region, known)}; known: {listing(known)}")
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
                                f"{did_you_mean(region, materials)}; regions with "
                                f"materials: {listing(materials)}")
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
    integration = cfg.solver.volumetric_integration or volumetric
    try:
        model = Model(mesh=mesh, materials=materials, constraints=constraints, gravity=gravity,
                      contact=contact, volumetric_integration=integration)
    except ConfigError as exc:
        raise cfg.error(exc.field, exc.message) from None
    return Structure(name, model, default, geometry,
                     {r: labels.get(r) or label_of(m) for r, m in materials.items()},
                     description)


def _schedule_keys(sched: Schedule) -> dict:
    """A schedule as run-file ``[schedule]`` keys (the step control's unset sizes left out)."""
    out = {"parameter": sched.parameter, "start": sched.start, "stop": sched.stop,
           "outputs": list(sched.outputs), "temperature": sched.temperature}
    out.update({k: v for k, v in dataclasses.asdict(sched.steps).items() if v is not None})
    return out


def schedule(cfg: RunConfig, structure: Structure | None = None) -> Schedule | TimeSchedule:
    """The :class:`~hydrofold.solvers.Schedule`: the structure's default schedule overridden
    key by key by ``[schedule]``. Default outputs outside a changed range are dropped; the
    file's own are checked. A time schedule (swelling kinetics) is
    :func:`hydrofold.run.kinetics_file.time_schedule`'s."""
    if is_time_schedule(cfg, structure):
        return time_schedule(cfg, structure)
    defaults = (_schedule_keys(structure.schedule) if structure is not None
                and isinstance(structure.schedule, Schedule) else {})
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
            moved = [k.split(".")[1] for k in ("schedule.start", "schedule.stop")
                     if k in cfg.overrides and "schedule.outputs" not in cfg.overrides]
            hint = (f" (the file's output; the schedule's {' and '.join(moved)} came from an "
                    "override)") if moved else ""
            raise cfg.error(f"schedule.outputs[{i}]", f"{v:g} is outside the schedule{hint}; "
                            f"allowed: between start {start:g} (excluded) and stop {stop:g}")
        if inside:
            outputs.append(float(v))
    steps = ContinuationOptions(**{k: merged[k] for k in STEP_KEYS if k in merged})
    try:
        return Schedule(parameter="temperature" if temp else "load", start=start, stop=stop,
                        outputs=tuple(outputs), temperature=float(merged.get("temperature",
                                                                             300.0)),
                        steps=steps, path=merged.get("path", "auto"),
                        stability=bool(merged.get("stability", True)))
    except ConfigError as exc:
        raise cfg.error(exc.field, exc.message) from None


def newton_options(cfg: RunConfig) -> NewtonOptions:
    """:class:`~hydrofold.solvers.NewtonOptions` from ``[solver]``."""
    return NewtonOptions(**cfg.solver.model_dump(exclude={"linear_solver", "threads",
                                                           "volumetric_integration"}))


def linear_solver(cfg: RunConfig) -> str:
    """The linear solver name of ``[solver]`` (``auto``, ``pardiso``, ``superlu``, ``amg``);
    ``pardiso`` needs MKL (the mkl package) installed."""
    name = cfg.solver.linear_solver
    if name == "pardiso" and not pardiso_available():
        raise cfg.error("solver.linear_solver", "'pardiso' needs MKL (the mkl package, x86-64 "
                        "only), which is not installed; allowed here: 'auto', 'superlu', 'amg'")
    return name
