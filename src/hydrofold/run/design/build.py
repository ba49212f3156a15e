"""The design problem of a run file: ``[design]`` -> a :class:`~hydrofold.design.
DesignProblem` (variables, objective terms with their targets, constraints), and the run file
of a design (``best.toml``).

Targets of the objective terms: a list of points, a file of points (``.npy``, or text with
one point per line), the deformed nodes of another run file or bundled example at the term's
temperature (``{run = "heart"}``: the design-heart example's target, run at the design's own
size), or, for a curve, an Euler spiral (``{spiral = {curvature = [k0, k1], length = L, start =
[x, y], heading = deg}}``: curvature growing linearly along the arc).
"""

from __future__ import annotations

import inspect
import logging
from dataclasses import replace
from typing import Any, Mapping

import numpy as np

from ...analysis.objectives import (ClosureGap, CurveDistance, FoldAngles, FoldFraction,
                                    NodeDistance, TipPosition, TipRotation, spiral)
from ...design import (CellField, DesignProblem, KineticDesignProblem, MaterialVariable,
                       StructureVariable, TotalVariation, VolumeFraction, get_path, set_path)
from ...errors import ConfigError
from ...materials import NeoHookean
from ...materials.gel import PNIPAMGel
from ...solvers import TimeSchedule, simulate
from ...structures import BUILDERS, Structure
from ..build import build_structure, linear_solver, newton_options, schedule
from ..bundled import resolve_run_file
from ..config import (RunConfig, RunFileError, StructureSection, load_config)
from ..gel_law import gel_table
from ..kinetics_file import solvent_boundary
from .config import (ClosureGapTerm, CurveTerm, DesignSection, FoldAnglesTerm,
                     FoldFractionTerm, NodesTerm, TipPositionTerm, TipRotationTerm,
                     TotalVariationTerm)

log = logging.getLogger(__name__)

__all__ = ["best_run_file", "design_problem", "run_data"]


def run_data(cfg: RunConfig) -> dict[str, Any]:
    """The run file as the dict the user wrote (keys set), paths made absolute so that a copy
    written elsewhere (``best.toml``) still finds its files."""
    data = cfg.model_dump(mode="json", exclude_unset=True)
    if "mesh" in data:
        data["mesh"]["file"] = str((cfg.base_dir / data["mesh"]["file"]).resolve())
    for table in data.get("materials", {}).values():
        if table.get("type") == "user":
            table["module"] = str((cfg.base_dir / table["module"]).resolve())
    return data


def _builder_default(cfg: RunConfig, key: str):
    head = key.split("[")[0].split(".")[0]
    params = cfg.structure.params()
    if head in params:
        return get_path(params, key)
    sig = inspect.signature(BUILDERS[cfg.structure.builder])
    if head not in sig.parameters:
        raise cfg.error("design.variables.parameter", f"builder {cfg.structure.builder!r} "
                        f"has no argument {head!r}")
    default = sig.parameters[head].default
    if default is inspect.Parameter.empty:
        raise cfg.error("design.variables.parameter", f"{head!r} has no default; give it in "
                        "[structure]")
    return get_path({head: default}, key)


def _variables(cfg: RunConfig, section: DesignSection) -> list:
    out = []
    for i, v in enumerate(section.variables):
        where = f"design.variables[{i}].parameter"
        parts = v.parameter.split(".")
        initial = v.initial
        if parts[0] == "structure":
            if cfg.structure is None:
                raise cfg.error(where, "a [mesh] run has no builder arguments to design")
            key = v.parameter[len("structure."):]
            if not key:
                raise cfg.error(where, "name the argument: structure.<name>")
            if initial is None:
                value = _builder_default(cfg, key)
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise cfg.error(where, f"{key!r} is {value!r}, not a number")
                initial = float(value)
            out.append(StructureVariable(v.name, key, v.lower, v.upper, v.log, initial))
        elif parts[0] == "materials" and len(parts) == 3:
            if v.per_cell:
                if parts[2] != "E":
                    raise cfg.error(where, "a per-cell field interpolates E: "
                                    "materials.<region>.E")
                e_min, e_max = v.between
                out.append(CellField(v.name, parts[1], e_min, e_max, v.interpolation,
                                     v.penalty, v.filter_radius,
                                     0.5 if initial is None else initial))
            else:
                if isinstance(initial, list):
                    raise cfg.error(f"design.variables[{i}].initial", "one number (a "
                                    "per-region value)")
                out.append(MaterialVariable(v.name, parts[1], parts[2], v.lower, v.upper,
                                            v.log, initial))
        else:
            raise cfg.error(where, f"{v.parameter!r} is not structure.<argument> or "
                            "materials.<region>.<field>")
    return out


def _points(cfg: RunConfig, value: Any, field: str) -> np.ndarray:
    """Points from a list or a file."""
    if isinstance(value, list):
        try:
            return np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise cfg.error(field, "expected a list of points [[x, y], ...]") from None
    if isinstance(value, dict) and set(value) == {"file"}:
        path = cfg.base_dir / str(value["file"])
        if not path.is_file():
            raise cfg.error(f"{field}.file", f"no such file: {str(path)!r}")
        return np.load(path) if path.suffix == ".npy" else np.loadtxt(path, ndmin=2)
    raise cfg.error(field, "expected a list of points, {file = ...}, {run = ...} or "
                    "{spiral = {...}}")


