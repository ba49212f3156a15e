"""Continuation in a load parameter with adaptive steps.

Steps are cut on failure and grown after easy steps; they land exactly on the requested output
values. The predictor extrapolates linearly from the last two converged states (the tangent
predictor overshoots large rotations of the gel bilayers; FIELD-NOTES). Every converged step is
handed to ``on_step`` before the next one starts, so a caller can write it to disk.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..errors import ConfigError, ConvergenceError
from .newton import NewtonResult

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ContinuationOptions:
    """Step control (absolute sizes in the units of the parameter, e.g. K).

    initial_step, min_step, max_step : step sizes; None: 1/8, 1/2000 and 1/4 of the range.
    grow : factor after a step that converged in at most ``easy_iterations`` iterations.
    cut : factor after a failed step.
    predictor : "extrapolate" (linear, from the last two states) or "previous".
    """

    initial_step: float | None = None
    min_step: float | None = None
    max_step: float | None = None
    grow: float = 1.5
    cut: float = 0.5
    easy_iterations: int = 5
    predictor: str = "extrapolate"


@dataclass
class StepRecord:
    """One converged step."""

    index: int
    value: float
    iterations: int
    energy: float
    residual_norm: float
    output: bool
    cuts: int = 0


@dataclass
class ContinuationResult:
    x: np.ndarray
    steps: list = field(default_factory=list)


SolveFn = Callable[[float, float, np.ndarray, np.ndarray], NewtonResult]


def continuation(solve: SolveFn, x0: np.ndarray, start: float, stop: float,
                 outputs: Sequence[float] = (), options: ContinuationOptions = ContinuationOptions(),
                 on_step: Callable[[StepRecord, np.ndarray], None] | None = None,
                 on_attempt: Callable[[float, float], None] | None = None,
                 previous: tuple[float, np.ndarray] | None = None) -> ContinuationResult:
    """Follow the solution from ``start`` to ``stop``.

    Parameters
    ----------
    solve : (value, previous value, previous state, guess) -> NewtonResult; raises
        ConvergenceError on failure.
    x0 : the converged state at ``start``.
    outputs : values strictly between start and stop (inclusive of stop) where a step must
        land; ``stop`` is always an output.
    on_step : called with (record, state) after every converged step.
    on_attempt : called with (value, step size) before every attempt (progress reporting).
    previous : (value, state) converged before ``start`` (resuming a run): the predictor's
        second point for the first step.
    """
    span = stop - start
    if span == 0:
        raise ConfigError("schedule", "start and stop are equal")
    direction = math.copysign(1.0, span)
    length = abs(span)
    outs = sorted({float(v) for v in outputs} | {float(stop)}, key=lambda v: direction * v)
    for v in outs:
        if not (0.0 < direction * (v - start) <= length + 1e-12 * length):
            raise ConfigError("schedule.outputs", f"output value {v:g} is outside the schedule "
                              f"({start:g} -> {stop:g})")
    dt = options.initial_step or length / 8.0
    dt_min = options.min_step or length / 2000.0
    dt_max = options.max_step or length / 4.0
    dt = min(dt, dt_max)
    t, x = float(start), np.array(x0, dtype=float)
    t_prev, x_prev = (None, None) if previous is None else (float(previous[0]),
                                                            np.asarray(previous[1], float))
    result = ContinuationResult(x)
    index = 0
    cuts = 0
    last_error = ""
    while outs:
        target = outs[0]
        t_new = t + direction * dt
        if direction * (t_new - target) >= -1e-9 * length:
            t_new = target
        guesses = []
        if options.predictor == "extrapolate" and x_prev is not None:
            ratio = (t_new - t) / (t - t_prev)
            guesses.append(x + ratio * (x - x_prev))
        guesses.append(x)
        res = None
        if on_attempt is not None:
            on_attempt(t_new, abs(t_new - t))
        for guess in guesses:
            try:
                res = solve(t_new, t, x, guess)
                break
            except ConvergenceError as exc:
                last_error = exc.reason
                res = None
        if res is None:
            dt = abs(t_new - t) * options.cut
            cuts += 1
            log.info("step to %.6g failed (%s); cutting to %.3g", t_new, last_error, dt)
            if dt < dt_min:
                raise ConvergenceError(f"step size {dt:.3g} fell below the minimum "
                                       f"{dt_min:.3g}; last failure: {last_error}",
                                       step=index + 1, value=t_new)
            continue
        index += 1
        is_output = t_new == target
        rec = StepRecord(index, t_new, res.iterations, res.energy, res.residual_norm,
                         is_output, cuts)
        cuts = 0
        t_prev, x_prev = t, x
        t, x = t_new, res.x
        result.x = x
        result.steps.append(rec)
        if on_step is not None:
            on_step(rec, x)
        if is_output:
            outs.pop(0)
        # dt is the nominal step (a step shortened to land on an output does not shrink it)
        if res.iterations <= options.easy_iterations:
            dt = min(dt_max, dt * options.grow)
    return result
