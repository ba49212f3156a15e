"""Time schedules and solvent boundaries from a run file (swelling kinetics).

``[schedule] parameter = "time"`` (or a builder whose default schedule is a
:class:`~hydrofold.solvers.TimeSchedule`) makes the run follow the model in time::

    [schedule]
    parameter = "time"
    stop = 60.0                      # time, units l^2/D (D: the gel's diffusivity)
    outputs = [1.0, 5.0, 20.0]
    temperature_history = [[0.0, 300.0], [4.0, 284.0]]   # (time, K), linear between
    # ramp_rate = 4.0                # or: K per unit time ...
    # ramp_temperatures = [300.0, 284.0]                 # ... from, to
    # temperature = 296.0            # or: held throughout
    # bath_mu_history = [[0.0, 0.0], [0.0, 1e-3]]        # shift of the bath's mu (kT)

    [kinetics]
    immersed = ["bottom"]            # default: every free gel surface
    sealed = ["left"]
    equilibrium_reference = true     # also follow the equilibrium path, for comparison

Errors are :class:`~hydrofold.run.config.RunFileError` naming the key.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..analysis.shapes import measure
from ..assembly import KINETIC_FIELDS, cell_fields
from ..assembly.mixed import SolventBoundary, kinetic_regions
from ..errors import ConfigError
from ..solvers import (ContinuationOptions, History, NewtonOptions, Schedule, TimeSchedule,
                       simulate)
from ..structures import Structure
from .config import STEP_KEYS, RunConfig

__all__ = ["TIME_KEYS", "equilibrium_reference", "is_time_schedule", "solvent_boundary",
           "time_schedule"]

#: ``[schedule]`` keys of time schedules only.
TIME_KEYS = ("temperature_history", "ramp_rate", "ramp_temperatures", "bath_mu_history")
_SIZES = ("initial_step", "min_step", "max_step")


def is_time_schedule(cfg: RunConfig, structure: Structure | None) -> bool:
    """Whether the run follows time: ``parameter = "time"``, or no parameter given and the
    builder's default schedule is one. Time-only keys and ``[kinetics]`` with another
    parameter are errors."""
    given = cfg.schedule.parameter
    time = given == "time" or (given is None and structure is not None
                               and isinstance(structure.schedule, TimeSchedule))
    if not time:
        for key in TIME_KEYS:
            if getattr(cfg.schedule, key) is not None:
                raise cfg.error(f"schedule.{key}", "only for a time schedule (parameter = "
                                "'time')")
        if cfg.kinetics is not None:
            raise cfg.error("kinetics", "only for a time schedule ([schedule] parameter = "
                            "'time')")
        if cfg.output.field in KINETIC_FIELDS:
            raise cfg.error("output.field", f"{cfg.output.field!r} is a field of swelling "
                            "kinetics, only for a time schedule ([schedule] parameter = "
                            "'time')")
    return time


def _history(cfg: RunConfig, key: str, pairs) -> History:
    try:
        return History(tuple(tuple(p) for p in pairs), f"schedule.{key}")
    except ConfigError as exc:
        raise cfg.error(exc.field, exc.message) from None


def _temperature(cfg: RunConfig, given: dict, start: float, default: TimeSchedule | None
                 ) -> History:
    ways = [k for k in ("temperature_history", "ramp_rate", "temperature") if k in given]
    if "ramp_temperatures" in given and "ramp_rate" not in given:
        raise cfg.error("schedule.ramp_rate", "required with ramp_temperatures (K per unit "
                        "time, > 0)")
    if len(ways) > 1:
        raise cfg.error(f"schedule.{ways[1]}", f"give one of temperature_history, ramp_rate "
                        f"(with ramp_temperatures) and temperature, not {ways[0]} as well")
    if "temperature_history" in given:
        return _history(cfg, "temperature_history", given["temperature_history"])
    if "ramp_rate" in given:
        if "ramp_temperatures" not in given:
            raise cfg.error("schedule.ramp_temperatures", "required with ramp_rate: [from, "
                            "to] in K")
        t_from, t_to = given["ramp_temperatures"]
        return History.ramp(t_from, t_to, given["ramp_rate"], start, "schedule.ramp_rate")
    if "temperature" in given:
        return History.constant(given["temperature"], "schedule.temperature")
    return default.temperature if default is not None else History.constant(300.0)


def time_schedule(cfg: RunConfig, structure: Structure | None = None) -> TimeSchedule:
    """The :class:`~hydrofold.solvers.TimeSchedule` of a run file: its ``[schedule]`` keys
    over the builder's default time schedule (if it has one)."""
    given = cfg.schedule.model_dump(exclude_unset=True)
    default = structure.schedule if structure is not None and isinstance(
        structure.schedule, TimeSchedule) else None
    start = float(given.get("start", default.start if default is not None else 0.0))
    if "stop" not in given and default is None:
        raise cfg.error("schedule.stop", "required for a time schedule: the end time (units "
                        "l^2/D)")
    stop = float(given.get("stop", default.stop if default is not None else 0.0))
    if not stop > start:
        raise cfg.error("schedule.stop", f"{stop:g} is outside the allowed range "
                        f"({start:g}, inf) (after start)")
    outputs = []
    for i, v in enumerate(given.get("outputs", default.outputs if default else ())):
        inside = start < v <= stop
        if not inside and "outputs" in given:
            raise cfg.error(f"schedule.outputs[{i}]", f"{v:g} is outside the schedule; "
                            f"allowed: ({start:g}, {stop:g}]")
        if inside:
            outputs.append(float(v))
    steps = {}
    if default is not None:
        kept = default.start == start and default.stop == stop  # sizes fit the same span
        steps = {k: getattr(default.steps, k) for k in STEP_KEYS if kept or k not in _SIZES}
    steps.update({k: given[k] for k in STEP_KEYS if k in given})
    bath = (_history(cfg, "bath_mu_history", given["bath_mu_history"])
            if "bath_mu_history" in given else
            default.bath if default is not None else History.constant(0.0))
    try:
        return TimeSchedule(stop=stop, outputs=tuple(outputs),
                            temperature=_temperature(cfg, given, start, default), bath=bath,
                            start=start, steps=ContinuationOptions(**steps))
    except ConfigError as exc:
        field = exc.field if exc.field.startswith("schedule") else f"schedule.{exc.field}"
        raise cfg.error(field, exc.message) from None


