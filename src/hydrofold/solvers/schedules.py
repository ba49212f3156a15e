"""The schedules a model is followed along: :class:`Schedule` (temperature or load
continuation to equilibrium) and :class:`TimeSchedule` (swelling kinetics in time, its
temperature and bath given as :class:`History` functions of time).

Time is measured in units of ``l^2 / D`` for the length unit ``l`` of the geometry and a gel of
diffusivity ``D = 1`` (a gel's ``diffusivity`` rescales its own clock). The temperature is
uniform in space and a function of time only: heat diffuses through a water-swollen gel about a
hundred times faster than the solvent does (thermal diffusivity of water about 1.4e-7 m^2/s
against 1e-9 m^2/s for the solvent in PNIPAM; ``docs/kinetics.md``), so across a structure the
temperature has evened out long before the solvent has moved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import ClassVar, Sequence

import numpy as np

from ..errors import ConfigError
from ..model import LoadState
from .continuation import ContinuationOptions

__all__ = ["History", "Schedule", "TimeSchedule"]

#: the ways of following a schedule (``Schedule.path``)
PATHS = ("auto", "plain", "arclength")


@dataclass(frozen=True)
class Schedule:
    """What is varied.

    parameter : "temperature" (T from ``start`` to ``stop`` K, load factor 1) or "load"
        (load factor from ``start`` to ``stop`` at fixed ``temperature``).
    outputs : values where results are written (``stop`` always is one).
    temperature : the fixed temperature of a load schedule (K).
    steps : step control.
    path : "plain" (continuation in the parameter), "arclength" (pseudo-arc-length through
        limit points, :mod:`hydrofold.solvers.arclength`) or "auto" (plain, switching to arc
        length where the plain path fails at a limit point).
    stability : compute the lowest eigenvalues of the exact tangent at every output step.
    """

    parameter: str = "temperature"
    start: float = 300.0
    stop: float = 284.0
    outputs: Sequence[float] = ()
    temperature: float = 300.0
    steps: ContinuationOptions = ContinuationOptions()
    path: str = "auto"
    stability: bool = True

    def __post_init__(self):
        if self.path not in PATHS:
            raise ConfigError("schedule.path", f"{self.path!r} is not one of "
                              + ", ".join(repr(p) for p in PATHS))
        if self.parameter not in ("temperature", "load"):
            raise ConfigError("schedule.parameter", f"{self.parameter!r} is not one of "
                              "'temperature', 'load'")
        if self.parameter == "temperature":
            for name, v in (("start", self.start), ("stop", self.stop)):
                if not v > 0:
                    raise ConfigError(f"schedule.{name}", f"temperature {v:g} K is outside "
                                      "the allowed range (0, inf)")
        if not self.temperature > 0:
            raise ConfigError("schedule.temperature", f"{self.temperature:g} K is outside "
                              "the allowed range (0, inf)")
        object.__setattr__(self, "outputs", tuple(float(v) for v in self.outputs))

    def load(self, value: float) -> LoadState:
        """The (temperature, load factor) at parameter ``value``."""
        if self.parameter == "temperature":
            return LoadState(float(value), 1.0)
        return LoadState(float(self.temperature), float(value))

    def state(self, value: float) -> tuple[float, float]:
        """(temperature, load factor) at parameter ``value``."""
        load = self.load(value)
        return load.temperature, load.load_factor

    def where(self, value: float) -> str:
        """A parameter value in words: ``T = 299.5 K`` or ``load factor 0.5``."""
        return (f"T = {value:g} K" if self.parameter == "temperature"
                else f"load factor {value:g}")


@dataclass(frozen=True)
class History:
    """A function of time given by ``(time, value)`` pairs: linear between them, constant
    before the first and after the last. Two pairs at one time make a jump: the value at that
    time and after is the second one's (right-continuous), :attr:`initial` is the first's.

    ``field`` names the input in errors.
    """

    points: tuple[tuple[float, float], ...]
    field: str = "history"

    def __post_init__(self):
        try:
            pts = tuple((float(t), float(v)) for t, v in self.points)
        except (TypeError, ValueError):
            raise ConfigError(self.field, "expected (time, value) pairs") from None
        if not pts:
            raise ConfigError(self.field, "needs at least one (time, value) pair")
        times = [t for t, _ in pts]
        if not all(math.isfinite(t) and math.isfinite(v) for t, v in pts):
            raise ConfigError(self.field, "times and values must be finite")
        for k in range(1, len(times)):
            if times[k] < times[k - 1]:
                raise ConfigError(f"{self.field}[{k}]", f"time {times[k]:g} is before the "
                                  f"previous one ({times[k - 1]:g}); times must not decrease")
            if k >= 2 and times[k] == times[k - 2]:
                raise ConfigError(f"{self.field}[{k}]", "at most two pairs may share a time "
                                  "(a jump)")
        object.__setattr__(self, "points", pts)

    @classmethod
    def constant(cls, value: float, field: str = "history") -> History:
        return cls(((0.0, float(value)),), field)

    @classmethod
    def ramp(cls, start_value: float, stop_value: float, rate: float, start_time: float = 0.0,
             field: str = "ramp_rate") -> History:
        """From ``start_value`` at ``start_time`` to ``stop_value`` at ``rate`` (> 0, value
        per unit time), held after."""
        if not (math.isfinite(rate) and rate > 0.0):
            raise ConfigError(field, f"{rate:g} is outside the allowed range (0, inf)")
        duration = abs(float(stop_value) - float(start_value)) / rate
        return cls(((start_time, float(start_value)),
                    (start_time + duration, float(stop_value))), field)

    @property
    def initial(self) -> float:
        """The value before anything happens (before a jump at the first time)."""
        return self.points[0][1]

    @property
    def values(self) -> tuple[float, ...]:
        return tuple(v for _, v in self.points)

    @property
    def times(self) -> tuple[float, ...]:
        return tuple(t for t, _ in self.points)

    def jumps(self) -> tuple[float, ...]:
        """The times where the value jumps (two pairs at one time with different values)."""
        pts = self.points
        return tuple(pts[k][0] for k in range(1, len(pts))
                     if pts[k][0] == pts[k - 1][0] and pts[k][1] != pts[k - 1][1])

    def before(self, t: float) -> float:
        """The left limit at ``t``: the value just before a jump at ``t`` (elsewhere the
        value itself). A backward-Euler step that ends at ``t`` takes it: the value over the
        step's open interval, so that a jump at ``t`` acts on the steps after ``t``."""
        times = self.times
        k = int(np.searchsorted(times, float(t), side="left"))
        if k == 0:
            return self.points[0][1]
        if k == len(times):
            return self.points[-1][1]
        (t0, v0), (t1, v1) = self.points[k - 1], self.points[k]
        return v0 + (v1 - v0) * (float(t) - t0) / (t1 - t0)

    def __call__(self, t: float) -> float:
        times = [p[0] for p in self.points]
        k = int(np.searchsorted(times, float(t), side="right"))
        if k == 0:
            return self.points[0][1]
        if k == len(times):
            return self.points[-1][1]
        (t0, v0), (t1, v1) = self.points[k - 1], self.points[k]
        return v0 + (v1 - v0) * (float(t) - t0) / (t1 - t0)

    def monotone(self) -> bool:
        """Whether the values never change direction."""
        d = np.diff(self.values)
        return bool(np.all(d >= 0) or np.all(d <= 0))


