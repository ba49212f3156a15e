"""Newton's method on a total energy with an energy line search.

The solver takes functions (energy, gradient-and-tangent, linear solve, step cap) and knows
nothing of finite elements. Safeguards (docs/engine.md, "Newton"):

- far from convergence the tangent is the quadrature-point PSD projection (positive
  semi-definite by construction); near convergence (relative residual below
  ``exact_tangent_below``) the exact tangent is used, falling back to the projected one when
  the factorization reports it indefinite or the direction is not a descent direction;
- backtracking (Armijo) line search on the total energy, started from the largest step that
  keeps the state admissible (energy finite) and, with contact, collision free (CCD cap);
- with an iterative linear solve (Newton-Krylov), each system is solved only to the relative
  residual of Eisenstat and Walker's second forcing term, eta_k = 0.9 (|g_k| / |g_k-1|)^2
  within [1e-10, 0.1] and no tighter than half the Newton tolerance needs: accurate where
  Newton converges quadratically, loose far from the solution where an exact step is wasted
  (Eisenstat & Walker, SIAM J. Sci. Comput. 17 (1996) 16-32); direct solves ignore it;
- converged when the residual norm is below ``atol + rtol * reference``, or when the last
  update is below ``xtol`` relative to the size of the state while the residual is within
  1e3 of the tolerance (round-off stagnation);
- past ``max_iterations`` a solve whose energy is still falling steadily goes on (up to
  ``snap_iterations`` more): a snap to the next equilibrium where a branch ended.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError
from .linear import NotPositiveDefinite

log = logging.getLogger(__name__)

#: Iterations over which a solve past ``max_iterations`` must keep lowering the energy.
SNAP_WINDOW = 10


@dataclass(frozen=True)
class NewtonOptions:
    """Newton settings.

    rtol, atol : residual tolerance ``||g|| <= atol + rtol * reference`` where reference is
        ``residual_reference`` if given, else the residual norm at the start.
    xtol : update tolerance ``||dx||_inf <= xtol * max(1, ||x||_inf)``.
    max_iterations : Newton iterations before giving up.
    tangent : "auto" (projected far, exact near convergence), "exact" or "projected".
    exact_tangent_below : relative residual where "auto" switches to the exact tangent.
    armijo : sufficient-decrease constant c in E(x + a d) <= E(x) + c a g.d.
    max_backtracks : halvings of the step before the line search fails.
    snap_iterations : iterations a solve may take beyond ``max_iterations`` while it is
        still travelling downhill: while every ``SNAP_WINDOW`` iterations lower the energy by
        more than ``snap_decrease`` of its size (a snap to another equilibrium, e.g. where a
        contact slips off a corner, docs/contact.md "Contact events"). 0: off.
    snap_decrease : see ``snap_iterations``.
    linear_method : how the Newton systems are solved: "direct" (a factorization per
        iteration), "krylov" (conjugate gradients preconditioned by the last factorization,
        refactorizing when CG needs more than a few iterations: ``linear.KrylovSolver``) or
        "auto" (Krylov on large problems: ``linear.KRYLOV_FROM_UNKNOWNS``).
    """

    rtol: float = 1e-8
    atol: float = 1e-10
    xtol: float = 1e-8
    max_iterations: int = 30
    tangent: str = "auto"
    exact_tangent_below: float = 1e-2
    armijo: float = 1e-4
    max_backtracks: int = 30
    snap_iterations: int = 200
    snap_decrease: float = 1e-8
    linear_method: str = "auto"


@dataclass
class NewtonResult:
    x: np.ndarray
    converged: bool
    iterations: int
    residual_norm: float
    energy: float
    residual_history: list = field(default_factory=list)
    message: str = ""
    #: whether the potential is smooth around the solution (no contact pair within reach):
    #: the continuation's step control aims at an iteration count only there
    smooth: bool = True


def newton(x0: np.ndarray,
           energy: Callable[[np.ndarray], float],
           gradient: Callable[[np.ndarray], np.ndarray],
           gradient_and_tangent: Callable[[np.ndarray, bool], tuple],
           linear_solve: Callable,
           options: NewtonOptions = NewtonOptions(),
           max_step: Callable[[np.ndarray, np.ndarray], float] | None = None,
           residual_reference: float | None = None,
           on_iteration: Callable[[int, float], None] | None = None) -> NewtonResult:
    """Minimize ``energy`` from ``x0``.

    Parameters
    ----------
    energy : x -> total energy (``inf`` where the state is inadmissible).
    gradient : x -> gradient (free dofs).
    gradient_and_tangent : (x, projected) -> (gradient, sparse tangent in the storage the
        linear solver expects).
    linear_solve : (K, b, rtol) -> x with ``|K x - b| <= rtol |b|`` (a direct solve is
        exact); raises :class:`NotPositiveDefinite` on an indefinite K.
    max_step : (x, dx) -> largest safe fraction of dx in (0, 1] (e.g. CCD); None: 1.
    on_iteration : called with (iteration, residual norm) after each iteration.

    Raises
    ------
    ConvergenceError : inadmissible start, failed line search, too many iterations.
    """
    x = np.array(x0, dtype=float, copy=True)
    E = energy(x)
    if not np.isfinite(E):
        raise ConvergenceError("the starting state is inadmissible (J <= 0 or a gel at its "
                               "dry state somewhere)")
    energy_scale = max(abs(E), 1e-300)
    history: list[float] = []
    ref = residual_reference
    mode = options.tangent
    last_update = np.inf
    limit = options.max_iterations
    energies = [E]  # after every accepted iterate (the snap test)
    eta = FORCING_MAX
    for it in range(options.max_iterations + options.snap_iterations + 1):
        projected = mode == "projected"
        if mode == "auto":
            rel = history[-1] / ref if history and ref else np.inf
            projected = rel > options.exact_tangent_below
        g, K = gradient_and_tangent(x, projected)
        gnorm = float(np.linalg.norm(g))
        history.append(gnorm)
        if ref is None:
            ref = max(gnorm, 1e-300)
            if mode == "auto":
                projected_next = gnorm / ref > options.exact_tangent_below
                if projected_next != projected:
                    g, K = gradient_and_tangent(x, projected_next)
                    projected = projected_next
        if on_iteration is not None:
            on_iteration(it, gnorm)
        tol = options.atol + options.rtol * ref
        small_step = it > 0 and last_update <= options.xtol * max(1.0, np.max(np.abs(x)))
        # residual test; or round-off stagnation: a vanishing update with a residual within
        # three orders of the tolerance (the residual cannot fall further in float64)
        if gnorm <= tol or (small_step and gnorm <= 1e3 * tol):
            return NewtonResult(x, True, it, gnorm, E, history)
        if it == limit:
            # a solve that is still falling steadily has left a branch that ended (a
            # snap), and one whose residual still falls is converging, if slowly (a
            # contact sliding over the kinks of a piecewise-linear surface, on a soft
            # structure); cutting the step cannot help either: let it arrive
            if (limit < options.max_iterations + options.snap_iterations
                    and len(energies) > SNAP_WINDOW
                    and (energies[-SNAP_WINDOW - 1] - energies[-1]
                         > options.snap_decrease * energy_scale
                         or _residual_falling(history))):
                limit = min(limit + SNAP_WINDOW, options.max_iterations +
                            options.snap_iterations)
                log.debug("iteration %d: energy still falling, solve goes on", it)
            else:
                break
        eta = forcing_term(gnorm, history[-2] if len(history) > 1 else None, eta, tol)
        d = _direction(g, K, projected, x, gradient_and_tangent,
                       lambda M, b: linear_solve(M, b, eta))
        slope = float(g @ d)
        alpha = 1.0
        if max_step is not None:
            alpha = min(1.0, max_step(x, d))
            if not alpha > 0.0:
                raise ConvergenceError("the collision-free step is zero (surfaces touch)")
        accepted = False
        for _ in range(options.max_backtracks):
            x_try = x + alpha * d
            E_try = energy(x_try)
            if np.isfinite(E_try):
                if E_try <= E + options.armijo * alpha * slope:
                    accepted = True
                    break
                # near convergence the predicted decrease (the Newton decrement -g.d) falls
                # below the rounding error of the energy, which sums terms that cancel (about
                # 1e-9 of it on stiff problems): there the full step is taken when it reduces
                # the residual
                if alpha == 1.0 and -slope <= 1e-6 * energy_scale:
                    if np.linalg.norm(gradient(x_try)) < gnorm:
                        accepted = True
                        break
            alpha *= 0.5
        if not accepted:
            raise ConvergenceError(f"line search failed after {options.max_backtracks} "
                                   f"halvings (residual {gnorm:.3e})")
        if alpha == 1.0 and _stalled(history):
            alpha, x_try, E_try = _extend(x, d, E_try, energy, max_step)
        log.debug("Newton iteration %d: residual %.3e, %s tangent, step %.3g of |dx| %.3g",
                  it, gnorm, "projected" if projected else "exact", alpha,
                  float(np.max(np.abs(d))))
        last_update = float(np.max(np.abs(alpha * d)))
        x, E = x_try, E_try
        energies.append(E)
        energy_scale = max(energy_scale, abs(E))
    raise ConvergenceError(f"no convergence in {it} iterations "
                           f"(residual {history[-1]:.3e}, tolerance {tol:.3e})")


FORCING_MAX, FORCING_MIN, FORCING_GAMMA = 0.1, 1e-10, 0.9


#: Iterations over which a residual that fell by less than 10 % counts as stalled.
STALL_WINDOW = 3


def _stalled(history: list[float]) -> bool:
    """Whether the residual fell by less than 10 % over the last ``STALL_WINDOW``
    iterations."""
    return (len(history) > STALL_WINDOW
            and history[-1] >= 0.9 * history[-1 - STALL_WINDOW])


def _extend(x, d, E_full, energy, max_step, max_doublings: int = 10):
    """The full Newton step ``d`` doubled while the energy keeps falling (and the move
    stays admissible and collision free): (alpha, x + alpha d, its energy).

    For a solve whose residual has stalled while every full step is accepted: the tangent
    overestimates the curvature along ``d``, so each step is a small, constant slide down a
    nearly straight slope. Measured on the bundled swiss-roll at full size, where a sliding
    contact has a tangent change at every vertex of the linear surface it crosses: 30
    iterations of full steps of |dx| 7.5e-5 with the residual fixed at 1.3e-7 (tolerance
    1.7e-9), until the step was cut below its minimum."""
    alpha, E = 1.0, E_full
    for _ in range(max_doublings):
        trial = 2.0 * alpha
        if max_step is not None and max_step(x, trial * d) < 1.0:
            break
        E_trial = energy(x + trial * d)
        if not (np.isfinite(E_trial) and E_trial < E):
            break
        alpha, E = trial, E_trial
    if alpha > 1.0:
        log.debug("stalled residual: the full step extended %g times", alpha)
    return alpha, x + alpha * d, E


def _residual_falling(history: list[float]) -> bool:
    """Whether the smallest residual of the last ``SNAP_WINDOW`` iterations is at most half
    the smallest of the window before: linear convergence at a rate of 0.93 or better."""
    if len(history) < 2 * SNAP_WINDOW:
        return False
    return min(history[-SNAP_WINDOW:]) <= 0.5 * min(history[-2 * SNAP_WINDOW:-SNAP_WINDOW])


def forcing_term(gnorm: float, gnorm_before: float | None, eta_before: float, tol: float) -> float:
    """Eisenstat-Walker forcing term (choice 2, with its safeguard against a sudden drop)."""
    if gnorm_before is None or not gnorm_before > 0.0:
        eta = FORCING_MAX
    else:
        eta = FORCING_GAMMA * (gnorm / gnorm_before) ** 2
        if FORCING_GAMMA * eta_before**2 > 0.1:
            eta = max(eta, FORCING_GAMMA * eta_before**2)
    # no more accuracy than the Newton tolerance needs: |g + K d| <= tol / 2
    eta = max(eta, 0.5 * tol / max(gnorm, 1e-300))
    return float(min(FORCING_MAX, max(FORCING_MIN, eta)))


def _direction(g, K, projected, x, gradient_and_tangent, linear_solve):
    """A descent direction: Newton on K; else on the projected tangent; else on the projected
    tangent shifted by tau I (a PSD tangent can be singular: a mechanism); else -g."""

    def descent(M):
        try:
            d = linear_solve(M, -g)
        except NotPositiveDefinite:
            return None
        return d if float(g @ d) < 0.0 else None

    d = descent(K)
    if d is not None:
        return d
    Kp = K if projected else gradient_and_tangent(x, True)[1]
    if not projected:
        d = descent(Kp)
        if d is not None:
            return d
    scale = float(np.max(np.abs(Kp.diagonal()))) or 1.0
    eye = sp.identity(Kp.shape[0], format="csr")
    for tau in scale * 10.0 ** np.arange(-8, 3):
        d = descent(sp.csr_matrix(Kp + tau * eye))
        if d is not None:
            return d
    return -g / max(1.0, float(np.linalg.norm(g)))
