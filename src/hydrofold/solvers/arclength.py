"""Pseudo-arc-length continuation: follow an equilibrium path through its limit points.

The unknowns are the free values and the load parameter, ``(x, lam)``. From a converged point
``(x0, lam0)`` with unit tangent ``t0 = (tx, tl)`` the next point solves the bordered system

    r(x, lam) = 0,
    w^2 tx . (x - x0) + tl (lam - lam0) = ds,

(Keller's pseudo-arc-length constraint) in the weighted norm ``||(dx, dl)||^2 = w^2 |dx|^2 +
dl^2``; ``w`` (``arc_weight``) is fixed once per path so that the state and the parameter count
alike (``docs/engine.md``, "Path following and stability"). The tangent at a converged point
solves ``K tx + r_lam tl = 0`` with the bordering row of the previous tangent (``w^2 t0x . tx
+ t0l tl = 1``), which stays regular at a limit point where ``K`` is singular, and orients the
new tangent along the old one. Each Newton iteration of the corrector factorizes ``K`` once
(symmetric indefinite: :class:`~hydrofold.solvers.stability.IndefiniteFactorization`) and
solves for two right-hand sides (block elimination).

This is not a minimization: the corrector damps on the residual norm (merit ``|r|^2 +
(scale c / ds)^2``), keeps every iterate admissible (energy finite) and collision free (the
CCD cap of ``max_step``), and ``begin_solve`` is called before each corrected step (the
barrier stiffness adapts between solves only).

Outputs land exactly on the requested values on every branch that crosses them: when a step
crosses one, the point at that value is solved for at fixed parameter from the interpolated
guess, and it becomes the next point of the path. The path ends where it first reaches
``stop``. A sign change of the tangent's parameter component between two points is a limit
point (located by cubic Hermite interpolation of ``lam(s)``); a change of the number of
negative eigenvalues of ``K`` (its inertia) without one is a bifurcation.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Callable, Iterator, Mapping, Sequence

import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError
from .continuation import ContinuationState, StepRecord
from .newton import NewtonOptions
from .stability import IndefiniteFactorization, Stability

log = logging.getLogger(__name__)

__all__ = ["ArcLengthOptions", "PathEvent", "PathFunctions", "PathStep", "arclength",
           "locate_turn"]


@dataclass(frozen=True)
class ArcLengthOptions:
    """Arc-length step control (sizes in the weighted norm, i.e. roughly parameter units).

    initial_step, min_step, max_step : None: the schedule's (plain) step sizes.
    grow, cut : factors after an easy step (at most ``easy_iterations``) and a failed one.
    max_iterations : corrector iterations before a step counts as failed.
    min_cosine : smallest cosine between consecutive tangents: a sharper turn is a step too
        long for the curvature of the path (it may have jumped branches) and is cut.
    max_steps : a guard against a path that never reaches ``stop`` (a closed loop).
    """

    initial_step: float | None = None
    min_step: float | None = None
    max_step: float | None = None
    grow: float = 1.5
    cut: float = 0.5
    easy_iterations: int = 4
    max_iterations: int = 15
    min_cosine: float = 0.8
    max_steps: int = 5000


@dataclass(frozen=True)
class PathFunctions:
    """What :func:`arclength` needs of a problem, on the free values ``x`` and the parameter.

    residual_and_tangent : (x, lam, storage) -> (free residual, exact tangent in CSR
        ``storage``).
    residual : (x, lam) -> free residual.
    parameter_derivative : (x, lam) -> d r / d lam.
    energy : (x, lam) -> total energy (``inf`` where inadmissible).
    max_step : (x, lam, x1, lam1) -> the largest admissible fraction of the move (CCD).
    begin_solve : (x, lam, adapted) -> the adapted numbers of the solve (or None), before
        every corrected step; ``adapted`` are those of the converged point it starts from
        (``ContinuationState.adapted``; the barrier stiffness).
    n : the number of free values.
    """

    residual_and_tangent: Callable[[np.ndarray, float, str], tuple[np.ndarray, sp.csr_matrix]]
    residual: Callable[[np.ndarray, float], np.ndarray]
    parameter_derivative: Callable[[np.ndarray, float], np.ndarray]
    energy: Callable[[np.ndarray, float], float]
    max_step: Callable[[np.ndarray, float, np.ndarray, float], float]
    begin_solve: Callable[[np.ndarray, float, Mapping[str, float]],
                          "Mapping[str, float] | None"]
    n: int


@dataclass(frozen=True)
class PathEvent:
    """A limit point or a bifurcation found between two converged points.

    kind : "limit point" or "bifurcation".
    value : the parameter there (a limit point: interpolated to the turn; a bifurcation: the
        point after the change).
    x : the free values there (interpolated; a limit point plain continuation snapped over:
        the last state on the branch that ended).
    step : the index of the point after it.
    between : the parameters of the two converged states around a limit point that plain
        continuation stepped over (``solvers/snaps.py``), or None.
    """

    kind: str
    value: float
    x: np.ndarray
    step: int
    between: tuple[float, float] | None = None


@dataclass(frozen=True)
class PathStep:
    """A converged point of the path: its record, the state after it, its stability (the
    inertia of its tangent) and the events found on the step that led to it."""

    record: StepRecord
    state: ContinuationState
    stability: Stability
    events: tuple[PathEvent, ...] = ()


def _wdot(w: float, a: np.ndarray, b: np.ndarray) -> float:
    """The weighted inner product of two (x, lam) vectors stored as ``(n + 1,)``."""
    return float(w * w * (a[:-1] @ b[:-1]) + a[-1] * b[-1])


def _normalized(w: float, t: np.ndarray) -> np.ndarray:
    return t / math.sqrt(max(_wdot(w, t, t), 1e-300))


def locate_turn(w: float, p0: np.ndarray, t0: np.ndarray, p1: np.ndarray,
                t1: np.ndarray) -> tuple[float, float]:
    """(theta, lam) at the turning point of ``lam(s)`` between the points ``p0``, ``p1``
    (``(x, lam)`` as ``(n + 1,)``) with unit tangents ``t0``, ``t1`` whose parameter components
    have opposite signs: the extremum of the cubic Hermite interpolant of ``lam`` over the
    chord length ``h`` (``theta`` in [0, 1] along the chord)."""
    h = math.sqrt(max(_wdot(w, p1 - p0, p1 - p0), 1e-300))
    l0, l1, m0, m1 = float(p0[-1]), float(p1[-1]), float(t0[-1]) * h, float(t1[-1]) * h
    # p(th) = a th^3 + b th^2 + m0 th + l0 (Hermite form); p'(th) = 3a th^2 + 2b th + m0
    a = 2.0 * l0 + m0 - 2.0 * l1 + m1
    b = -3.0 * l0 - 2.0 * m0 + 3.0 * l1 - m1
    roots = np.roots([3.0 * a, 2.0 * b, m0]) if abs(a) > 1e-300 else np.roots([2.0 * b, m0])
    real = [float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) < 1e-12
            and -1e-9 <= r.real <= 1.0 + 1e-9]
    th = min(real, key=lambda r: abs(r - 0.5)) if real else m0 / (m0 - m1)
    th = min(1.0, max(0.0, th))
    return th, float(a * th**3 + b * th**2 + m0 * th + l0)


class _Corrector:
    """Damped Newton on the bordered system ``r = 0, c = 0`` with the linear constraint
    ``c(x, lam) = w^2 a . (x - x_ref) + b (lam - lam_ref) - ds`` (``a = 0, b = 1``: fixed
    parameter)."""

    def __init__(self, fns: PathFunctions, fac: IndefiniteFactorization,
                 newton: NewtonOptions, max_iterations: int):
        self.fns, self.fac, self.newton, self.max_iterations = fns, fac, newton, max_iterations

    def solve(self, x: np.ndarray, lam: float, a: np.ndarray | None, b: float,
              c: Callable[[np.ndarray, float], float], reference: float | None, length: float):
        """Returns (x, lam, iterations, residual norm, residual, tangent at the solution,
        reference); raises ConvergenceError. ``reference`` is the residual scale of the
        tolerance (None: this solve's initial residual, handed back for the path)."""
        fns, fac = self.fns, self.fac
        last_update = math.inf
        for it in range(self.max_iterations + 1):
            r, K = fns.residual_and_tangent(x, lam, fac.storage)
            rn = float(np.linalg.norm(r))
            if reference is None:
                reference = max(rn, 1e-300)
            tol = self.newton.atol + self.newton.rtol * reference
            cval = c(x, lam)
            small = last_update <= self.newton.xtol * max(1.0, float(np.max(np.abs(x))))
            if abs(cval) <= 1e-9 * max(length, 1e-300) and (
                    rn <= tol or (small and rn <= 1e3 * tol)):
                return x, lam, it, rn, r, K, reference
            if not np.all(np.isfinite(r)):
                raise ConvergenceError("the residual is not finite")
            if it == self.max_iterations:
                break
            fac.factor(K)
            if a is None:  # fixed parameter (b = 1): lam moves only to meet c = 0
                dlam = -cval / b
                rhs = -r if dlam == 0.0 else -r - dlam * fns.parameter_derivative(x, lam)
                dx = fac.solve(rhs)
            else:
                r_lam = fns.parameter_derivative(x, lam)
                y = fac.solve(np.column_stack([-r, r_lam]))
                y1, y2 = y[:, 0], y[:, 1]
                den = b - float(a @ y2)
                if den == 0.0 or not math.isfinite(den):
                    raise ConvergenceError("the bordered system is singular")
                dlam = (-cval - float(a @ y1)) / den
                dx = y1 - dlam * y2
            alpha = min(1.0, fns.max_step(x, lam, x + dx, lam + dlam))
            if not alpha > 0.0:
                raise ConvergenceError("the collision-free step is zero (surfaces touch)")
            cw = reference / max(length, 1e-300)
            merit = rn * rn + (cw * cval) ** 2
            for _ in range(30):
                x_try, lam_try = x + alpha * dx, lam + alpha * dlam
                if math.isfinite(fns.energy(x_try, lam_try)):
                    r_try = fns.residual(x_try, lam_try)
                    c_try = (1.0 - alpha) * cval  # c is linear
                    m_try = float(r_try @ r_try) + (cw * c_try) ** 2
                    if m_try <= (1.0 - 1e-4 * alpha) * merit:
                        break
                alpha *= 0.5
            else:
                if rn <= 1e3 * tol and abs(cval) <= 1e-9 * max(length, 1e-300):
                    # round-off stagnation: the residual cannot fall further in float64
                    return x, lam, it, rn, r, K, reference
                raise ConvergenceError(f"the residual-norm line search failed (residual "
                                       f"{rn:.3e})")
            last_update = float(np.max(np.abs(alpha * dx))) if dx.size else 0.0
            x, lam = x_try, lam_try
        raise ConvergenceError(f"no convergence in {self.max_iterations} corrector iterations "
                               f"(residual {rn:.3e}, tolerance {tol:.3e})")


def initial_weight(state: ContinuationState, start: float, z_norm: float) -> float:
    """The arc weight ``w`` of a path that begins (or switches to arc length) at ``state``:
    the parameter travelled per unit of state so far, ``|lam - start| / |x|``, where the path
    has come some way; else ``1 / |K^-1 r_lam|`` (``z_norm``), which makes the first tangent's
    two parts equal; else 1."""
    xn = float(np.linalg.norm(state.x))
    dl = abs(state.value - start)
    if xn > 0 and dl > 0:
        return dl / xn
    if z_norm > 0 and math.isfinite(z_norm):
        return 1.0 / z_norm
    return 1.0


def _tangent(fns: PathFunctions, fac: IndefiniteFactorization, x: np.ndarray, lam: float,
             w: float, previous: np.ndarray | None, orient: np.ndarray | None
             ) -> tuple[np.ndarray, float]:
    """(unit tangent ``(n + 1,)``, ``|K^-1 r_lam|``) at a converged point whose tangent ``K``
    is factorized in ``fac``: bordered by the previous tangent when there is one, else
    ``(-K^-1 r_lam, 1)`` oriented along ``orient``."""
    r_lam = fns.parameter_derivative(x, lam)
    y = fac.solve(r_lam)
    if previous is not None:
        den = float(previous[-1] - w * w * (previous[:-1] @ y))
        if den != 0.0 and math.isfinite(den):
            t = np.append(-y / den, 1.0 / den)
            return _normalized(w, t), float(np.linalg.norm(y))
    t = np.append(-y, 1.0)
    if orient is not None and _wdot(w, t, orient) < 0.0:
        t = -t
    return t, float(np.linalg.norm(y))


def arclength(fns: PathFunctions, state: ContinuationState, start: float, stop: float,
              outputs: Sequence[float], newton: NewtonOptions = NewtonOptions(),
              options: ArcLengthOptions = ArcLengthOptions(),
              sizes: tuple[float, float, float] | None = None,
              orient: float | np.ndarray | None = None, linear_solver: str = "auto",
              on_attempt: Callable[[float, float], None] | None = None,
              on_converged: Callable[[np.ndarray, float, sp.csr_matrix], Stability] |
              None = None) -> Iterator[PathStep]:
    """Follow the path from the converged ``state`` until the parameter reaches ``stop``,
    yielding every converged point (output points included) as a :class:`PathStep`.

    start, stop : the schedule's range (the path may leave it between its turns, not beyond
        one range before ``start``).
    outputs : every value where results are wanted (``stop`` is one); each is landed on
        exactly, every time the path crosses it.
    sizes : (initial, min, max) arc steps; the defaults of ``options``, else these.
    orient : the initial direction of travel: a vector ``(n + 1,)`` (the secant of the plain
        path before a switch) or a sign of the parameter's change; None: towards ``stop``.
    on_converged : (x, lam, exact tangent) -> Stability of a written (output) point; None:
        the inertia of the tangent only.

    Raises ConvergenceError (step, value) when the arc step falls below its minimum.
    """
    length = abs(stop - start)
    direction = math.copysign(1.0, stop - start)
    ds0, ds_min, ds_max = sizes or (length / 8.0, length / 2000.0, length / 4.0)
    ds_min = options.min_step or ds_min
    ds_max = options.max_step or ds_max
    fac = IndefiniteFactorization(fns.n, linear_solver if linear_solver in (
        "pardiso", "superlu") else "auto")
    corrector = _Corrector(fns, fac, newton, options.max_iterations)
    outs = sorted({float(v) for v in outputs} | {float(stop)})

    x, lam = state.x, state.value
    r, K = fns.residual_and_tangent(x, lam, fac.storage)
    fac.factor(K)
    negative = fac.negative
    reference = state.force_scale  # None: the first corrector's initial residual
    t = state.tangent
    w = state.arc_weight
    if t is None or w is None:
        if isinstance(orient, np.ndarray):
            vec = orient
        else:
            vec = np.zeros(fns.n + 1)
            vec[-1] = direction if orient is None else math.copysign(1.0, orient)
        w0 = 1.0 if w is None else w
        t, z_norm = _tangent(fns, fac, x, lam, w0, None, vec)
        w = initial_weight(state, start, z_norm) if w is None else w
        t = _normalized(w, t)
        if _wdot(w, t, vec) < 0.0:
            t = -t
        ds = options.initial_step or (ds0 if state.path != "arclength" else state.step)
        ds = min(max(ds, ds_min), ds_max)
    else:
        ds = state.step
    state = replace(state, tangent=t, arc_weight=w, step=ds, path="arclength",
                    force_scale=reference)
    log.info("arc-length continuation from %.6g (weight %.3g, step %.3g)", lam, w, ds)
    cuts = 0
    steps = 0
    while True:
        steps += 1
        if steps > options.max_steps:
            raise ConvergenceError(f"the path did not reach {stop:g} in {options.max_steps} "
                                   "arc-length steps", step=state.index + 1,
                                   value=state.value)
        x0, lam0, t0 = state.x, state.value, state.tangent
        p0 = np.append(x0, lam0)
        x_pred, lam_pred = x0 + ds * t0[:-1], lam0 + ds * t0[-1]
        alpha = fns.max_step(x0, lam0, x_pred, lam_pred)
        if alpha < 1.0:  # the predictor would pass surfaces through each other: shorten it
            x_pred, lam_pred = x0 + 0.9 * alpha * ds * t0[:-1], lam0 + 0.9 * alpha * ds * t0[-1]
        if on_attempt is not None:
            on_attempt(lam_pred, abs(lam_pred - lam0))
        a = w * w * t0[:-1]

        def c_arc(xx, ll, a=a, x0=x0, lam0=lam0, tl=t0[-1], ds=ds):
            return float(a @ (xx - x0) + tl * (ll - lam0) - ds)

        error = ""
        try:
            adapted = fns.begin_solve(x_pred, lam_pred, state.adapted) or state.adapted
            x1, lam1, its, rn, r1, K1, reference = corrector.solve(
                x_pred, lam_pred, a, float(t0[-1]), c_arc, reference, ds)
            fac.factor(K1)
            t1, _ = _tangent(fns, fac, x1, lam1, w, t0, None)
            cosine = _wdot(w, t1, t0)
            # a sharp turn is cut while the step may shrink; at the smallest step it is taken
            # (a corner of the path, e.g. where a contact closes)
            if cosine < options.min_cosine and ds * options.cut >= ds_min:
                turn = math.degrees(math.acos(max(-1.0, min(1.0, cosine))))
                raise ConvergenceError(f"the tangent turned by {turn:.0f} deg in one step")
            neg1 = fac.negative
            # an output crossed on the way: its point (at fixed parameter) is the next point
            crossed = [v for v in outs if (lam0 - v) * (lam1 - v) < 0.0 or
                       (lam1 == v and lam0 != v)]
            is_output = False
            if crossed:
                v = min(crossed, key=lambda u: abs(u - lam0))
                if lam1 != v:
                    th = (v - lam0) / (lam1 - lam0)
                    guess = x0 + th * (x1 - x0)
                    adapted = fns.begin_solve(guess, v, adapted) or adapted
                    xv, _, its_v, rn, r1, Kv, reference = corrector.solve(
                        guess, v, None, 1.0, lambda xx, ll, v=v: ll - v, reference, ds)
                    dist = math.sqrt(_wdot(w, np.append(xv - guess, 0.0),
                                          np.append(xv - guess, 0.0)))
                    if dist > ds:
                        raise ConvergenceError(f"the point at {v:g} is off this branch")
                    fac.factor(Kv)
                    t1, _ = _tangent(fns, fac, xv, v, w, t0, None)
                    neg1 = fac.negative
                    x1, lam1, its, K1 = xv, v, its + its_v, Kv
                is_output = True
        except ConvergenceError as exc:
            error = exc.reason
        if error:
            cuts += 1
            ds_new = ds * options.cut
            log.info("arc step %.3g from %.6g failed (%s); cutting to %.3g", ds, lam0, error,
                     ds_new)
            if ds_new < ds_min:
                raise ConvergenceError(f"arc-length step {ds_new:.3g} fell below the minimum "
                                       f"{ds_min:.3g}; last failure: {error}",
                                       step=state.index + 1, value=lam_pred)
            ds = ds_new
            continue
        events = []
        p1 = np.append(x1, lam1)
        turned = t0[-1] * t1[-1] < 0.0
        if turned:
            th, lam_turn = locate_turn(w, p0, t0, p1, t1)
            events.append(PathEvent("limit point", lam_turn, x0 + th * (x1 - x0),
                                    state.index + 1))
            log.info("limit point at %.6g", lam_turn)
        if negative is not None and neg1 is not None and neg1 != negative and not turned:
            events.append(PathEvent("bifurcation", lam1, x1, state.index + 1))
            log.info("bifurcation between %.6g and %.6g (negative eigenvalues %d -> %d)",
                     lam0, lam1, negative, neg1)
        stability = Stability((), neg1, neg1 == 0) if neg1 is not None else Stability(
            (), None, True)
        if is_output and on_converged is not None:
            stability = on_converged(x1, lam1, K1)
        negative = neg1
        if its <= options.easy_iterations:
            ds = min(ds_max, ds * options.grow)
        record = StepRecord(state.index + 1, float(lam1), its, fns.energy(x1, lam1), rn,
                            is_output, cuts)
        state = replace(state, value=float(lam1), x=x1, step=ds, index=state.index + 1,
                        previous_value=lam0, previous_x=x0, cuts=state.cuts + cuts,
                        tangent=t1, outputs=tuple(v for v in state.outputs if v != lam1),
                        force_scale=reference, adapted=adapted)
        cuts = 0
        yield PathStep(record, state, stability, tuple(events))
        if is_output and lam1 == stop:
            return
        if direction * (lam1 - start) < -length:
            raise ConvergenceError("the path turned back past the start of the schedule",
                                   step=state.index, value=lam1)
