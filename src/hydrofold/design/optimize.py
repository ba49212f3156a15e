"""The optimiser drivers of a design: L-BFGS-B (scipy, bounds) and MMA (nlopt, bounds and
inequality constraints) on the scaled variables ``z`` in [0, 1] of a
:class:`~hydrofold.design.problem.DesignProblem`.

:class:`Optimization` holds what one optimisation has done: every evaluation (answered from a
cache when the optimiser asks again for a design it has seen, or when a resumed design replays
its checkpoint), the iterations (an index into the evaluations per accepted design), the
failed evaluations and the warm start the next evaluation takes (a value it passes to
:meth:`DesignProblem.evaluate` and replaces by the evaluation's own). It knows no files: the
caller is told of each new evaluation and iteration (``on_evaluation``, ``on_iteration``) and
writes what it wants (``hydrofold design``'s checkpoint, progress lines).

An evaluation is *failed* when it raises (a forward path that cannot pass a contact event, a
state outside an energy's domain, a builder that refuses an in-bounds value, any other error;
KeyboardInterrupt passes through) or when its
gradient cannot be trusted: a differentiated state that is unstable (its exact tangent has a
negative eigenvalue) or near-singular (its lowest eigenvalue below :data:`NEAR_SINGULAR` of
the starting design's at the same temperature: a limit point of the path is near, where the
state, and the objective with it, stops depending smoothly on the design). Its objective is
ten times the worst seen (plus one), its gradient the last good evaluation's, so that the
optimiser's line search steps back; the failure and the states' stability stay in the
evaluation (``forward == "failed"``, ``failure``, ``stability``). A failure of the starting
design raises :class:`DesignFailure` (there is nothing to step back to).
"""

from __future__ import annotations

import logging
from typing import Callable

import numpy as np
import scipy.optimize

from ..errors import ConvergenceError, HydrofoldError
from .problem import DesignProblem, Evaluation, WarmStart

log = logging.getLogger(__name__)

__all__ = ["DesignFailure", "FEASIBLE", "NEAR_SINGULAR", "OPTIMIZERS", "Optimization",
           "untrusted"]

#: a constraint value at most this is satisfied (the optimiser's own tolerance)
FEASIBLE = 1e-6
OPTIMIZERS = ("lbfgsb", "mma")
#: a state whose lowest tangent eigenvalue fell below this fraction of the starting design's
#: is near-singular (a design that softens a region 100-fold lowers it 100-fold; at a fold of
#: the path it goes to zero)
NEAR_SINGULAR = 1e-3


class DesignFailure(ConvergenceError):
    """The starting design cannot be evaluated (its path fails, or its state is unstable)."""


def untrusted(ev: Evaluation, start: Evaluation | None) -> str:
    """Why the gradient of ``ev`` cannot be used ("" where it can): an unstable or
    near-singular differentiated state (against the starting design ``start``)."""
    for T, st in ev.stability.items():
        if st is None:
            continue
        if not st.stable:
            n = "some" if st.negative is None else str(st.negative)
            return f"the state at {T:g} K is unstable ({n} negative tangent eigenvalues)"
        ref = None if start is None else start.stability.get(T)
        if ref is not None and ref.eigenvalues and st.eigenvalues and ref.eigenvalues[0] > 0:
            ratio = st.eigenvalues[0] / ref.eigenvalues[0]
            if ratio < NEAR_SINGULAR:
                return (f"the state at {T:g} K is near-singular (lowest tangent eigenvalue "
                        f"{st.eigenvalues[0]:.3g}, {ratio:.2g} of the start's: a limit point "
                        "is near)")
    return ""


#: restarts of L-BFGS-B from the best design after its line search fails (see _lbfgsb)
LBFGSB_RESTARTS = 3


