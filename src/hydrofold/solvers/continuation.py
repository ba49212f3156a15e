"""Continuation in a load parameter with adaptive steps, its state handed back as a value.

Steps are cut on failure and otherwise scaled to a target number of Newton iterations; they
land exactly on the requested output values. The default predictor is the quadratic through
the last two converged states with the path tangent at the last (:func:`predictions`; the
measured choice among tangent, secant and quadratic guesses is in ``docs/engine.md``,
"Continuation").

:func:`continuation` is a generator: it yields a :class:`ContinuationStep` (the step's record
and the :class:`ContinuationState` after it) for every converged step, before it attempts the
next one, so a caller can write each step to disk. The state is everything the path needs to
go on (parameter, solution, previous solution, nominal step size, outputs still to reach,
index, cuts, force scale): a run checkpoints exactly that value, and ``continuation(...,
state=checkpointed)`` goes on as the uninterrupted path would have.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Callable, Iterator, Mapping, Sequence

import numpy as np

from ..errors import ConfigError, ConvergenceError
from .newton import NewtonResult

log = logging.getLogger(__name__)


#: The Newton iterations an equilibrium step aims at (the 2D bilayer 300 -> 290 K: 5.7
#: iterations per step against 11.3 with the grow-after-easy rule, benchmarks/bilayer.py).
DEFAULT_TARGET_ITERATIONS = 4
#: A step that took exactly the aimed iterations grows by ``grow ** AT_AIM``. In 3D a
#: converged step takes 4 iterations from the Hermite predictor however short it is (the
#: floor sits at the aim), so this growth alone sets the step sizes there: with 1/4 the
#: full-size star-fish took 19 steps of exactly 4 iterations (73 in all), with 1/2 15 steps
#: and 57, the box 24 steps and 103 against 18 and 80, both to the same shape (1e-8); the 2D
#: bilayer, whose floor is 3, 17 steps either way (98 and 102 iterations). benchmarks/README.md,
#: "box.py".
AT_AIM = 0.5


@dataclass(frozen=True)
class ContinuationOptions:
    """Step control (absolute sizes in the units of the parameter, e.g. K).

    initial_step, min_step, max_step : step sizes; None: 1/8, 1/2000 and 1/4 of the range.
    grow : factor after a step that converged in at most ``easy_iterations`` iterations.
    cut : factor after a failed step.
    target_iterations : when set, every converged step rescales the next by
        ``target_iterations / iterations``, within [cut, grow] (a step that took twice the
        target is halved, an easy one grown), instead of the grow-after-easy rule (0);
        None: the path's default (:data:`DEFAULT_TARGET_ITERATIONS` for equilibrium paths;
        time stepping keeps the grow-after-easy rule: see :func:`continuation`).
    predictor : "extrapolate" (linear, from the last two states), "tangent" (the path
        tangent at the last state), "hermite" (quadratic: the last two states and the tangent
        at the last) or "previous" (:func:`predictions`).
    """

    initial_step: float | None = None
    min_step: float | None = None
    max_step: float | None = None
    grow: float = 1.5
    cut: float = 0.5
    easy_iterations: int = 5
    predictor: str = "hermite"
    target_iterations: int | None = None

    def sizes(self, length: float) -> tuple[float, float, float]:
        """(initial, minimum, maximum) step for a path of ``length`` (absolute value)."""
        dt_max = self.max_step or length / 4.0
        dt_min = self.min_step or length / 2000.0
        return min(self.initial_step or length / 8.0, dt_max), dt_min, dt_max


@dataclass
class StepRecord:
    """One converged step: its index along the path, parameter value, Newton iterations,
    energy, final residual norm, whether it is an output, and the cuts it took."""

    index: int
    value: float
    iterations: int
    energy: float
    residual_norm: float
    output: bool
    cuts: int = 0


@dataclass(frozen=True, eq=False)
class ContinuationState:
    """Where a path stands after a converged step.

    Attributes
    ----------
    value : the parameter of the last converged state.
    x : its solution (the free unknowns).
    step : the nominal size of the next step (a step shortened to land on an output does not
        shrink it).
    outputs : the output values still to reach, in path order (the stop is the last).
    index : converged steps so far (0: the starting state).
    previous_value, previous_x : the converged state before (the predictor's second point),
        or None.
    cuts : step cuts along the path so far.
    force_scale : the path's residual reference (the first step's initial residual; None
        until a step has converged).
    path : "plain" (this module's continuation) or "arclength"
        (:mod:`hydrofold.solvers.arclength`; then ``step`` is the nominal arc step).
    tangent : the unit tangent ``(n_free + 1,)`` (free values, then the parameter) of an
        arc-length path at ``x``, or None.
    arc_weight : the arc-length norm's weight of the state against the parameter, or None.
    adapted : the numbers the energy terms adapted for the solve that converged to ``x``
        (the barrier stiffness and the minimum distance it was judged by: ``EnergyTerm.
        begin_solve``), handed to the next solve; empty where nothing adapts.
    """

    value: float
    x: np.ndarray
    step: float
    outputs: tuple[float, ...]
    index: int = 0
    previous_value: float | None = None
    previous_x: np.ndarray | None = field(default=None, repr=False)
    cuts: int = 0
    force_scale: float | None = None
    path: str = "plain"
    tangent: np.ndarray | None = field(default=None, repr=False)
    arc_weight: float | None = None
    adapted: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def start(cls, x0: np.ndarray, start: float, stop: float, outputs: Sequence[float] = (),
              options: ContinuationOptions = ContinuationOptions()) -> ContinuationState:
        """The state at ``start`` with the converged solution ``x0`` of the path from
        ``start`` to ``stop`` through ``outputs`` (``stop`` is always an output)."""
        span = stop - start
        if span == 0:
            raise ConfigError("schedule", "start and stop are equal")
        direction = math.copysign(1.0, span)
        length = abs(span)
        outs = sorted({float(v) for v in outputs} | {float(stop)}, key=lambda v: direction * v)
        for v in outs:
            if not (0.0 < direction * (v - start) <= length + 1e-12 * length):
                raise ConfigError("schedule.outputs", f"output value {v:g} is outside the "
                                  f"schedule ({start:g} -> {stop:g})")
        step, _, _ = options.sizes(length)
        return cls(float(start), np.array(x0, dtype=float), step, tuple(outs))

    # ------------------------------------------------------------------ serialisation
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The state as named arrays (``numpy.savez``); NaN and empty arrays stand for
        None. The arc-length keys (``path``, ``tangent``, ``arc_weight``) and the adapted
        numbers (``adapted_names``, ``adapted_values``) are optional on reading: a
        checkpoint written before them is a plain path's, with nothing adapted."""
        none = np.nan
        return {"value": np.float64(self.value), "x": self.x, "step": np.float64(self.step),
                "outputs": np.asarray(self.outputs, float), "index": np.int64(self.index),
                "previous_value": np.float64(none if self.previous_value is None
                                             else self.previous_value),
                "previous_x": (np.empty(0) if self.previous_x is None else self.previous_x),
                "cuts": np.int64(self.cuts),
                "force_scale": np.float64(none if self.force_scale is None
                                          else self.force_scale),
                "path": np.array(self.path),
                "tangent": (np.empty(0) if self.tangent is None else self.tangent),
                "arc_weight": np.float64(none if self.arc_weight is None
                                         else self.arc_weight),
                "adapted_names": np.array(sorted(self.adapted), dtype=str),
                "adapted_values": np.array([self.adapted[k] for k in sorted(self.adapted)],
                                           dtype=float)}

    @classmethod
    def from_arrays(cls, arrays) -> ContinuationState:
        """The state :meth:`to_arrays` wrote."""
        prev = float(arrays["previous_value"])
        scale = float(arrays["force_scale"])
        keys = set(arrays.keys())
        path = str(arrays["path"]) if "path" in keys else "plain"
        tangent = np.array(arrays["tangent"], dtype=float) if "tangent" in keys else None
        weight = float(arrays["arc_weight"]) if "arc_weight" in keys else math.nan
        adapted = ({str(k): float(v) for k, v in zip(arrays["adapted_names"],
                                                      arrays["adapted_values"])}
                   if "adapted_names" in keys else {})
        return cls(float(arrays["value"]), np.array(arrays["x"], dtype=float),
                   float(arrays["step"]), tuple(float(v) for v in arrays["outputs"]),
                   int(arrays["index"]), None if math.isnan(prev) else prev,
                   None if math.isnan(prev) else np.array(arrays["previous_x"], dtype=float),
                   int(arrays["cuts"]), None if math.isnan(scale) else scale, path,
                   None if tangent is None or tangent.size == 0 else tangent,
                   None if math.isnan(weight) else weight, adapted)


@dataclass(frozen=True)
class ContinuationStep:
    """A converged step: its record and the state after it."""

    record: StepRecord
    state: ContinuationState


#: (value, last converged state, guess) -> NewtonResult; raises ConvergenceError on failure.
SolveFn = Callable[[float, ContinuationState, np.ndarray], NewtonResult]
#: (value, x) -> dx/dvalue along the path at a converged state (K dx = -dr/dvalue), or None.
TangentFn = Callable[[float, np.ndarray], "np.ndarray | None"]


def predictions(options: ContinuationOptions, state: ContinuationState, t_new: float,
                tangent: np.ndarray | None) -> list[np.ndarray]:
    """The guesses for the step from ``state`` to ``t_new``, best first (the last converged
    solution is always the last).

    "extrapolate": the secant through the last two states; "tangent": the path tangent at the
    last state, x + h v; "hermite": the quadratic through the last two states with the
    tangent at the last, x + h v + h^2 c, c = (x_prev - x + h_p v) / h_p^2 (the tangent's
    curvature correction from the secant: what a rotation of a rolling strip needs); both fall
    back to "extrapolate" without a tangent, and "hermite" to "tangent" without a previous
    state."""
    t, x = state.value, state.x
    h = t_new - t
    guesses = []
    have_previous = state.previous_x is not None and state.previous_value is not None
    if options.predictor in ("tangent", "hermite") and tangent is not None:
        if options.predictor == "hermite" and have_previous:
            h_p = t - state.previous_value
            c = (state.previous_x - x + h_p * tangent) / h_p**2
            guesses.append(x + h * tangent + h * h * c)
        guesses.append(x + h * tangent)
    elif options.predictor != "previous" and have_previous:
        guesses.append(x + (h / (t - state.previous_value)) * (x - state.previous_x))
    guesses.append(x)
    return guesses


def step_factor(options: ContinuationOptions, aim: int, result: NewtonResult) -> float:
    """The factor on the nominal step after a step converged as ``result``, aiming at ``aim``
    Newton iterations (0: no aim).

    With an aim, on a smooth potential (``result.smooth``): ``grow`` under the aim,
    ``grow^AT_AIM`` (``grow^(1/2)``) at it (a converged solve takes a few iterations however
    short the step: the box at full size sat at 4 iterations and 0.14 K steps when a step at
    the aim kept its size, and grew too slowly at ``grow^(1/4)``; :data:`AT_AIM`),
    ``max(cut, aim / iterations)`` over it. Without an aim, or where the solution has contact
    pairs within reach, the older rule: ``grow`` after at most ``easy_iterations``,
    else the step is kept; only a failure cuts it.

    Why contact is different: aiming at an iteration count assumes a shorter step takes
    fewer iterations. Along a sliding contact the potential is only piecewise smooth (its
    formula changes wherever the closest point crosses a vertex of the linear surface) and
    the structure is soft along the contact; there Newton's iterations stop falling with the
    step. Measured on the bundled swiss-roll: 2-17 iterations (6 in the median) at 0.008 K
    steps, with predictor errors of the order of the step itself, and 25-130 at 0.5 K, so a
    long step costs fewer iterations per kelvin; aiming at 4 walked its steps down to the
    minimum, 0.008 K, where the next hard step could not be cut (the run failed at 296.66 K)."""
    its = result.iterations
    if aim and result.smooth:
        return (options.grow if its < aim else options.grow ** AT_AIM if its == aim else
                max(options.cut, aim / its))
    return options.grow if its <= options.easy_iterations else 1.0


def continuation(solve: SolveFn, state: ContinuationState, start: float, stop: float,
                 options: ContinuationOptions = ContinuationOptions(),
                 on_attempt: Callable[[float, float], None] | None = None,
                 tangent: TangentFn | None = None,
                 default_target: int = DEFAULT_TARGET_ITERATIONS,
                 landings: Sequence[float] = ()) -> Iterator[ContinuationStep]:
    """Follow the path from ``state`` to ``stop``, yielding every converged step.

    Parameters
    ----------
    solve : solves at a new value from the last converged state and a guess (see
        :data:`SolveFn`); the guess is the predictor's, then the last solution.
    state : where to start (:meth:`ContinuationState.start`, or a state a previous call
        yielded: the path then goes on exactly as it would have).
    start, stop : the whole path's range (the step-size bounds follow from it).
    options : step control.
    on_attempt : called with (value, step size) before every attempt (progress reporting).
    tangent : the path tangent at a converged state, for the "tangent" and "hermite"
        predictors (computed once per converged state, when such a predictor asks).
    default_target : the Newton iterations a step aims at where ``options.target_iterations``
        is None (0: grow after easy steps). Time stepping passes 0: a kinetic step's Newton
        iterations follow the contact and the hinges' diffusion, not the step size alone
        (measured on the sequential-folding smoke: 91 steps with the grow-after-easy rule,
        2452 aiming at 4 iterations).
    landings : values the steps land on exactly without being outputs (the breakpoints of a
        time schedule's histories: a quench at t > 0); like an output, a step shortened to
        land on one does not shrink the nominal step.

    Raises ConvergenceError (with the step index and value) when the step size falls below
    the minimum; every step before has been yielded.
    """
    length = abs(stop - start)
    _, dt_min, dt_max = options.sizes(length)
    direction = math.copysign(1.0, stop - start)
    outs = list(state.outputs)
    dt = state.step
    cuts = 0  # of the step in progress
    last_error = ""
    tangent_at: tuple[float, np.ndarray | None] | None = None  # (value, tangent) of the state
    aim = (default_target if options.target_iterations is None
           else options.target_iterations)
    stops = sorted({float(v) for v in landings}, key=lambda v: direction * v)
    while outs:
        t, x = state.value, state.x
        # the next output, or a landing before it
        target = next((v for v in stops if 0.0 < direction * (v - t)
                       and direction * (v - outs[0]) < 0.0), outs[0])
        t_new = t + direction * dt
        if direction * (t_new - target) >= -1e-9 * length:
            t_new = target
        v = None
        if tangent is not None and options.predictor in ("tangent", "hermite"):
            if tangent_at is None or tangent_at[0] != t:
                tangent_at = (t, tangent(t, x))
            v = tangent_at[1]
        guesses = predictions(options, state, t_new, v)
        if on_attempt is not None:
            on_attempt(t_new, abs(t_new - t))
        res = None
        for guess in guesses:
            try:
                res = solve(t_new, state, guess)
                break
            except ConvergenceError as exc:
                last_error = exc.reason
        if res is None:
            dt = abs(t_new - t) * options.cut
            cuts += 1
            log.info("step to %.6g failed (%s); cutting to %.3g", t_new, last_error, dt)
            if dt < dt_min:
                raise ConvergenceError(f"step size {dt:.3g} fell below the minimum "
                                       f"{dt_min:.3g}; last failure: {last_error}",
                                       step=state.index + 1, value=t_new)
            continue
        is_output = t_new == outs[0]
        if is_output:
            outs.pop(0)
        # dt is the nominal step (a step shortened to land on an output does not shrink it)
        dt = max(dt_min, min(dt_max, dt * step_factor(options, aim, res)))
        scale = state.force_scale
        if scale is None and res.residual_history and res.residual_history[0] > 0:
            scale = res.residual_history[0]
        record = StepRecord(state.index + 1, t_new, res.iterations, res.energy,
                            res.residual_norm, is_output, cuts)
        state = replace(state, value=t_new, x=res.x, step=dt, outputs=tuple(outs),
                        index=state.index + 1, previous_value=t, previous_x=x,
                        cuts=state.cuts + cuts, force_scale=scale,
                        adapted=state.adapted if res.adapted is None else res.adapted)
        cuts = 0
        yield ContinuationStep(record, state)