def solvent_boundary(cfg: RunConfig) -> SolventBoundary:
    """The immersed and sealed surfaces of ``[kinetics]`` (default: every free gel surface
    immersed)."""
    k = cfg.kinetics
    if k is None:
        return SolventBoundary()
    return SolventBoundary(None if k.immersed is None else tuple(k.immersed), tuple(k.sealed))


def equilibrium_reference(structure: Structure, schedule: TimeSchedule,
                          summary: dict[str, Any], newton: NewtonOptions,
                          solver_name: str) -> list[dict[str, Any]]:
    """The shape measures of the equilibrium path (temperature continuation, the gel in
    equilibrium with the bath at every temperature) at the temperatures of the kinetic
    run's outputs (``summary["measures"]``): what the structure would do if the solvent kept
    up. Needs a monotone temperature history that changes and a constant bath; else a
    ConfigError (field ``kinetics.equilibrium_reference``) says why."""
    field = "kinetics.equilibrium_reference"
    if any(v != 0.0 for v in schedule.bath.values):
        raise ConfigError(field, "the bath's mu changes in time; the equilibrium path follows "
                          "the temperature only")
    history = schedule.temperature
    if not history.monotone():
        raise ConfigError(field, "the temperature history is not monotone")
    T0, T_end = history.initial, schedule.temperature_at(schedule.stop)
    if T0 == T_end:
        raise ConfigError(field, "the temperature does not change")
    direction = 1.0 if T_end > T0 else -1.0
    temps = sorted({round(float(m["temperature"]), 9) for m in summary["measures"]
                    if 0.0 < direction * (float(m["temperature"]) - T0)
                    < direction * (T_end - T0)}, key=lambda T: direction * T)
    path = Schedule("temperature", T0, T_end, tuple(temps),
                    steps=ContinuationOptions(initial_step=min(0.5, abs(T_end - T0) / 8)))
    result = simulate(structure.model, path, newton, solver_name)
    model = structure.model
    gel = np.isin(model.material_of_cell(), [list(model.materials).index(r)
                                             for r in kinetic_regions(model)])
    volume = result.potential.geometry.dV.sum(axis=1)[gel]
    out = []
    for st in result.outputs:
        J = cell_fields(model, st.displacement, st.temperature,
                        result.potential.geometry)["volume_ratio"][gel]
        out.append({"temperature": st.temperature,
                    "gel_volume_ratio": float(np.sum(J * volume) / np.sum(volume)),
                    **measure(structure, st.displacement, surface_distance=False)})
    return out