def _run_target(cfg: RunConfig, name: str, temperature: float, smoke: bool, field: str,
                nodes: np.ndarray, n_nodes: int) -> np.ndarray:
    """The deformed positions of ``nodes`` in the run ``name`` at ``temperature``."""
    local = cfg.base_dir / name
    try:
        path = local if local.is_file() else resolve_run_file(name)
    except ConfigError as exc:
        raise cfg.error(f"{field}.run", exc.message) from None
    target_cfg = load_config(path)
    built = build_structure(target_cfg, smoke=smoke)
    if built.mesh.n_nodes != n_nodes:
        raise cfg.error(f"{field}.run", f"{name!r} has {built.mesh.n_nodes} nodes, the design "
                        f"{n_nodes}: the target needs the same mesh")
    sched = schedule(target_cfg, built)
    sched = replace(sched, outputs=tuple(sorted(set(sched.outputs) | {float(temperature)})))
    log.info("target: running %s to %g K", path, temperature)
    result = simulate(built.model, sched, newton_options(target_cfg), linear_solver(target_cfg))
    for st in result.outputs:
        if abs(st.temperature - temperature) <= 1e-9:
            return (built.mesh.points + st.displacement)[nodes]
    raise cfg.error(f"{field}.run", f"{name!r} does not reach {temperature:g} K")


def _objective(cfg: RunConfig, section: DesignSection, base: Structure, smoke: bool,
               in_time: bool = False):
    terms, penalties = [], []
    for i, t in enumerate(section.objective):
        field = f"design.objective[{i}]"
        if not isinstance(t, TotalVariationTerm):
            wrong, right = ("temperature", "time") if in_time else ("time", "temperature")
            if getattr(t, wrong) is not None:
                raise cfg.error(f"{field}.{wrong}", f"a design on a "
                                f"{'time' if in_time else 'temperature'} schedule reads its "
                                f"states at a {right}: give {right} instead")
            if isinstance(t, FoldFractionTerm) and not in_time:
                raise cfg.error(f"{field}.type", "fold_fraction is a term of a design through "
                                "time ([schedule] parameter = 'time')")
            if in_time and isinstance(t, NodesTerm) and isinstance(t.target, dict) and \
                    set(t.target) == {"run"}:
                raise cfg.error(f"{field}.target", "a run's target is at a temperature; give "
                                "the points on a time schedule")
        try:
            if isinstance(t, TotalVariationTerm):
                penalties.append(TotalVariation(t.variable, t.weight, t.epsilon))
            elif isinstance(t, NodesTerm):
                nodes = (np.arange(base.mesh.n_nodes) if t.nodes is None
                         else base.mesh.nodes_of(t.nodes))
                if isinstance(t.target, dict) and set(t.target) == {"run"}:
                    target = _run_target(cfg, str(t.target["run"]), t.at, smoke,
                                         f"{field}.target", nodes, base.mesh.n_nodes)
                else:
                    target = _points(cfg, t.target, f"{field}.target")
                terms.append(NodeDistance(target, t.at, t.nodes, t.weight))
            elif isinstance(t, CurveTerm):
                axis = {"x": 0, "y": 1, "z": 2}.get(str(t.line[0]), t.line[0])
                if isinstance(t.target, dict) and set(t.target) == {"spiral"}:
                    s = dict(t.target["spiral"])
                    target = spiral(tuple(s["curvature"]), float(s["length"]),
                                    tuple(s.get("start", (0.0, 0.0))),
                                    float(s.get("heading", 0.0)))
                else:
                    target = _points(cfg, t.target, f"{field}.target")
                terms.append(CurveDistance(target, t.at, (int(axis), float(t.line[1])),
                                           t.softness, t.weight, t.match_ends))
            elif isinstance(t, TipPositionTerm):
                terms.append(TipPosition(t.nodes, t.target, t.at, t.weight))
            elif isinstance(t, TipRotationTerm):
                terms.append(TipRotation(t.target, t.at, t.weight))
            elif isinstance(t, FoldAnglesTerm):
                terms.append(FoldAngles(t.target, t.at, t.weight, t.window))
            elif isinstance(t, ClosureGapTerm):
                terms.append(ClosureGap(t.at, t.weight, t.softness))
            elif isinstance(t, FoldFractionTerm):
                terms.append(FoldFraction(t.fraction, t.at, None if t.hinges is None
                                          else tuple(t.hinges), t.target, t.mode,
                                          t.softness, t.weight))
        except (KeyError, TypeError, ValueError) as exc:
            raise cfg.error(f"{field}.target", f"cannot read the target: {exc}") from None
        except ConfigError as exc:
            if exc.field.startswith("design"):
                raise
            raise cfg.error(field, exc.message) from None
    # fail here, not in the first iteration; the error names the term's table
    where = [i for i, t in enumerate(section.objective) if not isinstance(t, TotalVariationTerm)]
    for i, term in zip(where, terms):
        try:
            term.prepare(base)
        except ConfigError as exc:
            raise cfg.error(f"design.objective[{i}].{exc.field.split('.')[-1]}",
                            exc.message) from None
    return terms, penalties


