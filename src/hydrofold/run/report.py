"""The units of a run's summary: what each number of ``summary.json`` is measured in (its
``units`` entry) and the main numbers again in the user's units (its ``report`` entry).

The user's units are those the run file chose in ``[units.report]``; otherwise those it wrote
its quantities in (a schedule in degC is reported in degC, moduli in kPa in kPa), moduli in
Pa when ``[units]`` set the reference (v or the T of kT/v), lengths in the unit of
``[units] length``. Without any of those the summary reports in the model's units only.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..analysis.measure_units import MEASURE_UNITS
from ..materials import NeoHookean
from ..materials.gel import PNIPAMGel
from ..solvers import Schedule, TimeSchedule
from ..units import UnitSystem, unit_text
from .config import RunConfig

__all__ = ["report_units", "summary_report", "units_entry"]


def report_units(cfg: RunConfig) -> dict[str, str]:
    """Kind (temperature, stress, length) -> the unit the summary reports it in."""
    system = cfg.unit_system
    used = cfg.units_used
    out = dict(system.report)
    if "temperature" not in out and used.get("temperature"):
        out["temperature"] = used["temperature"][0]
    if "stress" not in out:
        if used.get("stress"):
            out["stress"] = used["stress"][0]
        elif cfg.units is not None and (cfg.units.molecular_volume is not None
                                        or cfg.units.kT_temperature is not None):
            out["stress"] = "Pa"
    if "length" not in out and system.length_text is not None:
        out["length"] = used.get("length", [unit_text(system.length_text)])[0]
    return out


def _measure_unit(name: str, system: UnitSystem) -> str:
    unit = MEASURE_UNITS.get(name, "")
    return system.model_unit("length") if unit == "length" else unit


def units_entry(cfg: RunConfig, schedule: Schedule | TimeSchedule, dim: int,
                measures: dict | None = None) -> dict[str, Any]:
    """The ``units`` entry of ``summary.json``: the model's units, the reference they rest
    on, the unit of every reported field, and the units of the ``report`` entry."""
    system = cfg.unit_system
    time_unit = (system.model_unit("time") if system.time_s is not None
                 else "l^2/D (time; l the length unit, D = 1)")
    value_unit = {"temperature": "K", "time": time_unit}.get(schedule.parameter,
                                                             "1 (load factor)")
    stress, length = system.model_unit("stress"), system.model_unit("length")
    per = "" if dim == 3 else " per unit thickness"
    fields = {
        "wall_time_s": "s",
        "schedule.start": value_unit, "schedule.stop": value_unit,
        "schedule.outputs": value_unit, "schedule.temperature": "K",
        "steps.value": value_unit, "steps.temperature": "K", "steps.load_factor": "1",
        "steps.energy": f"kT/v L^{dim}{per}",
        "steps.residual_norm": f"kT/v L{'^2' if dim == 3 else ''}{per} (a nodal force)",
        "outputs.time": f"distance from schedule.start, {value_unit}",
        "materials.parameters.E": stress, "materials.parameters.shear_modulus": stress,
        "materials.parameters.lame_lambda": stress, "materials.parameters.nv": stress,
        "materials.parameters.mu": system.model_unit("energy"),
        "materials.parameters.mu_used": system.model_unit("energy"),
        "materials.parameters.reference_temperature": "K",
        "materials.parameters.density": system.model_unit("density"),
        "cauchy_stress, von_mises (result.xdmf)": stress,
        "displacement (result.xdmf)": length,
    }
    if schedule.parameter == "time":  # swelling kinetics (docs/kinetics.md)
        fields.update({"steps.time": value_unit, "steps.gel_volume_ratio": "1",
                       "steps.solvent_volume": f"L^{dim}{per} (solvent volume)",
                       "materials.parameters.diffusivity": (
                           system.model_unit("diffusivity") if system.time_s is not None
                           else "L^2 per unit time"),
                       "mu (result.xdmf)": system.model_unit("energy"),
                       "solvent_concentration (result.xdmf)": "1 (solvent volume per "
                       "reference volume)"})
        fields.pop("schedule.temperature")
    for name in sorted(measures or {}):
        unit = _measure_unit(name, system)
        if unit:
            fields[f"measures.{name}"] = unit
    return {"model": {"temperature": "K", "stress": stress, "length": length,
                      "energy": system.model_unit("energy"),
                      "density": system.model_unit("density"),
                      "acceleration": system.model_unit("acceleration"),
                      "angle": "deg"},
            "reference": {"molecular_volume_m3": system.molecular_volume_m3,
                          "kT_temperature_K": system.kT_temperature_K,
                          "kT_over_v_Pa": system.stress_pa,
                          "length_m": system.length_m, "length": system.length_text},
            "fields": fields, "report": report_units(cfg)}


def _convert(system: UnitSystem, value: Any, kind: str, unit: str) -> Any:
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, (int, float)):
        return _rounded(system.from_model(float(value), kind, unit))
    if isinstance(value, list):
        return [_convert(system, v, kind, unit) for v in value]
    if isinstance(value, dict):
        return {k: _convert(system, v, kind, unit) for k, v in value.items()}
    return value


def summary_report(cfg: RunConfig, summary: dict[str, Any], model_materials) -> dict | None:
    """The ``report`` entry: the schedule, the written steps, the moduli and the final
    measures in :func:`report_units` (None when the file chose no unit of its own)."""
    units = report_units(cfg)
    if not units:
        return None
    system = cfg.unit_system
    out: dict[str, Any] = {"units": units}
    temp_unit = units.get("temperature")
    sched = summary.get("schedule", {})
    if temp_unit is not None:
        kind = "temperature" if sched.get("parameter") == "temperature" else None
        entry = {} if kind else {"temperature": _convert(system, sched.get("temperature"),
                                                           "temperature", temp_unit)}
        if kind:
            entry.update({k: _convert(system, sched[k], kind, temp_unit)
                          for k in ("start", "stop", "outputs")})
        out["schedule"] = entry
        out["outputs"] = [{"index": s["index"], "temperature":
                           _convert(system, s["temperature"], "temperature", temp_unit)}
                          for s in summary.get("steps", []) if s.get("output")]
    stress_unit = units.get("stress")
    if stress_unit is not None:
        moduli: dict[str, Any] = {}
        for region, material in model_materials.items():
            if isinstance(material, NeoHookean):
                moduli[region] = {"E": _convert(system, _plain(material.E), "stress",
                                                stress_unit)}
            elif isinstance(material, PNIPAMGel):
                moduli[region] = {"nv": _convert(system, float(material.nv), "stress",
                                                 stress_unit)}
        out["moduli"] = moduli
    final = summary.get("final_measures")
    if isinstance(final, dict):
        length_unit = units.get("length")
        out["final_measures"] = {
            name: (_convert(system, value, "length", length_unit)
                   if MEASURE_UNITS.get(name) == "length" and length_unit else value)
            for name, value in final.items()}
        if length_unit:
            out["units"] = {**units, "measures": f"lengths in {length_unit}, angles in deg"}
    return out


def _rounded(value: float) -> float:
    """12 significant digits: 300 K is 26.85 degC, not 26.850000000000023."""
    return float(f"{value:.12g}")


def _plain(value):
    """A modulus as a number, or [min, max] of one given per cell."""
    arr = np.asarray(value, dtype=float)
    return float(arr) if arr.ndim == 0 else [float(arr.min()), float(arr.max())]