@dataclass(frozen=True)
class TimeSchedule:
    """A schedule in time for swelling kinetics.

    stop : the end time (units l^2/D), after ``start`` (default 0).
    outputs : times where results are written (``stop`` always is one).
    temperature : T(t) in K, a :class:`History` (default 300 K throughout). The run starts
        from the equilibrium at ``temperature.initial``.
    bath : the shift of the bath's chemical potential from each gel's ``mu`` (kT) in time
        (default 0): immersed surfaces are held at ``mu + bath(t)``.
    steps : step control; sizes left None default to 1e-4 (initial), 1e-9 (minimum) and 1/10
        (maximum) of the span.
    """

    stop: float = 1.0
    outputs: Sequence[float] = ()
    temperature: History = History.constant(300.0, "schedule.temperature_history")
    bath: History = History.constant(0.0, "schedule.bath_mu_history")
    start: float = 0.0
    steps: ContinuationOptions = ContinuationOptions()

    parameter: ClassVar[str] = "time"

    def __post_init__(self):
        for name in ("start", "stop"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"schedule.{name}", "must be finite")
        if not self.stop > self.start:
            raise ConfigError("schedule.stop", f"{self.stop:g} is outside the allowed range "
                              f"({self.start:g}, inf) (after start)")
        for v in self.temperature.values:
            if not v > 0:
                raise ConfigError(self.temperature.field, f"temperature {v:g} K is outside "
                                  "the allowed range (0, inf)")
        outputs = tuple(float(v) for v in self.outputs)
        for i, v in enumerate(outputs):
            if not self.start < v <= self.stop:
                raise ConfigError(f"schedule.outputs[{i}]", f"{v:g} is outside the schedule; "
                                  f"allowed: ({self.start:g}, {self.stop:g}]")
        object.__setattr__(self, "outputs", outputs)
        span = self.stop - self.start
        s = self.steps
        object.__setattr__(self, "steps", replace(
            s, initial_step=s.initial_step or 1e-4 * span, min_step=s.min_step or 1e-9 * span,
            max_step=s.max_step or 0.1 * span))

    def load(self, t: float) -> LoadState:
        """The (temperature, load factor 1) of the state at time ``t``."""
        return LoadState(self.temperature_at(t), 1.0)

    def temperature_at(self, t: float) -> float:
        """The temperature (K) of the state at time ``t``: the history's left limit there
        (:meth:`History.before`), so that the step ending at a jump's time is solved before
        the jump and the jump acts from that time on; at (or before) ``start`` the initial
        value (the equilibrium the run starts from)."""
        return float(self.temperature.initial if t <= self.start else
                     self.temperature.before(t))

    def bath_at(self, t: float) -> float:
        """The bath's mu shift (kT) of the state at ``t`` (the left limit, as
        :meth:`temperature_at`)."""
        return float(self.bath.initial if t <= self.start else self.bath.before(t))

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The times strictly inside the schedule where the temperature or the bath history
        has a pair (a kink or a jump): every step lands on them, as on the outputs, so that
        a quench is applied when it happens rather than from the start of the step that
        crosses it."""
        times = {t for h in (self.temperature, self.bath) for t in h.times
                 if self.start < t < self.stop}
        return tuple(sorted(times))

    @property
    def jumps(self) -> tuple[float, ...]:
        """The breakpoints where the temperature or the bath's mu jumps: after one the step
        starts again from ``initial_step`` (the transient of a jump is the one a run starts
        with)."""
        times = {t for h in (self.temperature, self.bath) for t in h.jumps()
                 if self.start < t < self.stop}
        return tuple(sorted(times))

    def where(self, t: float) -> str:
        """A time in words: ``t = 0.25 (T = 296 K)``."""
        return f"t = {t:.6g} (T = {self.temperature_at(t):.6g} K)"
