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

A design whose forward path fails (a path that cannot pass a contact event) is a *failed
evaluation*: its objective is ten times the worst seen (plus one), its gradient the last good
evaluation's, so that the optimiser's line search steps back; the starting design's failure is
raised (there is nothing to step back to).
"""

from __future__ import annotations

import logging
from typing import Callable

import numpy as np
import scipy.optimize

from ..errors import ConvergenceError
from .problem import DesignProblem, Evaluation, WarmStart

log = logging.getLogger(__name__)

__all__ = ["FEASIBLE", "OPTIMIZERS", "Optimization"]

#: a constraint value at most this is satisfied (the optimiser's own tolerance)
FEASIBLE = 1e-6
OPTIMIZERS = ("lbfgsb", "mma")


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
            except ConvergenceError as exc:
                if not self.evaluations:
                    raise  # the starting design itself: nothing to step back to
                ev = self._failed(z, exc)
            if ev.warm is not None:
                self.warm = ev.warm
            self.add(ev)
            if self.on_evaluation is not None:
                self.on_evaluation(ev)
        if ev.forward != "failed":
            self.last_good = ev
        if self.scale is None:
            self.scale = abs(ev.objective) if ev.objective != 0.0 else 1.0
        return ev

    def _failed(self, z: np.ndarray, exc: Exception) -> Evaluation:
        # worse than every design seen, so that the optimiser's line search steps back (its
        # gradient: the last good one's)
        self.failures += 1
        worst = max(e.objective for e in self.evaluations) if self.evaluations else 1.0
        value = 10.0 * abs(worst) + 1.0
        log.warning("design at z = %s failed (%s); objective set to %g",
                    np.array2string(z, precision=4), exc, value)
        m = len(self.problem.constraints)
        good = self.last_good
        return Evaluation(z, value, np.zeros(z.size) if good is None else good.gradient.copy(),
                          {}, np.zeros(m) if good is None else good.constraints.copy(),
                          np.zeros((m, z.size)) if good is None
                          else good.constraint_gradients.copy(), "failed", {})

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
        design raises ConvergenceError; KeyboardInterrupt passes through."""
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

        res = scipy.optimize.minimize(
            fun, p.z0, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * p.n,
            callback=callback, options={"maxiter": max_iterations, "ftol": tolerance,
                                        "gtol": tolerance, "maxls": 30})
        capped = n_done[0] >= max_iterations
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