def design_problem(cfg: RunConfig, section: DesignSection, smoke: bool = False,
                   shifts: Mapping[str, tuple[float, float, float]] | None = None
                   ) -> DesignProblem:
    """The :class:`DesignProblem` of a run file with a validated ``[design]`` table;
    ``shifts``: ``(lower, upper, initial)`` of the named scalar variables in place of the
    table's (a sample of a robust design, :mod:`hydrofold.run.design.robust`)."""
    params = cfg.structure.params() if cfg.structure is not None else {}
    # a file that asks for the smoke size itself (a smoke design's best.toml) is designed at it
    smoke = smoke or (cfg.structure is not None and cfg.structure.smoke)

    def build(p: Mapping[str, Any]) -> Structure:
        if cfg.structure is None:
            return build_structure(cfg, smoke=smoke)
        # the file's configuration with other builder arguments: not validated again from
        # the TOML, so that a user module it names is not executed again per design (its
        # functions, and the kernels JAX compiled for them, stay the same)
        section = StructureSection.model_validate({"builder": cfg.structure.builder,
                                                   "smoke": cfg.structure.smoke, **p})
        return build_structure(cfg.model_copy(update={"structure": section}), smoke=smoke)

    variables = [replace(v, lower=shifts[v.name][0], upper=shifts[v.name][1],
                         initial=shifts[v.name][2]) if shifts and v.name in shifts else v
                 for v in _variables(cfg, section)]
    base = build(params)
    sched = schedule(cfg, base)
    in_time = isinstance(sched, TimeSchedule)
    terms, penalties = _objective(cfg, section, base, smoke, in_time)
    constraints = [VolumeFraction(c.variable, c.max) for c in section.constraints]
    if section.times is not None and not in_time:
        raise cfg.error("design.times", "fixed step times are for a time schedule "
                        "([schedule] parameter = 'time')")
    try:
        if in_time:
            for i, v in enumerate(section.variables):
                if v.per_cell:
                    raise cfg.error(f"design.variables[{i}].per_cell", "a design through "
                                    "time takes scalar variables (no per-cell fields)")
            if penalties or constraints:
                raise cfg.error("design.constraints" if constraints else "design.objective",
                                "a design through time takes no total variation or volume "
                                "constraints (they act on per-cell fields)")
            return KineticDesignProblem(build, params, variables, terms, sched,
                                        newton_options(cfg), linear_solver(cfg),
                                        section.times, solvent_boundary(cfg))
        return DesignProblem(build, params, variables, terms, penalties, constraints,
                             sched, newton_options(cfg), linear_solver(cfg),
                             warm_start=section.warm_start)
    except RunFileError:
        raise
    except ConfigError as exc:
        raise cfg.error(exc.field, exc.message) from None


def _material_table(material) -> dict[str, Any]:
    """A ``[materials.R]`` table that builds ``material``."""
    if isinstance(material, NeoHookean):
        E = np.asarray(material.E, dtype=float)
        return {"type": "neo-hookean", "E": E.tolist() if E.ndim else float(E),
                "nu": float(material.nu), "density": float(material.density)}
    if isinstance(material, PNIPAMGel):
        return gel_table(material)
    raise ConfigError("design", f"cannot write a {type(material).__name__} as a run-file "
                      "table")


def best_run_file(cfg: RunConfig, problem: DesignProblem, values: Mapping[str, Any]
                  ) -> dict[str, Any]:
    """The run file (a dict for TOML) of the design ``values``: the file's own tables with
    the structure variables in ``[structure]``, the designed regions' materials in
    ``[materials.R]`` and the contact barrier fixed as the design had it."""
    data = run_data(cfg)
    data.pop("design", None)
    structure = problem.structure(values)
    for v in problem.variables:
        if isinstance(v, StructureVariable):
            data["structure"] = set_path(data["structure"], v.key, float(values[v.name]))
        else:
            data.setdefault("materials", {})[v.region] = _material_table(
                structure.model.materials[v.region])
    if isinstance(problem, KineticDesignProblem):
        # the path on the design's fixed step times: every step an output, as long as the
        # schedule lets it (hydrofold run follows the same steps, so that its states are
        # the design's), to the objective's last time
        times = problem.step_times
        span = times[-1] - problem.schedule.start
        table = dict(data.get("schedule", {}))
        table.update(stop=float(times[-1]), outputs=[float(t) for t in times],
                     initial_step=float(span), max_step=float(span), grow=1.0)
        data["schedule"] = table
    contact = structure.model.contact
    if contact is not None and contact.enabled:
        table = dict(data.get("contact", {}))
        table.update(enabled=True, dhat=float(contact.dhat), stiffness=float(contact.stiffness))
        data["contact"] = table
    return data