class Optimization:
    """One optimisation of ``problem`` (see the module docstring).

    warm : the warm start of the first evaluation not answered from the cache (None: the
        path); a resumed design passes its checkpoint's.
    on_evaluation : ``(Evaluation) -> None`` after each new evaluation (not a cached one).
    on_iteration : ``(k, Evaluation) -> None`` after each iteration ``k`` (0: the start).
    """

    def __init__(self, problem: DesignProblem, warm: WarmStart | None = None,
                 on_evaluation: Callable[[Evaluation], None] | None = None,
                 on_iteration: Callable[[int, Evaluation], None] | None = None):
        self.problem = problem
        self.warm = warm
        self.on_evaluation = on_evaluation
        self.on_iteration = on_iteration
        self.evaluations: list[Evaluation] = []
        self.iterations: list[int] = []  # index into evaluations of each iteration's design
        self.failures = 0
        self._cache: dict[bytes, Evaluation] = {}
        self.scale: float | None = None
        self.last_good: Evaluation | None = None
        self.start: Evaluation | None = None  # the first evaluation (the starting design)

    def add(self, ev: Evaluation) -> None:
        """Record an evaluation (a new one, or one read back from a checkpoint)."""
        self.evaluations.append(ev)
        self._cache[ev.z.tobytes()] = ev

    # ------------------------------------------------------------- evaluations
    def evaluate(self, z: np.ndarray) -> Evaluation:
        """The evaluation at ``z``: from the cache, else a new one (a failed one where the
        forward path fails; see the module docstring)."""
        z = np.asarray(z, dtype=float).copy()
        ev = self._cache.get(z.tobytes())
        if ev is None:
            try:
                ev = self.problem.evaluate(z, warm=self.warm)
            except Exception as exc:  # noqa: BLE001 (any error of one design fails it alone)
                # an error of the package (a path that fails, a value a builder refuses) by
                # its message; any other (a solver library's, a user function's) with its type
                reason = str(exc) if isinstance(exc, HydrofoldError) else \
                    f"{type(exc).__name__}: {exc}".splitlines()[0]
                log.debug("evaluation %d raised", len(self.evaluations), exc_info=True)
                if not self.evaluations:  # the starting design: nothing to step back to
                    raise DesignFailure(f"the starting design cannot be evaluated: "
                                        f"{reason}") from exc
                ev = self._failed(z, reason)
            else:
                if ev.warm is not None:
                    self.warm = ev.warm
                reason = untrusted(ev, self.start)
                if reason and not self.evaluations:
                    raise DesignFailure(f"the starting design's gradient cannot be used: "
                                        f"{reason}")
                if reason:
                    ev = self._failed(z, reason, ev)
            self.add(ev)
            if self.on_evaluation is not None:
                self.on_evaluation(ev)
        if self.start is None:
            self.start = ev
        if ev.forward != "failed":
            self.last_good = ev
        if self.scale is None:
            self.scale = abs(ev.objective) if ev.objective != 0.0 else 1.0
        return ev

    def _failed(self, z: np.ndarray, reason: str, ev: Evaluation | None = None) -> Evaluation:
        """The failed evaluation at ``z``: worse than every design seen, so that the
        optimiser's line search steps back (its gradient: the last good one's); ``ev``: the
        evaluation whose gradient is not to be used (its terms and stability are kept)."""
        self.failures += 1
        worst = max(e.objective for e in self.evaluations) if self.evaluations else 1.0
        value = 10.0 * abs(worst) + 1.0
        log.warning("evaluation %d failed: %s; objective set to %g (the optimiser steps "
                    "back)", len(self.evaluations), reason, value)
        m = len(self.problem.constraints)
        good = self.last_good
        return Evaluation(z, value, np.zeros(z.size) if good is None else good.gradient.copy(),
                          {} if ev is None else dict(ev.terms),
                          np.zeros(m) if good is None else good.constraints.copy(),
                          np.zeros((m, z.size)) if good is None
                          else good.constraint_gradients.copy(), "failed", {},
                          stability={} if ev is None else dict(ev.stability), failure=reason)

    def iteration(self, z: np.ndarray) -> None:
        """Record the design ``z`` as the next iteration (once)."""
        ev = self.evaluate(z)
        index = next(i for i, e in enumerate(self.evaluations) if e is ev)
        if self.iterations and self.iterations[-1] == index:
            return
        self.iterations.append(index)
        k = len(self.iterations) - 1
        log.info("iteration %d: objective %.9g, |gradient| %.3g, %s (%s)", k, ev.objective,
                 float(np.linalg.norm(ev.gradient)), ev.terms, ev.forward)
        if self.on_iteration is not None:
            self.on_iteration(k, ev)

    def best(self) -> Evaluation | None:
        """The feasible evaluation of least objective (None: none yet)."""
        ok = [e for e in self.evaluations if e.forward != "failed"
              and (not e.constraints.size or np.all(e.constraints <= FEASIBLE))]
        return min(ok, key=lambda e: e.objective) if ok else None

    # ------------------------------------------------------------- optimisers
    def run(self, optimizer: str = "lbfgsb", max_iterations: int = 60,
            tolerance: float = 1e-12) -> tuple[str, str]:
        """Optimise from the problem's ``z0``: the start is iteration 0, then ``optimizer``
        (``"lbfgsb"`` or ``"mma"``) with at most ``max_iterations`` iterations and relative
        tolerance ``tolerance`` (the objective scaled to 1 at the start). Returns the status
        (``"completed"``: the optimiser's tolerance met, ``"max_iterations"``, ``"stopped"``:
        the optimiser gave up first) and the optimiser's message. A failure of the starting
        design raises :class:`DesignFailure`; KeyboardInterrupt passes through."""
        self.iteration(self.problem.z0)
        if optimizer == "mma":
            return self._mma(max_iterations, tolerance)
        if optimizer == "lbfgsb":
            return self._lbfgsb(max_iterations, tolerance)
        raise ValueError(f"optimizer {optimizer!r} is not one of {OPTIMIZERS}")

    def _lbfgsb(self, max_iterations: int, tolerance: float) -> tuple[str, str]:
        p = self.problem
        n_done = [0]

        def fun(z):
            ev = self.evaluate(z)
            return ev.objective / self.scale, ev.gradient / self.scale

        def callback(z):
            self.iteration(z)
            n_done[0] += 1

        z, restarts = p.z0, 0
        while True:
            res = scipy.optimize.minimize(
                fun, z, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * p.n,
                callback=callback, options={"maxiter": max_iterations - n_done[0],
                                            "ftol": tolerance, "gtol": tolerance,
                                            "maxls": 30})
            capped = n_done[0] >= max_iterations
            best = self.best()
            if (res.success or capped or restarts >= LBFGSB_RESTARTS or best is None
                    or "ABNORMAL" not in str(res.message)):
                break
            # The line search found no decrease along the quasi-Newton direction: where a
            # contact or the mesh's cell counts change with the design, the objective is
            # only piecewise smooth and the curvature pairs L-BFGS-B has gathered describe
            # another piece. Start again from the best design with a fresh memory (a
            # projected-gradient step first). Measured on design-hinges at full size: one run
            # stopped so at iteration 3 (objective 4987), where others went on to 0.27.
            restarts += 1
            z = best.z
            log.info("L-BFGS-B: %s; restarting from the best design so far (objective %.9g), "
                     "restart %d of %d", res.message, best.objective, restarts,
                     LBFGSB_RESTARTS)
        return ("completed" if res.success and not capped else
                "max_iterations" if capped else "stopped"), str(res.message)

    def _mma(self, max_iterations: int, tolerance: float) -> tuple[str, str]:
        import nlopt  # noqa: PLC0415 (optional optimiser, loaded when a design asks for it)

        p = self.problem
        opt = nlopt.opt(nlopt.LD_MMA, p.n)
        opt.set_lower_bounds(np.zeros(p.n))
        opt.set_upper_bounds(np.ones(p.n))
        opt.set_maxeval(max_iterations)
        opt.set_ftol_rel(tolerance)

        def objective(z, grad):
            ev = self.evaluate(z)
            self.iteration(z)
            if grad.size:
                grad[:] = ev.gradient / self.scale
            return float(ev.objective / self.scale)

        opt.set_min_objective(objective)
        for i in range(len(p.constraints)):
            def constraint(z, grad, i=i):
                ev = self.evaluate(z)
                if grad.size:
                    grad[:] = ev.constraint_gradients[i]
                return float(ev.constraints[i])
            opt.add_inequality_constraint(constraint, 1e-8)
        opt.optimize(p.z0.copy())
        code = opt.last_optimize_result()
        done = code in (nlopt.SUCCESS, nlopt.FTOL_REACHED, nlopt.XTOL_REACHED,
                        nlopt.STOPVAL_REACHED)
        return ("completed" if done else "max_iterations" if code == nlopt.MAXEVAL_REACHED
                else "stopped"), f"nlopt result {code}"
